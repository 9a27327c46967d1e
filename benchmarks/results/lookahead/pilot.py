"""The pilot of the look-ahead check: one suite condition, N episodes, the default agent with or
without the check.

    python benchmarks/results/lookahead/pilot.py POLICY agv:crossing 200 1   # 1: checked, 0: alone
    python benchmarks/results/lookahead/pilot.py POLICY asv:static 500 1 truth   # CheckConfig.velocity
"""
import sys, time, json
from jaxnav import suite as S
from jaxnav.evaluator import shared_evaluator, summarize, CheckConfig
from jaxnav.policy_file import load_policy, agent_period_steps
from jaxnav import CONTROL_DT_S
policy = sys.argv[1]; conds = sys.argv[2].split(","); episodes = int(sys.argv[3]); checked = sys.argv[4] == "1"
velocity = sys.argv[5] if len(sys.argv) > 5 else "ground"
weights, manifest = load_policy(policy)
for name in conds:
    cond = S.select("agv", [name])[0]
    ev = shared_evaluator(cond.vehicle, episodes, agent_period_steps=agent_period_steps(manifest),
                          check=CheckConfig(velocity=velocity) if checked else None)
    t = time.perf_counter()
    if cond.kind == "procedural":
        m = ev.rollout_procedural(weights, 0, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, sizes=S.SUITE_SIZES, **cond.overrides)
    else:
        m = ev.rollout(weights, cond.scenario, 0, sizes=S.SUITE_SIZES)
    r = summarize(m, CONTROL_DT_S)
    import numpy as np
    print(json.dumps({"condition": name, "checked": checked, "velocity": velocity if checked else None,
                      "collided_episodes": np.flatnonzero(np.asarray(m.collided)).tolist(), "episodes": r["episodes"], "collisions": r["collisions"],
                      "success": r["success"], "mean_xte_m": round(r["mean_xte_m"], 3),
                      "overridden": r.get("check_overridden_share"), "wall_s": round(time.perf_counter() - t, 1)}), flush=True)
