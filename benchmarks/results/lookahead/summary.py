"""The default agent alone against the same agent with the look-ahead check, per condition:
collisions of N (Wilson 95 %), success, mean XTE, the share of consulted decisions the check
replaced. Reads suite JSON files (``jaxnav.evaluate --suite robustness --json``).

    python benchmarks/results/lookahead/summary.py BASELINE.json CHECKED.json [CHECKED2.json ...]
"""

import json
import sys


def rows(path):
    with open(path) as f:
        return {(r["domain"], r["condition"]): r for r in json.load(f)["rows"]}


def main(argv):
    base = rows(argv[0])
    checked = {}
    for path in argv[1:]:
        checked.update(rows(path))
    print("| condition | alone: collisions / success / XTE m | checked: collisions / success / XTE m | replaced |")
    print("|---|---|---|---|")
    for key, r in checked.items():
        b = base.get(key)
        lo, hi = r["collision_ci95"]
        alone = (f"{b['collisions']} of {b['episodes']} / {b['success']:.3f} / {b['mean_xte_m']:.2f}" if b else "-")
        print(f"| {key[0]}:{key[1]} | {alone} | {r['collisions']} of {r['episodes']} ({100 * lo:.1f}-{100 * hi:.1f} %) "
              f"/ {r['success']:.3f} / {r['mean_xte_m']:.2f} | {100 * r.get('check_overridden_share', 0):.1f} % |")


if __name__ == "__main__":
    main(sys.argv[1:])
