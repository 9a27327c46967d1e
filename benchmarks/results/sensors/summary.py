"""Print the boat's-sensors tables of the README from this folder's suite JSON files.

    python benchmarks/results/sensors/summary.py [--rows sea|all] [--files A.json B.json ...]

Rows are the first file's conditions (domain:condition); each cell: collisions of the
episodes (Wilson 95 %) / mean XTE m / agent in command. The default compares the vessel
suite without and with the scan memory; ``--rows all --files robust_agent.json
default_agent_asv_suite_memory2.json default_agent_agv_suite_memory0.json`` sets the
sensor-randomised agent beside the default one.
"""

import argparse
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def _rows(name):
    path = os.path.join(HERE, name)
    rows = json.load(open(path))["rows"] if os.path.exists(path) else []
    return {f"{r['domain']}:{r['condition']}": r for r in rows}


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
    names = [c for c in tables[0][1] if args.rows == "all" or c.split(":")[1].startswith("sea_")]
    print("| condition | " + " | ".join(n.removesuffix(".json") for n, _ in tables) + " |")
    print("|---|" + "---|" * len(tables))
    for c in names:
        print(f"| {c} | " + " | ".join(cell(t[c]) if c in t else "-" for _, t in tables) + " |")


if __name__ == "__main__":
    main()
