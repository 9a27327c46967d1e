"""The checked agent's collisions, one by one, against the same episodes without the check.

    python benchmarks/results/lookahead/check_anatomy.py POLICY asv:static 1000 [FIELD=VALUE ...] [OUT.json]

FIELD=VALUE: ``evaluator.CheckConfig`` fields (``velocity=truth``, ``memory=10``...).

For each collision with the check: the decision it happened in, how many decisions before it
the check last overrode the agent and last saw it (gate open), and whether the agent alone
collided in the same episode. A collision a decision or two after an override followed the
check's own choice; one long after the last consultation happened with the path follower
driving (the gate closed), where only the check of the closed gate (``CheckConfig.closed``)
has a say; ``since_forced``: decisions since it last opened the gate.
"""
import json
import sys
import time

import numpy as np

from jaxnav import CONTROL_DT_S
from jaxnav import suite as S
from jaxnav.evaluator import CheckConfig, shared_evaluator, summarize
from jaxnav.policy_file import agent_period_steps, load_policy


def rollout(weights, cond, episodes, period, check):
    ev = shared_evaluator(cond.vehicle, episodes, agent_period_steps=period, check=check)
    if cond.kind == "procedural":
        return ev.rollout_procedural(weights, 0, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, sizes=S.SUITE_SIZES,
                                     **cond.overrides)
    return ev.rollout(weights, cond.scenario, 0, sizes=S.SUITE_SIZES)


def main():
    policy, name, episodes = sys.argv[1], sys.argv[2], int(sys.argv[3])
    fields = dict(a.split("=", 1) for a in sys.argv[4:] if "=" in a)
    outputs = [a for a in sys.argv[4:] if "=" not in a]
    types = {k: bool if v is None else type(v) for k, v in CheckConfig()._asdict().items()}  # None: closed
    read = lambda k, v: v.lower() in ("1", "true", "yes") if types[k] is bool else types[k](v)  # noqa: E731
    check = CheckConfig(**{k: read(k, v) for k, v in fields.items()})
    weights, manifest = load_policy(policy)
    period = agent_period_steps(manifest)
    cond = S.select("agv", [name])[0]
    alone = rollout(weights, cond, episodes, period, None)
    t = time.perf_counter()
    checked = rollout(weights, cond, episodes, period, check)
    wall = time.perf_counter() - t
    alone_hit = np.asarray(alone.collided)
    rows = []
    for i in np.flatnonzero(np.asarray(checked.collided)):
        decision = (int(checked.length[i]) - 1) // period
        rows.append({"episode": int(i), "decision": decision,
                     "since_override": decision - int(checked.check_last_overridden[i])
                     if checked.check_last_overridden[i] >= 0 else None,
                     "since_consulted": decision - int(checked.check_last_consulted[i])
                     if checked.check_last_consulted[i] >= 0 else None,
                     "alone_collided": bool(alone_hit[i]),
                     "since_forced": decision - int(checked.check_last_forced[i])
                     if checked.check_last_forced[i] >= 0 else None})
    summary = summarize(checked, CONTROL_DT_S)
    out = {"command": " ".join(["python"] + sys.argv), "condition": name, "episodes": episodes, "check": check._asdict(),
           "alone_collisions": int(alone_hit.sum()), "alone_collided_episodes": np.flatnonzero(alone_hit).tolist(),
           "checked_collisions": summary["collisions"], "checked_ci95": summary["collision_ci95"],
           "checked_mean_xte_m": round(summary["mean_xte_m"], 3),
           "check_overridden_share": summary["check_overridden_share"], "check_forced": summary["check_forced"],
           "check_consulted": summary["check_consulted"], "checked_wall_s": round(wall, 1),
           "collisions": rows}
    print(json.dumps(out, indent=1))
    if outputs:
        with open(outputs[0], "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
