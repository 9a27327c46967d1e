"""Onboard decision latency (NumPy only): scan resampling + observation + Q-network
forward + temporary waypoint + guidance + PID, i.e. one ``Autonomy.step`` at an agent
tick with the gate open (the most expensive call).

    python benchmarks/onboard_latency.py --policy runs/NAME/policy.npz [--calls 5000] [--json OUT]
"""

import argparse
import json
import math
import os
import platform
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from jaxnav.onboard import Agent, Autonomy  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--policy", required=True)
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    agent = Agent(args.policy)
    auto = Autonomy(agent, "wamv", [(40.43, -86.86), (40.431, -86.86)], agent_period_s=0.0)
    rng = np.random.default_rng(0)
    scans = rng.uniform(2.0, 15.0, (args.calls, 360))  # 360-beam raw scan, gate open (min < 10 m)
    times = []
    for k in range(args.calls):
        t0 = time.perf_counter()
        auto.step(k * 0.1, 40.43 + 1e-7 * k, -86.86, 0.0, 1.0, scans[k], -math.pi, math.pi / 180)
        times.append(time.perf_counter() - t0)
    us = np.asarray(times[100:]) * 1e6
    result = {"benchmark": "onboard_latency", "machine": f"{platform.machine()} {os.cpu_count()} CPU",
              "numpy": np.__version__, "calls": len(us), "p50_us": float(np.percentile(us, 50)),
              "p99_us": float(np.percentile(us, 99)), "mean_us": float(us.mean()),
              "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
              "jax_imported": "jax" in sys.modules}
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
