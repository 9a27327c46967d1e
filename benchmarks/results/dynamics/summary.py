"""Print the dynamics-randomisation table of the README from this folder's suite JSON files.

    python benchmarks/results/dynamics/summary.py [NAME ...]

One column per run (NAME.json, default: every JSON here but the *.train.json); rows are
the first run's conditions; each cell: collisions of the episodes (Wilson 95 %) / mean XTE m.
"""

import glob
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    names = sys.argv[1:] or sorted(os.path.basename(p)[:-5] for p in glob.glob(os.path.join(HERE, "*.json"))
                                   if not p.endswith(".train.json"))
    runs = {n: {f"{r['domain']}:{r['condition']}": r for r in json.load(open(os.path.join(HERE, n + ".json")))["rows"]}
            for n in names}
    print("| condition | " + " | ".join(names) + " |")
    print("|---" * (len(names) + 1) + "|")
    for key in runs[names[0]]:
        cells = []
        for n in names:
            r = runs[n].get(key)
            c = r and r["collision_ci95"]
            cells.append("-" if r is None else
                         f"{r['collisions']} ({100 * c[0]:.1f}-{100 * c[1]:.1f} %) / {r['mean_xte_m']:.2f}")
        print(f"| {key} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
