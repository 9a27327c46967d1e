"""The check's primitives near the hull at each consultation of one traced episode (the
pickle of ``s33/trace_run.py`` run with ``s36/trace_obs.patch`` applied, ``TRACE_EPS``
naming the episode):

    git worktree add /tmp/trace HEAD && git -C /tmp/trace apply benchmarks/results/lookahead/s36/trace_obs.patch
    TRACE_EPS=40 PYTHONPATH=/tmp/trace python /tmp/trace/benchmarks/results/lookahead/s33/trace_run.py \
        benchmarks/results/overlap/default_s22_policy.npz overtaking 41 /tmp/ot41.pkl
    python benchmarks/results/lookahead/s36/show_primitives.py /tmp/ot41.pkl 40 [FIRST_DECISION] [WITHIN_M]

Prints, from FIRST_DECISION on, every valid primitive whose distance from the tracker-frame
position is under WITHIN_M (default 0.6 m): circles by their origin in
``lookahead.perceived_world`` / ``with_remembered`` (the ``obstacles`` fitted circles, then as
many lone returns, then the remembered returns), and segments (faces).
"""
import pickle
import sys

import numpy as np

from jaxnav.evaluator import CheckConfig
from jaxnav.lookahead import _to_segment


def main():
    path, episode = sys.argv[1], int(sys.argv[2])
    first = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    within = float(sys.argv[4]) if len(sys.argv) > 4 else 0.6
    trace = pickle.load(open(path, "rb"))["trace"]
    fitted = lone = CheckConfig().obstacles  # that many fitted circles, then lone returns (the trace's default)
    for tag, t, row, pose, cc, cr, cv, cval, ss, se, sv, sval in trace["obs"]:
        if row != episode or t < first:
            continue
        p = pose[:2]
        to_circle = np.linalg.norm(cc - p, axis=1) - cr
        to_segment = _to_segment(p[0], p[1], ss[:, 0], ss[:, 1], se[:, 0], se[:, 1], np)
        print(f"decision {t} ({'gate open' if tag == 0 else 'gate closed'}) pose {np.round(pose, 2)}")
        for i in np.flatnonzero(cval & (to_circle < within)):
            origin = "fitted" if i < fitted else "lone return" if i < fitted + lone else "remembered"
            print(f"  circle {i:2d} {origin:11s} centre {np.round(cc[i], 2)} r {cr[i]:.2f} "
                  f"v {np.round(cv[i], 2)} m/s, {to_circle[i]:.2f} m off the centre")
        for i in np.flatnonzero(sval & (to_segment < within)):
            print(f"  face {i:2d} {np.round(ss[i], 2)}-{np.round(se[i], 2)} v {np.round(sv[i], 2)} m/s, "
                  f"{to_segment[i]:.2f} m off")


if __name__ == "__main__":
    main()
