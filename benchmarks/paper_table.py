"""The paper's Table 2 (its simulation rows and the simulated twins of its field tests) and
the cross-domain transfer matrix, as Markdown and JSON.

    python benchmarks/paper_table.py [--agv-short RUN] [--agv-long RUN] [--asv RUN] [--both RUN]
        [--work DIR] [--episodes 200] [--seed 0] [--json OUT] [--markdown OUT]

Policies: the exported ``policy.npz`` of run folders (``python -m jaxnav.train``); a run
that is not given is trained into ``--work`` first: the ground robot after a short and a
long training (the paper's 50 vs 350 episodes: 1/6 of the default steps vs the default)
and, for the transfer matrix, an agent trained on the vessel (``--domain asv``) and one
trained on both at once (``--domain both``: half the envs ground robot, half WAM-V).

Table rows: every agent row uses the agent trained on the ground robot, as the paper did,
run through Algorithm 1; ``--episodes`` randomised episodes per row (each draws the
domain's default disturbances: start, obstacle positions and drift, wind and current;
``jaxnav.disturb``) and, beside them, the nominal run (the scenario as written, no
random draw: the figure earlier versions reported). The "no obstacle" rows run the same
agent on the obstacle-free twin (the gate never opens). Columns: mean XTE, mean XTE while
the agent is in command, max XTE (metres, the nominal leg, every control step),
collisions (episodes) and the collision rate's Wilson 95 % interval, success with its
interval; the paper's numbers beside.

Transfer matrix: each agent's success and collision rates (pooled over the episodes of
every built-in mission of the domain, with Wilson 95 % intervals) and mean XTE
(agv: the ground robot; asv: WAM-V, and BREAM on the lake missions).
"""

import argparse
import dataclasses
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from jaxnav.config import VEHICLES_BY_DOMAIN, preset  # noqa: E402
from jaxnav.evaluator import Evaluator, wilson_interval  # noqa: E402
from jaxnav.policy_file import load_policy  # noqa: E402
from jaxnav.scenarios import builtin_names, load_scenario  # noqa: E402

# Paper Table 2: (test, our scenario, which agent, mean XTE, mean XTE activated, max XTE).
PAPER_ROWS = [
    ("agv_sim_50_eps", "agv_arena", "agv_short", 1.10, 1.14, 3.40),
    ("agv_sim_350_eps", "agv_arena", "agv_long", 0.68, 0.89, 1.85),
    ("agv_sim_no_obstacle", "agv_arena_clear", "agv_long", 0.16, None, 0.34),
    ("agv_real (sim twin)", "agv_square", "agv_long", 1.80, 1.93, 2.70),
    ("agv_real_no_obstacle (sim twin)", "agv_square_clear", "agv_long", 0.56, None, 2.91),
    ("asv_sim_with_wind", "asv_course", "agv_long", 5.99, 7.78, 15.59),
    ("asv_sim_with_wind_no_obstacle", "asv_course_clear", "agv_long", 3.01, None, 4.98),
    ("asv_real_square (sim twin)", "asv_lake", "agv_long", 1.39, 4.88, 7.75),
    ("asv_real_triangle (sim twin, drifting boat)", "asv_triangle", "agv_long", 1.81, 5.66, 7.80),
    ("asv_real_no_obstacle (sim twin)", "asv_lake_clear", "agv_long", 0.75, None, 7.90),
]


def _train(name: str, work: str, domain: str, steps_fraction: float, seed: int) -> str:
    from jaxnav.loop import run

    out = os.path.join(work, name)
    if os.path.exists(os.path.join(out, "policy.npz")):
        return out
    vehicle = VEHICLES_BY_DOMAIN[domain][0]
    config = preset("fast", domain=domain, vehicle=vehicle, seed=seed)
    chunk = config.num_envs * config.iterations_per_chunk  # whole chunks, as the trainer ran them before
    steps = -(-int(config.total_steps * steps_fraction) // chunk) * chunk
    config = dataclasses.replace(config, total_steps=steps).validate()
    print(f"training {name}: {config.vehicle}, {config.total_steps:,} decisions -> {out}", flush=True)
    run(config, out, progress=False)
    return out


def _policy(run_dir: str):
    path = os.path.join(run_dir, "policy.npz") if os.path.isdir(run_dir) else run_dir
    weights, manifest = load_policy(path)
    return path, weights


class Evaluators:
    """One compiled evaluator per vehicle, shared by every row."""

    def __init__(self, episodes: int):
        self.episodes = episodes
        self.cache = {}

    def __call__(self, weights, scenario_name: str, seed: int, nominal: bool = False) -> dict:
        scenario = load_scenario("builtin:" + scenario_name)
        if scenario.vehicle not in self.cache:
            self.cache[scenario.vehicle] = Evaluator(scenario.vehicle, self.episodes)
        return self.cache[scenario.vehicle].evaluate(weights, scenario, seed, nominal=nominal)


def _fmt(x):
    return "—" if x is None else f"{x:.2f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agv-short", default=None, metavar="RUN")
    parser.add_argument("--agv-long", default=None, metavar="RUN")
    parser.add_argument("--asv", default=None, metavar="RUN")
    parser.add_argument("--both", default=None, metavar="RUN")
    parser.add_argument("--work", default="runs/paper_table")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None)
    parser.add_argument("--markdown", default=None)
    args = parser.parse_args()
    t0 = time.perf_counter()
    runs = {"agv_short": args.agv_short or _train("agv_short", args.work, "agv", 1 / 6, args.seed),
            "agv_long": args.agv_long or _train("agv_long", args.work, "agv", 1.0, args.seed),
            "asv": args.asv or _train("asv", args.work, "asv", 1.0, args.seed),
            "both": args.both or _train("both", args.work, "both", 1.0, args.seed)}
    policies = {name: _policy(r) for name, r in runs.items()}
    evaluate = Evaluators(args.episodes)

    rows = []
    for test, scenario, agent, p_mean, p_active, p_max in PAPER_ROWS:
        r = evaluate(policies[agent][1], scenario, args.seed)
        n = evaluate(policies[agent][1], scenario, args.seed, nominal=True)
        rows.append({"test": test, "scenario": scenario, "vehicle": r["vehicle"], "agent": agent,
                     "policy": policies[agent][0], "mean_xte_m": r["mean_xte_m"],
                     "mean_xte_active_m": r["mean_xte_active_m"] if r["active_fraction"] > 0 else None,
                     "max_xte_m": r["max_xte_m"], "collisions": r["collisions"],
                     "collision_rate": r["collision_rate"], "collision_ci95": r["collision_ci95"],
                     "success": r["success"], "success_ci95": r["success_ci95"], "timeout_rate": r["timeout_rate"],
                     "active_fraction": r["active_fraction"], "episodes": r["episodes"],
                     # The nominal episodes are one replay: it collided or it did not.
                     "nominal": {"mean_xte_m": n["mean_xte_m"], "max_xte_m": n["max_xte_m"],
                                 "collided": n["collisions"] > 0, "success": n["success"] == 1.0},
                     "paper": {"mean_xte_m": p_mean, "mean_xte_active_m": p_active, "max_xte_m": p_max},
                     "mean_xte_at_most_half_paper": r["mean_xte_m"] <= 0.5 * p_mean})
        print(f"{test:45s} {r['vehicle']:5s} xte {r['mean_xte_m']:.2f} (nominal {n['mean_xte_m']:.2f}, paper "
              f"{p_mean:.2f})  collisions {r['collisions']}/{r['episodes']}  success {r['success']:.3f}", flush=True)

    transfer = []
    for agent in ("agv_long", "asv", "both"):
        for domain in ("agv", "asv"):
            results = [evaluate(policies[agent][1], n, args.seed) for n in builtin_names(domain)]
            episodes = sum(r["episodes"] for r in results)
            successes = sum(round(r["success"] * r["episodes"]) for r in results)
            collisions = sum(r["collisions"] for r in results)
            transfer.append({"agent": agent, "domain": domain, "episodes": episodes,
                             "success": successes / episodes, "success_ci95": wilson_interval(successes, episodes),
                             "collisions": collisions, "collision_rate": collisions / episodes,
                             "collision_ci95": wilson_interval(collisions, episodes),
                             "mean_xte_m": float(np.mean([r["mean_xte_m"] for r in results])),
                             "scenarios": [{k: r[k] for k in ("scenario", "vehicle", "episodes", "success",
                                                              "collisions", "collision_ci95", "mean_xte_m")}
                                           for r in results]})

    ci = lambda c: f"[{c[0]:.3f}, {c[1]:.3f}]"
    lines = ["| Test | Scenario (vehicle) | mean XTE m: randomised / nominal (paper) | mean XTE active m (paper) "
             "| max XTE m (paper) | collisions (rate 95 % CI) | nominal run collides | success (95 % CI) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r["paper"]
        lines.append(f"| {r['test']} | {r['scenario']} ({r['vehicle']}) | {_fmt(r['mean_xte_m'])} / "
                     f"{_fmt(r['nominal']['mean_xte_m'])} ({_fmt(p['mean_xte_m'])}) "
                     f"| {_fmt(r['mean_xte_active_m'])} ({_fmt(p['mean_xte_active_m'])}) "
                     f"| {_fmt(r['max_xte_m'])} ({_fmt(p['max_xte_m'])}) | {r['collisions']} / {r['episodes']} "
                     f"{ci(r['collision_ci95'])} | {'yes' if r['nominal']['collided'] else 'no'} | {r['success']:.3f} "
                     f"{ci(r['success_ci95'])} |")
    lines += ["", "| Agent trained on | evaluated on | episodes | success (95 % CI) | collisions (rate 95 % CI) "
              "| mean XTE m |", "|---|---|---|---|---|---|"]
    for t in transfer:
        lines.append(f"| {t['agent']} | {t['domain']} | {t['episodes']} | {t['success']:.3f} "
                     f"{ci(t['success_ci95'])} | {t['collisions']} {ci(t['collision_ci95'])} | "
                     f"{t['mean_xte_m']:.2f} |")
    markdown = "\n".join(lines)
    print(markdown)
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "episodes": args.episodes, "seed": args.seed,
           "runs": runs, "rows": rows, "transfer": transfer, "wall_s": time.perf_counter() - t0}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    if args.markdown:
        with open(args.markdown, "w") as fh:
            fh.write(markdown + "\n")


if __name__ == "__main__":
    main()
