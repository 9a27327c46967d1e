"""Mission following without obstacles or agent: LOS vs ILOS vs ALOS (guidance issue targets).

    python benchmarks/path_following.py [--json OUT]

Ground robot on the 40 m square (target mean XTE <= 0.08 m); WAM-V on the 160 x 100 m
rectangle in a constant 5 m/s wind toward -y (target mean <= 0.5 m, max <= 3 m after the
first leg). XTE is the distance to the nominal mission leg, sampled every control step.
"""

import argparse
import dataclasses
import json
import platform
import time

import jax
import numpy as np

from jaxnav import presets
from jaxnav.ilos import LAWS
from jaxnav.scenarios import load_scenario
from jaxnav.sim import initial_sim_state, rollout, scenario_inputs

CASES = [("agv_square_clear", "agv", 4000), ("asv_course_clear", "wamv", 6000)]
# The world-frame ILOS (an option, not Fossen's) at the best gains of a sweep of kappa
# (0.07 .. 2) and Delta (4 .. 10) on this run.
TUNED = [("asv_course_clear", "wamv", 6000, "wilos", {"kappa": 0.1, "lookahead": 5.0})]


def run_case(scenario_name, vehicle, steps, law, guidance=None):
    scenario = load_scenario("builtin:" + scenario_name)
    preset = presets.get_preset(vehicle)
    if guidance:
        preset = dataclasses.replace(preset, guidance=preset.guidance._replace(**guidance))
    world, path, env, pos, heading = scenario_inputs(scenario)
    state = initial_sim_state(preset, world, pos, heading)
    fn = jax.jit(lambda s: rollout(preset, s, path, env, steps, law=law))
    final, trace = fn(state)
    valid = np.asarray(trace["valid"])
    xte = np.asarray(trace["xte"])[valid]
    leg = np.asarray(trace["leg"])[valid]
    after_first = xte[leg >= 2]
    return {
        "scenario": scenario_name, "vehicle": vehicle, "law": law, "guidance_overrides": guidance or {},
        "completed": bool(final.autonomy.guidance.done), "sim_time_s": float(valid.sum() * 0.1),
        "mean_xte_m": float(xte.mean()), "max_xte_m": float(xte.max()),
        "mean_xte_after_first_leg_m": float(after_first.mean()), "max_xte_after_first_leg_m": float(after_first.max()),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", help="write results to this file")
    args = parser.parse_args()
    t0 = time.time()
    rows = [run_case(s, v, n, law) for s, v, n in CASES for law in LAWS]
    rows += [run_case(*case) for case in TUNED]
    for r in rows:
        print(f"{r['scenario']:18s} {r['vehicle']:5s} {r['law']:5s} {json.dumps(r['guidance_overrides'])} done={r['completed']!s:5s} "
              f"mean={r['mean_xte_m']:.3f} max={r['max_xte_m']:.2f} "
              f"mean>1={r['mean_xte_after_first_leg_m']:.3f} max>1={r['max_xte_after_first_leg_m']:.2f} "
              f"t={r['sim_time_s']:.0f}s")
    out = {"machine": platform.processor() or platform.machine(), "wall_s": time.time() - t0, "results": rows}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
