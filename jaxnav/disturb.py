"""Randomised episodes: each evaluation episode redraws its scenario's disturbances.

A scenario's ``"disturbances"`` block (DESIGN.md) says how far each episode may differ
from the nominal mission: start position and heading, obstacle positions, moving
obstacles' velocities, wind and current. ``perturb_layout`` draws one episode's
variation from its own key (jit and vmap friendly); zero jitter leaves the layout exact.
A scenario without the block gets ``DEFAULT_DISTURBANCES`` of its domain: small, about a
hull length and a few degrees at the start, so that N episodes are N different missions
and not one replayed N times.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .scenarios import Disturbances, Scenario
from .sim import Environment
from .vehicles import random_dynamics_scale
from ._xp import wrap_angle
from .world import World

# Documented defaults, per domain (README "Evaluation"). Ground robot: start within its
# 0.6 m footprint diameter, obstacles placed within 0.1 m (a tape measure), moving ones
# 0.05 m/s off. Vessels: start within a WAM-V hull length (4.9 m), buoys within 1 m (a
# GPS fix), 1 m/s of wind and 0.05 m/s of current off the scenario's own.
DEFAULT_DISTURBANCES = {
    "agv": Disturbances(start_jitter_m=0.6, start_heading_jitter_deg=5.0, obstacle_jitter_m=0.1,
                        obstacle_speed_jitter=0.05, wind_jitter=0.0, current_jitter=0.0),
    "asv": Disturbances(start_jitter_m=4.9, start_heading_jitter_deg=5.0, obstacle_jitter_m=1.0,
                        obstacle_speed_jitter=0.1, wind_jitter=1.0, current_jitter=0.05),
}


class DisturbanceParams(NamedTuple):
    """One scenario's jitter magnitudes as pytree leaves, plus which segments move together.

    start_jitter: () m; start_heading_jitter: () rad; obstacle_jitter: () m;
    obstacle_speed_jitter, wind_jitter, current_jitter: () m/s;
    seg_group: (S,) int32, the box or polygon each segment slot belongs to (-1: a wall
    or an empty slot, never moved);
    dynamics_spread: () the vehicle's mass, damping and thrust multipliers' spread; None
    where the scenario asks for none (its episodes then run the model itself).
    """

    start_jitter: object
    start_heading_jitter: object
    obstacle_jitter: object
    obstacle_speed_jitter: object
    wind_jitter: object
    current_jitter: object
    seg_group: object
    dynamics_spread: object = None


def disturbance_params(scenario: Scenario, max_segments: int, disturbances: Disturbances | None = None):
    """Host-side: the scenario's jitter (its own block, else the domain default) as float32 leaves."""
    d = disturbances or scenario.disturbances or DEFAULT_DISTURBANCES[scenario.domain]
    f = np.float32
    return DisturbanceParams(
        start_jitter=f(d.start_jitter_m), start_heading_jitter=f(math.radians(d.start_heading_jitter_deg)),
        obstacle_jitter=f(d.obstacle_jitter_m), obstacle_speed_jitter=f(d.obstacle_speed_jitter),
        wind_jitter=f(d.wind_jitter), current_jitter=f(d.current_jitter),
        seg_group=scenario.obstacle_groups(max_segments),
        dynamics_spread=f(d.dynamics_spread) if d.dynamics_spread else None)


def uniform_disc(key, radius, shape=()):
    """Points uniform in a disc of ``radius`` about 0: ``shape + (2,)``."""
    k_r, k_a = jax.random.split(key)
    r = radius * jnp.sqrt(jax.random.uniform(k_r, shape))
    a = jax.random.uniform(k_a, shape, minval=-math.pi, maxval=math.pi)
    return jnp.stack([r * jnp.cos(a), r * jnp.sin(a)], axis=-1)


def perturb_layout(key, d: DisturbanceParams, world: World, env: Environment, position, heading):
    """One episode's draw -> (world, env, position, heading) of the same shapes.

    Circles and segment obstacles (all edges of a box or polygon by one offset) move by
    ``obstacle_jitter`` within a disc; moving ones (non-zero velocity) get a velocity
    jitter within ``obstacle_speed_jitter``; walls never move. The start moves within a
    disc, its heading uniformly within +-``start_heading_jitter``; the waves' pitch and roll
    phases are drawn uniformly; with a ``dynamics_spread``, the vehicle's dynamics multipliers.
    """
    keys = jax.random.split(key, 8)
    num_c, num_s = world.circle_radius.shape[-1], world.seg_valid.shape[-1]
    circle_offset = uniform_disc(keys[0], d.obstacle_jitter, (num_c,))
    group_offset = uniform_disc(keys[1], d.obstacle_jitter, (num_s,))
    circle_dv = uniform_disc(keys[2], d.obstacle_speed_jitter, (num_c,))
    group_dv = uniform_disc(keys[3], d.obstacle_speed_jitter, (num_s,))
    grouped = (d.seg_group >= 0)[:, None]
    group = jnp.maximum(d.seg_group, 0)
    seg_offset = jnp.where(grouped, group_offset[group], 0.0)
    circle_moving = jnp.any(world.circle_velocity != 0, axis=-1, keepdims=True)
    seg_moving = jnp.any(world.seg_velocity != 0, axis=-1, keepdims=True) & grouped
    world = world._replace(
        circle_center=world.circle_center + circle_offset,
        circle_velocity=world.circle_velocity + jnp.where(circle_moving, circle_dv, 0.0),
        seg_start=world.seg_start + seg_offset, seg_end=world.seg_end + seg_offset,
        seg_velocity=world.seg_velocity + jnp.where(seg_moving, group_dv[group], 0.0))
    # The sea state's phases are the episode's own (DESIGN.md); calm water ignores them.
    # (Folded in, not a ninth split: the earlier draws stay those of published results.)
    phases = jax.random.uniform(jax.random.fold_in(key, 8), (2,), minval=-math.pi, maxval=math.pi)
    env = env._replace(wind=env.wind + uniform_disc(keys[4], d.wind_jitter),
                       current=env.current + uniform_disc(keys[5], d.current_jitter),
                       waves=env.waves._replace(pitch_phase=phases[0].astype(env.waves.period.dtype),
                                                roll_phase=phases[1].astype(env.waves.period.dtype)))
    if d.dynamics_spread is not None:
        scale = random_dynamics_scale(jax.random.fold_in(key, 9), d.dynamics_spread)
        env = env._replace(dynamics_scale=scale.astype(env.wind.dtype))
    position = position + uniform_disc(keys[6], d.start_jitter)
    heading = wrap_angle(heading + jax.random.uniform(keys[7], (), minval=-1.0, maxval=1.0) * d.start_heading_jitter,
                         jnp)
    return world, env, position.astype(world.seg_start.dtype), heading.astype(world.seg_start.dtype)
