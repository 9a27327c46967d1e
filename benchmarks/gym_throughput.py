"""Decisions per second through the Gymnasium adapters: one ``JaxNavGymEnv`` and the
native ``JaxNavVectorEnv`` (``gymnasium.make_vec``) at several batch sizes, host
round trips included (what an SB3 / CleanRL loop pays).

    python benchmarks/gym_throughput.py [--envs 1 64 256] [--steps 200] [--json OUT]
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import gymnasium  # noqa: E402

import jaxnav.gym  # noqa: E402,F401


def bench_single(steps: int) -> float:
    env = gymnasium.make("jaxnav/Nav-v0", vehicle="agv").unwrapped
    env.reset(seed=0)
    env.step(2)  # compile
    t0 = time.perf_counter()
    for t in range(steps):
        _, _, terminated, truncated, _ = env.step(t % 5)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def bench_vector(num_envs: int, steps: int) -> float:
    envs = gymnasium.make_vec("jaxnav/Nav-v0", num_envs=num_envs, vehicle="agv")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    envs.step(rng.integers(0, 5, num_envs))  # compile
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(rng.integers(0, 5, num_envs))
    return steps * num_envs / (time.perf_counter() - t0)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--envs", nargs="+", type=int, default=[1, 64, 256])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    rows = [{"adapter": "JaxNavGymEnv", "num_envs": 1, "decisions_per_s": round(bench_single(args.steps))}]
    for n in args.envs:
        rows.append({"adapter": "JaxNavVectorEnv", "num_envs": n,
                     "decisions_per_s": round(bench_vector(n, args.steps))})
    for row in rows:
        print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": f"{platform.machine()} {os.cpu_count()} cores", "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
