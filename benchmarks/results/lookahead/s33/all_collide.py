"""Episodes of a trace (trace_run.py's pickle) with a consultation where every plan of the
check collides in its own prediction, against those that collided.

    python benchmarks/results/lookahead/s33/all_collide.py TRACE.pkl
"""
import pickle
import sys

import numpy as np

d = pickle.load(open(sys.argv[1], "rb"))
first = {}
for tag, t, rows, consulted, taken, replaced, gap, hit in d["trace"]["plans"]:
    if int(tag) != 0:  # the gate open only
        continue
    for i, row in enumerate(rows):
        if consulted[i] and np.all(hit[i] < 1e8):
            first.setdefault(int(row), int(t))
collided = np.flatnonzero(d["collided"]).tolist()
print(f"episodes {len(d['collided'])}, collided {len(collided)}: {collided}")
print(f"episodes with a consultation where every plan collides: {len(first)}, "
      f"of which collided: {sum(e in first for e in collided)}")
print("collided without one:", [e for e in collided if e not in first])
