"""NumPy-only runtime for the vehicle computer (Jetson): the paper's Figure 2 stack.

Imports NumPy and the project's array-namespace modules only (never JAX, Flax, Optax,
Brax, Chex or Orbax). A decision runs ``onboard.fused``: the simulator's guidance, PID,
Algorithm 1, observation and Q-network arithmetic written out for one vehicle (a few
NumPy calls and Python floats), tested equal to the shared functions, which
``Autonomy(fused=False)`` runs instead (under NumPy for the beams and network and the
scalar namespace ``jaxnav._scalar`` for one vehicle's state).

    agent = Agent("policy.npz")
    auto = Autonomy(agent, vehicle="wamv", mission=[(lat, lon), ...], loop=True)
    out = auto.step(t, lat, lon, compass_deg, speed_mps, ranges, angle_min, angle_increment, scan_time)
    out["command"]  # (v, omega) for the ground robot, (T_left, T_right) N for a vessel

Defined behaviour on bad sensor data (every case is counted in ``out["diagnostics"]``):
- ranges NaN/inf: no return (max range); <= 0: invalid, treated as no return.
- a scan of another length than the first one seen, an empty or non-1-D scan, or non-
  finite scan metadata: rejected; the last good scan is used while it is younger than
  ``max_scan_age_s``; after that the vehicle is commanded to stop (zero speed /
  zero thrust) and ``mode`` is "stale_scan" until a good scan arrives.
- a scan timestamp older than ``max_scan_age_s``: the same as a missing scan.
- a GPS fix implying a speed above ``max_fix_speed_mps``: rejected and the position
  dead-reckoned from the last one; ``max_fix_rejects`` rejections in a row accept the
  new fix (the vehicle really is there). Non-finite fixes are always rejected.
- heading outside [0, 360): wrapped; a non-finite heading reuses the last one.
- a ``ground_velocity`` that is not two finite numbers: the dead reckoning falls back to
  the speed along the heading for that call (``velocity_invalid``).
- a ``wind`` (or ``apparent_wind``) that is not two finite numbers: the check assumes no
  wind known for that call (``wind_invalid``).
- water rejection (a LiDAR at a finite ``lidar_height_m``): with the IMU's ``pitch_deg``
  and ``roll_deg`` (REP-103: bow down, starboard down positive) a raw return within the
  window of the water's predicted echo for its beam reads as no return (counted in
  ``water_rejected``); a return nearer than the water stays. Without a finite pitch and
  roll the scan is used as it comes and ``no_attitude`` says so.

With ``scan_memory=K`` (default: the preset's, 2 for the vessels, 0 for the ground robot)
the scan the agent and the gate read at a tick also holds the returns of the K previous
ticks, moved by dead reckoning (the GPS's velocity over ground where ``step`` is given
one, else the speed along the compass heading) into the present
(``autonomy.recall``, as the simulator's ``NavEnv(scan_memory=K)``; kept in place by
``onboard.memory.ScanMemoryBuffer``, the same arithmetic in fewer NumPy calls).

With ``track_obstacles=K`` (default 0: off) the runtime also tracks the obstacles in the
raw scan (after the water rejection) at every agent tick, with the shared tracker
(``jaxnav.tracking``: clusters, Kasa circles, a gated constant-velocity least-squares
filter over up to 12 ticks) in K track slots, in the dead-reckoned frame (free of GPS
noise), and reports them as ``out["tracks"]``: each live track's position (m, the
mission's ENU frame), velocity (m/s ENU, None until its second measurement) and count of
measurements.

With ``check=True`` (default off; it needs an agent, and tracks 32 slots unless
``track_obstacles`` says otherwise) each of the agent's choices is checked against the
tracks before it is taken (``jaxnav.lookahead``, the same function the simulator's
``CheckConfig`` runs): 13 plans predicted with the vehicle's own stack over the preset's
horizon (10 s, ``lookahead.HORIZON_S``), the agent's action kept while a plan that starts
with it keeps ``check_margin_m`` clear of every tracked obstacle, else the best plan's.
At a tick with the gate closed the check predicts the path follower's course too and,
where it comes within the margin before the gate would open (an obstacle beside or behind
the hull), opens the gate for the best plan's first action (``lookahead.check_closed``; on
for vessels, ``check_closed`` True or False to choose). ``out["checked"]`` says whether
the check replaced the agent's action, or opened the gate, at this call.
"""

from __future__ import annotations

import collections
import math
from typing import NamedTuple

import numpy as np

from .. import AGENT_BEAMS, CONTROL_DT_S
from .. import _scalar, geo
from .._scalar import Vec2
from .._xp import wrap_angle
from ..autonomy import (FORCE_OPEN, blend_fix, fix_weight, initial_history, push_history, resample_scan,
                        scan_sectors, sector_plan, water_returns)
from ..ilos import ILOS, Path
from ..policy_file import agent_period_steps, check_observation, load_policy
from ..presets import get_preset
from ..qnet import layers, q_values
from .. import lookahead as LA
from ..tracking import empty_tracks, return_points, track_step
from ..vehicles import VESSEL
from .fused import decision_path
from .memory import ScanMemoryBuffer


TRACK_MEMORY = 12  # ticks the tracks' filter averages over: the oracle's best of 3, 6, 12 (README)
CHECK_TRACKS = 32  # track slots the check tracks in when none are asked for
CHECK_FIT_RESIDUAL_M = 0.01  # a cluster a return lies farther than this from its circle is faces (a box's corner)


class Agent:
    """The exported Q-network: observation (4 + B (1 + H),) -> (action, Q-values (5,));
    H = ``scan_history``, the previous agent ticks' scans the policy reads."""

    def __init__(self, path: str):
        self.weights, self.manifest = load_policy(path)
        self.path = path
        self.num_beams = int(self.manifest["observation"]["num_beams"])
        self.scan_history = int(self.manifest["observation"]["scan_history"])
        self.layers = layers(self.weights)

    def q(self, obs):
        return q_values(self.weights, np.asarray(obs, np.float32), np, prepared=self.layers)

    def act(self, obs):
        q = self.q(obs)
        return int(q.argmax()), q


class Diagnostics(NamedTuple):
    """What a call found wrong with its inputs (``out["diagnostics"]``, as a dict)."""

    invalid_returns: int = 0
    no_returns: int = 0
    out_of_fov: int = 0
    rejected_scans: int = 0
    stale_scan: bool = False
    rejected_fixes: int = 0
    dead_reckoned: bool = False
    heading_wrapped: bool = False
    heading_invalid: bool = False
    water_rejected: int = 0
    no_attitude: bool = False
    velocity_invalid: bool = False
    no_yaw_rate: bool = False
    wind_invalid: bool = False


_CLEAN = Diagnostics()._asdict()


def _finite_pair(value):
    """(east, north) floats from a two-number reading, or None where it is not two finite numbers."""
    try:
        east, north = value
    except (TypeError, ValueError):
        return None
    return (float(east), float(north)) if _finite(east) and _finite(north) else None


def true_wind(apparent_speed, apparent_angle_deg, compass_deg, ground_velocity):
    """An anemometer's apparent wind -> the true wind (east, north) m/s, toward which the air
    moves over ground (what ``Autonomy.step(wind=...)`` takes).

    apparent_speed: m/s; apparent_angle_deg: the direction it blows from, clockwise from
    the bow (NMEA MWV, reference R); compass_deg: the hull's heading, clockwise from north;
    ground_velocity: (east, north) m/s, the hull's velocity over ground. The air meets
    the hull at the true wind less the hull's velocity, so that velocity is added back."""
    from_bearing = math.radians(float(compass_deg) + float(apparent_angle_deg))
    speed = float(apparent_speed)
    return (ground_velocity[0] - speed * math.sin(from_bearing), ground_velocity[1] - speed * math.cos(from_bearing))


def _finite(value) -> bool:
    """A real, finite number (None, strings and NaN/inf are not)."""
    try:
        return math.isfinite(value)
    except TypeError:
        return False


class Autonomy:
    """Stateful onboard stack (state held between calls).

    vehicle: preset name (its LiDAR range, safety threshold, D, gains, cruise speed);
    mission: [(lat, lon), ...] degrees, or ENU metres with ``frame="enu"``;
    origin: ENU origin (lat, lon) (default: the first mission waypoint);
    lidar_height_m: the scan plane above the water (default: the preset's; the ground
    robot's is infinite: a level plane, no water rejection);
    fused: decide with ``onboard.fused`` (the default); False runs the simulator's own
    functions, over the ``_scalar`` namespace (Python floats, ``Vec2`` positions) and
    NumPy (beams, network): the same numbers, several times slower;
    track_obstacles: track slots for ``out["tracks"]`` (0: no tracking);
    track_max_speed_mps: the fastest obstacle the tracker follows (default twice the
    preset's cruise speed): it widens the association gate and caps the estimates;
    fix_time_constant_s: the GPS and compass filter's time constant (default: the
    preset's, 2 s for the vessels, 0 for the ground robot; 0: every fix and reading as it
    comes). Each accepted fix is blended into the position dead-reckoned since the last
    one (``ground_velocity``, else ``speed`` along the heading) with weight
    1 - exp(-elapsed / time constant); each compass reading likewise into the heading
    dead-reckoned with ``step``'s ``yaw_rate_dps``;
    check: each of the agent's choices checked against the tracked obstacles
    (``jaxnav.lookahead``) before it is taken; check_margin_m the clearance a plan must
    keep for the agent's choice to stand (None: ``lookahead.check_scale``'s for the
    vehicle's kind, which also sizes the check's tracker); check_memory: agent ticks of raw
    returns the check keeps, of which the nearest outside the present view count as static
    obstacles (``lookahead.with_remembered``; None: ``lookahead.MEMORY_TICKS`` with the
    check, 0: none); check_velocity: how a vessel's check reads
    its velocity from ``ground_velocity`` (``evaluator.CheckConfig.velocity``: "ground",
    "sway", "drift" or "current"); check_closed: at ticks with the gate closed, the path follower's
    course checked too (``evaluator.CheckConfig.closed``; None: the kind's
    ``lookahead.CheckScale.closed``, on for every kind); check_match_chains,
    check_trust_face_centres, check_measure_births: the check's tracker measures its
    velocities on the returns, with a face's centre trusted along the face, and a new
    track's on its first returns (``tracking.track_step``'s match_chains,
    trust_face_centres, measure_births; None: the kind's ``lookahead.CheckScale``'s);
    check_course_grace_ticks, check_closed_hold_ticks: with the gate closed, the agent
    ticks of the path follower's course that count once its predicted gate opens, and
    those a plan is carried through the closed gate (``lookahead.LookaheadParams``;
    None: the kind's ``lookahead.CheckScale``'s).
    """

    def __init__(self, agent: Agent | None, vehicle: str, mission, loop: bool = False, laps: int = 1,
                 frame: str = "geodetic", origin=None, agent_period_s: float | None = None, law: str = ILOS,
                 max_scan_age_s: float = 1.0, max_fix_speed_mps: float = 15.0, max_fix_rejects: int = 5,
                 dt: float = CONTROL_DT_S, lidar_height_m: float | None = None, scan_memory: int | None = None,
                 fused: bool = True, track_obstacles: int = 0, track_max_speed_mps: float | None = None,
                 fix_time_constant_s: float | None = None, check: bool = False, check_margin_m: float | None = None,
                 check_memory: int | None = None, check_velocity: str = "drift",
                 check_closed: bool | None = None, check_match_chains: bool | None = None,
                 check_trust_face_centres: bool | None = None, check_measure_births: bool | None = None,
                 check_course_grace_ticks: float | None = None, check_closed_hold_ticks: float | None = None):
        self.preset = get_preset(vehicle)
        self.fused = bool(fused)
        self.agent = agent
        self.max_scan_age = float(max_scan_age_s)
        self.max_fix_speed = float(max_fix_speed_mps)
        self.max_fix_rejects = int(max_fix_rejects)
        self.dt = float(dt)
        if agent is not None:
            check_observation(agent.manifest, agent.num_beams, agent.path)
            period = agent_period_s if agent_period_s is not None else agent_period_steps(agent.manifest) * self.dt
            history_period = float(agent.manifest["observation"]["history_period_s"])
            if agent.scan_history and abs(float(period) - history_period) > 1e-6:
                # Its motion cue is the change between scans one agent period apart.
                raise ValueError(f"{agent.path}: a policy with a scan history of {agent.scan_history} reads scans "
                                 f"{history_period:g} s apart; agent_period_s {period:g} would change what it sees")
        else:
            period = agent_period_s if agent_period_s is not None else 0.5
        self.agent_period_s = float(period)
        # The agent's sectors are its policy file's (Eq. 6's 24 without a policy).
        self.num_beams = agent.num_beams if agent is not None else AGENT_BEAMS
        # Without an agent the gate never opens: mission following only.
        vehicle = self.preset.params
        self.params = vehicle if agent is not None else vehicle._replace(
            autonomy=vehicle.autonomy._replace(safety_threshold=-1.0))
        if lidar_height_m is not None:
            if not (_finite(lidar_height_m) and float(lidar_height_m) > 0.0):
                raise ValueError(f"lidar_height_m must be a finite number > 0, got {lidar_height_m!r}")
            self.params = self.params._replace(lidar=self.params.lidar._replace(mount_height=float(lidar_height_m)))
        if fix_time_constant_s is not None:
            if not (_finite(fix_time_constant_s) and float(fix_time_constant_s) >= 0.0):
                raise ValueError(f"fix_time_constant_s must be a finite number >= 0, got {fix_time_constant_s!r}")
            self.params = self.params._replace(
                autonomy=self.params.autonomy._replace(fix_time_constant=float(fix_time_constant_s)))
        self.water_check = math.isfinite(self.params.lidar.mount_height)
        self.raw_angles = None
        self.tracked_beams = None  # (N,) bool: the raw beams the tracker reads (``_scan``)
        self.scan_view = self.params.lidar.fov  # rad about the bow: the last scan's (``_scan``)
        scan_memory = self.preset.scan_memory if scan_memory is None else scan_memory
        if int(scan_memory) < 0:
            raise ValueError(f"scan_memory must be >= 0, got {scan_memory}")
        self.memory = ScanMemoryBuffer(int(scan_memory), self.num_beams, self.params.autonomy.fov,
                                       self.params.lidar.max_range) if scan_memory else None
        self.odometry = Vec2(0.0, 0.0)
        if int(track_obstacles) < 0:
            raise ValueError(f"track_obstacles must be >= 0, got {track_obstacles}")
        self.check = bool(check)
        tracker = {"match_chains": check_match_chains, "trust_face_centres": check_trust_face_centres,
                   "measure_births": check_measure_births}
        chosen = {k: bool(v) for k, v in tracker.items() if v is not None}
        closed_gate = {"course_grace_ticks": (check_course_grace_ticks, 0.0),
                       "closed_hold_ticks": (check_closed_hold_ticks, 1.0)}
        for key, (value, least) in closed_gate.items():
            if value is not None and not (_finite(value) and float(value) >= least):
                raise ValueError(f"check_{key} must be a finite number >= {least:g}, got {value!r}")
        chosen.update({k: float(v) for k, (v, _) in closed_gate.items() if v is not None})
        if self.check:
            if agent is None:
                raise ValueError("check=True checks the agent's choices: it needs an agent")
            self.check_scale = LA.check_scale(self.preset.kind)._replace(**chosen)
            if check_margin_m is None:
                check_margin_m = self.check_scale.margin_m
            if not (_finite(check_margin_m) and float(check_margin_m) >= 0.0):
                raise ValueError(f"check_margin_m must be a finite number >= 0, got {check_margin_m!r}")
            track_obstacles = int(track_obstacles) or CHECK_TRACKS
            self.check_params = LA.LookaheadParams(margin_m=float(check_margin_m),
                                                   course_grace_ticks=self.check_scale.course_grace_ticks,
                                                   closed_hold_ticks=self.check_scale.closed_hold_ticks)
            self.check_period_steps = max(1, int(round(self.agent_period_s / self.dt)))
            self.check_horizon = LA.default_horizon(self.preset.kind, self.check_period_steps, self.dt)
        elif chosen:
            raise ValueError(f"the check's options ({', '.join('check_' + k for k in chosen)}) go with check=True")
        if check_memory is None:
            check_memory = LA.MEMORY_TICKS if self.check else 0
        if int(check_memory) < 0 or (int(check_memory) and not self.check):
            raise ValueError(f"check_memory must be >= 0 and goes with check=True, got {check_memory!r}")
        self.check_memory = collections.deque(maxlen=int(check_memory)) if check_memory else None
        self.remembered = None  # the returns remembered before this tick's, for the check
        self.remembered_moving = None  # and with their tracks' velocities and ages, for the closed gate
        if check_velocity not in LA.VELOCITY_READINGS:
            raise ValueError(f"check_velocity must be one of {', '.join(LA.VELOCITY_READINGS)}, "
                             f"got {check_velocity!r}")
        self.check_velocity = check_velocity
        self.check_closed = self.check and (self.check_scale.closed if check_closed is None else bool(check_closed))
        # The water's motion the check assumes ("drift", "current") and the current filter's covariance.
        self.drift, self.drift_cov = LA.current_prior(np, np.float64)
        self.wind = None  # the true wind (2,) m/s ENU the last call gave (vessels), or None
        self.drift_time = None
        self.last_clusters = None  # the last tracker step's returns and clusters, for the check
        self.last_yaw = None
        cruise = float(self.params.frontseat.cruise_speed)
        self.track_max_speed = 2.0 * cruise if track_max_speed_mps is None else track_max_speed_mps
        if not (_finite(self.track_max_speed) and float(self.track_max_speed) > 0.0):
            raise ValueError(f"track_max_speed_mps must be a finite number > 0, got {track_max_speed_mps!r}")
        self.track_max_speed = float(self.track_max_speed)
        self.tracks = empty_tracks(int(track_obstacles), np, np.float64, beams=1) if track_obstacles else None
        self.last_track_time = None
        self.fresh_raw_scan = None  # this call's accepted raw scan (m, inf: no return), for the tracker
        points = np.asarray(mission, np.float64)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2 or not np.all(np.isfinite(points)):
            raise ValueError("mission must be at least two finite (lat, lon) or (x, y) points")
        self.frame = frame
        if frame == "geodetic":
            self.origin = tuple(map(float, points[0] if origin is None else origin))
            east, north = geo.geodetic_to_enu(points[:, 0], points[:, 1], *self.origin)
            points = np.stack([east, north], axis=1)
        elif frame != "enu":
            raise ValueError(f"frame must be 'geodetic' or 'enu', got {frame!r}")
        legs = [points] * laps
        if loop:
            legs = [np.concatenate([points, points[:1]])] + [np.concatenate([points[1:], points[:1]])] * (laps - 1)
        full = np.concatenate(legs)
        self.path = Path(points=tuple(Vec2(float(x), float(y)) for x, y in full), count=len(full))
        control, policy, geodesy = decision_path(self.fused)
        self.control = control(self.preset.kind, self.params, self.path, law, self.dt)
        self.policy = policy(agent.weights, self.params.autonomy, self.num_beams, agent.scan_history) \
            if agent is not None else None
        self.geodesy = geodesy(*self.origin) if frame == "geodetic" else None
        self.compass_to_yaw, self.yaw_to_compass = geodesy.compass_to_yaw, geodesy.yaw_to_compass
        self.last_tick = -math.inf
        self.last_scan = None
        self.last_scan_time = -math.inf
        self.scan_length = None
        self.scan_geometry, self.sector = None, None
        self.position = None
        self.last_fix_time = None
        self.heading = 0.0
        self.last_heading_time = None
        self.rejects = 0
        self.action = 2
        # The agent-resolution scans of the previous agent ticks, newest first (the
        # policy's motion cue), kept at every tick whether or not the agent is consulted,
        # exactly as the simulator keeps them between decisions.
        self.scan_history = agent.scan_history if agent is not None else 0
        self.history = None

    @property
    def state(self):
        """The stack's ``autonomy.AutonomyState`` (None before the first call)."""
        return self.control.state() if self.control.started else None

    # ------------------------------------------------------------------ sensors

    def _position(self, t, a, b, speed, velocity, diag):
        finite = _finite(a) and _finite(b)
        if self.frame == "geodetic":
            fix = Vec2(*self.geodesy.to_enu(float(a), float(b))) if finite else None
        else:
            fix = Vec2(float(a), float(b)) if finite else None
        if fix is not None and not (math.isfinite(fix[0]) and math.isfinite(fix[1])):
            fix = None
        if self.position is None:
            if fix is None:
                raise ValueError("the first GPS fix must be finite")
            self.position, self.last_fix_time = fix, t
            return
        elapsed = max(t - self.last_fix_time, self.dt)
        jump = math.hypot(*(fix - self.position)) if fix is not None else math.inf
        if jump > self.max_fix_speed * elapsed + 1.0 and (self.rejects < self.max_fix_rejects or fix is None):
            self.rejects += 1
            step = speed * elapsed
            self.position = self.position + Vec2(step * math.cos(self.heading), step * math.sin(self.heading))
            self.last_fix_time = t
            diag["rejected_fixes"], diag["dead_reckoned"] = self.rejects, True
            return
        self.rejects = 0
        # The autonomy's GPS filter (``AutonomyParams.fix_time_constant``): the fix blended
        # into the position dead-reckoned since the last one, as the simulator does.
        predicted = self.position + Vec2(velocity[0] * elapsed, velocity[1] * elapsed)
        self.position = blend_fix(predicted, fix, elapsed, self.params.autonomy.fix_time_constant, _scalar)
        self.last_fix_time = t

    def _heading(self, t, compass_yaw, yaw_rate_dps, diag):
        """The heading the stack steers by (rad, ENU): the compass reading blended into
        the heading dead-reckoned with the IMU's yaw rate since the last reading, as the
        GPS filter does the position; the reading itself without a yaw rate or a filter."""
        time_constant = self.params.autonomy.fix_time_constant
        last, self.last_heading_time = self.last_heading_time, t
        if not time_constant > 0.0:
            return compass_yaw
        if not _finite(yaw_rate_dps):
            diag["no_yaw_rate"] = True
            return compass_yaw
        if last is None:
            return compass_yaw
        elapsed = max(t - last, self.dt)
        predicted = self.heading + math.radians(float(yaw_rate_dps)) * elapsed
        innovation = math.remainder(compass_yaw - predicted, math.tau)
        return math.remainder(predicted + fix_weight(elapsed, time_constant, _scalar) * innovation, math.tau)

    def _reject_water(self, ranges, pitch_deg, roll_deg, diag):
        """The raw scan with the water's echoes as no return (inf), from the IMU's attitude."""
        if not self.water_check:
            return ranges
        if not (_finite(pitch_deg) and _finite(roll_deg)):
            diag["no_attitude"] = True
            return ranges
        water = water_returns(ranges, self.raw_angles, math.radians(pitch_deg), math.radians(roll_deg),
                              self.params.lidar, self.params.autonomy, np)
        rejected = int(np.count_nonzero(water))
        diag["water_rejected"] = rejected
        return np.where(water, np.inf, ranges) if rejected else ranges

    def _scan(self, t, ranges, angle_min, angle_increment, scan_time, diag, pitch_deg=None, roll_deg=None):
        p = self.params
        ranges = np.asarray(ranges, np.float64) if ranges is not None else np.zeros(0)
        ok = ranges.ndim == 1 and ranges.size > 0 and _finite(angle_min) and _finite(angle_increment)
        if ok and self.scan_length is None:
            self.scan_length = ranges.size
        ok = ok and ranges.size == self.scan_length
        stamp = t if scan_time is None else (float(scan_time) if _finite(scan_time) else math.nan)
        ok = ok and math.isfinite(stamp) and (t - stamp) <= self.max_scan_age
        if ok:
            geometry = (ranges.size, float(angle_min), float(angle_increment))
            if geometry != self.scan_geometry:
                self.scan_geometry = geometry
                self.sector = sector_plan(scan_sectors(ranges.size, geometry[1], geometry[2], self.num_beams,
                                                       p.autonomy.fov, np), self.num_beams)
                self.raw_angles = geometry[1] + geometry[2] * np.arange(ranges.size)
                # The check's tracker reads the beams within its scale's field of view about the
                # bow, as the simulator's does (a 360 deg scan is read as the UTM-30LX's 270 deg);
                # half a beam's spacing of slack keeps the edge beams of a float32 scan message.
                bearing = np.abs(wrap_angle(self.raw_angles, np))
                edge = (math.radians(self.check_scale.scan_fov_deg) / 2 + 0.5 * abs(geometry[2]) if self.check
                        else math.inf)
                self.tracked_beams = bearing <= edge
                # What the check's memory stands in for is what the tracked beams do not cover
                # (their outermost beams' span); one no wider than the agent's view counts as that view.
                tracked = int(np.count_nonzero(self.tracked_beams))
                span = min(math.tau, max(tracked - 1, 0) * abs(geometry[2]))
                self.scan_view = span if span > p.lidar.fov + 1e-6 else p.lidar.fov
            ranges = self._reject_water(ranges, pitch_deg, roll_deg, diag)
            self.fresh_raw_scan = ranges
            sectors, d = resample_scan(ranges, angle_min, angle_increment, self.num_beams, p.autonomy.fov,
                                       p.lidar.max_range, sector=self.sector)
            self.last_scan, self.last_scan_time = sectors, stamp
            diag["invalid_returns"], diag["no_returns"], diag["out_of_fov"] = d.invalid, d.no_return, d.out_of_fov
        else:
            diag["rejected_scans"] = 1
        if self.last_scan is None or t - self.last_scan_time > self.max_scan_age:
            diag["stale_scan"] = True
            return None
        return self.last_scan

    # ------------------------------------------------------------------ one call

    def step(self, t, lat_or_x, lon_or_y, compass_deg, speed, ranges, angle_min, angle_increment,
             scan_time=None, pitch_deg=None, roll_deg=None, ground_velocity=None, yaw_rate_dps=None,
             wind=None, apparent_wind=None) -> dict:
        """t: seconds; fix in the mission frame; compass_deg clockwise from north; speed m/s
        along the heading; ranges (N,) metres with beam i at angle_min + i * angle_increment
        (rad, CCW from the bow); pitch_deg, roll_deg: the IMU's hull attitude (REP-103),
        for the water rejection (None: not known); ground_velocity: (east, north) m/s over
        ground (a GPS's Doppler velocity), for the dead reckoning that places the scan
        memory's and the tracker's returns (None: ``speed`` along the heading, which misses
        a vessel's leeway and its sway in turns); yaw_rate_dps: the IMU's yaw rate
        (REP-103: counter-clockwise seen from above positive), which the compass filter
        dead-reckons the heading with (None: each compass reading as it comes, and
        ``no_yaw_rate`` says so where the filter is on); wind: (east, north) m/s, the true
        wind (toward which the air moves; a weather station's, the vessel's own motion taken
        out of the anemometer's apparent wind): a vessel's check then predicts its push on
        the hull and leaves its leeway out of the drift estimate (``evaluator.CheckConfig.wind``
        "truth"; None: its push is taken for the water's); apparent_wind: (speed m/s, angle
        deg it blows from, clockwise from the bow), the anemometer's own reading (NMEA MWV,
        relative), made the true wind with this call's heading and velocity over ground
        (``true_wind``; give it or ``wind``, not both). Returns mode, command, desired
        heading/speed, temporary waypoint, action, tracks and diagnostics."""
        if wind is not None and apparent_wind is not None:
            raise ValueError("give the true wind or the anemometer's apparent_wind, not both")
        diag = dict(_CLEAN)
        t = float(t)
        self.fresh_raw_scan = None
        if not _finite(compass_deg):
            diag["heading_invalid"] = True
            yaw = self.heading
        else:
            compass_deg = float(compass_deg)
            if not 0.0 <= compass_deg < 360.0:
                diag["heading_wrapped"] = True
            yaw = self._heading(t, self.compass_to_yaw(compass_deg % 360.0), yaw_rate_dps, diag)
        speed = float(speed) if _finite(speed) else 0.0
        if ground_velocity is not None:
            ground_velocity = _finite_pair(ground_velocity)
            diag["velocity_invalid"] = ground_velocity is None
        velocity = ground_velocity if ground_velocity is not None else (speed * math.cos(yaw), speed * math.sin(yaw))
        if apparent_wind is not None:
            apparent_wind = _finite_pair(apparent_wind)
            diag["wind_invalid"] = apparent_wind is None
            if apparent_wind is not None:
                wind = true_wind(apparent_wind[0], apparent_wind[1], self.yaw_to_compass(yaw), velocity)
        elif wind is not None:
            wind = _finite_pair(wind)
            diag["wind_invalid"] = wind is None
        self.wind = np.array(wind) if wind is not None and self.preset.kind == VESSEL else None
        # Dead reckoning, the scan memory's and the tracker's frame: exact over a few ticks,
        # free of GPS noise.
        if self.memory is not None or self.tracks is not None:
            if ground_velocity is not None:
                self.odometry = self.odometry + Vec2(ground_velocity[0] * self.dt, ground_velocity[1] * self.dt)
            else:
                step = speed * self.dt
                self.odometry = self.odometry + Vec2(step * math.cos(yaw), step * math.sin(yaw))
        self._position(t, lat_or_x, lon_or_y, speed, velocity, diag)
        self.heading = yaw
        position = self.position
        control = self.control
        if not control.started:
            control.reset(position, yaw)
        sectors = self._scan(t, ranges, angle_min, angle_increment, scan_time, diag, pitch_deg, roll_deg)
        if sectors is None:
            # No trustworthy picture of the surroundings: stop, hold the state.
            return {"mode": "stale_scan", "command": [0.0, 0.0], "desired_heading_deg": None, "action": None,
                    "temp_waypoint": None, "mission_done": bool(control.done), "tracks": self._reported_tracks(),
                    "diagnostics": diag}
        tick = (t - self.last_tick) >= self.agent_period_s - 1e-9
        if tick:
            self.last_tick = t
        q = None
        if tick and self.memory is not None:
            seen = sectors
            sectors = self.memory.recall(seen, self.odometry, yaw)
            self.memory.remember(seen, self.odometry, yaw)
        if tick and self.tracks is not None and self.fresh_raw_scan is not None:
            self._track(t, yaw)
        if tick and self.check and self.check_velocity in LA.ESTIMATED_DRIFT and ground_velocity is not None:
            # Once a tick, as the simulator's check updates it at each decision.
            elapsed = self.agent_period_s if self.drift_time is None else t - self.drift_time
            ground = np.asarray(ground_velocity, np.float64)
            leeway = None if self.wind is None else LA.steady_leeway(self.params.dynamics, self.wind, ground, yaw, np)
            self.drift, self.drift_cov = LA.update_drift(self.check_velocity, self.drift, self.drift_cov, ground, yaw,
                                                         elapsed, np, leeway)
            self.drift_time = t
        if tick and self.history is None:
            self.history = initial_history(sectors, self.scan_history, np)
        nearest = int(sectors.argmin())
        closest = float(sectors[nearest])
        # Algorithm 1's gate (``autonomy.gate_open``): the agent is consulted at a tick only.
        checked = False
        taken = self.action  # + FORCE_OPEN where the check opens a closed gate, at this tick only
        gate = closest <= self.params.autonomy.safety_threshold
        if tick and self.policy is not None and gate:
            obs = self.policy.observe(sectors, nearest, position, yaw, control.objective(), self.history)
            self.action, q = self.policy.act(obs)
            if self.check and self.last_clusters is not None:
                self.action, checked = self._checked(self.action, yaw, speed, ground_velocity, yaw_rate_dps, t)
            taken = self.action
        elif tick and self.check and self.check_closed and self.last_clusters is not None and not self._holding():
            opened, checked = self._checked(None, yaw, speed, ground_velocity, yaw_rate_dps, t)
            if checked:
                self.action, taken = opened - FORCE_OPEN, opened
        self.last_yaw = (t, yaw)
        if tick and self.scan_history:
            self.history = push_history(self.history, sectors, np)
        command, desired, xte, active = control.step(sectors, closest, position, yaw, speed, taken, tick)
        temp = None
        if active:
            temp = list(self.geodesy.to_geodetic(*control.temp_waypoint()) if self.frame == "geodetic"
                        else control.temp_waypoint())
        return {"mode": "avoid" if active else "mission", "command": list(command),
                "desired_heading_deg": self.yaw_to_compass(desired), "cruise_speed": float(
                    self.params.frontseat.cruise_speed), "action": self.action if active else None,
                "q_values": None if q is None else q.tolist(), "temp_waypoint": temp,
                "xte_m": xte, "mission_done": bool(control.done), "tracks": self._reported_tracks(),
                "checked": checked, "diagnostics": diag}

    # ------------------------------------------------------------------ obstacle tracks

    def _track(self, t, yaw):
        """One tracker step on this call's raw scan, in the dead-reckoned frame."""
        raw = self.fresh_raw_scan[self.tracked_beams]
        raw = np.where(np.isfinite(raw) & (raw > 0.0), raw, np.inf)
        points, valid = return_points(raw, np.array(self.odometry, np.float64), yaw,
                                      self.raw_angles[self.tracked_beams],
                                      self.params.lidar.max_range, np)
        # The first tick only starts tracks; its period is never used (no track to predict).
        period = self.agent_period_s if self.last_track_time is None else max(t - self.last_track_time, 1e-3)
        scale = (self.check_scale.cluster_gap_m, self.check_scale.fit_max_radius_m,
                 self.check_scale.match_chains, self.check_scale.trust_face_centres,
                 self.check_scale.measure_births) if self.check else ()
        self.tracks, velocity, clusters = track_step(self.tracks, points, valid, period, self.track_max_speed,
                                                     TRACK_MEMORY, CHECK_FIT_RESIDUAL_M if self.check else None, np,
                                                     *scale)
        self.last_clusters = (points, valid, clusters)
        self.last_track_time = t
        if self.check_memory is not None:
            if self.check_memory:
                ticks = list(self.check_memory)
                self.remembered = (np.concatenate([m[0] for m in ticks])[None],
                                   np.concatenate([m[1] for m in ticks])[None])
                # The closed gate's memory (``lookahead.with_remembered(per_beam=True)``): the
                # ticks as rows (K, B) where every scan had the same beams, else one row.
                rows = len({m[1].shape for m in ticks}) == 1
                join = np.stack if rows else np.concatenate
                ages = np.array([[t - m[3]] for m in ticks]) if rows else np.concatenate(
                    [np.full(m[1].shape, t - m[3]) for m in ticks])[None]
                self.remembered_moving = tuple(a if rows else a[None] for a in (
                    join([m[0] for m in ticks]), join([m[1] for m in ticks]),
                    join([m[2] for m in ticks]))) + (ages,)
            self.check_memory.appendleft((points, valid, velocity, t))

    def _holding(self) -> bool:
        """Whether this tick, the gate closed, keeps the last waypoint (the release)."""
        state, autonomy = self.control.state(), self.params.autonomy
        release = autonomy.closing_release_ticks if state.closing else autonomy.release_ticks
        return bool(state.has_temp) and state.closed_ticks + 1.0 <= release

    def _checked(self, proposal: int | None, yaw: float, speed: float, ground_velocity, yaw_rate_dps, t: float):
        """``lookahead.check_action`` on the agent's ``proposal``, in the tracker's frame (the
        dead-reckoned one) -> (the action to take, whether it replaced the proposal); with
        ``proposal`` None (the gate closed) ``lookahead.check_closed``'s (the action that
        opens the gate, whether it does)."""
        points, valid, clusters = self.last_clusters
        here = np.array(self.odometry, np.float64)
        obstacles = LA.perceived_world(points, valid, clusters, here, self.check_params.obstacles, np,
                                       self.check_scale.shape)
        pose = np.array([here[0], here[1], yaw])
        if self.check_memory is not None and proposal is None:  # as the simulator's closed gate
            remembered = self.remembered_moving or (np.zeros((1, 1, 2)), np.zeros((1, 1), bool), np.zeros((1, 1, 2)),
                                                    np.zeros((1, 1)))
            obstacles = LA.with_remembered(obstacles, *remembered[:2], pose, self.scan_view,
                                           LA.CLOSED_REMEMBERED, np, *remembered[2:], per_beam=True)
        elif self.check_memory is not None:
            remembered = self.remembered or (np.zeros((1, 1, 2)), np.zeros((1, 1), bool))
            obstacles = LA.with_remembered(obstacles, *remembered, pose, self.scan_view,
                                           LA.REMEMBERED_RETURNS, np)
        state = self.control.state()
        to_odometry = here - np.array(self.position, np.float64)
        current, sway = np.zeros(2), 0.0
        if ground_velocity is not None:  # as the simulator's check reads it
            speed, sway, current = LA.read_velocity(self.check_velocity, np.asarray(ground_velocity, np.float64),
                                                    yaw, self.drift, np)
            speed, sway = float(speed), float(sway)
        if _finite(yaw_rate_dps):
            rate = math.radians(float(yaw_rate_dps))
        elif self.last_yaw is not None and t > self.last_yaw[0]:
            rate = math.remainder(yaw - self.last_yaw[1], math.tau) / (t - self.last_yaw[0])
        else:
            rate = 0.0
        leg = min(max(int(state.guidance.leg), 1), self.path.count - 1)
        autonomy = self.params.autonomy
        start = LA.Start(pose=np.array([here[0], here[1], yaw]), velocity=np.array([speed, sway, rate]),
                         frontseat=state.frontseat, current=current,
                         leg_start=np.array(self.path.points[leg - 1], np.float64) + to_odometry,
                         leg_end=np.array(self.path.points[leg], np.float64) + to_odometry,
                         y_int=np.float64(state.guidance.y_int),
                         release_ticks=np.float64(autonomy.closing_release_ticks if state.closing
                                                  else autonomy.release_ticks), wind=self.wind)
        objective = np.array(self.control.objective(), np.float64) + to_odometry
        if proposal is None:
            action, forced = LA.check_closed(self.preset.kind, self.params, self.check_params, start, obstacles,
                                             objective, self.check_horizon, self.check_period_steps, self.dt, np)
            return int(action), bool(forced)
        action, overridden = LA.check_action(self.preset.kind, self.params, self.check_params, start, obstacles,
                                             proposal, objective, self.check_horizon, self.check_period_steps,
                                             self.dt, np)
        return int(action), bool(overridden)

    def _reported_tracks(self):
        if self.tracks is None:
            return None
        to_mission = np.array(self.position, np.float64) - np.array(self.odometry, np.float64)
        return [{"position_m": (self.tracks.position[i] + to_mission).tolist(),
                 "velocity_mps": self.tracks.velocity[i].tolist() if self.tracks.count[i] >= 2 else None,
                 "measurements": int(self.tracks.count[i])}
                for i in np.flatnonzero(self.tracks.count > 0)]
