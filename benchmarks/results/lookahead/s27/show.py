"""Print check_anatomy.py outputs: python benchmarks/results/lookahead/s27/show.py FILE.json ..."""
import json
import sys

for path in sys.argv[1:]:
    d = json.load(open(path))
    c = d.get("check") or {"velocity": d.get("velocity"), "memory": 0}
    print(path.split("/")[-1], d["condition"], "| alone", d["alone_collisions"], "| checked", d["checked_collisions"],
          "(%.1f-%.1f %%)" % tuple(100 * x for x in d["checked_ci95"]), "| XTE", d["checked_mean_xte_m"],
          "| replaced %.1f %%" % (100 * d["check_overridden_share"]), "| velocity", c.get("velocity"),
          "memory", c.get("memory", 0), "defer", c.get("defer_when_tight", False))
    for r in d["collisions"]:
        print("   ", r)
