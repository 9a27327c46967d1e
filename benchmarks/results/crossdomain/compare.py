"""Issue 18's cross-domain target, condition by condition: the ground-trained agent's
collision rate on the water against a vessel-trained agent's.

    python benchmarks/results/crossdomain/compare.py GROUND.json VESSEL.json [--markdown OUT.md]
    python benchmarks/results/crossdomain/compare.py --ground G0.json G1.json G2.json \
        --vessel V0.json V1.json V2.json [--markdown OUT.md]

One file a side: the difference's 95 % interval is Newcombe's hybrid score method from
the two Wilson intervals. Several (one per training seed): each side's rate is the mean
of its seeds' rates, and the difference's range is the smallest and largest over every
pairing of a ground seed with a vessel seed; a binomial interval would leave out the
seeds' own spread, which is the larger part here.
"""
import argparse
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
from benchmarks._tables import write_table  # noqa: E402


def wilson(k, n, z=1.959964):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def newcombe(k1, n1, k2, n2):
    """95 % interval of p1 - p2 (Newcombe 1998, method 10)."""
    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson(k1, n1)
    l2, u2 = wilson(k2, n2)
    d = p1 - p2
    return d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)


def water_rows(path):
    return {r["condition"]: r for r in json.load(open(path))["rows"] if r["domain"] == "asv"}


def one_pair(ground, vessel):
    lines = ["| condition | ground-trained | vessel-trained | difference, points (95 %) | within 1 point |",
             "|---|---|---|---|---|"]
    within = 0
    for name in [c for c in ground if c in vessel]:
        g, v = ground[name], vessel[name]
        d_lo, d_hi = newcombe(g["collisions"], g["episodes"], v["collisions"], v["episodes"])
        d = 100 * (g["collision_rate"] - v["collision_rate"])
        ok = d <= 1.0
        within += ok
        lines.append(f"| {name} | {g['collisions']} / {g['mean_xte_m']:.2f} m | {v['collisions']} / "
                     f"{v['mean_xte_m']:.2f} m | {d:+.1f} ({100 * d_lo:+.1f} to {100 * d_hi:+.1f}) | "
                     f"{'yes' if ok else 'no'} |")
    lines.append(f"\n{within} of {len(lines) - 2} conditions: the ground-trained agent's rate at most 1 point "
                 f"above the vessel-trained one's (point estimates; collisions of "
                 f"{next(iter(ground.values()))['episodes']} / mean XTE).")
    return lines


def seeds(grounds, vessels):
    mean = lambda rows, name, key: sum(r[name][key] for r in rows) / len(rows)  # noqa: E731
    lines = [f"| condition | ground-trained, seeds ({len(grounds)}) | vessel-trained, seeds ({len(vessels)}) | "
             "difference of the means, points (range over seed pairs) | within 1 point |", "|---|---|---|---|---|"]
    within = total = 0
    for name in [c for c in grounds[0] if all(c in r for r in grounds + vessels)]:
        g = [r[name]["collision_rate"] for r in grounds]
        v = [r[name]["collision_rate"] for r in vessels]
        d = 100 * (sum(g) / len(g) - sum(v) / len(v))
        pairs = [100 * (a - b) for a in g for b in v]
        ok = d <= 1.0
        within, total = within + ok, total + 1
        counts = lambda rows: " / ".join(str(r[name]["collisions"]) for r in rows)  # noqa: E731
        lines.append(f"| {name} | {counts(grounds)}, {mean(grounds, name, 'mean_xte_m'):.2f} m | {counts(vessels)}, "
                     f"{mean(vessels, name, 'mean_xte_m'):.2f} m | {d:+.1f} ({min(pairs):+.1f} to {max(pairs):+.1f}) | "
                     f"{'yes' if ok else 'no'} |")
    episodes = next(iter(grounds[0].values()))["episodes"]
    lines.append(f"\n{within} of {total} conditions: the ground-trained seeds' mean rate at most 1 point above the "
                 f"vessel-trained seeds' (collisions of {episodes} per seed, then the seeds' mean XTE).")
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("pair", nargs="*", help="GROUND.json VESSEL.json")
    parser.add_argument("--ground", nargs="+", default=None, help="the ground-trained seeds' suite files")
    parser.add_argument("--vessel", nargs="+", default=None, help="the vessel-trained seeds' suite files")
    parser.add_argument("--markdown", default=None)
    args = parser.parse_args()
    if args.pair:
        if len(args.pair) != 2 or args.ground or args.vessel:
            parser.error("give GROUND.json VESSEL.json, or --ground ... --vessel ...")
        lines = one_pair(water_rows(args.pair[0]), water_rows(args.pair[1]))
    elif args.ground and args.vessel:
        lines = seeds([water_rows(p) for p in args.ground], [water_rows(p) for p in args.vessel])
    else:
        parser.error("give GROUND.json VESSEL.json, or --ground ... --vessel ...")
    write_table(lines, args.markdown)


if __name__ == "__main__":
    main()
