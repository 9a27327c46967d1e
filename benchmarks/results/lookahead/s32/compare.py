"""Two check_anatomy.py outputs on the same episodes, paired: collisions of each (Wilson 95 %),
the episodes only one collides in, and the two-sided sign test on those. With a third
argument N only the first N episodes of both count (their episodes are the first N of
any larger run: ``split(key, n)[i]`` does not depend on n).

    python benchmarks/results/lookahead/s32/compare.py BEFORE.json AFTER.json [N]
"""
import json
import math
import sys


def wilson(k, n, z=1.959964):
    centre = (k + z * z / 2) / (n + z * z)
    half = z * math.sqrt(k * (n - k) / n + z * z / 4) / (n + z * z)
    return max(0.0, centre - half), min(1.0, centre + half)


def sign_test(only_before, only_after):
    n, k = only_before + only_after, min(only_before, only_after)
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


def main():
    before, after = (json.load(open(p)) for p in sys.argv[1:3])
    n = int(sys.argv[3]) if len(sys.argv) > 3 else min(before["episodes"], after["episodes"])
    if n > min(before["episodes"], after["episodes"]):
        sys.exit(f"compare.py: N {n} is more than a run's {min(before['episodes'], after['episodes'])} episodes")
    hit = [{r["episode"] for r in d["collisions"] if r["episode"] < n} for d in (before, after)]
    out = {"episodes": n, "condition": after["condition"]}
    for name, episodes in zip(("before", "after"), hit):
        low, high = wilson(len(episodes), n)
        out[name] = {"collisions": len(episodes), "ci95_pct": [round(100 * low, 1), round(100 * high, 1)]}
    only_before, only_after = len(hit[0] - hit[1]), len(hit[1] - hit[0])
    out.update(only_before=only_before, only_after=only_after, both=len(hit[0] & hit[1]),
               sign_test_p=float(f"{sign_test(only_before, only_after):.2g}"))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
