"""Print the boat's-sensors table of the README from this folder's suite JSON files.

    python benchmarks/results/sensors/summary.py [--rows sea]   # sea: the sea_* conditions only
"""

import argparse
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def _rows(name):
    path = os.path.join(HERE, name)
    return {r["condition"]: r for r in json.load(open(path))["rows"]} if os.path.exists(path) else {}


def cell(r):
    c = r["collision_ci95"]
    return f"{r['collisions']} ({100 * c[0]:.1f}-{100 * c[1]:.1f} %) / {r['mean_xte_m']:.2f} / {100 * r['active_fraction']:.1f} %"


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rows", choices=("sea", "all"), default="sea")
    parser.add_argument("--files", nargs="+", default=["default_agent_asv_suite_memory0.json",
                                                        "default_agent_asv_suite_memory2.json"])
    args = parser.parse_args()
    tables = [(name, _rows(name)) for name in args.files]
    names = [c for c in tables[0][1] if args.rows == "all" or c.startswith("sea_")]
    print("| condition | " + " | ".join(n.removesuffix(".json") for n, _ in tables) + " |")
    print("|---|" + "---|" * len(tables))
    for c in names:
        print(f"| {c} | " + " | ".join(cell(t[c]) if c in t else "-" for _, t in tables) + " |")


if __name__ == "__main__":
    main()
