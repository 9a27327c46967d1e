"""Mission following without obstacles or agent: LOS vs ILOS vs ALOS (guidance issue targets).

    python benchmarks/path_following.py [--json OUT] [--robustness] [--sweep LAW]

Ground robot on the 40 m square (target mean XTE <= 0.08 m); WAM-V on the 160 x 100 m
rectangle in a constant 5 m/s wind toward -y (target mean <= 0.5 m, max <= 3 m after the
first leg). ``mean_xte_leg_end_m``: the last 40 % of each later leg (steady state). XTE is
the distance to the nominal mission leg, sampled every control step.

--robustness adds the WAM-V preset under ILOS in other winds (5 m/s from four directions,
8 m/s, none) and currents; --sweep LAW reruns the WAM-V gain sweep that chose the preset
(972 closed loops, vmapped in chunks of 162) and prints the ten best.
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
from jaxnav.sim import Environment, initial_sim_state, rollout, scenario_inputs

CASES = [("agv_square_clear", "agv", 4000), ("asv_course_clear", "wamv", 6000)]
# The world-frame ILOS (an option, not Fossen's) at its best Delta in the preset's sweep.
TUNED = [("asv_course_clear", "wamv", 6000, "wilos", {"lookahead": 4.0})]
# (wind, current) m/s ENU for --robustness.
CONDITIONS = [((0.0, -5.0), (0.0, 0.0)), ((0.0, 5.0), (0.0, 0.0)), ((5.0, 0.0), (0.0, 0.0)),
              ((-3.5, -3.5), (0.0, 0.0)), ((0.0, 0.0), (0.0, 0.0)), ((0.0, -8.0), (0.0, 0.0)),
              ((0.0, 0.0), (0.3, 0.3)), ((0.0, -5.0), (0.0, -0.3))]
SWEEP = {"kp": [700.0, 1000.0, 1500.0, 2500.0], "kd": [100.0, 200.0, 300.0], "kappa": [0.05, 0.1, 0.15],
         "lookahead": [3.0, 4.0, 5.0], "switch_radius": [2.0, 4.0, 6.0], "turn_slowdown": [3.0, 6.0, 10.0]}


def _xte_summary(final, trace):
    """Traced: (done, valid steps, mean, max, mean after the first leg, max after it)."""
    import jax.numpy as jnp

    valid, xte = trace["valid"], trace["xte"]
    later = valid & (trace["leg"] >= 2)
    mean = lambda m: jnp.sum(jnp.where(m, xte, 0.0)) / jnp.maximum(m.sum(), 1)
    peak = lambda m: jnp.max(jnp.where(m, xte, 0.0))
    return final.autonomy.guidance.done, valid.sum(), mean(valid), peak(valid), mean(later), peak(later)


def _row(summary, **labels):
    done, steps, mean, peak, mean_later, peak_later = (np.asarray(v) for v in summary)
    return {**labels, "completed": bool(done), "sim_time_s": float(steps * 0.1), "mean_xte_m": float(mean),
            "max_xte_m": float(peak), "mean_xte_after_first_leg_m": float(mean_later),
            "max_xte_after_first_leg_m": float(peak_later)}


def _tuned(preset, gains):
    """The preset with heading PID (kp, kd), guidance and turn-slowdown overrides (traceable)."""
    params = preset.params
    fs = params.frontseat
    heading = fs.heading._replace(**{k: gains[k] for k in ("kp", "kd") if k in gains})
    guidance = params.guidance._replace(**{k: v for k, v in gains.items() if k in params.guidance._fields})
    return dataclasses.replace(preset, params=params._replace(guidance=guidance, frontseat=fs._replace(
        heading=heading, turn_slowdown=gains.get("turn_slowdown", fs.turn_slowdown))))


def run_case(scenario_name, vehicle, steps, law, guidance=None):
    scenario = load_scenario("builtin:" + scenario_name)
    preset = _tuned(presets.get_preset(vehicle), guidance or {})
    world, path, env, pos, heading = scenario_inputs(scenario)
    state = initial_sim_state(world, pos, heading)
    def closed_loop(s):
        final, trace = rollout(preset.kind, preset.params, s, path, env, steps, law=law)
        return _xte_summary(final, trace), trace

    summary, trace = jax.jit(closed_loop)(state)
    row = _row(summary, scenario=scenario_name, vehicle=vehicle, law=law, guidance_overrides=guidance or {})
    # Steady state: the last 40 % of each leg after the first, past the corner transient. A
    # constant crosswind leaves plain LOS a standing offset here; ILOS/ALOS remove it.
    valid, leg, xte = (np.asarray(trace[k]) for k in ("valid", "leg", "xte"))
    tails = []
    for k in np.unique(leg[valid & (leg >= 2)]):
        idx = np.flatnonzero(valid & (leg == k))
        tails.append(xte[idx[int(0.6 * len(idx)):]])
    row["mean_xte_leg_end_m"] = float(np.concatenate(tails).mean())
    return row


def _wamv_wind_run():
    """The WAM-V preset and asv_course_clear's (world, path, env, start position, heading)."""
    return presets.get_preset("wamv"), scenario_inputs(load_scenario("builtin:asv_course_clear"))


def _summarised_rollout(preset, inputs, env, steps, law):
    world, path, _, pos, heading = inputs
    return _xte_summary(*rollout(preset.kind, preset.params, initial_sim_state(world, pos, heading), path, env, steps,
                                law=law))


def run_robustness(steps=6000, law="ilos"):
    """The WAM-V preset on asv_course_clear under each of CONDITIONS (one vmapped program)."""
    import jax.numpy as jnp

    preset, inputs = _wamv_wind_run()

    def one(wind, current):
        return _summarised_rollout(preset, inputs, Environment(wind=wind, current=current), steps, law)

    winds, currents = (jnp.asarray([c[i] for c in CONDITIONS], jnp.float32) for i in (0, 1))
    out = jax.jit(jax.vmap(one))(winds, currents)
    return [_row([o[i] for o in out], scenario="asv_course_clear", vehicle="wamv", law=law,
                 wind=list(CONDITIONS[i][0]), current=list(CONDITIONS[i][1])) for i in range(len(CONDITIONS))]


def run_sweep(law, steps=6000, chunk=162):
    """Grid over SWEEP on the WAM-V wind run; rows sorted by mean XTE after the first leg,
    those breaking the 3 m max or not completing last."""
    import itertools

    import jax.numpy as jnp

    base, inputs = _wamv_wind_run()
    names = list(SWEEP)

    def one(values):
        return _summarised_rollout(_tuned(base, dict(zip(names, values))), inputs, inputs[2], steps, law)

    grid = list(itertools.product(*SWEEP.values()))
    fn = jax.jit(jax.vmap(one))
    rows = []
    for i in range(0, len(grid), chunk):
        out = fn(jnp.asarray(grid[i:i + chunk], jnp.float32))
        rows += [_row([o[j] for o in out], law=law, **dict(zip(names, grid[i + j])))
                 for j in range(len(grid[i:i + chunk]))]
    ok = lambda r: r["completed"] and r["max_xte_after_first_leg_m"] <= 3.0
    return sorted(rows, key=lambda r: (not ok(r), r["mean_xte_after_first_leg_m"]))


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", help="write results to this file")
    parser.add_argument("--robustness", action="store_true", help="also run the WAM-V preset in other winds")
    parser.add_argument("--sweep", choices=LAWS, help="rerun the WAM-V gain sweep for this law")
    args = parser.parse_args()
    t0 = time.time()
    rows = [run_case(s, v, n, law) for s, v, n in CASES for law in LAWS]
    rows += [run_case(*case) for case in TUNED]
    if args.robustness:
        rows += run_robustness()
    for r in rows:
        extra = json.dumps(r.get("guidance_overrides") or {k: r[k] for k in ("wind", "current") if k in r})
        print(f"{r['scenario']:18s} {r['vehicle']:5s} {r['law']:5s} {extra} done={r['completed']!s:5s} "
              f"mean={r['mean_xte_m']:.3f} max={r['max_xte_m']:.2f} "
              f"mean>1={r['mean_xte_after_first_leg_m']:.3f} max>1={r['max_xte_after_first_leg_m']:.2f} "
              f"leg-end={r.get('mean_xte_leg_end_m', float('nan')):.3f} t={r['sim_time_s']:.0f}s")
    out = {"machine": platform.processor() or platform.machine(), "wall_s": time.time() - t0, "results": rows}
    if args.sweep:
        sweep = run_sweep(args.sweep)
        for r in sweep[:10]:
            print("sweep", json.dumps({k: r[k] for k in SWEEP}), f"mean>1={r['mean_xte_after_first_leg_m']:.3f} "
                  f"max>1={r['max_xte_after_first_leg_m']:.2f} done={r['completed']}")
        out["sweep"] = sweep
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
