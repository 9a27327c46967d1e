"""Collision rates of every variant in this folder: python benchmarks/results/moving/summary.py"""
import glob
import json
import os

here = os.path.dirname(os.path.abspath(__file__))
for path in sorted(glob.glob(os.path.join(here, "*.json")) + glob.glob(os.path.join(here, "privileged", "*.json"))):
    if path.endswith(".train.json"):
        continue
    rows = json.load(open(path)).get("rows")
    if rows is None:  # the throughput and latency figures beside them
        continue
    cells = " ".join(f"{r['domain']}:{r['condition']}={r['collision_rate']:.3f}" for r in rows)
    print(f"{os.path.relpath(path, here)[:-5]:32s} {cells}")
