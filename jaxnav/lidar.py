"""Exact analytic 2-D LiDAR ray casting against circles and segments.

A beam returns the distance to the nearest point of the ray (from the sensor, along the
beam) that lies on or inside an obstacle, capped at ``max_range``; a ray that hits
nothing returns ``max_range``. A sensor inside a circle therefore reads 0, like a real
scanner pressed against a surface. Vectorised over beams (and, under NumPy, over
primitives as dense (B, C) and (B, S) arrays); jit/vmap-able.

Beam layout (paper, DESIGN.md): ``num_beams`` beams evenly over the forward field of view,
beam i at the centre of sector i, angles ascending counter-clockwise (right to left, as a
ROS LaserScan), relative to the vehicle heading.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import AGENT_BEAMS
from ._xp import default_float, dense_over_primitives, materialize, namespace
from .world import World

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
    index = xp.arange(num_beams, dtype=default_float(xp))
    return -fov / 2.0 + (index + 0.5) * (fov / num_beams)


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _circle_t(dx, dy, ocx, ocy, radius, valid, xp):
    """Ray parameter of the first point on or inside a circle (inf: missed), for beams
    (dx, dy) and circle terms broadcast against them (see ``cast_rays``)."""
    # |o + t d - c|^2 = r^2  ->  t = b -+ sqrt(b^2 - q), b = d.(c - o), q = |c - o|^2 - r^2.
    # A masked slot gets q = inf: no real root and not inside, so it never hits.
    q = ocx**2 + ocy**2 - radius**2
    q = xp.where(valid, q, xp.inf)
    b = dx * ocx + dy * ocy
    disc = b * b - q
    t_enter = b - xp.sqrt(xp.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (t_enter >= 0.0)
    return xp.where(q <= 0.0, 0.0, xp.where(hit, t_enter, xp.inf))


def _segment_t(dx, dy, wx, wy, ex, ey, valid, xp):
    """Ray parameter of the first point on a segment start + u (ex, ey), u in [0, 1]
    (inf: missed), with w = start - origin; terms broadcast as in ``_circle_t``."""
    # o + t d = a + u e  ->  t = (w x e)/(d x e), u = (w x d)/(d x e).
    seg_len = xp.sqrt(ex**2 + ey**2)
    w_cross_e = _cross(wx, wy, ex, ey)
    # A masked slot is "always parallel, never collinear", so it never hits.
    parallel_tol = xp.where(valid, _PARALLEL_EPS * xp.maximum(seg_len, 1e-12), xp.inf)
    collinear_tol = xp.where(valid, _PARALLEL_EPS * xp.maximum(seg_len, 1.0), -1.0)
    denom = _cross(dx, dy, ex, ey)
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
    return xp.where(hit_cross, t_cross, xp.where(collinear, t_near_end, xp.inf))


def cast_rays(world, origin, directions, max_range):
    """Ranges (B,) of rays from ``origin`` (2,) along unit ``directions`` (B, 2)."""
    xp = namespace(world, origin, directions, max_range)
    ocx = world.circle_center[:, 0] - origin[0]  # (C,) per-primitive terms
    ocy = world.circle_center[:, 1] - origin[1]
    ex = world.seg_end[:, 0] - world.seg_start[:, 0]  # (S,)
    ey = world.seg_end[:, 1] - world.seg_start[:, 1]
    wx = world.seg_start[:, 0] - origin[0]
    wy = world.seg_start[:, 1] - origin[1]
    if dense_over_primitives(xp, ocx.shape[0] + ex.shape[0]):
        # Dense (B, P) arrays: a handful of NumPy calls; under XLA for a large world
        # (the full padded one, cast for resets and fallbacks), where unrolling would
        # add compile time for little run time.
        dx, dy = directions[:, 0:1], directions[:, 1:2]
        t_circle = _circle_t(dx, dy, ocx[None], ocy[None], world.circle_radius[None], world.circle_valid[None], xp)
        t_segment = _segment_t(dx, dy, wx[None], wy[None], ex[None], ey[None], world.seg_valid[None], xp)
        nearest = xp.minimum(xp.min(t_circle, axis=1), xp.min(t_segment, axis=1))
    else:
        # Unrolled over primitives with a running minimum over (B,) beams: XLA fuses it
        # into one pass. The dense (B, P) form was materialised and then reduced on its
        # own, 1.7x slower (4096 envs x 24 beams, 56 or 20 primitives, measured).
        dx, dy = directions[:, 0], directions[:, 1]
        near_circle = xp.full(dx.shape, xp.inf, dx.dtype)
        for c in range(ocx.shape[0]):
            t = _circle_t(dx, dy, ocx[c], ocy[c], world.circle_radius[c], world.circle_valid[c], xp)
            near_circle = xp.minimum(near_circle, t)
        near_segment = xp.full(dx.shape, xp.inf, dx.dtype)
        for k in range(ex.shape[0]):
            t = _segment_t(dx, dy, wx[k], wy[k], ex[k], ey[k], world.seg_valid[k], xp)
            near_segment = xp.minimum(near_segment, t)
        # Joined by a reduction, not an elementwise minimum: a reduction ends an XLA
        # fusion, so the scan is kept in memory; as an elementwise chain XLA fused the
        # whole cast into each consumer (each observation entry, each gathered reset)
        # and recast it there, measured 2x slower overall.
        nearest = xp.min(xp.stack([near_circle, near_segment]), axis=0)
    return xp.minimum(nearest, max_range)


def scan(world: World, position, heading, params: LidarParams, num_beams: int = AGENT_BEAMS):
    """Noise-free scan (num_beams,) metres from a sensor at ``position`` (2,) with ENU
    ``heading`` (rad); ranges in [0, params.max_range]."""
    xp = namespace(world, position, heading, params)
    # Beam directions as the heading's rotation of the fixed beam offsets: two cos/sin
    # per scan instead of 2 x num_beams (XLA:CPU's are per-element libm calls).
    offsets = beam_angles(num_beams, params.fov, xp)
    co, so = xp.cos(offsets), xp.sin(offsets)
    ch, sh = xp.cos(heading), xp.sin(heading)
    directions = materialize(xp.stack([ch * co - sh * so, sh * co + ch * so], axis=-1), xp)
    # The scan feeds the observation's every entry (its min and argmin too): kept in
    # memory, not re-cast inside each consumer's fusion.
    return materialize(cast_rays(world, position, directions, params.max_range), xp)


def apply_sensor_effects(key, ranges, params: LidarParams):
    """Gaussian noise and beam dropout on a scan (JAX only: uses a PRNG key).

    Noisy ranges are clipped to [0, max_range]; a dropped beam reads NaN when
    ``dropout_nan`` is set (what a Hokuyo reports for no echo), else max_range.
    """
    import jax  # this module also serves the NumPy-only vehicle, which never gets here
    import jax.numpy as jnp

    key_noise, key_drop = jax.random.split(key)
    noisy = ranges + params.noise_std * jax.random.normal(key_noise, ranges.shape, ranges.dtype)
    noisy = jnp.clip(noisy, 0.0, params.max_range)
    dropped = jax.random.uniform(key_drop, ranges.shape) < params.dropout_prob
    no_echo = jnp.where(params.dropout_nan > 0.5, jnp.nan, params.max_range).astype(ranges.dtype)
    return jnp.where(dropped, no_echo, noisy)
