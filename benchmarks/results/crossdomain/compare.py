"""Issue 18's cross-domain target, condition by condition: the ground-trained agent's
collision rate on the water against a vessel-trained agent's, with the difference's 95 %
interval (Newcombe's hybrid score method from the two Wilson intervals).

    python benchmarks/results/crossdomain/compare.py GROUND.json VESSEL.json [--markdown OUT.md]
"""
import argparse
import json
import math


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


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("ground")
    parser.add_argument("vessel")
    parser.add_argument("--markdown", default=None)
    args = parser.parse_args()
    rows = lambda path: {r["condition"]: r for r in json.load(open(path))["rows"] if r["domain"] == "asv"}  # noqa: E731
    ground, vessel = rows(args.ground), rows(args.vessel)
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
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        open(args.markdown, "w").write(text + "\n")


if __name__ == "__main__":
    main()
