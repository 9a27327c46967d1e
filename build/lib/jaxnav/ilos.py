"""Backseat guidance: path manager and LOS / ILOS / ALOS path following (paper Eq. 11).

The mission path is the polyline through ``Path.points[:count]`` (laps unrolled and the
loop closed by ``Scenario.mission_waypoints``). Leg k runs from point k-1 to point k.
Conventions: ENU metres, yaw CCW from east. The cross-track error y_e is positive to
the LEFT of the leg, so the laws below steer right (lower yaw) when y_e > 0:

    pi_h  = atan2(leg)                               path-tangential angle
    y_e   = -(x - x_k) sin(pi_h) + (y - y_k) cos(pi_h)
    LOS   psi_d = pi_h - atan(y_e / Delta)
    ILOS  psi_d = pi_h - atan((y_e + kappa y_int) / Delta)
          y_int += h Delta y_e / (Delta^2 + (y_e + kappa y_int)^2)     (Fossen, MSS ILOSpsi)
    ALOS  psi_d = pi_h - beta_hat - atan(y_e / Delta)
          beta_hat += h gamma Delta y_e / sqrt(Delta^2 + y_e^2)         (Fossen 2023, Eq. 11)
    WILOS (ours, an option) ILOS with the integral kept as a world-frame vector d (2,):
          y_int = d . n_k (n_k: the leg's left normal), d += (ILOS increment) n_k.
          A drift learned on one leg carries over, projected, to the next; Fossen's
          scalar y_int is carried unchanged, which is right only for parallel legs.

The desired heading is computed from the current state, then the state is updated
(explicit Euler, as ILOSpsi). y_int and beta_hat are not reset at a leg switch; both are
clamped (anti-windup) and frozen while ``integrate`` is false (the agent is in command,
so the deliberate deviation must not wind them up) or |y_e| is outside
``integral_band`` (conditional integration: the recovery after an avoidance). Pure functions over NumPy or JAX.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._xp import clip as _clip, default_float, dot2, leg_direction, namespace, norm2, wrap_angle

LOS, ILOS, ALOS, WORLD_ILOS = "los", "ilos", "alos", "wilos"
LAWS = (LOS, ILOS, ALOS, WORLD_ILOS)


class Path(NamedTuple):
    """Mission polyline. points: (W, 2) metres ENU, padded; count: () int, >= 2 valid."""

    points: object
    count: object


def pad_path(points, width: int, xp=None) -> Path:
    """A Path of ``points`` (N, 2) padded to ``width`` rows by repeating the last point, so
    that missions of different lengths share one static shape. ValueError if N > width."""
    xp = xp or namespace(points)
    count = points.shape[0]
    if count > width:
        raise ValueError(f"mission has {count} waypoints, more than the {width} this configuration holds")
    padded = xp.concatenate([points, xp.repeat(points[-1:], width - count, axis=0)])
    return Path(points=padded, count=xp.asarray(count, dtype="int32"))


class GuidanceParams(NamedTuple):
    lookahead: float = 2.0  # Delta, metres (the maximum when dynamic)
    kappa: float = 1.0  # ILOS integral gain (dimensionless)
    gamma: float = 0.002  # ALOS adaptation gain, 1/(m s)
    switch_radius: float = 1.0  # metres of along-track distance left at which the leg switches
    max_integral: float = 20.0  # |y_int| bound, metres
    max_sideslip: float = 0.6  # |beta_hat| bound, rad
    lookahead_min: float = 2.0  # dynamic lookahead: Delta(y_e) = (Delta - min) exp(-decay y_e^2) + min
    lookahead_decay: float = 0.0  # 1/m^2; 0 keeps Delta fixed
    # Conditional integration (anti-windup): the integrators advance only while |y_e| is
    # within this band, metres. A vehicle handed back off the path after an avoidance is
    # brought back by the LOS term alone; integrating that transient winds the integrator
    # up and the vehicle overshoots to the far side of the leg. inf: always integrate.
    integral_band: float = float("inf")


class GuidanceState(NamedTuple):
    """leg: () int, index of the waypoint being approached (1 .. count-1);
    y_int: () metres (ILOS); beta_hat: () rad (ALOS); done: () bool, last waypoint reached;
    drift: (2,) metres ENU (WILOS)."""

    leg: object
    y_int: object
    beta_hat: object
    done: object
    drift: object  # (2,) metres, world-frame integral (WILOS only)


def initial_state(xp=None, dtype=None) -> GuidanceState:
    """Approaching waypoint 1 (the vehicle starts at or near waypoint 0), integrators zero."""
    xp = xp or np
    dtype = dtype or default_float(xp)
    zero = xp.zeros((), dtype)
    return GuidanceState(leg=xp.asarray(1, dtype=np.int32), y_int=zero, beta_hat=zero, done=xp.asarray(False),
                         drift=xp.zeros((2,), dtype))


def leg_geometry(a, b, position, xp=None):
    """(pi_h, y_e, along_left) of ``position`` relative to the leg a -> b."""
    xp = xp or namespace(a, b, position)
    dx, dy = b[0] - a[0], b[1] - a[1]
    pi_h = xp.arctan2(dy, dx)
    c, s = leg_direction(pi_h, dx, dy, xp)
    y_e = -(position[0] - a[0]) * s + (position[1] - a[1]) * c
    along_left = (b[0] - position[0]) * c + (b[1] - position[1]) * s
    return pi_h, y_e, along_left


def los_heading(a, b, position, lookahead, xp=None):
    """Plain LOS heading (rad) to follow the line a -> b (and its extension)."""
    xp = xp or namespace(a, b, position)
    pi_h, y_e, _ = leg_geometry(a, b, position, xp)
    return wrap_angle(pi_h - xp.arctan(y_e / lookahead), xp)


def active_leg(path: Path, leg, xp):
    """Endpoints (a, b) of leg ``leg`` (clamped into the valid range)."""
    k = _clip(leg, 1, path.count - 1, xp)
    points = xp.asarray(path.points)  # a NumPy constant may be indexed by a traced leg
    return points[k - 1], points[k]


def update_leg(params: GuidanceParams, state: GuidanceState, position, path: Path, xp=None) -> GuidanceState:
    """Path manager: switch to the next leg when the along-track distance left is under the
    switching radius (or the waypoint was passed). At most one switch per call, so a
    vehicle cannot skip a leg; past the last waypoint ``done`` is set and the last leg kept."""
    xp = xp or namespace(state, position, path)
    a, b = active_leg(path, state.leg, xp)
    _, _, along_left = leg_geometry(a, b, position, xp)
    reached = along_left < params.switch_radius
    last = state.leg >= path.count - 1
    leg = xp.where(reached & xp.logical_not(last), state.leg + 1, state.leg)
    done = state.done | (reached & last)
    # Built field by field: NamedTuple._replace costs ~1.5 us a call on the vehicle.
    return GuidanceState(leg, state.y_int, state.beta_hat, done, state.drift)


def lookahead_distance(params: GuidanceParams, y_e, xp):
    """Fixed Delta, or the time-varying Delta(y_e) of Lekkas & Fossen when decay > 0."""
    dynamic = (params.lookahead - params.lookahead_min) * xp.exp(-params.lookahead_decay * y_e * y_e) + params.lookahead_min
    return xp.where(params.lookahead_decay > 0, dynamic, params.lookahead)


def guidance_step(params: GuidanceParams, state: GuidanceState, position, path: Path, dt, law: str = ILOS,
                  integrate=True, xp=None):
    """One guidance step -> (desired heading psi_d rad, cross-track error y_e m, new state).

    ``law`` is static ('los' | 'ilos' | 'alos'). The leg is updated first, then y_e and
    psi_d are computed on the (possibly new) leg, then the integrator is advanced.
    """
    if law not in LAWS:
        raise ValueError(f"unknown guidance law {law!r}; choose one of {LAWS}")
    xp = xp or namespace(state, position, path)
    state = update_leg(params, state, position, path, xp)
    a, b = active_leg(path, state.leg, xp)
    pi_h, y_e, _ = leg_geometry(a, b, position, xp)
    delta = lookahead_distance(params, y_e, xp)
    gate = xp.where(integrate & (xp.abs(y_e) <= params.integral_band), 1.0, 0.0)
    if law == LOS:
        psi_d = pi_h - xp.arctan(y_e / delta)
        new = state
    elif law == ILOS:
        shifted = y_e + params.kappa * state.y_int
        psi_d = pi_h - xp.arctan(shifted / delta)
        y_int = state.y_int + gate * dt * delta * y_e / (delta * delta + shifted * shifted)
        new = GuidanceState(state.leg, _clip(y_int, -params.max_integral, params.max_integral, xp), state.beta_hat,
                            state.done, state.drift)
    elif law == WORLD_ILOS:
        normal = xp.stack([-xp.sin(pi_h), xp.cos(pi_h)])
        y_int = dot2(state.drift, normal)
        shifted = y_e + params.kappa * y_int
        psi_d = pi_h - xp.arctan(shifted / delta)
        drift = state.drift + (gate * dt * delta * y_e / (delta * delta + shifted * shifted)) * normal
        drift = drift * xp.minimum(1.0, params.max_integral / xp.maximum(norm2(drift, xp), 1e-12))
        new = GuidanceState(state.leg, y_int, state.beta_hat, state.done, drift)
    else:
        psi_d = pi_h - state.beta_hat - xp.arctan(y_e / delta)
        beta = state.beta_hat + gate * dt * params.gamma * delta * y_e / xp.sqrt(delta * delta + y_e * y_e)
        new = GuidanceState(state.leg, state.y_int, _clip(beta, -params.max_sideslip, params.max_sideslip, xp),
                            state.done, state.drift)
    return wrap_angle(psi_d, xp), y_e, new
