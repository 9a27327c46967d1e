"""Print a suite table of the README from a folder's suite JSON files (this one by default).

    python benchmarks/results/dynamics/summary.py [--dir benchmarks/results/release] [NAME ...]

One column per run (NAME.json, default: every suite JSON there; a NAME with a slash is a
path without its .json, from the working folder); rows are the first run's conditions;
each cell: collisions of the episodes (Wilson 95 %) / mean XTE m.
"""

import glob
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def _is_suite(data) -> bool:
    return isinstance(data, dict) and bool(data.get("rows")) and "domain" in data["rows"][0]


def main():
    args = sys.argv[1:]
    folder = HERE
    if args[:1] == ["--dir"]:
        folder, args = args[1], args[2:]
    names = args or sorted(os.path.basename(p)[:-5] for p in glob.glob(os.path.join(folder, "*.json"))
                           if _is_suite(json.load(open(p))))
    path = lambda n: (n if "/" in n else os.path.join(folder, n)) + ".json"  # noqa: E731
    runs = {n: {f"{r['domain']}:{r['condition']}": r for r in json.load(open(path(n)))["rows"]} for n in names}
    print("| condition | " + " | ".join(os.path.basename(n) for n in names) + " |")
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
