"""The robustness suite: named conditions, each a rate with its interval.

    python -m jaxnav.evaluate --policy P.npz --suite robustness [--episodes 500] [--seed 0]
        [--json OUT] [--markdown OUT] [--plot OUT.png]

For the policy's domain and the other one (cross-domain: the paper's claim), each
condition runs ``episodes`` randomised episodes and reports success and collision rates
with Wilson 95 % intervals, the timeout rate and the mean |XTE|:

- procedural conditions (the domain's default vehicle, layouts of ``generator`` from a
  key stream of their own, never used for training or model selection): static layouts;
  LiDAR noise (1 % of range) and 5 % beam dropout; dense clutter (every slot filled, the
  minimum gap two thirds of training's, obstacles nearer the leg); small obstacles (the
  lake's buoys and smaller); drifting obstacles (every circle at 40 % of cruise speed in
  a random direction); crossing, head-on and overtaking encounters (every obstacle, any
  shape, that can be timed to meet the vehicle on its leg at 40 % of cruise speed after
  at most two LiDAR ranges of travel; ``generator``); static layouts with the vehicle's
  mass, damping and thrust each off the model by up to 20 % (the autonomy stack keeps
  the model's numbers); on the water, wind up to 10 m/s plus current up to 0.5 m/s;
- scenario conditions: a long mission (a built-in looped three times) and each built-in
  mission, randomised with the domain's default disturbances (``disturb``);
- on the water, the boat's sensors (the sensor-model issue's targets, ``SEA_STATE``):
  BREAM on asv_lake with 0.35 m buoys, its LiDAR 0.3 m up, pitch 2 / roll 1.5 degrees at
  2.5 s, GPS sigma 1 m and compass sigma 2 degrees; the same with the water rejection off
  and with the GPS and compass noise off; the same sea on asv_lake_clear, with and
  without the rejection (how often the agent takes command with nothing to avoid); the WAM-V on asv_course in 5 m/s wind and
  0.25 m/s current with GPS sigma 1.5 m and compass sigma 2 degrees, and without the noise.
"""

from __future__ import annotations

import dataclasses
import json
import time

from . import AGENT_BEAMS, CONTROL_DT_S, DEFAULT_VEHICLE
from . import generator as G
from .evaluator import shared_evaluator, summarize
from .presets import domain_of, get_preset
from .scenarios import Sensors, builtin_names, load_scenario

SUITES = ("robustness",)
# A built-in that the long-mission condition loops three times, per domain.
LONG_MISSION = {"agv": "agv_square", "asv": "asv_lake"}
LONG_LAPS = 3
# The paper's episode limit (6,000 control steps), for procedural layouts.
PROCEDURAL_CONTROL_STEPS = 6000
# Every scenario of the suite is padded alike (the long mission's 13 waypoints).
SUITE_SIZES = (16, 40, 20)
# The sensor-model issue's sea states (DESIGN.md's "sensors" block).
BREAM_SEA = Sensors(lidar_height_m=0.3, gps_noise_std_m=1.0, compass_noise_std_deg=2.0, waves=(2.0, 1.5, 2.5))
BREAM_BUOY_HEIGHT_M = 0.35
WAMV_SENSORS = Sensors(gps_noise_std_m=1.5, compass_noise_std_deg=2.0)
# The moving-obstacle issue's "mass, damping, thrust within about +-20 %".
DYNAMICS_SPREAD = 0.2


def sea_state_conditions() -> list:
    """The boat's-sensors conditions (asv domain), with and without each part."""
    lake = load_scenario("builtin:asv_lake")
    lake = dataclasses.replace(lake, obstacles=tuple(dataclasses.replace(o, height_m=BREAM_BUOY_HEIGHT_M)
                                                     for o in lake.obstacles))
    clear = load_scenario("builtin:asv_lake_clear")
    course = dataclasses.replace(load_scenario("builtin:asv_course"), current=(0.25, 0.0))
    quiet = dict(gps_noise_std_m=0.0, compass_noise_std_deg=0.0)
    sea = "pitch 2 / roll 1.5 deg at 2.5 s"

    def row(name, scenario, sensors, description):
        scenario = dataclasses.replace(scenario, name=name, sensors=sensors)
        return Condition(name, "asv", scenario.vehicle, "scenario", description, scenario=scenario)

    return [
        row("sea_bream_lake", lake, BREAM_SEA, f"0.35 m buoys, LiDAR 0.3 m, {sea}, GPS 1 m, compass 2 deg"),
        row("sea_bream_lake_no_rejection", lake, dataclasses.replace(BREAM_SEA, water_rejection=False),
            "the same, water rejection off"),
        row("sea_bream_lake_no_pose_noise", lake, dataclasses.replace(BREAM_SEA, **quiet),
            "the same, GPS and compass exact"),
        row("sea_bream_clear", clear, BREAM_SEA, f"no obstacles, {sea}, GPS 1 m, compass 2 deg"),
        row("sea_bream_clear_no_rejection", clear, dataclasses.replace(BREAM_SEA, water_rejection=False),
            "the same, water rejection off"),
        row("sea_wamv_course", course, WAMV_SENSORS, "5 m/s wind, 0.25 m/s current, GPS 1.5 m, compass 2 deg"),
        row("sea_wamv_course_no_pose_noise", course, Sensors(lidar_height_m=1.0),
            "the same wind and current, GPS and compass exact"),
    ]


@dataclasses.dataclass(frozen=True)
class Condition:
    """One row of the suite. kind 'procedural': ``overrides`` are EnvParams fields over
    the vehicle's defaults; kind 'scenario': ``scenario`` is a loaded Scenario."""

    name: str
    domain: str
    vehicle: str
    kind: str
    description: str
    overrides: dict = dataclasses.field(default_factory=dict)
    lidar_noise: tuple = (0.0, 0.0)  # (range noise std m, dropout probability)
    scenario: object = None


def _generator(vehicle: str) -> G.GeneratorParams:
    return G.GeneratorParams() if domain_of(vehicle) == "agv" else G.GeneratorParams.for_vessel()


def conditions(domain: str) -> list:
    """The suite's conditions of one domain, in table order."""
    vehicle = DEFAULT_VEHICLE[domain]
    params = get_preset(vehicle).params
    cruise, max_range = float(params.frontseat.cruise_speed), float(params.lidar.max_range)
    static = _generator(vehicle)._replace(moving_prob=0.0)
    calm = {"max_wind": 0.0, "max_current": 0.0}
    moving = 0.4 * cruise

    def procedural(name, description, generator=static, lidar_noise=(0.0, 0.0), **env):
        return Condition(name, domain, vehicle, "procedural", description,
                         dict(calm, generator=generator, **env), lidar_noise)

    def encounter(**probs):
        return static._replace(walls_prob=0.0, encounter_speed=moving, vehicle_speed=cruise, **probs)

    small = (0.05, 0.15) if domain == "agv" else (0.25, 0.6)
    rows = [
        procedural("static", "procedural static layouts"),
        procedural("lidar_noise_dropout", f"static, LiDAR noise {0.01 * max_range:.2f} m, 5 % dropout",
                   lidar_noise=(0.01 * max_range, 0.05)),
        procedural("dense_clutter", "every slot filled, 2/3 of the minimum gap, obstacles near the leg",
                   static._replace(occupancy=1.0, min_gap=static.min_gap * 2 / 3,
                                   max_lateral=static.max_lateral * 0.5, box_prob=0.4, triangle_prob=0.2)),
        procedural("small_obstacles", f"obstacles {small[0]}-{small[1]} m",
                   static._replace(obstacle_min_radius=small[0], obstacle_max_radius=small[1])),
        procedural("drifting", f"every circle drifts at {moving:.2f} m/s, random direction",
                   static._replace(moving_prob=1.0, max_obstacle_speed=moving)),
        procedural("crossing", f"obstacles cross the leg at {moving:.2f} m/s", encounter(crossing_prob=1.0)),
        procedural("head_on", f"obstacles come head-on at {moving:.2f} m/s", encounter(head_on_prob=1.0)),
        procedural("overtaking", f"obstacles moving ahead at {moving:.2f} m/s, overtaken",
                   encounter(overtaking_prob=1.0)),
        procedural("dynamics", f"static, the vehicle's mass, damping and thrust each x U({1 - DYNAMICS_SPREAD:g}, "
                   f"{1 + DYNAMICS_SPREAD:g})", dynamics_spread=DYNAMICS_SPREAD),
    ]
    if domain == "asv":
        rows.append(procedural("wind_current", "static, wind up to 10 m/s and current up to 0.5 m/s",
                               max_wind=10.0, max_current=0.5))
    long = load_scenario("builtin:" + LONG_MISSION[domain])
    long = dataclasses.replace(long, name=f"{long.name}_x{LONG_LAPS}", laps=long.laps * LONG_LAPS,
                               time_limit_s=long.time_limit_s * LONG_LAPS)
    rows.append(Condition(long.name, domain, long.vehicle, "scenario",
                          f"{LONG_MISSION[domain]} looped {LONG_LAPS} times, randomised", scenario=long))
    for name in builtin_names(domain):
        scenario = load_scenario("builtin:" + name)
        rows.append(Condition(name, domain, scenario.vehicle, "scenario", "built-in, randomised",
                              scenario=scenario))
    if domain == "asv":
        rows += sea_state_conditions()
    return rows


def select(policy_domain: str, only=None) -> list:
    """The suite's conditions, the policy's domain first; ``only``: names to keep, each
    ``CONDITION`` (in both domains) or ``DOMAIN:CONDITION``. ValueError names an unknown one."""
    rows = [c for d in (policy_domain, "asv" if policy_domain == "agv" else "agv") for c in conditions(d)]
    if not only:
        return rows
    known = {c.name for c in rows} | {f"{c.domain}:{c.name}" for c in rows}
    unknown = [name for name in only if name not in known]
    if unknown:
        raise ValueError(f"unknown suite condition {unknown[0]!r}; choose from "
                         f"{', '.join(sorted({c.name for c in rows}))} (optionally prefixed agv: or asv:)")
    return [c for c in rows if c.name in only or f"{c.domain}:{c.name}" in only]


def run_suite(weights, policy_domain: str, episodes: int = 500, seed: int = 0, progress=None, only=None,
              scan_memory: int | None = None, agent_period_steps: int = 5,
              fix_time_constant: float | None = None, num_beams: int = AGENT_BEAMS, check=None) -> list:
    """The conditions of both domains (the policy's first; ``only``: see ``select``) ->
    rows: the condition's name, domain, vehicle, ``cross_domain``, description,
    ``evaluator.summarize``'s keys and the wall time.

    progress: optional callable(row) after each condition; scan_memory: agent ticks of
    returns the scan keeps (``NavEnv(scan_memory=K)``; None: each vehicle preset's);
    agent_period_steps: control steps between the agent's decisions (its policy file's);
    fix_time_constant: the GPS and compass filter's, s (None: each vehicle preset's);
    num_beams: the agent's LiDAR sectors (its policy file's); check: an
    ``evaluator.CheckConfig`` to check the agent's choices with (None: off)."""
    rows = []
    for cond in select(policy_domain, only):
        start = time.perf_counter()
        evaluator = shared_evaluator(cond.vehicle, episodes, num_beams=num_beams, agent_period_steps=agent_period_steps,
                                     scan_memory=scan_memory, fix_time_constant=fix_time_constant, check=check)
        if cond.kind == "procedural":
            metrics = evaluator.rollout_procedural(weights, seed, PROCEDURAL_CONTROL_STEPS, cond.lidar_noise,
                                                   sizes=SUITE_SIZES, **cond.overrides)
        else:
            metrics = evaluator.rollout(weights, cond.scenario, seed, sizes=SUITE_SIZES)
        row = {"condition": cond.name, "domain": cond.domain, "vehicle": cond.vehicle,
               "cross_domain": cond.domain != policy_domain, "description": cond.description,
               **summarize(metrics, CONTROL_DT_S), "wall_s": round(time.perf_counter() - start, 2)}
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def _ci(interval) -> str:
    return f"[{interval[0]:.3f}, {interval[1]:.3f}]"


def markdown(rows) -> str:
    """The suite's table: condition x success / collision rate with 95 % CIs, timeouts, mean XTE."""
    lines = ["| domain | condition | vehicle | episodes | success (95 % CI) | collision rate (95 % CI) "
             "| timeout rate | mean XTE m |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        domain = r["domain"] + (" (cross)" if r["cross_domain"] else "")
        lines.append(f"| {domain} | {r['condition']} | {r['vehicle']} | {r['episodes']} "
                     f"| {r['success']:.3f} {_ci(r['success_ci95'])} "
                     f"| {r['collision_rate']:.3f} {_ci(r['collision_ci95'])} | {r['timeout_rate']:.3f} "
                     f"| {r['mean_xte_m']:.2f} |")
    return "\n".join(lines)


def plot(rows, path: str, title: str = "") -> str:
    """Success and collision rates per condition with 95 % CI whiskers -> ``path`` (PNG)."""
    import matplotlib  # an optional extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r['domain']}: {r['condition']}" for r in rows]
    y = list(range(len(rows)))
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.32 * len(rows) + 1.4), sharey=True)
    for ax, key, colour in ((axes[0], "success", "tab:green"), (axes[1], "collision_rate", "tab:red")):
        ci = "success_ci95" if key == "success" else "collision_ci95"
        values = [r[key] for r in rows]
        low = [max(r[key] - r[ci][0], 0.0) for r in rows]
        high = [max(r[ci][1] - r[key], 0.0) for r in rows]
        ax.errorbar(values, y, xerr=[low, high], fmt="o", color=colour, capsize=3, markersize=4)
        ax.set_xlim(-0.02, 1.02)
        ax.set_xlabel(("success" if key == "success" else "collision rate") + " (95 % Wilson CI)")
        ax.grid(axis="x", alpha=0.3)
        if key == "collision_rate":
            ax.set_xscale("symlog", linthresh=0.01)
            ax.set_xlim(0, 1.02)
    axes[0].set_yticks(y, labels, fontsize=8)
    axes[0].invert_yaxis()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_json(rows, path: str, **meta) -> None:
    with open(path, "w") as fh:
        json.dump({**meta, "rows": rows}, fh, indent=2)

