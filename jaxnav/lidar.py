"""Exact analytic 2-D LiDAR ray casting against circles and segments.

A beam returns the distance to the nearest point of the ray (from the sensor, along the
beam) that lies on or inside an obstacle, capped at ``max_range``; a ray that hits
nothing returns ``max_range``. A sensor inside a circle therefore reads 0, like a real
scanner pressed against a surface. Vectorised over beams x primitives as dense
(B, C) and (B, S) arrays, which XLA fuses into one pass; jit/vmap-able.

Beam layout (paper, DESIGN.md): ``num_beams`` beams evenly over the forward field of view,
beam i at the centre of sector i, angles ascending counter-clockwise (right to left, as a
ROS LaserScan), relative to the vehicle heading.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._xp import namespace
from .world import World

DEFAULT_NUM_BEAMS = 24
DEFAULT_FOV_RAD = math.radians(120.0)
# Relative tolerance under which a beam is treated as parallel to a segment.
_PARALLEL_EPS = 1e-9


class LidarParams(NamedTuple):
    """Tunable sensor numbers (pytree leaves, so they can be vmapped).

    max_range:     metres (paper: 3 m ground robot, 15 m vessel)
    fov:           field of view, radians (paper: 120 degrees)
    noise_std:     Gaussian range noise, metres (0 = off)
    dropout_prob:  probability a beam returns no echo (0 = off)
    dropout_nan:   1.0 -> a dropped beam reads NaN (Hokuyo-like), 0.0 -> reads max_range
    """

    max_range: float = 3.0
    fov: float = DEFAULT_FOV_RAD
    noise_std: float = 0.0
    dropout_prob: float = 0.0
    dropout_nan: float = 0.0


def beam_angles(num_beams: int, fov, xp=None):
    """Beam angles (num_beams,) in radians relative to heading: sector centres of the FOV."""
    xp = xp or namespace(fov)
    index = xp.arange(num_beams, dtype=np.float32 if xp is not np else np.float64)
    return -fov / 2.0 + (index + 0.5) * (fov / num_beams)


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def cast_rays(world: World, origin, directions, max_range):
    """Ranges (B,) of rays from ``origin`` (2,) along unit ``directions`` (B, 2)."""
    xp = namespace(world, origin, directions, max_range)
    dx, dy = directions[:, 0:1], directions[:, 1:2]  # (B, 1)

    # Circles: |o + t d - c|^2 = r^2  ->  t = b -+ sqrt(b^2 - q), b = d.(c - o), q = |c - o|^2 - r^2.
    # A masked slot gets q = inf: no real root and not inside, so it never hits (folding
    # the mask into a per-circle term spares a (B, C) select).
    ocx = (world.circle_center[:, 0] - origin[0])[None, :]  # (1, C)
    ocy = (world.circle_center[:, 1] - origin[1])[None, :]
    q = ocx**2 + ocy**2 - world.circle_radius[None, :] ** 2
    q = xp.where(world.circle_valid[None, :], q, xp.inf)
    inside = q <= 0.0
    b = dx * ocx + dy * ocy  # (B, C)
    disc = b * b - q
    t_enter = b - xp.sqrt(xp.maximum(disc, 0.0))
    hit_circle = (disc >= 0.0) & (t_enter >= 0.0)
    t_circle = xp.where(inside, 0.0, xp.where(hit_circle, t_enter, xp.inf))

    # Segments: o + t d = a + u e  ->  t = (w x e)/(d x e), u = (w x d)/(d x e), w = a - o.
    # Per-segment terms are (1, S); the (B, S) work is kept to a few multiplies, one
    # reciprocal and selects (this loop is most of the simulator's time).
    ex = (world.seg_end[:, 0] - world.seg_start[:, 0])[None, :]
    ey = (world.seg_end[:, 1] - world.seg_start[:, 1])[None, :]
    wx = (world.seg_start[:, 0] - origin[0])[None, :]
    wy = (world.seg_start[:, 1] - origin[1])[None, :]
    seg_len = xp.sqrt(ex**2 + ey**2)
    w_cross_e = _cross(wx, wy, ex, ey)
    # A masked slot is "always parallel, never collinear", so it never hits.
    valid = world.seg_valid[None, :]
    parallel_tol = xp.where(valid, _PARALLEL_EPS * xp.maximum(seg_len, 1e-12), xp.inf)
    collinear_tol = xp.where(valid, _PARALLEL_EPS * xp.maximum(seg_len, 1.0), -1.0)
    denom = _cross(dx, dy, ex, ey)  # (B, S)
    w_cross_d = _cross(wx, wy, dx, dy)
    parallel = xp.abs(denom) <= parallel_tol
    inv = 1.0 / xp.where(parallel, 1.0, denom)
    t_cross = w_cross_e * inv
    u_cross = w_cross_d * inv
    hit_cross = (~parallel) & (t_cross >= 0.0) & (u_cross >= 0.0) & (u_cross <= 1.0)
    # A beam running along a collinear segment first meets its nearer end (or 0 if the
    # sensor is on it: the ends straddle it); a merely parallel one never meets it.
    collinear = parallel & (xp.abs(w_cross_d) <= collinear_tol)
    t_a = wx * dx + wy * dy
    t_b = t_a + (ex * dx + ey * dy)
    t_near_end = xp.where(xp.maximum(t_a, t_b) >= 0.0, xp.maximum(xp.minimum(t_a, t_b), 0.0), xp.inf)
    t_segment = xp.where(hit_cross, t_cross, xp.where(collinear, t_near_end, xp.inf))

    nearest = xp.minimum(xp.min(t_circle, axis=1), xp.min(t_segment, axis=1))
    return xp.minimum(nearest, max_range)


def scan(world: World, position, heading, params: LidarParams, num_beams: int = DEFAULT_NUM_BEAMS):
    """Noise-free scan (num_beams,) metres from a sensor at ``position`` (2,) with ENU
    ``heading`` (rad); ranges in [0, params.max_range]."""
    xp = namespace(world, position, heading, params)
    # Beam directions as the heading's rotation of the fixed beam offsets: two cos/sin
    # per scan instead of 2 x num_beams (XLA:CPU's are per-element libm calls).
    offsets = beam_angles(num_beams, params.fov, xp)
    co, so = xp.cos(offsets), xp.sin(offsets)
    ch, sh = xp.cos(heading), xp.sin(heading)
    directions = xp.stack([ch * co - sh * so, sh * co + ch * so], axis=-1)
    return cast_rays(world, position, directions, params.max_range)


def apply_sensor_effects(key, ranges, params: LidarParams):
    """Gaussian noise and beam dropout on a scan (JAX only: uses a PRNG key).

    Noisy ranges are clipped to [0, max_range]; a dropped beam reads NaN when
    ``dropout_nan`` is set (what a Hokuyo reports for no echo), else max_range.
    """
    import jax
    import jax.numpy as jnp

    key_noise, key_drop = jax.random.split(key)
    noisy = ranges + params.noise_std * jax.random.normal(key_noise, ranges.shape, ranges.dtype)
    noisy = jnp.clip(noisy, 0.0, params.max_range)
    dropped = jax.random.uniform(key_drop, ranges.shape) < params.dropout_prob
    no_echo = jnp.where(params.dropout_nan > 0.5, jnp.nan, params.max_range).astype(ranges.dtype)
    return jnp.where(dropped, no_echo, noisy)
