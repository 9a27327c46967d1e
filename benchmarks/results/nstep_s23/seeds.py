"""The default config against the 'robust' preset over seeds 0-2, condition by condition:
collisions of 1,000 per seed and the mean XTE over the seeds.

    python benchmarks/results/nstep_s23/seeds.py [--markdown OUT.md]

Seed 0's default is benchmarks/results/sensors/gps_filter_default_s22.json (the session-22
default agent under today's code); the rest are in this folder (run.sh's commands in
README.md, "The robust preset")."""
import argparse
import json
import os

here = os.path.dirname(os.path.abspath(__file__))
results = os.path.join(here, "..")
DEFAULT = [os.path.join(results, "sensors", "gps_filter_default_s22.json"),
           os.path.join(here, "default_s1.json"), os.path.join(here, "default_s2.json")]
ROBUST = [os.path.join(here, f"nstep5_h1_enc60_s{seed}.json") for seed in range(3)]


def rows(path):
    return {f'{r["domain"]}:{r["condition"]}': r for r in json.load(open(path))["rows"]}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--markdown", default=None)
    args = parser.parse_args()
    default, robust = [rows(p) for p in DEFAULT], [rows(p) for p in ROBUST]
    lines = ["| condition | default, seeds 0 / 1 / 2 | robust, seeds 0 / 1 / 2 | mean XTE m, default -> robust |",
             "|---|---|---|---|"]
    totals = [0, 0]
    for name in default[0]:
        cells = []
        for i, group in enumerate((default, robust)):
            counts = [g[name]["collisions"] for g in group]
            totals[i] += sum(counts)
            cells.append(" / ".join(str(c) for c in counts))
        xte = [sum(g[name]["mean_xte_m"] for g in group) / 3 for group in (default, robust)]
        lines.append(f"| {name} | {cells[0]} | {cells[1]} | {xte[0]:.2f} -> {xte[1]:.2f} |")
    lines.append(f"| all conditions, summed | {totals[0]} | {totals[1]} | |")
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        open(args.markdown, "w").write(text + "\n")


if __name__ == "__main__":
    main()
