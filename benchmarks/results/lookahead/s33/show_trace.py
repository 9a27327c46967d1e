"""Print a trace's decisions (trace_run.py's pickle): the agent's proposal, the action
taken, the gate (consulted), the check's override and forced opening, the true pose,
surge and yaw rate, the scan's nearest range, and at each checked decision every plan's
predicted clearance (gap, m) and collision time (hit, s; - none), tag0 with the gate open,
tag1 closed.

    python benchmarks/results/lookahead/s33/show_trace.py TRACE.pkl 76,10 [BACK]      # each episode's last BACK decisions
    python benchmarks/results/lookahead/s33/show_trace.py TRACE.pkl 76 --window 27 45   # decisions 27-45
"""
import pickle
import sys

import numpy as np


def load(path):
    d = pickle.load(open(path, "rb"))
    steps = sorted(d["trace"]["steps"], key=lambda s: int(s[0]))
    plans = {}
    for tag, t, rows, consulted, taken, replaced, gap, hit in d["trace"]["plans"]:
        for i, row in enumerate(rows):
            if consulted[i]:
                plans[(int(tag), int(t), int(row))] = (gap[i], hit[i])
    return d, steps, plans


def show(steps, plans, e, first, last):
    for t, prop, act, cons, over, forced, done, pose, nearest, vel in steps:
        t = int(t)
        if first <= t <= last:
            print(f"t={t:4d} prop={int(prop[e])} act={int(act[e])} cons={int(cons[e])} over={int(over[e])} "
                  f"forced={int(forced[e])} done={int(done[e])} pose=({pose[e][0]:.1f},{pose[e][1]:.1f},"
                  f"{np.degrees(pose[e][2]):.0f}) u={vel[e][0]:.2f} r={vel[e][2]:.2f} minr={nearest[e]:.2f}")
            for tag in (0, 1):
                if (tag, t, e) in plans:
                    gap, hit = plans[(tag, t, e)]
                    print(f"     tag{tag} gap=" + " ".join(f"{x:.1f}" for x in gap) + " hit="
                          + " ".join("-" if x >= 1e8 else f"{x:.1f}" for x in hit))


if __name__ == "__main__":
    d, steps, plans = load(sys.argv[1])
    episodes = [int(x) for x in sys.argv[2].split(",")]
    if "--window" in sys.argv:
        i = sys.argv.index("--window")
        for e in episodes:
            show(steps, plans, e, int(sys.argv[i + 1]), int(sys.argv[i + 2]))
    else:
        back = int(sys.argv[3]) if len(sys.argv) > 3 else 12
        for e in episodes:
            last = (int(d["length"][e]) - 1) // 5
            print(f"== episode {e} length {int(d['length'][e])} last decision {last} collided {bool(d['collided'][e])}")
            show(steps, plans, e, last - back, last)
