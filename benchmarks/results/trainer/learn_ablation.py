"""One gradient step on a fixed minibatch, 400 in a scan, with less and less of it: the
trainer's sgd_step (clip, Adam, lr schedule, target bookkeeping), the optimiser chain
alone, Adam alone, plain SGD. Run: python benchmarks/results/trainer/learn_ablation.py
(output: learn_ablation.txt)."""
import time, sys, jax, jax.numpy as jnp, optax
sys.path.insert(0, __import__("os").path.join(__import__("os").path.dirname(__file__), "..", "..", ".."))
from jaxnav.dqn import Trainer, sgd_step, td_loss
from jaxnav.config import TrainConfig
c = TrainConfig(); tr = Trainer(c)
state = tr.init(jax.random.key(0)); one = jax.tree.map(lambda x: x[0], state)
batch = {"obs": one.obs[:256], "next_obs": one.obs[256:], "action": jnp.zeros(256, jnp.int32), "reward": jnp.ones(256), "discount": jnp.ones(256)*.99}
def mk(opt):
    st0 = opt.init(one.params)
    @jax.jit
    def f(p, tp, key):
        def body(carry, k):
            p, st = carry
            g = jax.grad(lambda q: td_loss(tr.network, c, q, tp, batch, k)[0])(p)
            u, st = opt.update(g, st, p)
            return (optax.apply_updates(p, u), st), None
        return jax.lax.scan(body, (p, st0), jax.random.split(key, 400))[0]
    return f
@jax.jit
def full(p, tp, key):
    def body(carry, k): return sgd_step(tr.network, tr.optimizer, c, carry, batch, k)[0], None
    return jax.lax.scan(body, (p, tp, tr.optimizer.init(p), jnp.int32(0)), jax.random.split(key, 400))[0]
fns = {"full": full, "clip+adam+sched": mk(tr.optimizer), "adam": mk(optax.adam(3e-4)), "sgd": mk(optax.sgd(1e-9))}
args = (one.params, one.target_params, one.key)
for f in fns.values(): jax.block_until_ready(f(*args))
for r in range(3):
    out=[]
    for n,f in fns.items():
        b=1e9
        for _ in range(3):
            t=time.perf_counter(); jax.block_until_ready(f(*args)); b=min(b,time.perf_counter()-t)
        out.append(f"{n} {b/400*1e6:.0f}us")
    print("  ".join(out))
