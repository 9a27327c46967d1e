"""The default chunk's two halves (as train_throughput.py splits them) alone, one after the
other, and side by side from two threads, beside the whole in-step chunk (seconds).

    python benchmarks/results/trainer/overlap_probe.py
"""
import functools, os, sys, threading, time
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
import jax, jax.numpy as jnp
from jaxnav.dqn import Trainer
from jaxnav.train import build_parser, config_from_args
from jaxnav import replay as R
c = config_from_args(build_parser().parse_args(["--overlap", "0"]))  # the in-step chunk
trainer = Trainer(c)
state = trainer.init(jax.random.key(0))
state, _ = trainer.run_chunk(state); state, _ = trainer.run_chunk(state)
jax.block_until_ready(state)
one = jax.tree.map(lambda x: x[0], state)
iterations = c.iterations_per_chunk
@jax.jit
def env_part(s):
    def body(carry, k):
        env_state, obs = carry
        k_explore, k_random, k_step = jax.random.split(k, 3)
        _, _, actions = trainer.act(s.replace(obs=obs), k_explore, k_random)
        obs, env_state, *_ = trainer.env.batch_step(k_step, env_state, actions, trainer.env_params, trainer.num_resets)
        return (env_state, obs), None
    return jax.lax.scan(body, (s.env_state, s.obs), jax.random.split(s.key, iterations))[0]
@functools.partial(jax.jit, donate_argnums=0)
def learn_part(buffer, s):
    def body(carry, k):
        buffer, learner = carry
        item = {"obs": s.obs, "action": jnp.zeros(c.num_envs, jnp.int32), "reward": jnp.zeros(c.num_envs),
                "next_obs": s.obs, "discount": jnp.zeros(c.num_envs)}
        buffer = R.add_masked(buffer, item, jnp.ones(c.num_envs, bool))
        learner, _ = trainer.learn(buffer, learner, k)
        return (buffer, learner), None
    learner = (s.params, s.target_params, s.opt_state, s.updates)
    return jax.lax.scan(body, (buffer, learner), jax.random.split(s.key, iterations))[0]
buf = [jax.tree.map(jnp.copy, one.buffer)]
s_nb = one.replace(buffer=None)
def learn():
    buf[0], l = learn_part(buf[0], s_nb); jax.block_until_ready(l)
def env():
    jax.block_until_ready(env_part(one))
env(); learn()
def chunk_full():
    global state
    state, _ = trainer.run_chunk(state); jax.block_until_ready(state)
for rep in range(4):
    t = time.perf_counter(); env(); te = time.perf_counter() - t
    t = time.perf_counter(); learn(); tl = time.perf_counter() - t
    t = time.perf_counter(); th = threading.Thread(target=learn); th.start(); env(); th.join(); tb = time.perf_counter() - t
    t = time.perf_counter(); chunk_full(); tc = time.perf_counter() - t
    print(f"env {te:.3f} learn {tl:.3f} sum {te+tl:.3f} threads-both {tb:.3f} full-chunk {tc:.3f}", flush=True)
