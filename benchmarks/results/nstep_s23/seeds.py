"""The default config against the 'robust' preset over seeds 0-2, condition by condition:
collisions of 1,000 per seed and the mean XTE over the seeds; where all three exist, also
the robust preset validated on the ground robot and the WAM-V (robust_wamvval_sS.json).

    python benchmarks/results/nstep_s23/seeds.py [--markdown OUT.md]
    python benchmarks/results/nstep_s23/seeds.py --group NAME S0.json S1.json S2.json --group ... [--markdown OUT.md]

Seed 0's default is benchmarks/results/sensors/gps_filter_default_s22.json (the session-22
default agent under today's code); the rest are in this folder (run.sh's commands in
README.md, "The robust preset")."""
import argparse
import json
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
results = os.path.join(here, "..")
DEFAULT = [os.path.join(results, "sensors", "gps_filter_default_s22.json"),
           os.path.join(here, "default_s1.json"), os.path.join(here, "default_s2.json")]
ROBUST = [os.path.join(here, f"nstep5_h1_enc60_s{seed}.json") for seed in range(3)]
ROBUST_WATER = [os.path.join(here, f"robust_wamvval_s{seed}.json") for seed in range(3)]

sys.path.insert(0, os.path.join(here, "..", "..", ".."))
from benchmarks._tables import write_table  # noqa: E402


def rows(path):
    return {f'{r["domain"]}:{r["condition"]}': r for r in json.load(open(path))["rows"]}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--markdown", default=None)
    parser.add_argument("--group", nargs=4, action="append", metavar=("NAME", "SEED0", "SEED1", "SEED2"),
                        help="a column group of three seeds' suite files (instead of the default groups)")
    args = parser.parse_args()
    if args.group:
        groups = {name: paths for name, *paths in args.group}
    else:
        groups = {"default": DEFAULT, "robust": ROBUST}
        if all(os.path.exists(p) for p in ROBUST_WATER):
            groups["robust, ground + WAM-V validation"] = ROBUST_WATER
    loaded = {name: [rows(p) for p in paths] for name, paths in groups.items()}
    names = list(loaded)
    lines = ["| condition | " + " | ".join(f"{n}, seeds 0 / 1 / 2" for n in names) + " | mean XTE m, "
             + " -> ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    totals = dict.fromkeys(names, 0)
    for condition in loaded[names[0]][0]:
        cells, xtes = [], []
        for name in names:
            counts = [g[condition]["collisions"] for g in loaded[name]]
            totals[name] += sum(counts)
            cells.append(" / ".join(str(c) for c in counts))
            xtes.append(f"{sum(g[condition]['mean_xte_m'] for g in loaded[name]) / 3:.2f}")
        lines.append(f"| {condition} | " + " | ".join(cells) + " | " + " -> ".join(xtes) + " |")
    lines.append("| all conditions, summed | " + " | ".join(str(totals[n]) for n in names) + " | |")
    write_table(lines, args.markdown)


if __name__ == "__main__":
    main()
