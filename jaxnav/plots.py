"""Figures in the paper's style; matplotlib (an optional extra) is imported only when a figure is drawn.

- ``plot_training_curves``: average max-Q and mean episode return vs training (Fig. 6).
- ``plot_scenarios``: trajectories (Figs. 5, 7-10): mission waypoints as green squares,
  obstacles in red (true shapes), the agent's temporary-waypoint segments in red, the
  vehicle track in blue, moving obstacles' tracks dotted.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from . import CONTROL_DT_S
from .presets import get_preset
from .qnet import q_values
from .scenarios import size_bucket
from .sim import initial_sim_state, rollout, scenario_inputs


def _pyplot():
    import matplotlib  # an optional extra: only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_training_curves(lines: list, path: str) -> str:
    """lines: metrics.jsonl records. Writes a PNG with two panels; returns ``path``."""
    plt = _pyplot()
    steps = [line["env_steps"] for line in lines]
    fig, (ax_q, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax_q.plot(steps, [line["mean_max_q"] for line in lines], color="tab:blue")
    ax_q.set_xlabel("agent decisions")
    ax_q.set_ylabel("average max Q")
    ax_q.set_title("Average max Q")
    with_eps = [(s, line["mean_return"]) for s, line in zip(steps, lines) if line["mean_return"] is not None]
    if with_eps:
        ax_r.plot(*zip(*with_eps), color="tab:red")
    ax_r.set_xlabel("agent decisions")
    ax_r.set_ylabel("mean episode return")
    ax_r.set_title("Total reward")
    for ax in (ax_q, ax_r):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trajectory(weights, scenario, vehicle: str | None = None, seed: int = 0):
    """Closed-loop noise-free run of one scenario -> dict of NumPy traces (pose, active,
    temp_waypoint, circles, valid) and the scenario arrays."""
    preset = get_preset(vehicle or scenario.vehicle)
    circles, segments, _ = size_bucket(scenario)
    world, path, env, position, heading = jax.tree.map(jnp.asarray, scenario_inputs(scenario, circles, segments))
    state = initial_sim_state(world, position, heading, jnp)
    steps = int(math.ceil(scenario.time_limit_s / CONTROL_DT_S))
    policy = None
    if weights is not None:
        w = {k: jnp.asarray(v) for k, v in weights.items()}
        policy = lambda obs: jnp.argmax(q_values(w, obs, jnp)).astype(jnp.int32)
    _, trace = jax.jit(lambda s: rollout(preset.kind, preset.params, s, path, env, steps, policy=policy))(state)
    return {k: np.asarray(v) for k, v in trace.items()}


def plot_scenarios(weights, scenarios, path: str, vehicle: str | None = None) -> str:
    """One panel per scenario, in the paper's colours; returns ``path``."""
    plt = _pyplot()
    n = len(scenarios)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 4.5 * rows), squeeze=False)
    for ax, scenario in zip(axes.flat, scenarios):
        trace = trajectory(weights, scenario, vehicle)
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
