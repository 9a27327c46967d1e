"""Frontseat: two PID loops (heading, speed) and their mapping to each vehicle's inputs.

PID form: u = kp e + ki integral(e) - kd d(measurement)/dt, derivative on measurement
(no kick when the setpoint jumps, e.g. a new temporary waypoint), output saturation,
anti-windup by clamping (the integral only grows while the output is unsaturated or the
error pulls it back), and an output rate limit. Heading errors are wrapped to (-pi, pi].

Gain switching (paper 4.1, "PID switching function"): the heading loop has a nominal
gain set and a more aggressive one used while the agent is in command. Gains are
per-vehicle presets (``FRONTSEAT_PRESETS``), never per agent. Pure functions over NumPy
or JAX.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._xp import clip as _clip, namespace, wrap_angle
from .vehicles import DIFF_DRIVE, VESSEL


class PIDGains(NamedTuple):
    kp: float
    ki: float
    kd: float
    out_min: float
    out_max: float
    integral_limit: float = 1e9  # |ki * integral| bound, output units
    rate_limit: float = 1e9  # output units per second


class PIDState(NamedTuple):
    integral: object  # () accumulated error x seconds
    prev_measurement: object  # ()
    prev_output: object  # ()


def pid_init(measurement=0.0, xp=None) -> PIDState:
    xp = xp or namespace(measurement)
    m = xp.asarray(measurement)
    return PIDState(integral=xp.zeros_like(m), prev_measurement=m, prev_output=xp.zeros_like(m))


def pid_step(gains: PIDGains, state: PIDState, error, measurement, dt, angular: bool = False, xp=None):
    """-> (output, new state). ``angular`` wraps the measurement difference (headings)."""
    xp = xp or namespace(state, error, measurement)
    delta = measurement - state.prev_measurement
    if angular:
        delta = wrap_angle(delta, xp)
    derivative = delta / dt
    unclamped_integral = state.integral + error * dt
    raw = gains.kp * error + gains.ki * unclamped_integral - gains.kd * derivative
    saturated_high = (raw > gains.out_max) & (error > 0)
    saturated_low = (raw < gains.out_min) & (error < 0)
    integral = xp.where(saturated_high | saturated_low, state.integral, unclamped_integral)
    bound = gains.integral_limit / xp.maximum(xp.abs(gains.ki), 1e-12)
    integral = _clip(integral, -bound, bound, xp)
    output = gains.kp * error + gains.ki * integral - gains.kd * derivative
    output = _clip(output, gains.out_min, gains.out_max, xp)
    step = gains.rate_limit * dt
    output = _clip(output, state.prev_output - step, state.prev_output + step, xp)
    return output, PIDState(integral, measurement, output)


def select_gains(active, nominal: PIDGains, aggressive: PIDGains, xp=None) -> PIDGains:
    """The PID switching function: aggressive gains while the agent is in command."""
    xp = xp or namespace(active, nominal, aggressive)
    if isinstance(active, (bool, np.bool_)):  # one vehicle: pick the whole set
        return aggressive if active else nominal
    return PIDGains(*(xp.where(active, g_a, g_n) for g_n, g_a in zip(nominal, aggressive)))


class FrontseatParams(NamedTuple):
    """Per-vehicle low-level control preset.

    heading, heading_avoid: PID on heading error -> yaw-rate command (rad/s, ground robot)
        or yaw moment (N m, vessel); nominal and agent-in-command gain sets.
    speed: PID on speed error -> correction added to the feedforward surge command
        (m/s for the ground robot, newtons for the vessel).
    cruise_speed: desired speed over ground, m/s.
    turn_slowdown: desired speed is scaled by max(cos(heading error), 0) ** turn_slowdown,
        so an under-actuated hull turns before it runs on (0 = no slowdown).
    surge_linear, surge_quadratic: feedforward thrust = a u + b u^2 (vessel only).
    thruster_y, max_thrust, max_reverse_thrust: thrust allocation (vessel only).
    """

    heading: PIDGains
    heading_avoid: PIDGains
    speed: PIDGains
    cruise_speed: float
    turn_slowdown: float = 2.0
    surge_linear: float = 0.0
    surge_quadratic: float = 0.0
    thruster_y: float = 1.0
    max_thrust: float = 1.0
    max_reverse_thrust: float = 1.0


class FrontseatState(NamedTuple):
    heading: PIDState
    speed: PIDState


def frontseat_init(heading=0.0, speed=0.0, xp=None) -> FrontseatState:
    xp = xp or namespace(heading, speed)
    return FrontseatState(heading=pid_init(heading, xp), speed=pid_init(speed, xp))


def frontseat_step(kind: str, params: FrontseatParams, state: FrontseatState, desired_heading, heading, speed,
                   dt, active=False, desired_speed=None, xp=None):
    """Desired heading (rad) and the measured heading (rad) and speed (m/s) -> vehicle
    command and new state. Ground robot: (v, omega). Vessel: (T_left, T_right) newtons.
    ``active`` switches to the aggressive heading gains."""
    xp = xp or namespace(state, desired_heading, heading, speed)
    heading_error = wrap_angle(desired_heading - heading, xp)
    gains = select_gains(active, params.heading, params.heading_avoid, xp)
    turn, heading_state = pid_step(gains, state.heading, heading_error, heading, dt, angular=True, xp=xp)
    cruise = params.cruise_speed if desired_speed is None else desired_speed
    target = cruise * xp.maximum(xp.cos(heading_error), 0.0) ** params.turn_slowdown
    correction, speed_state = pid_step(params.speed, state.speed, target - speed, speed, dt, xp=xp)
    new_state = FrontseatState(heading_state, speed_state)
    if kind == DIFF_DRIVE:
        return xp.stack([target + correction, turn]), new_state
    if kind == VESSEL:
        surge = params.surge_linear * target + params.surge_quadratic * target * target + correction
        return allocate_thrust(params, surge, turn, xp), new_state
    raise ValueError(f"unknown vehicle kind {kind!r}")


def allocate_thrust(params: FrontseatParams, surge_force, yaw_moment, xp=None):
    """Two fixed thrusters: T_r - T_l = N / y, T_l + T_r = X. Yaw has priority: the surge
    share is cut so that both thrusts stay within [-reverse, forward]."""
    xp = xp or namespace(surge_force, yaw_moment)
    half_diff = 0.5 * yaw_moment / params.thruster_y
    half_diff = _clip(half_diff, -0.5 * (params.max_thrust + params.max_reverse_thrust),
                      0.5 * (params.max_thrust + params.max_reverse_thrust), xp)
    lo = -params.max_reverse_thrust + xp.abs(half_diff)
    hi = params.max_thrust - xp.abs(half_diff)
    half_sum = _clip(0.5 * surge_force, lo, xp.maximum(hi, lo), xp)
    return xp.stack([half_sum - half_diff, half_sum + half_diff])
