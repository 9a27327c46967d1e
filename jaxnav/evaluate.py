"""``python -m jaxnav.evaluate``: run a policy (or none) on scenarios or the robustness suite.

    python -m jaxnav.evaluate --policy P.npz|none --scenario FILE|DIR|builtin:NAME [...]
        [--domain agv|asv] [--vehicle NAME] [--episodes N] [--seed S] [--nominal]
        [--json OUT] [--per-episode OUT.jsonl] [--plot OUT.png]
    python -m jaxnav.evaluate --policy P.npz --suite robustness [--episodes 500] [--seed S]
        [--conditions NAME,...] [--json OUT] [--markdown OUT.md] [--plot OUT.png]

Prints one JSON object per scenario (DESIGN.md's keys; ``jaxnav.evaluator`` defines
them). The N episodes really differ: each draws the scenario's ``"disturbances"`` (or
the domain's default jitter, ``jaxnav.disturb``) and ``"sensors"`` noise from its own
key; ``--nominal`` switches every draw off and replays the scenario as written. The same
seed gives the same results. ``--suite robustness`` runs ``jaxnav.suite``'s conditions
for the policy's domain and the other one and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from . import CONTROL_DT_S, DEFAULT_VEHICLE, DOMAINS, VEHICLES, compile_cache, suite
from .evaluator import (CHECK_WINDS, CHECK_WORLDS, VELOCITY_READINGS, CheckConfig, EvalError, episode_records,
                        shared_evaluator)
from .plots import plot_scenarios
from .policy_file import PolicyError, agent_period_steps, check_observation, load_policy, observed_beams
from .scenarios import ScenarioError, builtin_names, load_scenario

DEFAULT_EPISODES = 100
DEFAULT_SUITE_EPISODES = 500


def _scenarios(specs):
    out = []
    for spec in specs:
        if not spec.startswith("builtin:") and os.path.isdir(spec):
            files = sorted(os.path.join(spec, f) for f in os.listdir(spec) if f.endswith(".json"))
            if not files:
                raise EvalError(f"{spec}: folder holds no .json scenario files")
            out.extend(load_scenario(f) for f in files)
        else:
            out.append(load_scenario(spec))
    return out


def _parser():
    parser = argparse.ArgumentParser(prog="python -m jaxnav.evaluate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="exported policy .npz, a run folder (its policy.npz), or 'none' for no agent")
    parser.add_argument("--scenario", action="append", default=None,
                        help="scenario JSON file, folder of JSON files, or builtin:NAME (repeatable; "
                             "default: every built-in of the domain)")
    parser.add_argument("--suite", default=None, choices=suite.SUITES,
                        help="run a named suite of conditions instead of scenarios")
    parser.add_argument("--conditions", default=None, metavar="NAME[,NAME...]",
                        help="suite: run only these conditions (NAME or DOMAIN:NAME)")
    parser.add_argument("--domain", choices=DOMAINS, default=None,
                        help="scenarios: the domain whose vehicle runs them (default: each scenario's own); "
                             "suite: the policy's domain, listed first (default: the policy file's)")
    parser.add_argument("--vehicle", default=None, help=f"vehicle preset: {', '.join(VEHICLES)}")
    parser.add_argument("--episodes", type=int, default=None,
                        help=f"randomised episodes per scenario (default {DEFAULT_EPISODES}) or per suite "
                             f"condition (default {DEFAULT_SUITE_EPISODES})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scan-memory", type=int, default=None, metavar="K",
                        help="the scan keeps the returns of the K previous agent ticks, moved by odometry "
                             "(as onboard.Autonomy(scan_memory=K)); default: the vehicle preset's (vessels 2, "
                             "ground robot 0)")
    parser.add_argument("--fix-time-constant", type=float, default=None, metavar="S",
                        help="the GPS and compass filter's time constant, s (as onboard.Autonomy("
                             "fix_time_constant_s=S); default: the vehicle preset's (vessels 2, ground robot 0); "
                             "0: off)")
    parser.add_argument("--check", action="store_true",
                        help="check each of the agent's choices against the obstacles tracked from the LiDAR's "
                             "scan at 1 degree before it is taken (jaxnav.lookahead; as onboard.Autonomy(check=True))")
    parser.add_argument("--check-margin", type=float, default=None, metavar="M",
                        help="--check: the clearance (m) a plan must keep for the agent's choice to stand "
                             "(default lookahead.check_scale's for the vehicle: ground robot 0.2, vessels 1.0)")
    parser.add_argument("--check-memory", type=int, default=None, metavar="K",
                        help="--check: decisions of returns the check remembers beside and behind the hull "
                             f"(default {CheckConfig().memory}; 0: none)")
    parser.add_argument("--check-velocity", default=None, choices=VELOCITY_READINGS,
                        help="--check: how a vessel's check reads its velocity (default "
                             f"{CheckConfig().velocity!r}; 'truth' is the simulator's, which no vehicle has)")
    parser.add_argument("--check-wind", default=None, choices=CHECK_WINDS,
                        help="--check: the wind a vessel's plans feel (default 'none': its push is read as the "
                             "drift; 'truth': the episode's, as a perfect weather station gives it, as "
                             "onboard.Autonomy.step(wind=...); 'station': the same read with a station's errors)")
    station = CheckConfig()
    parser.add_argument("--check-wind-speed-error", type=float, default=None, metavar="FRACTION",
                        help="--check-wind station: sigma of each episode's scale error on the wind speed "
                             f"(default {station.wind_speed_error})")
    parser.add_argument("--check-wind-direction-error", type=float, default=None, metavar="DEG",
                        help="--check-wind station: sigma of each episode's error in the wind's direction "
                             f"(default {station.wind_direction_error_deg})")
    parser.add_argument("--check-wind-noise", type=float, default=None, metavar="M_PER_S",
                        help="--check-wind station: sigma of each reading's white noise per axis "
                             f"(default {station.wind_reading_noise})")
    parser.add_argument("--check-world", default=None, choices=CHECK_WORLDS,
                        help="--check: what the plans are checked against (default 'perceived', the tracked "
                             "scan; 'truth' is the simulator's obstacles whole, which no vehicle has)")
    parser.add_argument("--check-scan-fov", type=float, default=None, metavar="DEG",
                        help="--check: the field of view (deg) of the scan the check's tracker reads (default "
                             "lookahead.check_scale's for the vehicle: the LiDAR's whole 270 deg; 120: the "
                             "agent's own)")
    parser.add_argument("--check-open-only", action="store_true",
                        help="--check: only at decisions with the gate open (default: at those with "
                             "it closed too, the path follower's course checked and the gate opened where it comes "
                             "within the margin; as onboard.Autonomy(check_closed=False))")
    parser.add_argument("--nominal", action="store_true",
                        help="no random draws: every episode the scenario as written, noise-free")
    parser.add_argument("--json", default=None, help="also write the results as JSON to this file")
    parser.add_argument("--per-episode", default=None, metavar="OUT.jsonl",
                        help="write one JSON line per episode (scenario, seed, episode, outcome, XTE, time)")
    parser.add_argument("--markdown", default=None, help="suite: also write its Markdown table here")
    parser.add_argument("--plot", default=None,
                        help="scenarios: trajectory plot PNG of each scenario's nominal run; suite: rates "
                             "with 95 %% CI whiskers")
    return parser


def _check(args):
    if args.vehicle is not None and args.vehicle not in VEHICLES:
        raise EvalError(f"unknown vehicle {args.vehicle!r}; choose one of {', '.join(VEHICLES)}")
    if args.scan_memory is not None and args.scan_memory < 0:
        raise EvalError(f"--scan-memory must be >= 0, got {args.scan_memory}")
    if args.fix_time_constant is not None and not (math.isfinite(args.fix_time_constant)
                                                   and args.fix_time_constant >= 0):
        raise EvalError(f"--fix-time-constant must be a finite number >= 0, got {args.fix_time_constant}")
    for flag, value in (("--check-margin", args.check_margin), ("--check-memory", args.check_memory),
                        ("--check-velocity", args.check_velocity), ("--check-world", args.check_world),
                        ("--check-wind", args.check_wind),
                        ("--check-scan-fov", args.check_scan_fov),
                        ("--check-open-only", args.check_open_only or None)):
        if value is not None and not args.check:
            raise EvalError(f"{flag} goes with --check")
    for flag, value in (("--check-wind-speed-error", args.check_wind_speed_error),
                        ("--check-wind-direction-error", args.check_wind_direction_error),
                        ("--check-wind-noise", args.check_wind_noise)):
        if value is None:
            continue
        if args.check_wind != "station":
            raise EvalError(f"{flag} goes with --check-wind station")
        if not (math.isfinite(value) and value >= 0):
            raise EvalError(f"{flag} must be a finite number >= 0, got {value}")
    if args.check_scan_fov is not None and not (math.isfinite(args.check_scan_fov) and 0 < args.check_scan_fov <= 360):
        raise EvalError(f"--check-scan-fov must lie in (0, 360] degrees, got {args.check_scan_fov}")
    if args.check_memory is not None and args.check_memory < 0:
        raise EvalError(f"--check-memory must be >= 0, got {args.check_memory}")
    if args.check_margin is not None and not (math.isfinite(args.check_margin) and args.check_margin >= 0):
        raise EvalError(f"--check-margin must be a finite number >= 0, got {args.check_margin}")
    if args.check and args.policy == "none":
        raise EvalError("--check checks an agent's choices: give a policy, not 'none'")
    if args.episodes is not None and args.episodes < 1:
        raise EvalError(f"--episodes must be at least 1, got {args.episodes}")
    if args.vehicle and args.domain and (args.vehicle == "agv") != (args.domain == "agv"):
        raise EvalError(f"vehicle {args.vehicle!r} is not a {args.domain} vehicle")
    if args.suite:
        clash = [flag for flag, value in (("--scenario", args.scenario), ("--vehicle", args.vehicle),
                                          ("--nominal", args.nominal), ("--per-episode", args.per_episode))
                 if value]
        if clash:
            raise EvalError(f"--suite runs its own randomised conditions; drop {', '.join(clash)}")
        if args.policy == "none":
            raise EvalError("--suite needs a policy file (its domain picks the conditions' order)")
    elif args.markdown or args.conditions:
        raise EvalError(f"{'--markdown' if args.markdown else '--conditions'} goes with --suite only")


def _check_config(args):
    if not args.check:
        return None
    given = {"margin_m": None if args.check_margin is None else float(args.check_margin),
             "memory": args.check_memory, "velocity": args.check_velocity, "world": args.check_world,
             "closed": False if args.check_open_only else None, "scan_fov_deg": args.check_scan_fov,
             "wind": args.check_wind, "wind_speed_error": args.check_wind_speed_error,
             "wind_direction_error_deg": args.check_wind_direction_error,
             "wind_reading_noise": args.check_wind_noise}
    return CheckConfig(**{k: v for k, v in given.items() if v is not None})


def _policy(path: str):
    if path == "none":
        return None, {}
    if os.path.isdir(path):
        # A run folder: its selected policy (what python -m jaxnav.train wrote as policy.npz).
        folder, path = path, os.path.join(path, "policy.npz")
        if not os.path.isfile(path):
            raise EvalError(f"{folder}: a folder without policy.npz (not a finished run folder)")
    weights, manifest = load_policy(path)
    check_observation(manifest, observed_beams(manifest), path)
    return weights, manifest


def _run_scenarios(args, weights, manifest) -> None:
    domain = args.domain or ("agv" if args.vehicle in (None, "agv") else "asv")
    scenarios = _scenarios(args.scenario or ["builtin:" + n for n in builtin_names(domain)])
    episodes = args.episodes or DEFAULT_EPISODES
    period = agent_period_steps(manifest)
    results, records = [], []
    for scenario in scenarios:
        vehicle = args.vehicle or (scenario.vehicle if args.domain in (None, scenario.domain)
                                   else DEFAULT_VEHICLE[domain])
        evaluator = shared_evaluator(vehicle, episodes, num_beams=observed_beams(manifest), agent_period_steps=period,
                                     scan_memory=args.scan_memory,
                                     fix_time_constant=args.fix_time_constant, check=_check_config(args))
        metrics = evaluator.rollout(weights, scenario, args.seed, nominal=args.nominal)
        result = evaluator.result(scenario, metrics, args.seed, args.nominal)
        print(json.dumps(result), flush=True)
        results.append(result)
        records += episode_records(metrics, CONTROL_DT_S, scenario=scenario.name, vehicle=vehicle, seed=args.seed,
                                   nominal=args.nominal)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
    if args.per_episode:
        with open(args.per_episode, "w") as f:
            f.writelines(json.dumps(r) + "\n" for r in records)
    if args.plot:
        plot_scenarios(weights, scenarios, args.plot, vehicle=args.vehicle, agent_period_steps=period,
                       num_beams=observed_beams(manifest))


def _run_suite(args, weights, manifest) -> None:
    policy_domain = args.domain or manifest.get("trained_with", {}).get("domain") or "agv"
    policy_domain = "agv" if policy_domain not in DOMAINS else policy_domain
    episodes = args.episodes or DEFAULT_SUITE_EPISODES
    start = time.perf_counter()
    progress = lambda row: print(json.dumps({k: row[k] for k in ("domain", "condition", "vehicle", "episodes",
                                                                 "success", "collision_rate", "collision_ci95",
                                                                 "timeout_rate", "mean_xte_m",
                                                                 "check_overridden_share", "wall_s") if k in row}),
                                 file=sys.stderr, flush=True)
    only = [name.strip() for name in args.conditions.split(",") if name.strip()] if args.conditions else None
    try:
        suite.select(policy_domain, only)
    except ValueError as err:
        raise EvalError(str(err)) from None
    rows = suite.run_suite(weights, policy_domain, episodes, args.seed, progress=progress, only=only,
                           scan_memory=args.scan_memory, agent_period_steps=agent_period_steps(manifest),
                           fix_time_constant=args.fix_time_constant, num_beams=observed_beams(manifest),
                           check=_check_config(args))
    table = suite.markdown(rows)
    print(table, flush=True)
    check = _check_config(args)
    meta = {"suite": args.suite, "policy": args.policy, "policy_domain": policy_domain, "episodes": episodes,
            "seed": args.seed, "check": None if check is None else check._asdict(),
            "wall_s": round(time.perf_counter() - start, 1)}
    if args.json:
        suite.write_json(rows, args.json, **meta)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(table + "\n")
    if args.plot:
        suite.plot(rows, args.plot, title=f"{os.path.basename(args.policy)}: {episodes} episodes per condition")


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    compile_cache.enable()
    try:
        _check(args)
        weights, manifest = _policy(args.policy)
        if args.suite:
            _run_suite(args, weights, manifest)
        else:
            _run_scenarios(args, weights, manifest)
    except (EvalError, ScenarioError, PolicyError, OSError) as err:
        print(f"jaxnav.evaluate: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
