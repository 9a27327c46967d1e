"""What the look-ahead check costs on the vehicle (NumPy only): each check of
``Autonomy(check=True)`` (its perceived world, the remembered returns' discs and
``lookahead.check_action``) timed through the self-test's crossing encounter
(``python -m jaxnav.onboard --selftest --check --lidar-beams 120``), per vehicle, with the
encounter's outcome beside it.

    python benchmarks/lookahead_cost.py --policy P.npz [--vehicles agv wamv bream] [--check-memory 0 10]
        [--vessel-scale GAP FIT MARGIN SHAPE] [--json OUT]

--vessel-scale times the vessels' check with four of its ``lookahead.CheckScale`` numbers
replaced (session 27's: ``0.3 1.5 0.2 faces``); the others stay the shipped ones.

The check runs at agent ticks (2 Hz at most): with the gate open each call predicts 13 plans
over the preset's horizon (100 control steps, 10 s); with it
closed (``closed_*``) the path follower's course, and the 13 plans only where it comes
within the margin.
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jaxnav.onboard as onboard  # noqa: E402
from jaxnav.onboard.__main__ import selftest  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", required=True)
    ap.add_argument("--vehicles", nargs="+", default=["agv", "wamv", "bream"])
    ap.add_argument("--check-memory", type=int, nargs="+", default=[None], metavar="K",
                    help="Autonomy(check_memory=K) values to time in turn (default: the Autonomy's)")
    ap.add_argument("--vessel-scale", nargs=4, default=None, metavar=("GAP", "FIT", "MARGIN", "SHAPE"),
                    help="the vessels' lookahead.CheckScale for this run (default: the shipped one)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.vessel_scale:
        from jaxnav import lookahead as LA
        gap, fit, margin, shape = args.vessel_scale
        if shape not in LA.SHAPES:
            ap.error(f"--vessel-scale SHAPE must be one of {', '.join(LA.SHAPES)}, got {shape!r}")
        # Only these four: the shipped scale's other fields (the closed gate, the velocities
        # on the returns, the course's grace) stay as they are.
        LA.CHECK_SCALE[LA.VESSEL] = LA.CHECK_SCALE[LA.VESSEL]._replace(
            cluster_gap_m=float(gap), fit_max_radius_m=float(fit), margin_m=float(margin), shape=shape)
    agent = onboard.Agent(args.policy)
    durations, closed = [], []
    check = onboard.Autonomy._checked  # the perceived world, the memory's discs and check_action

    def timed(self, proposal, *a, **k):
        start = time.perf_counter()
        result = check(self, proposal, *a, **k)
        (closed if proposal is None else durations).append(time.perf_counter() - start)
        return result

    onboard.Autonomy._checked = timed
    rows = []
    for vehicle in args.vehicles:
        for memory in args.check_memory:
            durations.clear()
            closed.clear()
            out = selftest(agent, None, vehicle, 0, 120, True, memory)["drifting"]
            ms, shut = np.asarray(durations) * 1e3, np.asarray(closed) * 1e3
            row = {"vehicle": vehicle, "check_memory": memory, "checks": int(ms.size),
                   "p50_ms": round(float(np.median(ms)), 1), "p99_ms": round(float(np.percentile(ms, 99)), 1),
                   "max_ms": round(float(ms.max()), 1), "closed_checks": int(shut.size),
                   **({"closed_p50_ms": round(float(np.median(shut)), 1),
                       "closed_p99_ms": round(float(np.percentile(shut, 99)), 1)} if shut.size else {}),
                   "encounter": out}
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": "python benchmarks/lookahead_cost.py " + " ".join(argv or sys.argv[1:]),
                       "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()},
                       "numpy": np.__version__, "vessel_scale": args.vessel_scale, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
