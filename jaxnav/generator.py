"""Procedural random layouts for training and domain randomisation (jit/vmap-able).

A layout is a looped mission of ``num_legs`` waypoints around a random convex-ish
polygon, with obstacles of random shape (circle, box, triangle) and size placed on and
beside each leg, optional enclosing walls, optionally drifting circles and obstacles of any
shape timed to cross, meet head-on or be overtaken by the vehicle on its leg.

Passability by construction: every leg is cut into ``slots_per_leg`` equal slots between
two clear zones around its waypoints; a slot holds at most one obstacle, sized so that
its extent along the leg leaves at least ``min_gap`` to the slot's ends, and placed with
a lateral offset of at most ``max_lateral`` from the leg; the walls stand at least
``2 * max_radius + min_gap + max_lateral`` from every leg. So the vehicle can always
pass an obstacle on at least one side and between consecutive obstacles.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .world import TALL, World

SHAPE_CIRCLE, SHAPE_BOX, SHAPE_TRIANGLE = 0, 1, 2
SEGMENTS_PER_SLOT = 4


class GeneratorParams(NamedTuple):
    """Tunable layout numbers (pytree leaves). Defaults suit the ground robot (metres)."""

    min_radius: float = 6.0  # polygon circumradius range of the mission
    max_radius: float = 11.0
    # Obstacle bounding radius range. Down to 0.05 m (1/60 of the 3 m LiDAR range, one
    # beam wide at the gate): the lake's 0.255 m buoys at 15 m range are 1/59 of it, and
    # agents trained from 0.15 m up drove straight into them (measured: 1 of 3 seeds, and
    # 3 of 3 with an earlier preset); from 0.05 m, 0 of 3 under two AGV presets.
    obstacle_min_radius: float = 0.05
    obstacle_max_radius: float = 0.6
    max_lateral: float = 0.8  # obstacle centre offset from the leg, either side
    occupancy: float = 0.8  # probability a slot holds an obstacle
    box_prob: float = 0.35
    triangle_prob: float = 0.15
    min_gap: float = 1.5  # along-track free length between obstacles, and at waypoints
    walls_prob: float = 0.5
    moving_prob: float = 0.0  # probability a circle drifts
    max_obstacle_speed: float = 0.2  # m/s
    # Encounters (any shape): probability an obstacle is timed to meet the vehicle on its
    # leg, crossing it, head-on or being overtaken, at ``encounter_speed`` (m/s); the
    # meeting time assumes the vehicle drives the mission at ``vehicle_speed`` (m/s).
    crossing_prob: float = 0.0
    head_on_prob: float = 0.0
    overtaking_prob: float = 0.0
    encounter_speed: float = 0.2
    vehicle_speed: float = 0.5
    # An encounter travels at most this far (m) before the meeting (2 LiDAR ranges), and
    # an overtaken or head-on one stays on its own leg: a slot farther along the mission
    # stays static, so that no obstacle sweeps across other legs or comes from behind.
    encounter_max_travel: float = 6.0

    @classmethod
    def for_vessel(cls) -> "GeneratorParams":
        # The paper scaled the course and obstacles for the WAM-V (4 m obstacles, 15 m LiDAR).
        return cls(min_radius=45.0, max_radius=80.0, obstacle_min_radius=1.0, obstacle_max_radius=4.0,
                   max_lateral=4.0, min_gap=10.0, moving_prob=0.1, max_obstacle_speed=0.5, vehicle_speed=1.5,
                   encounter_speed=0.5, encounter_max_travel=30.0)


class Layout(NamedTuple):
    waypoints: jax.Array  # (num_legs, 2) metres ENU, a loop
    world: World
    start_position: jax.Array  # (2,)
    start_heading: jax.Array  # () rad ENU


def capacity(num_legs: int, slots_per_leg: int) -> tuple:
    """(circles, segments) slots a layout of this size needs (4 walls included)."""
    slots = num_legs * slots_per_leg
    return slots, 4 + slots * SEGMENTS_PER_SLOT


def max_mission_length(params: GeneratorParams, num_legs: int = 4) -> float:
    """The longest loop ``generate`` draws (m, host-side): ``num_legs`` chords of a circle
    of ``max_radius``, whose sum is largest at equal angles (sin is concave)."""
    return num_legs * 2.0 * float(params.max_radius) * math.sin(math.pi / num_legs)


def generate(key, params: GeneratorParams, num_legs: int = 4, slots_per_leg: int = 2,
             max_circles: int | None = None, max_segments: int | None = None) -> Layout:
    """Draw one random layout. Static: ``num_legs``, ``slots_per_leg`` and the padded sizes
    (at least ``capacity(num_legs, slots_per_leg)``; extra slots stay masked)."""
    need_c, need_s = capacity(num_legs, slots_per_leg)
    max_circles = need_c if max_circles is None else max_circles
    max_segments = need_s if max_segments is None else max_segments
    if max_circles < need_c or max_segments < need_s:
        raise ValueError(f"layout of {num_legs} legs x {slots_per_leg} slots needs {need_c} circle and "
                         f"{need_s} segment slots, got {max_circles} and {max_segments}")
    keys = jax.random.split(key, 10)
    k = num_legs
    n = k * slots_per_leg

    base = jnp.arange(k) * (2 * math.pi / k)
    angles = base + jax.random.uniform(keys[0], (k,), minval=-0.3, maxval=0.3) * (2 * math.pi / k)
    radii = jax.random.uniform(keys[1], (k,), minval=params.min_radius, maxval=params.max_radius)
    rotation = jax.random.uniform(keys[2], (), minval=-math.pi, maxval=math.pi)
    waypoints = jnp.stack([radii * jnp.cos(angles + rotation), radii * jnp.sin(angles + rotation)], axis=-1)

    start = waypoints
    end = jnp.roll(waypoints, -1, axis=0)
    leg = end - start
    leg_len = jnp.linalg.norm(leg, axis=-1)
    along = leg / leg_len[:, None]
    normal = jnp.stack([-along[:, 1], along[:, 0]], axis=-1)
    usable = jnp.maximum(leg_len - 2 * params.min_gap, 0.0)
    slot_len = usable / slots_per_leg  # (k,)

    slot_index = jnp.arange(slots_per_leg)
    radius_cap = jnp.maximum((slot_len - params.min_gap) / 2.0, 0.0)  # (k,)
    radius = jax.random.uniform(keys[3], (k, slots_per_leg), minval=params.obstacle_min_radius,
                                maxval=params.obstacle_max_radius)
    radius = jnp.minimum(radius, radius_cap[:, None])
    # Jitter the centre within what the gap allows.
    slack = jnp.maximum(slot_len[:, None] / 2.0 - radius - params.min_gap / 2.0, 0.0)
    jitter = jax.random.uniform(keys[4], (k, slots_per_leg), minval=-1.0, maxval=1.0) * slack
    s = params.min_gap + (slot_index[None, :] + 0.5) * slot_len[:, None] + jitter
    lateral = jax.random.uniform(keys[5], (k, slots_per_leg), minval=-1.0, maxval=1.0) * params.max_lateral
    centre = start[:, None, :] + s[..., None] * along[:, None, :] + lateral[..., None] * normal[:, None, :]
    occupied = (jax.random.uniform(keys[6], (k, slots_per_leg)) < params.occupancy) & (radius > 0.05)

    u = jax.random.uniform(keys[7], (k, slots_per_leg))
    shape = jnp.where(u < params.box_prob, SHAPE_BOX,
                      jnp.where(u < params.box_prob + params.triangle_prob, SHAPE_TRIANGLE, SHAPE_CIRCLE))
    centre, radius, occupied, shape = (x.reshape((n,) + x.shape[2:]) for x in (centre, radius, occupied, shape))

    # Circles, some drifting.
    k_move, k_dir, k_yaw, k_walls = jax.random.split(keys[8], 4)
    moving = jax.random.uniform(k_move, (n,)) < params.moving_prob
    heading = jax.random.uniform(k_dir, (n,), minval=-math.pi, maxval=math.pi)
    speed = jnp.where(moving, params.max_obstacle_speed, 0.0)
    velocity = speed[:, None] * jnp.stack([jnp.cos(heading), jnp.sin(heading)], axis=-1)
    # Encounters: the obstacle's generated centre is where the vehicle meets it, after
    # the along-track distance to the slot at ``vehicle_speed``; it starts that long
    # before, upstream of its own velocity. Crossing at 0.4 x the vehicle's speed stays
    # at a constant bearing of atan(0.4) = 22 deg, inside the 120 deg field of view; an
    # overtaken obstacle is slower than the vehicle; so none comes from out of view.
    k_kind, k_side = jax.random.split(keys[9])
    u_enc = jax.random.uniform(k_kind, (n,))
    crossing = u_enc < params.crossing_prob
    head_on = ~crossing & (u_enc < params.crossing_prob + params.head_on_prob)
    overtaking = ~crossing & ~head_on & (u_enc < params.crossing_prob + params.head_on_prob
                                         + params.overtaking_prob)
    slot_along = jnp.repeat(along, slots_per_leg, axis=0)  # (n, 2)
    slot_normal = jnp.repeat(normal, slots_per_leg, axis=0)
    side = jnp.where(jax.random.uniform(k_side, (n,)) < 0.5, -1.0, 1.0)
    direction = jnp.where(crossing[:, None], side[:, None] * slot_normal,
                          jnp.where(head_on[:, None], -slot_along, slot_along))
    legs_before = jnp.concatenate([jnp.zeros(1), jnp.cumsum(leg_len)[:-1]])
    slot_s = s.reshape(n)  # along-track position of the meeting on its own leg
    meet_time = (jnp.repeat(legs_before, slots_per_leg) + slot_s) / jnp.maximum(params.vehicle_speed, 1e-3)
    travel = params.encounter_speed * meet_time
    on_own_leg = jnp.where(overtaking, travel <= slot_s,
                           jnp.where(head_on, slot_s + travel <= jnp.repeat(leg_len, slots_per_leg), True))
    encounter = (crossing | head_on | overtaking) & (travel <= params.encounter_max_travel) & on_own_leg
    encounter_velocity = jnp.where(encounter[:, None], params.encounter_speed * direction, 0.0)
    centre = centre - encounter_velocity * meet_time[:, None]
    velocity = jnp.where(encounter[:, None], encounter_velocity, velocity)
    circle_valid = occupied & (shape == SHAPE_CIRCLE)

    # Polygons (box: 4 edges inscribed in the bounding radius; triangle: 3 edges + 1 masked).
    yaw = jax.random.uniform(k_yaw, (n,), minval=-math.pi, maxval=math.pi)
    corner_count = jnp.where(shape == SHAPE_BOX, 4, 3)
    corner = jnp.arange(SEGMENTS_PER_SLOT)
    corner_angle = yaw[:, None] + 2 * math.pi * corner[None, :] / corner_count[:, None]
    next_angle = yaw[:, None] + 2 * math.pi * (corner[None, :] + 1) / corner_count[:, None]
    p0 = centre[:, None, :] + radius[:, None, None] * jnp.stack([jnp.cos(corner_angle), jnp.sin(corner_angle)], -1)
    p1 = centre[:, None, :] + radius[:, None, None] * jnp.stack([jnp.cos(next_angle), jnp.sin(next_angle)], -1)
    edge_valid = (occupied & (shape != SHAPE_CIRCLE))[:, None] & (corner[None, :] < corner_count[:, None])

    # Walls around the mission, far enough from every leg to keep the side gaps.
    margin = 2 * params.obstacle_max_radius + params.min_gap + params.max_lateral
    lo = jnp.min(waypoints, axis=0) - margin
    hi = jnp.max(waypoints, axis=0) + margin
    wall_start = jnp.stack([lo, jnp.stack([hi[0], lo[1]]), hi, jnp.stack([lo[0], hi[1]])])
    wall_end = jnp.roll(wall_start, -1, axis=0)
    walls = jax.random.uniform(k_walls, ()) < params.walls_prob

    dtype = waypoints.dtype
    seg_start = jnp.concatenate([wall_start, p0.reshape(-1, 2)])
    seg_end = jnp.concatenate([wall_end, p1.reshape(-1, 2)])
    seg_valid = jnp.concatenate([jnp.full((4,), walls), edge_valid.reshape(-1)])
    edge_velocity = jnp.broadcast_to(encounter_velocity[:, None, :], (n, SEGMENTS_PER_SLOT, 2))
    seg_velocity = jnp.concatenate([jnp.zeros((4, 2)), edge_velocity.reshape(-1, 2)])
    pad_c, pad_s = max_circles - n, max_segments - need_s
    world = World(
        circle_center=jnp.pad(centre, ((0, pad_c), (0, 0))).astype(dtype),
        circle_radius=jnp.pad(radius, (0, pad_c)).astype(dtype),
        circle_velocity=jnp.pad(velocity, ((0, pad_c), (0, 0))).astype(dtype),
        circle_valid=jnp.pad(circle_valid, (0, pad_c)),
        seg_start=jnp.pad(seg_start, ((0, pad_s), (0, 0))).astype(dtype),
        seg_end=jnp.pad(seg_end, ((0, pad_s), (0, 0))).astype(dtype),
        seg_valid=jnp.pad(seg_valid, (0, pad_s)),
        seg_velocity=jnp.pad(seg_velocity, ((0, pad_s), (0, 0))).astype(dtype),
        circle_height=jnp.full((max_circles,), TALL, dtype),
        seg_height=jnp.full((max_segments,), TALL, dtype),
    )
    start_heading = jnp.arctan2(leg[0, 1], leg[0, 0])
    return Layout(waypoints=waypoints, world=world, start_position=waypoints[0], start_heading=start_heading)
