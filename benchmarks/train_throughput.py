"""Trainer throughput in control steps per second (0.1 s of simulated time each), and where
the time of a chunk goes.

    python benchmarks/train_throughput.py [--preset fast] [--set NAME=VALUE ...]
        [--sweep-envs 256 1024] [--chunks 2] [--profile DIR] [--json OUT]

For each config (the CLI's config, or one per ``--sweep-envs`` value), builds the Trainer
exactly as ``python -m jaxnav.train`` does, compiles a chunk (reported separately), then
times ``--chunks`` chunks. The same chunk is then split into its two halves, each timed
alone over as many iterations: the environment (epsilon-greedy act + ``batch_step``) and
learning (replay insert + ``updates_per_iteration`` gradient steps), each through the
Trainer's own ``act`` / ``learn``, so the split says
where the time goes. ``--profile DIR`` also writes a ``jax.profiler`` trace of one chunk
(open with Perfetto) and prints the slowest XLA ops.
"""

import collections
import dataclasses
import glob
import gzip
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from jaxnav import replay as R  # noqa: E402
from jaxnav.dqn import Trainer  # noqa: E402
from jaxnav.train import build_parser, config_from_args  # noqa: E402


def _best_time(fn, *args, repeats=3):
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def split_timings(trainer: Trainer, state):
    """(env seconds, learn seconds) for one chunk's worth of iterations, each alone."""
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

    @jax.jit
    def learn_part(s):
        def body(carry, k):
            buffer, learner = carry
            item = {"obs": s.obs, "action": jnp.zeros(c.num_envs, jnp.int32), "reward": jnp.zeros(c.num_envs),
                    "next_obs": s.obs, "discount": jnp.zeros(c.num_envs)}
            buffer = R.add_masked(buffer, item, jnp.ones(c.num_envs, bool))
            learner, _ = trainer.learn(buffer, learner, k)
            return (buffer, learner), None

        learner = (s.params, s.target_params, s.opt_state, s.updates)
        return jax.lax.scan(body, (s.buffer, learner), jax.random.split(s.key, iterations))[0]

    return _best_time(env_part, one), _best_time(learn_part, one)


def profile_chunk(trainer: Trainer, state, out_dir: str, top: int = 15):
    jax.profiler.start_trace(out_dir, create_perfetto_trace=True)
    state, _ = trainer.run_chunk(state)
    jax.block_until_ready(state)
    jax.profiler.stop_trace()
    traces = sorted(glob.glob(os.path.join(out_dir, "**", "*.trace.json.gz"), recursive=True))
    events = [e for e in json.load(gzip.open(traces[-1]))["traceEvents"] if e.get("ph") == "X"]
    total = collections.Counter()
    for e in events:
        if not e["name"].startswith(("ThunkExecutor", "$", "Pjit", "Slinky")):
            total[e["name"]] += e["dur"]
    ops = [{"op": name, "ms": us / 1e3} for name, us in total.most_common(top)]
    for row in ops:
        print(f"    {row['ms']:9.2f} ms  {row['op']}")
    return state, ops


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
    env_s, learn_s = split_timings(trainer, state)
    row = {"num_envs": config.num_envs, "num_seeds": config.num_seeds,
           "updates_per_iteration": config.updates_per_iteration, "batch_size": config.batch_size,
           "control_steps_per_s": decisions * config.agent_period_steps / run_s, "decisions_per_s": decisions / run_s,
           "gradient_steps_per_s": chunks * config.iterations_per_chunk * config.updates_per_iteration
           * config.num_seeds / run_s,
           "chunk_s": run_s / chunks, "compile_plus_first_chunk_s": compile_s,
           "chunk_env_alone_s": env_s, "chunk_learn_alone_s": learn_s}
    if profile_dir:
        _, row["profile_top_ops"] = profile_chunk(trainer, state, profile_dir)
    return row


def main():
    parser = build_parser()
    parser.add_argument("--sweep-envs", nargs="+", type=int, default=None)
    parser.add_argument("--chunks", type=int, default=2)
    parser.add_argument("--profile", default=None, metavar="DIR")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    base = config_from_args(args)
    configs = [base] if not args.sweep_envs else [dataclasses.replace(base, num_envs=n) for n in args.sweep_envs]
    rows = []
    for config in configs:
        row = bench(config, args.chunks, args.profile)
        rows.append(row)
        print(f"envs={row['num_envs']:5d} seeds={row['num_seeds']} {row['control_steps_per_s']:10,.0f} control-steps/s "
              f"{row['gradient_steps_per_s']:7,.0f} grad-steps/s  chunk {row['chunk_s']:.3f} s "
              f"(env alone {row['chunk_env_alone_s']:.3f} s, learning alone {row['chunk_learn_alone_s']:.3f} s)  "
              f"compile+first {row['compile_plus_first_chunk_s']:.1f} s", flush=True)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "device": str(jax.devices()[0]),
           "jax": jax.__version__, "config": base.to_json(), "results": rows}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
