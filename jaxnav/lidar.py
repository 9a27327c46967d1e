"""Exact analytic 2-D LiDAR ray casting against circles and segments.

A beam returns the distance to the nearest point of the ray (from the sensor, along the
beam) that lies on or inside an obstacle, capped at ``max_range``; a ray that hits
nothing returns ``max_range``. A sensor inside a circle therefore reads 0, like a real
scanner pressed against a surface. Vectorised over beams (and, under NumPy, over
primitives as dense (B, C) and (B, S) arrays); jit/vmap-able.

Beam layout (paper, DESIGN.md): ``num_beams`` beams evenly over the forward field of view,
beam i at the centre of sector i, angles ascending counter-clockwise (right to left, as a
ROS LaserScan), relative to the vehicle heading.

On a moving hull (DESIGN.md's sensor model; ``scan`` with an ``attitude``) the scan plane
pitches and rolls: beam a (rad, CCW from the bow) is depressed by e = pitch cos a -
roll sin a (pitch + bow down, roll + starboard down, REP-103), so at horizontal range r
it is h - r tan e above the water (h: ``mount_height``). It returns the first point
where that height lies within an obstacle (between the water and the obstacle's top,
``World.circle_height`` / ``seg_height``: a beam can pass over a low buoy, or drop onto
its top), else the water at h / tan e when e > 0. Ranges stay horizontal distances.
Boxes and polygons are their walls: a beam dropping inside one meets its far wall, not
its top face (their tops are not modelled; buoys are circles, whose tops are).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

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
    mount_height:  scan plane above the water or ground, metres (inf: a level, ideal
                   plane that sees every obstacle and never the surface)
    tilt:          static mount pitch, radians, + = scan plane down at the bow
    """

    max_range: float = 3.0
    fov: float = DEFAULT_FOV_RAD
    noise_std: float = 0.0
    dropout_prob: float = 0.0
    dropout_nan: float = 0.0
    mount_height: float = math.inf
    tilt: float = 0.0


class Waves(NamedTuple):
    """The hull's motion in a sea state: pitch(t) = tilt + A_p sin(2 pi t / T + phase_p),
    roll(t) = A_r sin(2 pi t / T + phase_r) (DESIGN.md). Amplitudes and phases rad,
    period s; all () leaves (an episode draws its phases)."""

    pitch_amplitude: object
    roll_amplitude: object
    period: object
    pitch_phase: object
    roll_phase: object


def calm(xp=None, dtype=None) -> Waves:
    """No waves (amplitudes 0, a 3 s period), as arrays of ``xp`` (default NumPy float32)."""
    xp = xp or np
    value = lambda v: xp.asarray(v, dtype or np.float32)
    return Waves(value(0.0), value(0.0), value(3.0), value(0.0), value(0.0))


def attitude(waves: Waves, tilt, time_s, xp=None):
    """(pitch, roll) rad of the scan plane at ``time_s`` seconds (REP-103 signs)."""
    xp = xp or namespace(waves, time_s)
    phase = 2.0 * math.pi * time_s / waves.period
    return (tilt + waves.pitch_amplitude * xp.sin(phase + waves.pitch_phase),
            waves.roll_amplitude * xp.sin(phase + waves.roll_phase))


def beam_depression(offsets, pitch, roll, xp=None):
    """Depression e (rad, + = below the horizon) of beams at ``offsets`` (B,) rad from the bow."""
    xp = xp or namespace(offsets, pitch, roll)
    return pitch * xp.cos(offsets) - roll * xp.sin(offsets)


def water_range(mount_height, depression, xp=None):
    """Horizontal range (m) at which a beam depressed by ``depression`` (rad) meets the
    water, inf for a beam at or above the horizon (or a plane at an infinite height)."""
    xp = xp or namespace(mount_height, depression)
    return _water_t(mount_height, xp.tan(depression), xp)


def _water_t(height, slope, xp):
    meets = (slope > 0.0) & xp.isfinite(height)
    return xp.where(meets, height / xp.where(meets, slope, 1.0), xp.inf)


def beam_angles(num_beams: int, fov, xp=None):
    """Beam angles (num_beams,) in radians relative to heading: sector centres of the FOV."""
    xp = xp or namespace(fov)
    index = xp.arange(num_beams, dtype=default_float(xp))
    return -fov / 2.0 + (index + 0.5) * (fov / num_beams)


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def _circle_t(dx, dy, ocx, ocy, radius, valid, xp, band=None):
    """Ray parameter of the first point on or inside a circle (inf: missed), for beams
    (dx, dy) and circle terms broadcast against them (see ``cast_rays``); ``band``: the
    (lo, hi) ranges where the beam is within the cylinder's height (``_visible_band``)."""
    # |o + t d - c|^2 = r^2  ->  t = b -+ sqrt(b^2 - q), b = d.(c - o), q = |c - o|^2 - r^2.
    # A masked slot gets q = inf: no real root and not inside, so it never hits.
    q = ocx**2 + ocy**2 - radius**2
    q = xp.where(valid, q, xp.inf)
    b = dx * ocx + dy * ocy
    disc = b * b - q
    root = xp.sqrt(xp.maximum(disc, 0.0))
    t_enter = b - root
    if band is None:
        hit = (disc >= 0.0) & (t_enter >= 0.0)
        return xp.where(q <= 0.0, 0.0, xp.where(hit, t_enter, xp.inf))
    # In 3-D the beam is inside the cylinder over [max(enter, 0), exit] of its horizontal
    # range and within its height over [lo, hi]: the hit is where both first hold.
    lo, hi = band
    t_in = xp.maximum(xp.where(q <= 0.0, 0.0, t_enter), lo)
    hit = (disc >= 0.0) & (t_in <= xp.minimum(b + root, hi))
    return xp.where(hit, t_in, xp.inf)


def _visible_band(height, slope, top, xp):
    """The horizontal ranges [lo, hi] (m) over which a beam starting ``height`` m above the
    water and falling ``slope`` m per m (tan of its depression) is between the water and
    an obstacle top ``top`` m high; hi < lo: never. An infinite height sees everything."""
    ideal = ~xp.isfinite(height)
    falling, rising = slope > 0.0, slope < 0.0
    safe = xp.where(falling | rising, slope, 1.0)
    starts_below_top = height <= top
    lo = xp.where(falling, xp.maximum((height - top) / safe, 0.0), 0.0)
    hi = xp.where(falling, height / safe,
                  xp.where(starts_below_top, xp.where(rising, (height - top) / safe, xp.inf), -1.0))
    return xp.where(ideal, 0.0, lo), xp.where(ideal, xp.inf, hi)


def _in_band(t, band, xp):
    """``t`` where it lies within ``band`` = (lo, hi) (``_visible_band``), else inf (missed)."""
    return xp.where((t >= band[0]) & (t <= band[1]), t, xp.inf)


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


def cast_rays(world, origin, directions, max_range, vertical=None):
    """Ranges (B,) of rays from ``origin`` (2,) along unit ``directions`` (B, 2).

    vertical: None (a level plane, every obstacle tall) or (mount height m, slopes (B,):
    tan of each beam's depression) for the wave-pitched scan, which also meets the water."""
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
        band_c = band_s = None
        if vertical is not None:
            height, slope = vertical[0], vertical[1][:, None]
            band_c = _visible_band(height, slope, world.circle_height[None], xp)
            band_s = _visible_band(height, slope, world.seg_height[None], xp)
        t_circle = _circle_t(dx, dy, ocx[None], ocy[None], world.circle_radius[None], world.circle_valid[None], xp,
                             band_c)
        t_segment = _segment_t(dx, dy, wx[None], wy[None], ex[None], ey[None], world.seg_valid[None], xp)
        if band_s is not None:
            t_segment = _in_band(t_segment, band_s, xp)
        nearest = xp.minimum(xp.min(t_circle, axis=1), xp.min(t_segment, axis=1))
    else:
        # Unrolled over primitives with a running minimum over (B,) beams: XLA fuses it
        # into one pass. The dense (B, P) form was materialised and then reduced on its
        # own, 1.7x slower (4096 envs x 24 beams, 56 or 20 primitives, measured).
        dx, dy = directions[:, 0], directions[:, 1]
        band = (lambda top: None) if vertical is None else (lambda top: _visible_band(vertical[0], vertical[1], top, xp))
        near_circle = xp.full(dx.shape, xp.inf, dx.dtype)
        for c in range(ocx.shape[0]):
            t = _circle_t(dx, dy, ocx[c], ocy[c], world.circle_radius[c], world.circle_valid[c], xp,
                          band(world.circle_height[c]))
            near_circle = xp.minimum(near_circle, t)
        near_segment = xp.full(dx.shape, xp.inf, dx.dtype)
        for k in range(ex.shape[0]):
            t = _segment_t(dx, dy, wx[k], wy[k], ex[k], ey[k], world.seg_valid[k], xp)
            if vertical is not None:
                t = _in_band(t, band(world.seg_height[k]), xp)
            near_segment = xp.minimum(near_segment, t)
        # Joined by a reduction, not an elementwise minimum: a reduction ends an XLA
        # fusion, so the scan is kept in memory; as an elementwise chain XLA fused the
        # whole cast into each consumer (each observation entry, each gathered reset)
        # and recast it there, measured 2x slower overall.
        nearest = xp.min(xp.stack([near_circle, near_segment]), axis=0)
    if vertical is not None:
        nearest = xp.minimum(nearest, _water_t(vertical[0], vertical[1], xp))
    return xp.minimum(nearest, max_range)


def scan(world: World, position, heading, params: LidarParams, num_beams: int = AGENT_BEAMS, attitude=None):
    """Noise-free scan (num_beams,) metres from a sensor at ``position`` (2,) with ENU
    ``heading`` (rad); ranges in [0, params.max_range]. ``attitude``: None (a level plane)
    or the hull's (pitch, roll) rad (``attitude()``), for the wave-pitched scan of
    ``params.mount_height`` (its ``tilt`` is part of the pitch given)."""
    xp = namespace(world, position, heading, params)
    # Beam directions as the heading's rotation of the fixed beam offsets: two cos/sin
    # per scan instead of 2 x num_beams (XLA:CPU's are per-element libm calls).
    offsets = beam_angles(num_beams, params.fov, xp)
    co, so = xp.cos(offsets), xp.sin(offsets)
    ch, sh = xp.cos(heading), xp.sin(heading)
    directions = materialize(xp.stack([ch * co - sh * so, sh * co + ch * so], axis=-1), xp)
    # The scan feeds the observation's every entry (its min and argmin too): kept in
    # memory, not re-cast inside each consumer's fusion.
    vertical = None
    if attitude is not None:
        vertical = (params.mount_height, xp.tan(beam_depression(offsets, attitude[0], attitude[1], xp)))
    return materialize(cast_rays(world, position, directions, params.max_range, vertical), xp)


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
