"""One vehicle's decision in one pass: the vehicle's fast path, tested equal to the shared math.

The simulator's functions (``autonomy``, ``ilos``, ``pid``, ``geo``, ``qnet``) also run on the
vehicle (``Autonomy(fused=False)``), but there a decision is some 250 Python calls through
small functions written for batches, whose dispatch is most of its time (the README's "On
the vehicle" times both). Here the same arithmetic, in the same order, is written out once:

- ``FusedControl``: Algorithm 1's gate and temporary waypoint, the path manager and the
  LOS / ILOS / ALOS / WILOS laws of Eq. 11, the two PID loops (derivative on measurement,
  clamping anti-windup, rate limit, gain switching) and the thrust allocation, over Python
  floats, with every constant of the vehicle's parameters looked up once;
- ``FusedPolicy``: Eq. 6's observation and the Q-network's forward pass into preallocated
  NumPy buffers (a few calls, no temporaries);
- ``FusedGeodesy``: the azimuthal-equidistant ENU <-> geodetic bridge of ``geo`` about one
  origin, its trigonometry of the origin computed once.

``tests/test_onboard_fused.py`` steps ``Autonomy`` both ways on the same inputs (both vehicle
kinds, every guidance law, scan memory and history) and requires the same commands, states,
observations and Q-values; the closed-loop parity test against the JAX simulator runs the
fused path. A change to the shared math that is not made here fails that test.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _scalar, geo
from ..autonomy import (ACTION_OFFSETS_RAD, DISTANCE_SCALE, FORCE_OPEN, NO_RETURN_M, OBS_HEADER, SAME_OBSTACLE_RAD,
                        AutonomyState, autonomy_init, build_observation, control_step, objective_waypoint,
                        observation_size)
from ..geo import EARTH_RADIUS_M
from ..ilos import ILOS, LAWS, LOS, WORLD_ILOS, GuidanceState, Path
from ..pid import FrontseatState, PIDState
from ..qnet import layers as network_layers, q_values
from ..vehicles import DIFF_DRIVE, VESSEL
from .._scalar import Vec2

PI = math.pi
TWO_PI = 2.0 * math.pi
_atan, _atan2, _cos, _sin, _sqrt, _exp = math.atan, math.atan2, math.cos, math.sin, math.sqrt, math.exp


def _clip(x, lo, hi):
    """``_xp.clip`` on floats: max then min, a NaN propagates."""
    x = x if x >= lo or x != x else lo
    return x if x <= hi or x != x else hi


def _wrap(angle):
    """``_xp.wrap_angle`` on a float: (-pi, pi]."""
    return PI - (PI - angle) % TWO_PI


class _PID:
    """One PID loop's gains, with the per-call constants (integral bound, rate step) folded."""

    __slots__ = ("kp", "ki", "kd", "out_min", "out_max", "bound", "step")

    def __init__(self, gains, dt):
        self.kp, self.ki, self.kd = float(gains.kp), float(gains.ki), float(gains.kd)
        self.out_min, self.out_max = float(gains.out_min), float(gains.out_max)
        self.bound = gains.integral_limit / max(abs(gains.ki), 1e-12)
        self.step = gains.rate_limit * dt


class FusedControl:
    """``autonomy.control_step`` of one vehicle (kind, ``presets.VehicleParams``, mission
    ``Path``, guidance ``law``, period ``dt`` s), its state held in attributes.

    ``step(ranges, closest, position, heading, speed, action, tick)`` -> (command (a, b),
    desired heading rad, |cross-track error| m, active), with ``closest`` the scan's minimum
    (``ranges`` itself is not read); ``state()`` is the shared ``AutonomyState``.
    """

    def __init__(self, kind: str, params, path: Path, law: str = ILOS, dt: float = 0.1):
        if law not in LAWS:
            raise ValueError(f"unknown guidance law {law!r}; choose one of {LAWS}")
        if kind not in (DIFF_DRIVE, VESSEL):
            raise ValueError(f"unknown vehicle kind {kind!r}")
        a, g, f = params.autonomy, params.guidance, params.frontseat
        self.kind, self.law, self.dt = kind, law, float(dt)
        self.threshold, self.distance = a.safety_threshold, a.waypoint_distance
        self.release, self.temp_lookahead = a.release_ticks, a.temp_lookahead
        self.closing_speed, self.closing_release = a.closing_speed, a.closing_release_ticks
        self.fov, self.max_range = a.fov, a.max_range
        self.lookahead, self.lookahead_min, self.decay = g.lookahead, g.lookahead_min, g.lookahead_decay
        self.kappa, self.gamma, self.switch_radius = g.kappa, g.gamma, g.switch_radius
        self.max_integral, self.max_sideslip, self.band = g.max_integral, g.max_sideslip, g.integral_band
        self.heading_pid, self.avoid_pid = _PID(f.heading, self.dt), _PID(f.heading_avoid, self.dt)
        self.speed_pid = _PID(f.speed, self.dt)
        self.cruise, self.slowdown = f.cruise_speed, f.turn_slowdown
        self.surge_linear, self.surge_quadratic = f.surge_linear, f.surge_quadratic
        self.thruster_y, self.max_thrust, self.max_reverse = f.thruster_y, f.max_thrust, f.max_reverse_thrust
        self.half_span = 0.5 * (f.max_thrust + f.max_reverse_thrust)
        self.points = [(float(p[0]), float(p[1])) for p in path.points]
        self.count = int(path.count)
        # Leg k (k = 1 .. count - 1): its start, end and direction (pi_h, cos, sin), as
        # ``ilos.leg_geometry`` computes them on every call.
        self.legs = [None]
        for k in range(1, self.count):
            (ax, ay), (bx, by) = self.points[k - 1], self.points[k]
            pi_h = _atan2(by - ay, bx - ax)
            self.legs.append((ax, ay, bx, by, pi_h, _cos(pi_h), _sin(pi_h)))
        self.started = False

    def reset(self, position, heading: float):
        """``autonomy.autonomy_init``: approaching waypoint 1, integrators zero, no waypoint."""
        x, y = position
        self.leg, self.y_int, self.beta_hat, self.done = 1, 0.0, 0.0, False
        self.drift_x = self.drift_y = 0.0
        self.h_integral, self.h_prev, self.h_out = 0.0, float(heading), 0.0
        self.s_integral, self.s_prev, self.s_out = 0.0, 0.0, 0.0
        self.start_x, self.start_y, self.temp_x, self.temp_y = x, y, x, y
        self.has_temp, self.active, self.closed = False, False, 0.0
        self.nearest, self.nearest_bearing, self.since_tick, self.closing = NO_RETURN_M, 0.0, 0.0, False
        self.started = True

    def objective(self):
        """The mission waypoint approached (``autonomy.objective_waypoint``), (x, y) m."""
        return self.points[_clip(self.leg, 1, self.count - 1)]

    def temp_waypoint(self):
        return self.temp_x, self.temp_y

    def state(self) -> AutonomyState:
        guidance = GuidanceState(self.leg, self.y_int, self.beta_hat, self.done, Vec2(self.drift_x, self.drift_y))
        frontseat = FrontseatState(PIDState(self.h_integral, self.h_prev, self.h_out),
                                   PIDState(self.s_integral, self.s_prev, self.s_out))
        return AutonomyState(guidance, frontseat, Vec2(self.start_x, self.start_y), Vec2(self.temp_x, self.temp_y),
                             self.has_temp, self.active, self.closed, self.nearest, self.nearest_bearing,
                             self.since_tick, self.closing)

    def _guidance(self, x, y, integrate):
        """``ilos.guidance_step`` -> (psi_d rad, y_e m); the state advanced in place."""
        ax, ay, bx, by, pi_h, c, s = self.legs[self.leg]
        along_left = (bx - x) * c + (by - y) * s
        reached = along_left < self.switch_radius
        last = self.leg >= self.count - 1
        if reached and not last:
            self.leg += 1
            ax, ay, bx, by, pi_h, c, s = self.legs[self.leg]
        elif reached:
            self.done = True
        y_e = -(x - ax) * s + (y - ay) * c
        delta = ((self.lookahead - self.lookahead_min) * _exp(-self.decay * y_e * y_e) + self.lookahead_min
                 if self.decay > 0 else self.lookahead)
        gate = 1.0 if integrate and abs(y_e) <= self.band else 0.0
        law = self.law
        if law == ILOS:
            shifted = y_e + self.kappa * self.y_int
            psi_d = pi_h - _atan(shifted / delta)
            self.y_int = _clip(self.y_int + gate * self.dt * delta * y_e / (delta * delta + shifted * shifted),
                               -self.max_integral, self.max_integral)
        elif law == LOS:
            psi_d = pi_h - _atan(y_e / delta)
        elif law == WORLD_ILOS:
            nx, ny = -_sin(pi_h), _cos(pi_h)
            y_int = self.drift_x * nx + self.drift_y * ny
            shifted = y_e + self.kappa * y_int
            psi_d = pi_h - _atan(shifted / delta)
            increment = gate * self.dt * delta * y_e / (delta * delta + shifted * shifted)
            dx, dy = self.drift_x + increment * nx, self.drift_y + increment * ny
            scale = min(1.0, self.max_integral / max(_sqrt(dx * dx + dy * dy), 1e-12))
            self.drift_x, self.drift_y, self.y_int = dx * scale, dy * scale, y_int
        else:  # ALOS
            psi_d = pi_h - self.beta_hat - _atan(y_e / delta)
            self.beta_hat = _clip(self.beta_hat + gate * self.dt * self.gamma * delta * y_e
                                  / _sqrt(delta * delta + y_e * y_e), -self.max_sideslip, self.max_sideslip)
        return _wrap(psi_d), y_e

    def _pid(self, gains: _PID, integral, prev, prev_out, error, measurement, angular):
        """``pid.pid_step`` -> (output, integral)."""
        delta = measurement - prev
        if angular:
            delta = _wrap(delta)
        derivative = delta / self.dt
        unclamped = integral + error * self.dt
        raw = gains.kp * error + gains.ki * unclamped - gains.kd * derivative
        if not ((raw > gains.out_max and error > 0) or (raw < gains.out_min and error < 0)):
            integral = unclamped
        integral = _clip(integral, -gains.bound, gains.bound)
        output = gains.kp * error + gains.ki * integral - gains.kd * derivative
        output = _clip(output, gains.out_min, gains.out_max)
        output = _clip(output, prev_out - gains.step, prev_out + gains.step)
        return output, integral

    def step(self, ranges, closest: float, position, heading: float, speed: float, action: int, tick: bool):
        x, y = position
        forced = action >= FORCE_OPEN
        action = action - FORCE_OPEN if forced else action
        gate = closest <= self.threshold or forced
        self.since_tick += self.dt
        if tick:
            if gate:
                bearing = heading + ACTION_OFFSETS_RAD[action]
                self.temp_x, self.temp_y = x + self.distance * _cos(bearing), y + self.distance * _sin(bearing)
                self.start_x, self.start_y = x, y
                self.closed = 0.0
            else:
                self.closed = self.closed + 1.0
            # ``autonomy.closing_speed_estimate`` and the closing release
            nearest = float(closest)
            nearest_bearing = heading - 0.5 * self.fov + (int(ranges.argmin()) + 0.5) * (self.fov / len(ranges))
            rate = 0.0
            if (self.nearest < self.max_range and nearest < self.max_range
                    and abs(_wrap(nearest_bearing - self.nearest_bearing)) < SAME_OBSTACLE_RAD):
                rate = ((self.nearest - nearest) / max(self.since_tick, 1e-3)
                        - speed * _cos(_wrap(nearest_bearing - heading)))
            if gate:
                self.closing = self.closing or rate > self.closing_speed
            else:
                self.closing = self.closing and self.closed <= self.closing_release
            self.nearest, self.nearest_bearing, self.since_tick = nearest, nearest_bearing, 0.0
            release = self.closing_release if self.closing else self.release
            self.has_temp = gate or (self.has_temp and self.closed <= release)
        active = self.active = self.has_temp
        psi_mission, y_e = self._guidance(x, y, not active)
        if active:  # ``ilos.los_heading`` along (start -> temporary waypoint)
            ax, ay = self.start_x, self.start_y
            pi_h = _atan2(self.temp_y - ay, self.temp_x - ax)
            temp_e = -(x - ax) * _sin(pi_h) + (y - ay) * _cos(pi_h)
            desired = _wrap(pi_h - _atan(temp_e / self.temp_lookahead))
        else:
            desired = psi_mission
        # ``pid.frontseat_step``
        heading_error = _wrap(desired - heading)
        turn, self.h_integral = self._pid(self.avoid_pid if active else self.heading_pid, self.h_integral,
                                          self.h_prev, self.h_out, heading_error, heading, True)
        self.h_prev, self.h_out = heading, turn
        cosine = _cos(heading_error)
        target = self.cruise * (cosine if cosine >= 0.0 or cosine != cosine else 0.0) ** self.slowdown
        correction, self.s_integral = self._pid(self.speed_pid, self.s_integral, self.s_prev, self.s_out,
                                                target - speed, speed, False)
        self.s_prev, self.s_out = speed, correction
        if self.kind == DIFF_DRIVE:
            command = (target + correction, turn)
        else:  # ``pid.allocate_thrust``
            surge = self.surge_linear * target + self.surge_quadratic * target * target + correction
            half_diff = _clip(0.5 * turn / self.thruster_y, -self.half_span, self.half_span)
            lo = -self.max_reverse + abs(half_diff)
            hi = self.max_thrust - abs(half_diff)
            half_sum = _clip(0.5 * surge, lo, hi if hi >= lo or hi != hi else lo)
            command = (half_sum - half_diff, half_sum + half_diff)
        return command, desired, abs(y_e), active


class FusedPolicy:
    """``autonomy.build_observation`` and ``qnet.q_values`` for one vehicle: the observation
    (4 + B (1 + H),) float32 and the network's activations in buffers allocated once."""

    def __init__(self, weights, autonomy, num_beams: int, scan_history: int):
        self.fov, self.max_range = autonomy.fov, autonomy.max_range
        self.goal_scale = DISTANCE_SCALE * autonomy.max_range
        self.num_beams, self.scan_history = int(num_beams), int(scan_history)
        width = observation_size(self.num_beams, self.scan_history)
        self.obs = np.zeros(width, np.float32)
        self.beams = np.zeros(width - len(OBS_HEADER))  # float64, as the shared code scales
        # The constants as arrays of the operands' shape: a Python float costs a NumPy call
        # a conversion (1.7 against 0.9 us for a maximum over 64 values), the values are the same.
        self.range_divisor = np.full(self.beams.shape, self.max_range)
        self.zeros, self.ones = np.zeros(self.beams.shape), np.ones(self.beams.shape)
        self.layers = network_layers(weights)
        self.hidden, head = self.layers
        # In place for the exported float32 plain-head network; any other runs ``qnet``'s own pass.
        self.in_place = head[0] == "plain" and all(np.asarray(w).dtype == np.float32 for w in weights.values())
        self.activations = [np.zeros(kernel.shape[1], np.float32) for kernel, _ in self.hidden]
        self.floors = [np.zeros_like(out) for out in self.activations]
        self.head = head[1:]
        self.q = np.zeros(self.head[0].shape[1], np.float32) if self.in_place else None

    def observe(self, ranges, nearest: int, position, heading: float, goal, history=None):
        """ranges (B,) clean metres with its argmin ``nearest``; history (H, B) metres,
        newest first -> the observation buffer (overwritten at the next call)."""
        b, beams, obs = self.num_beams, self.beams, self.obs
        x, y = position
        beams[:b] = ranges
        if self.scan_history:
            beams[b:] = history.reshape(-1)
        np.divide(beams, self.range_divisor, out=beams)
        np.maximum(beams, self.zeros, out=beams)
        np.minimum(beams, self.ones, out=beams)
        obs[len(OBS_HEADER):] = beams
        gx, gy = goal[0] - x, goal[1] - y
        obs[0] = _clip((_wrap(_atan2(gy, gx) - heading) + PI) / (2 * PI), 0.0, 1.0)
        obs[1] = _clip(_sqrt(gx * gx + gy * gy) / self.goal_scale, 0.0, 1.0)
        obs[2] = _clip((-self.fov / 2 + (nearest + 0.5) * (self.fov / b)) / self.fov + 0.5, 0.0, 1.0)
        obs[3] = beams[nearest]
        return obs

    def act(self, obs):
        """-> (action, Q-values (A,) float32: a buffer overwritten at the next call)."""
        if not self.in_place:
            return SharedPolicy.act(self, obs)
        h = obs
        for (kernel, bias), out, floor in zip(self.hidden, self.activations, self.floors):
            np.dot(h, kernel, out=out)
            np.add(out, bias, out=out)
            np.maximum(out, floor, out=out)
            h = out
        q = np.dot(h, self.head[0], out=self.q)
        np.add(q, self.head[1], out=q)
        return int(q.argmax()), q


class FusedGeodesy:
    """``geo.geodetic_to_enu`` / ``geo.enu_to_geodetic`` about one origin (lat, lon deg), and
    ``geo.compass_to_yaw`` / ``geo.yaw_to_compass``."""

    @staticmethod
    def compass_to_yaw(bearing_deg: float) -> float:
        return _wrap(math.radians(90.0 - bearing_deg))

    @staticmethod
    def yaw_to_compass(yaw: float) -> float:
        return (90.0 - math.degrees(yaw)) % 360.0

    def __init__(self, lat_deg: float, lon_deg: float, radius_m: float = EARTH_RADIUS_M):
        self.radius = radius_m
        self.lat0, self.lon0 = math.radians(lat_deg), math.radians(lon_deg)
        self.lat0_deg, self.lon0_deg = lat_deg, lon_deg
        self.sin0, self.cos0 = _sin(self.lat0), _cos(self.lat0)

    def to_enu(self, lat_deg: float, lon_deg: float):
        """-> (east, north) m: the haversine distance along the initial bearing."""
        lat2, lon2 = math.radians(lat_deg), math.radians(lon_deg)
        a = _sin((lat2 - self.lat0) / 2) ** 2 + self.cos0 * _cos(lat2) * _sin((lon2 - self.lon0) / 2) ** 2
        distance = 2.0 * self.radius * math.asin(_sqrt(_clip(a, 0.0, 1.0)))
        dlon = math.radians(lon_deg - self.lon0_deg)
        cos2 = _cos(lat2)
        bearing = math.radians(math.degrees(_atan2(_sin(dlon) * cos2, self.cos0 * _sin(lat2)
                                                   - self.sin0 * cos2 * _cos(dlon))) % 360.0)
        return distance * _sin(bearing), distance * _cos(bearing)

    def to_geodetic(self, east: float, north: float):
        """-> (lat, lon) deg: the destination point along the bearing of (east, north)."""
        phi = math.radians(math.degrees(_atan2(east, north)))
        delta = math.hypot(east, north) / self.radius
        sin_delta, cos_delta = _sin(delta), _cos(delta)
        lat2 = math.asin(_clip(self.sin0 * cos_delta + self.cos0 * sin_delta * _cos(phi), -1.0, 1.0))
        lon2 = self.lon0 + _atan2(_sin(phi) * sin_delta * self.cos0, cos_delta - self.sin0 * _sin(lat2))
        return math.degrees(lat2), (math.degrees(lon2) + 180.0) % 360.0 - 180.0


# The reference: the same interfaces over the simulator's own functions (``Autonomy(fused=False)``).


class SharedControl:
    """``FusedControl``'s interface over ``autonomy.control_step`` (``_scalar`` namespace)."""

    def __init__(self, kind: str, params, path: Path, law: str = ILOS, dt: float = 0.1):
        self.kind, self.params, self.path, self.law, self.dt = kind, params, path, law, float(dt)
        self._state = None
        self.started = False

    def reset(self, position, heading: float):
        self._state = autonomy_init(position, heading, _scalar)
        self.started = True

    @property
    def done(self):
        return self._state.guidance.done

    def objective(self):
        return objective_waypoint(self.path, self._state.guidance, _scalar)

    def temp_waypoint(self):
        return tuple(self._state.temp_waypoint)

    def state(self) -> AutonomyState:
        return self._state

    def step(self, ranges, closest, position, heading, speed, action, tick):
        command, self._state, (desired, xte, active) = control_step(
            self.kind, self.params, self._state, ranges, position, heading, speed, self.path, action, tick, self.dt,
            self.law, xp=_scalar)
        return command, desired, xte, active


class SharedPolicy:
    """``FusedPolicy``'s interface over ``autonomy.build_observation`` and ``qnet.q_values``."""

    def __init__(self, weights, autonomy, num_beams: int, scan_history: int):
        self.autonomy, self.layers = autonomy, network_layers(weights)

    def observe(self, ranges, nearest, position, heading, goal, history=None):
        return build_observation(self.autonomy, ranges, position, heading, goal, np, history=history)

    def act(self, obs):
        q = q_values(None, np.asarray(obs, np.float32), np, prepared=self.layers)
        return int(q.argmax()), q


class SharedGeodesy:
    """``FusedGeodesy``'s interface over ``geo`` (``_scalar`` namespace)."""

    def __init__(self, lat_deg: float, lon_deg: float):
        self.origin = (lat_deg, lon_deg)

    @staticmethod
    def compass_to_yaw(bearing_deg: float) -> float:
        return geo.compass_to_yaw(bearing_deg, xp=_scalar)

    @staticmethod
    def yaw_to_compass(yaw: float) -> float:
        return geo.yaw_to_compass(yaw, xp=_scalar)

    def to_enu(self, lat_deg: float, lon_deg: float):
        return geo.geodetic_to_enu(lat_deg, lon_deg, *self.origin, xp=_scalar)

    def to_geodetic(self, east: float, north: float):
        return geo.enu_to_geodetic(east, north, *self.origin, xp=_scalar)


def decision_path(fused: bool):
    """(control, policy, geodesy) classes of the fused path or of the shared reference."""
    return (FusedControl, FusedPolicy, FusedGeodesy) if fused else (SharedControl, SharedPolicy, SharedGeodesy)
