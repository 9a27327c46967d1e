"""Sessions 28-30's check_anatomy.py outputs as one Markdown row each, and how each collision came:

    python benchmarks/results/lookahead/s28/show.py benchmarks/results/lookahead/s{28,29,30}/anat_*.json

"after an override" counts collisions at most 2 decisions after the check last replaced the
agent's choice; "gate closed" those more than 3 decisions after the check last saw the gate
open (the path follower driving); the rest came within the horizon of a consultation.
"gate opened": the decisions at which the check of the closed gate opened it (session 30).
"""
import json
import sys

# Session 27's check; a session-28 or -29 file written after the vessel scale became the default
# records margin_m -1 and cluster_gap_m / fit_max_radius_m 0 (the vehicle kind's).
DEFAULTS = {"world": "perceived", "velocity": "drift", "margin_m": 0.2, "cluster_gap_m": 0.3,
            "fit_max_radius_m": 1.5, "obstacles": 8, "memory": 10, "velocity_spread": 0.0, "complete_faces": False,
            "shape": "faces", "shadow_m": 0.0, "coast_memory": False, "closed": False,
            "match_chains": None, "trust_face_centres": None, "measure_births": None}
KIND_DEFAULT = {"margin_m": -1.0, "cluster_gap_m": 0.0, "fit_max_radius_m": 0.0, "shape": "", "closed": None}

print("| file | check (beyond session 27's) | collisions of N (Wilson 95 %) | replaced | gate opened | "
      "after an override | gate closed | other |")
print("|---|---|---|---|---|---|---|---|")
for path in sys.argv[1:]:
    d = json.load(open(path))
    check = d["check"]
    changed = ", ".join(f"{k} {'the kind' + chr(39) + 's' if check[k] == KIND_DEFAULT.get(k) else check[k]}"
                        for k in DEFAULTS if k in check and check[k] != DEFAULTS[k])
    rows = d["collisions"]
    after = sum(1 for r in rows if r["since_override"] is not None and r["since_override"] <= 2)
    closed = sum(1 for r in rows if not (r["since_override"] is not None and r["since_override"] <= 2)
                 and (r["since_consulted"] is None or r["since_consulted"] > 3))
    low, high = (100 * x for x in d["checked_ci95"])
    print(f"| `{path.split('/')[-1]}` | {changed or '-'} | {d['checked_collisions']} of {d['episodes']} "
          f"({low:.1f}-{high:.1f} %) | {100 * d['check_overridden_share']:.1f} % | {d.get('check_forced', '-')} | "
          f"{after} | {closed} | "
          f"{len(rows) - after - closed} |")
