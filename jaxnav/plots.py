"""Figures in the paper's style; matplotlib (an optional extra) is imported only when a figure is drawn.

    python -m jaxnav.plots RUN                 # re-plot RUN/training_curves.png from its metrics.jsonl
    python -m jaxnav.plots RUN_A RUN_B ... --out compare.png [--key success_rate]
    python -m jaxnav.plots --wave-scan OUT.png [--vehicle bream]   # the boat's pitched scan

- ``plot_training_curves``: average max-Q and mean episode return vs training (Fig. 6).
- ``plot_scenarios``: trajectories (Figs. 5, 7-10): mission waypoints as green squares,
  obstacles in red (true shapes), the agent's temporary-waypoint segments in red, the
  vehicle track in blue, moving obstacles' tracks dotted.
- ``plot_wave_scan``: one wave-pitched scan per attitude (the boat's LiDAR): buoys, the
  returns that are obstacles, the water's echoes the rejection drops, the beams that
  pass over a buoy, against the level plane's scan.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from . import AGENT_BEAMS, CONTROL_DT_S, lidar
from .autonomy import history_for_width, water_returns
from .presets import get_preset
from .qnet import input_width, q_values
from .scenarios import size_bucket
from .sim import initial_sim_state, rollout, scenario_inputs
from .world import pack_world


def _pyplot():
    import matplotlib  # an optional extra: only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_training_curves(lines: list, path: str) -> str:
    """lines: metrics.jsonl records (of one run). Writes a PNG of four panels: average max-Q
    and mean episode return (paper Fig. 6), training success and collision rates, and
    validation success and mean XTE (what selects the policy). A band shows the spread over
    seeds (min to max) where a run trained several. Returns ``path``."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    (ax_q, ax_r), (ax_s, ax_v) = axes
    steps = np.asarray([line["env_steps"] for line in lines], float)

    def draw(ax, key, label, color):
        mean = [line.get(key) for line in lines]
        keep = [i for i, v in enumerate(mean) if v is not None]
        if not keep:
            return
        ax.plot(steps[keep], [mean[i] for i in keep], color=color, label=label)
        per_seed = [line.get("per_seed", {}).get(key) for line in lines]
        if all(per_seed[i] is not None and len(per_seed[i]) > 1 for i in keep):
            values = np.asarray([per_seed[i] for i in keep], float)
            ax.fill_between(steps[keep], values.min(1), values.max(1), color=color, alpha=0.2, lw=0)

    draw(ax_q, "mean_max_q", "average max Q", "tab:blue")
    draw(ax_r, "mean_return", "mean episode return", "tab:red")
    draw(ax_s, "success_rate", "success", "tab:green")
    draw(ax_s, "collision_rate", "collision", "tab:red")
    draw(ax_v, "validation_success", "validation success", "tab:green")
    ax_x = ax_v.twinx()
    draw(ax_x, "validation_mean_xte_m", "validation mean XTE (m)", "tab:purple")
    ax_q.set_title("Average max Q")
    ax_r.set_title("Total reward")
    ax_s.set_title("Training episodes")
    ax_s.set_ylim(-0.02, 1.02)
    ax_v.set_title("Validation (model selection)")
    ax_v.set_ylim(-0.02, 1.02)
    ax_x.set_ylabel("mean XTE (m)")
    for ax in axes.flat:
        ax.set_xlabel("agent decisions")
        ax.grid(alpha=0.3)
    for ax in (ax_s, ax_v, ax_x):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="lower right" if ax is not ax_x else "upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def compare_runs(runs: list, path: str, key: str = "success_rate") -> str:
    """One curve of ``key`` per run folder (its metrics.jsonl) -> ``path`` (PNG)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for run in runs:
        lines = _metrics(run)
        points = [(line["env_steps"], line[key]) for line in lines if line.get(key) is not None]
        if points:
            ax.plot(*zip(*points), label=os.path.basename(os.path.normpath(run)))
    ax.set_xlabel("agent decisions")
    ax.set_ylabel(key)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trajectory(weights, scenario, vehicle: str | None = None, seed: int = 0, agent_period_steps: int = 5,
               num_beams: int = AGENT_BEAMS):
    """Closed-loop noise-free run of one scenario -> dict of NumPy traces (pose, active,
    temp_waypoint, circles, valid) and the scenario arrays; with the vehicle preset's scan
    memory, as the evaluation runs it; the agent asked every ``agent_period_steps``
    control steps (its policy file's), observing ``num_beams`` sectors (its policy file's)."""
    preset = get_preset(vehicle or scenario.vehicle)
    circles, segments, _ = size_bucket(scenario)
    world, path, env, position, heading = jax.tree.map(jnp.asarray, scenario_inputs(scenario, circles, segments))
    state = initial_sim_state(world, position, heading, jnp)
    steps = int(math.ceil(scenario.time_limit_s / CONTROL_DT_S))
    policy, history = None, 0
    if weights is not None:
        w = {k: jnp.asarray(v) for k, v in weights.items()}
        policy = lambda obs: jnp.argmax(q_values(w, obs, jnp)).astype(jnp.int32)
        history = history_for_width(input_width(weights), num_beams)
    _, trace = jax.jit(lambda s: rollout(preset.kind, preset.params, s, path, env, steps,
                                         agent_period_steps=agent_period_steps, policy=policy, num_beams=num_beams,
                                         scan_history=history, scan_memory=preset.scan_memory))(state)
    return {k: np.asarray(v) for k, v in trace.items()}


def plot_scenarios(weights, scenarios, path: str, vehicle: str | None = None, agent_period_steps: int = 5,
                   num_beams: int = AGENT_BEAMS) -> str:
    """One panel per scenario, in the paper's colours; returns ``path``."""
    plt = _pyplot()
    n = len(scenarios)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4.5 * rows), squeeze=False)
    for ax, scenario in zip(axes.flat, scenarios):
        trace = trajectory(weights, scenario, vehicle, agent_period_steps=agent_period_steps, num_beams=num_beams)
        valid = trace["valid"]
        pose = trace["pose"][valid]
        wps = np.asarray(scenario.waypoints)
        for ob in scenario.obstacles:
            if ob.kind == "circle":
                ax.add_patch(plt.Circle(ob.center, ob.radius, color="red", alpha=0.6))
            else:
                for x0, y0, x1, y1 in ob.segments():
                    ax.plot([x0, x1], [y0, y1], color="red", lw=2)
        moving = [i for i, ob in enumerate(o for o in scenario.obstacles if o.kind == "circle")
                  if any(v != 0 for v in ob.velocity)]
        for i in moving:
            track = trace["circles"][valid][:, i]
            ax.plot(track[:, 0], track[:, 1], ":", color="red", lw=1)
        if scenario.bounds:
            x0, y0, x1, y1 = scenario.bounds
            ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="red", lw=1)
        ax.plot(pose[:, 0], pose[:, 1], color="tab:blue", lw=1.2, label="vehicle")
        active = trace["active"][valid]
        temp = trace["temp_waypoint"][valid]
        for i in np.flatnonzero(active)[::5]:
            ax.plot([pose[i, 0], temp[i, 0]], [pose[i, 1], temp[i, 1]], color="red", lw=0.8)
        ax.plot(wps[:, 0], wps[:, 1], "s", color="green", ms=7, label="waypoints")
        collided = bool(trace["collided"].any())
        ax.set_title(f"{scenario.name}" + (" (collision)" if collided else ""))
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_wave_scan(path: str, vehicle: str = "bream", attitudes_deg=((2.0, 1.5), (-2.0, -1.5)), buoys=None,
                   buoy_height_m: float = 0.35, beams: int = 240) -> str:
    """For each (pitch, roll) in ``attitudes_deg`` (REP-103: bow down, starboard down +),
    a top view of the scan and its ranges against beam angle -> ``path`` (PNG).

    buoys: (x, y, radius) metres ahead of the vehicle (at the origin, heading +x); the
    LiDAR is the preset's (mount height, range, field of view), cast at ``beams`` beams.
    """
    plt = _pyplot()
    params = get_preset(vehicle).params
    lidar_params, autonomy = params.lidar, params.autonomy
    buoys = buoys if buoys is not None else [(5.0, 1.8, 0.255), (8.0, -2.5, 0.255), (11.0, 0.6, 0.255),
                                            (3.0, -0.8, 0.255), (13.0, -4.5, 0.255)]
    world = pack_world([(x, y, r, 0.0, 0.0) for x, y, r in buoys], [], len(buoys), 1, np.float64,
                       [buoy_height_m] * len(buoys))
    offsets = lidar.beam_angles(beams, lidar_params.fov)
    level = lidar.scan(world, np.zeros(2), 0.0, lidar_params._replace(mount_height=math.inf), beams)
    fig, axes = plt.subplots(len(attitudes_deg), 2, figsize=(11, 4.2 * len(attitudes_deg)), squeeze=False)
    for row, (pitch_deg, roll_deg) in enumerate(attitudes_deg):
        pitch, roll = math.radians(pitch_deg), math.radians(roll_deg)
        ranges = lidar.scan(world, np.zeros(2), 0.0, lidar_params, beams, (pitch, roll))
        water = water_returns(ranges, offsets, pitch, roll, lidar_params, autonomy, np)
        predicted = lidar.water_range(lidar_params.mount_height, lidar.beam_depression(offsets, pitch, roll))
        echo = ranges < lidar_params.max_range
        obstacle = echo & ~water
        # Past where the level plane met a buoy: the beam went over it.
        passed_over = (level < lidar_params.max_range) & (ranges > level + 1e-6)
        top, side = axes[row]
        for x, y, r in buoys:
            top.add_patch(plt.Circle((x, y), r, color="tab:red", alpha=0.6))
        xy = lambda rr, mask: (rr[mask] * np.cos(offsets[mask]), rr[mask] * np.sin(offsets[mask]))
        for a, rr in zip(offsets[passed_over], level[passed_over]):
            top.plot([0, rr * math.cos(a)], [0, rr * math.sin(a)], color="tab:orange", lw=0.4, alpha=0.6)
        top.scatter(*xy(ranges, obstacle), s=6, color="black", label="obstacle return", zorder=3)
        top.scatter(*xy(ranges, water), s=8, color="tab:blue", marker="x", label="water echo, rejected", zorder=3)
        top.plot([], [], color="tab:orange", lw=1, label="beam passes over a buoy")
        edge = lidar_params.max_range
        top.plot([0, edge * math.cos(offsets[0])], [0, edge * math.sin(offsets[0])], "k:", lw=0.6)
        top.plot([0, edge * math.cos(offsets[-1])], [0, edge * math.sin(offsets[-1])], "k:", lw=0.6)
        top.set_aspect("equal")
        top.set_xlim(-0.5, edge + 0.5)
        top.set_title(f"{vehicle}: LiDAR {lidar_params.mount_height:.2f} m up, buoys {buoy_height_m:.2f} m, "
                      f"pitch {pitch_deg:+.1f} / roll {roll_deg:+.1f} deg", fontsize=9)
        top.set_xlabel("ahead (m)")
        top.set_ylabel("left (m)")
        top.legend(fontsize=7, loc="lower left")
        degrees = np.degrees(offsets)
        side.plot(degrees, level, color="0.6", lw=1, label="level plane (the paper's sim)")
        side.plot(degrees, np.where(np.isfinite(predicted), np.minimum(predicted, edge), np.nan), "--",
                  color="tab:blue", lw=0.8, label="predicted water echo (IMU)")
        side.scatter(degrees[obstacle], ranges[obstacle], s=6, color="black", label="obstacle return")
        side.scatter(degrees[water], ranges[water], s=8, color="tab:blue", marker="x", label="rejected")
        side.set_xlabel("beam angle (deg, + left)")
        side.set_ylabel("range (m)")
        side.set_ylim(0, edge + 0.5)
        side.invert_xaxis()
        side.legend(fontsize=7)
        side.set_title(f"{int(water.sum())} water echoes rejected, {int(obstacle.sum())} obstacle returns, "
                       f"{int(passed_over.sum())} beams over a buoy", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _metrics(run: str) -> list:
    path = os.path.join(run, "metrics.jsonl")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{run}: no metrics.jsonl (not a run folder)")
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m jaxnav.plots", description="Re-plot one run's training "
                                     "curves, or compare several runs, from their metrics.jsonl.")
    parser.add_argument("runs", nargs="*", help="run folders written by python -m jaxnav.train")
    parser.add_argument("--wave-scan", default=None, metavar="OUT.png",
                        help="draw the wave-pitched scan of --vehicle bow down and bow up instead")
    parser.add_argument("--vehicle", default="bream", help="--wave-scan: vessel preset (wamv, otter, bream)")
    parser.add_argument("--out", default=None, help="PNG (default: RUN/training_curves.png for one run)")
    parser.add_argument("--key", default="success_rate", help="metrics.jsonl key compared across runs")
    args = parser.parse_args(argv)
    if args.wave_scan is None and not args.runs:
        parser.error("give run folders, or --wave-scan OUT.png")
    try:
        if args.wave_scan is not None:
            if args.vehicle not in ("wamv", "otter", "bream"):
                raise ValueError(f"--vehicle {args.vehicle!r}: the wave-pitched scan needs a vessel (wamv, otter, "
                                 "bream)")
            path = plot_wave_scan(args.wave_scan, args.vehicle)
        elif len(args.runs) == 1 and args.out is None:
            path = plot_training_curves(_metrics(args.runs[0]), os.path.join(args.runs[0], "training_curves.png"))
        else:
            for run in args.runs:
                _metrics(run)
            path = compare_runs(args.runs, args.out or "compare.png", args.key)
    except (FileNotFoundError, json.JSONDecodeError, ImportError, ValueError) as err:
        print(f"jaxnav.plots: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({"plot": path}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

