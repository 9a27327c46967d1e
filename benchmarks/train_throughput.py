"""Trainer throughput in control steps per second (0.1 s of simulated time each), and where
the time of a chunk goes.

    python benchmarks/train_throughput.py [--preset fast] [--set NAME=VALUE ...]
        [--sweep-envs 256 1024] [--chunks 2] [--profile DIR] [--json OUT]
    python benchmarks/train_throughput.py --compare-overlap ROUNDS [--overlap K] [--chunks C] [--json OUT]

For each config (the CLI's config, or one per ``--sweep-envs`` value), builds the Trainer
exactly as ``python -m jaxnav.train`` does, compiles a chunk (reported separately), then
times ``--chunks`` chunks. The same chunk is then split into its two halves, each timed
alone over as many iterations: the environment (epsilon-greedy act + ``batch_step``) and
learning (replay insert + ``updates_per_iteration`` gradient steps), each through the
Trainer's own ``act`` / ``learn``, so the split says
where the time goes. ``--profile DIR`` also writes a ``jax.profiler`` trace of one chunk
(open with Perfetto) and prints the slowest XLA ops.

Also printed: each half's CPU seconds, the gradient step's network arithmetic alone (the
TD loss's value and gradient on one fixed minibatch, plain SGD) with its FLOP count, and a
bound: the env half as it is plus that arithmetic, spread over every core with none idle,
as control steps/s of one seed (``benchmarks/results/trainer/README.md``).
"""

import dataclasses
import functools
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks._profile import traced  # noqa: E402
from jaxnav import replay as R  # noqa: E402
from jaxnav.dqn import Trainer, td_loss  # noqa: E402
from jaxnav.env import NUM_ACTIONS  # noqa: E402
from jaxnav.train import build_parser, config_from_args  # noqa: E402


def _best_time(fn, *args, repeats=3):
    """(best wall seconds, process CPU seconds of that call) over ``repeats`` calls."""
    jax.block_until_ready(fn(*args))
    best, cpu = float("inf"), float("nan")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn(*args))
        wall = time.perf_counter() - t0
        if wall < best:
            best, cpu = wall, time.process_time() - c0
    return best, cpu


def chunk_halves(trainer: Trainer, state):
    """Seed 0's chunk split into its halves, each one call over a chunk's iterations:
    -> (env(), the actors' half: epsilon-greedy act + ``batch_step``; learn(), the
    learner's: replay insert + ``learn``, its 1 M-row replay donated and threaded from
    call to call as the trainer does; an undonated one is copied on every call, about
    100 ms here). Each returns its outputs, not yet waited for."""
    c = trainer.config
    one = jax.tree.map(lambda x: x[0], state)  # seed 0
    iterations = c.iterations_per_chunk

    @jax.jit
    def env_part(s):
        def body(carry, k):
            env_state, obs = carry
            k_explore, k_random, k_step = jax.random.split(k, 3)
            _, _, actions = trainer.act(s.replace(obs=obs), k_explore, k_random)
            obs, env_state, *_ = trainer.env.batch_step(k_step, env_state, actions, trainer.env_params,
                                                        trainer.num_resets)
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

    buffer = jax.tree.map(jnp.copy, one.buffer)
    without_buffer = one.replace(buffer=None)

    def learn():
        nonlocal buffer
        buffer, learner = learn_part(buffer, without_buffer)
        return learner

    return (lambda: env_part(one)), learn


def split_timings(trainer: Trainer, state):
    """((wall, CPU) seconds of the environment half, (wall, CPU) of the learning half) for
    one chunk's worth of iterations, each alone."""
    env, learn = chunk_halves(trainer, state)
    return _best_time(env), _best_time(learn)


def network_flops(trainer: Trainer, params) -> float:
    """Floating-point operations of one gradient step's network arithmetic: the forward
    passes of the TD loss (online on obs, target on next_obs, and the online argmax on
    next_obs when double) plus the backward of the first (2 x its forward), counting the
    multiply-adds of every Dense kernel."""
    c = trainer.config
    kernels = [x for path, x in jax.tree_util.tree_leaves_with_path(params) if "kernel" in jax.tree_util.keystr(path)]
    forward = sum(2 * x.shape[-2] * x.shape[-1] for x in kernels) * c.batch_size
    return forward * ((3 if c.double else 2) + 2)


def arithmetic_floor(trainer: Trainer, state, steps: int):
    """Seconds for ``steps`` gradient steps that keep only the TD loss's value and gradient
    on one fixed minibatch, applied as plain SGD: no sampling, clipping, Adam or target
    bookkeeping. What the networks' arithmetic alone costs through XLA:CPU at these shapes."""
    c = trainer.config
    one = jax.tree.map(lambda x: x[0], state)
    batch = {"obs": one.obs[:c.batch_size], "next_obs": one.obs[:c.batch_size][::-1],
             "action": jnp.arange(c.batch_size, dtype=jnp.int32) % NUM_ACTIONS,
             "reward": jnp.ones(c.batch_size), "discount": jnp.full(c.batch_size, c.gamma)}

    @jax.jit
    def run(params, target_params, key):
        def body(p, k):
            grads = jax.grad(lambda q: td_loss(trainer.network, c, q, target_params, batch, k)[0])(p)
            return jax.tree.map(lambda w, g: w - 1e-9 * g, p, grads), None

        return jax.lax.scan(body, params, jax.random.split(key, steps))[0]

    return _best_time(run, one.params, one.target_params, one.key)


def profile_chunk(trainer: Trainer, state, out_dir: str, top: int = 15):
    return traced(lambda: trainer.run_chunk(state)[0], out_dir, top)


def bench(config, chunks: int, profile_dir=None) -> dict:
    trainer = Trainer(config)
    t0 = time.perf_counter()
    state = trainer.init(jax.random.key(config.seed))
    state, _ = trainer.run_chunk(state)
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(chunks):
        state, _ = trainer.run_chunk(state)
    jax.block_until_ready(state)
    run_s = time.perf_counter() - t0
    decisions = chunks * trainer.steps_per_chunk * config.num_seeds
    (env_s, env_cpu), (learn_s, learn_cpu) = split_timings(trainer, state)
    grad_steps = config.iterations_per_chunk * config.updates_per_iteration
    floor_s, floor_cpu = arithmetic_floor(trainer, state, grad_steps)
    flops = network_flops(trainer, jax.tree.map(lambda x: x[0], state.params))
    # The environment half as it is, the learning half reduced to its network arithmetic,
    # the two side by side with every core busy: with today's env half, no chunk of this
    # config can take less. One seed's (the halves are timed on seed 0 alone).
    best_chunk_s = (env_cpu + floor_cpu) / os.cpu_count()
    row = {"num_envs": config.num_envs, "num_seeds": config.num_seeds,
           "updates_per_iteration": config.updates_per_iteration, "batch_size": config.batch_size,
           "control_steps_per_s": decisions * config.agent_period_steps / run_s, "decisions_per_s": decisions / run_s,
           "gradient_steps_per_s": chunks * config.iterations_per_chunk * config.updates_per_iteration
           * config.num_seeds / run_s,
           "chunk_s": run_s / chunks, "compile_plus_first_chunk_s": compile_s,
           "chunk_env_alone_s": env_s, "chunk_learn_alone_s": learn_s,
           "chunk_env_alone_cpu_s": env_cpu, "chunk_learn_alone_cpu_s": learn_cpu,
           "chunk_network_only_s": floor_s, "chunk_network_only_cpu_s": floor_cpu,
           "gradient_step_s": learn_s / grad_steps, "gradient_step_network_only_s": floor_s / grad_steps,
           "network_flops_per_gradient_step": flops, "network_only_gflops_per_s": flops * grad_steps / floor_s / 1e9,
           "bound_control_steps_per_s": trainer.steps_per_chunk * config.agent_period_steps / best_chunk_s}
    if profile_dir:
        _, row["profile_top_ops"] = profile_chunk(trainer, state, profile_dir)
    return row


def compare_overlap(config, rounds: int, chunks: int, overlap: int) -> dict:
    """The config's trainer in step (``overlap`` 0) and with ``overlap``, in one process,
    ``chunks`` chunks of each in turn for ``rounds`` rounds: the machine's drift hits both
    alike. -> the control steps/s of every round of each, their medians and the median
    paired ratio."""
    trainers = {on: Trainer(dataclasses.replace(config, overlap=k)) for on, k in ((False, 0), (True, overlap))}
    states = {}
    for on, trainer in trainers.items():
        states[on], _ = trainer.run_chunk(trainer.init(jax.random.key(config.seed)))
        jax.block_until_ready(states[on])
    rates = {False: [], True: []}
    for _ in range(rounds):
        for on, trainer in trainers.items():
            t0 = time.perf_counter()
            for _ in range(chunks):
                states[on], _ = trainer.run_chunk(states[on])
            jax.block_until_ready(states[on])
            rates[on].append(chunks * trainer.steps_per_chunk * config.agent_period_steps * config.num_seeds
                             / (time.perf_counter() - t0))
    median = lambda xs: float(sorted(xs)[len(xs) // 2])  # noqa: E731
    return {"sequential_control_steps_per_s": rates[False], "overlap_control_steps_per_s": rates[True],
            "sequential_median": median(rates[False]), "overlap_median": median(rates[True]),
            "median_paired_ratio": median([b / a for a, b in zip(rates[False], rates[True])])}


def main():
    parser = build_parser()
    parser.add_argument("--sweep-envs", nargs="+", type=int, default=None)
    parser.add_argument("--chunks", type=int, default=2)
    parser.add_argument("--profile", default=None, metavar="DIR")
    parser.add_argument("--json", default=None)
    parser.add_argument("--compare-overlap", type=int, default=0, metavar="ROUNDS",
                        help="time the config with overlap off and on in turn, ROUNDS rounds of --chunks chunks each")
    args = parser.parse_args()
    base = config_from_args(args)
    if args.compare_overlap:
        # --overlap K picks the K compared (20 if the config runs in step).
        row = compare_overlap(base, args.compare_overlap, args.chunks, base.overlap or 20)
        row["overlap"] = base.overlap or 20
        for name in ("sequential", "overlap"):
            print(f"{name:10s} " + " ".join(f"{r / 1e6:.2f}" for r in row[f"{name}_control_steps_per_s"])
                  + f"  median {row[f'{name}_median'] / 1e6:.2f} M control steps/s", flush=True)
        print(f"median paired ratio (overlap / sequential): {row['median_paired_ratio']:.2f}")
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"machine": f"{platform.machine()} {os.cpu_count()} cores", "device": str(jax.devices()[0]),
                           "jax": jax.__version__, "config": base.to_json(), "compare_overlap": row}, fh, indent=2)
        return
    configs = [base] if not args.sweep_envs else [dataclasses.replace(base, num_envs=n) for n in args.sweep_envs]
    rows = []
    for config in configs:
        row = bench(config, args.chunks, args.profile)
        rows.append(row)
        print(f"envs={row['num_envs']:5d} seeds={row['num_seeds']} {row['control_steps_per_s']:10,.0f} control-steps/s "
              f"{row['gradient_steps_per_s']:7,.0f} grad-steps/s  chunk {row['chunk_s']:.3f} s "
              f"(env alone {row['chunk_env_alone_s']:.3f} s, learning alone {row['chunk_learn_alone_s']:.3f} s)  "
              f"compile+first {row['compile_plus_first_chunk_s']:.1f} s", flush=True)
        print(f"    CPU s per chunk: env {row['chunk_env_alone_cpu_s']:.3f}, learning {row['chunk_learn_alone_cpu_s']:.3f}, "
              f"its network arithmetic alone {row['chunk_network_only_cpu_s']:.3f} -> at most "
              f"{row['bound_control_steps_per_s']:,.0f} control-steps/s on {os.cpu_count()} cores; "
              f"gradient step {row['gradient_step_s'] * 1e6:.0f} us, its network arithmetic alone "
              f"{row['gradient_step_network_only_s'] * 1e6:.0f} us "
              f"({row['network_flops_per_gradient_step'] / 1e6:.1f} MFLOP, {row['network_only_gflops_per_s']:.1f} GFLOP/s)",
              flush=True)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "device": str(jax.devices()[0]),
           "jax": jax.__version__, "config": base.to_json(), "results": rows}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
