"""Onboard decision latency (NumPy only): GPS fix + compass -> ENU, scan resampling,
observation, Q-network forward, temporary waypoint (ENU and lat/lon), guidance, PID and
thrust allocation, i.e. one ``Autonomy.step`` of the WAM-V at an agent tick with the
gate open (the most expensive call).

Two scans: ``land`` (360 beams over 360 deg, every beam a return at 2-15 m) and
``water`` (the same with 80 % of the beams +inf, no echo, as a LiDAR over open water
reports them, ROS REP 117). Each is timed ``--repeats`` times over ``--calls`` calls;
the figure is the median over repeats of each repeat's median (this VM's timings move
by a few percent from run to run).

    python benchmarks/onboard_latency.py --policy runs/NAME/policy.npz [--calls 5000] [--json OUT]
        [--imu] [--scan-memory K] [--track-obstacles K]

``--imu`` feeds the IMU's pitch and roll (1 and -0.5 degrees) so that every call runs the
water rejection over the 360 raw beams; ``--scan-memory K`` folds in the returns of the K
previous ticks (``Autonomy(scan_memory=K)``); ``--shared`` times the simulator's own
functions (``Autonomy(fused=False)``) instead of the vehicle's fused path, the same numbers.
``--track-obstacles K`` tracks the raw scan's obstacles in K slots (``Autonomy(track_obstacles=K)``):
on these random scans every return is its own cluster, 360 (land) or about 72 (water) a
tick, and the tracks churn, the tracker's worst case.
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

# CPython on a Jetson Nano's Cortex-A57 (1.43 GHz, in-order-ish 3-wide) against one core
# of a current x86 server: pyperformance-style interpreter benchmarks run 4-6x slower
# there. The decision is interpreter-bound (NumPy dispatch and Python calls, not flops),
# so that factor is the expected one. An estimate: no Jetson was measured.
JETSON_NANO_FACTOR = (4.0, 6.0)


def time_calls(agent, scans, warmup=100, imu=False, scan_memory=None, fused=True, track_obstacles=0):
    # Every call is an agent tick: the clock advances one agent period per call (the
    # policy's own, which a scan-history policy requires), the fix a little.
    auto = Autonomy(agent, "wamv", [(40.43, -86.86), (40.431, -86.86)], max_scan_age_s=math.inf,
                    scan_memory=scan_memory, fused=fused, track_obstacles=track_obstacles)
    period = auto.agent_period_s
    attitude = (1.0, -0.5) if imu else (None, None)
    times = []
    for k, scan in enumerate(scans):
        t0 = time.perf_counter()
        auto.step(k * period, 40.43 + 1e-7 * k, -86.86, 0.0, 1.0, scan, -math.pi, math.pi / 180, None, *attitude)
        times.append(time.perf_counter() - t0)
    return np.asarray(times[warmup:]) * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--policy", required=True)
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    parser.add_argument("--imu", action="store_true", help="feed pitch and roll: the water rejection runs")
    parser.add_argument("--scan-memory", type=int, default=None, help="default: the WAM-V preset's (2)")
    parser.add_argument("--shared", action="store_true", help="time Autonomy(fused=False): the simulator's functions")
    parser.add_argument("--track-obstacles", type=int, default=0, metavar="K", help="Autonomy(track_obstacles=K)")
    args = parser.parse_args()
    if args.calls <= 100 or args.repeats < 1:
        parser.error("--calls must be over 100 (the first 100 are warm-up) and --repeats at least 1")
    agent = Agent(args.policy)
    # The runtime's own footprint: the interpreter, NumPy, the weights and a warmed-up
    # Autonomy, before this script allocates its banks of test scans.
    time_calls(agent, np.full((200, 360), 5.0), fused=not args.shared)
    runtime_rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rng = np.random.default_rng(0)
    land = rng.uniform(2.0, 15.0, (args.calls, 360))  # gate open: min < 10 m
    water = land.copy()
    water[rng.uniform(size=water.shape) < 0.8] = np.inf
    result = {"benchmark": "onboard_latency", "machine": f"{platform.machine()} {os.cpu_count()} CPU",
              "python": platform.python_version(), "numpy": np.__version__, "calls": args.calls - 100,
              "repeats": args.repeats, "imu": args.imu, "scan_memory": args.scan_memory,
              "path": "shared" if args.shared else "fused", "track_obstacles": args.track_obstacles}
    for name, scans in (("land", land), ("water", water)):
        runs = [time_calls(agent, scans, imu=args.imu, scan_memory=args.scan_memory, fused=not args.shared,
                           track_obstacles=args.track_obstacles)
                for _ in range(args.repeats)]
        p50 = [float(np.percentile(us, 50)) for us in runs]
        p99 = [float(np.percentile(us, 99)) for us in runs]
        result[name] = {"p50_us": float(np.median(p50)), "p99_us": float(np.median(p99)),
                        "p50_us_each_repeat": p50, "mean_us": float(np.mean([us.mean() for us in runs]))}
    result["p50_us"], result["p99_us"] = result["land"]["p50_us"], result["land"]["p99_us"]
    result["jetson_nano_p50_us_estimate"] = [round(result["p50_us"] * f) for f in JETSON_NANO_FACTOR]
    result["runtime_peak_rss_mb"] = runtime_rss_mb
    result["peak_rss_mb_with_test_scans"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result["jax_imported"] = "jax" in sys.modules
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
