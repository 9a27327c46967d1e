"""The tertiary controller (paper Algorithm 1, Fig. 2) and the observation of Eq. 6.

Per control step (10 Hz):

    gate = min(LiDAR) <= safety_threshold
    at an agent tick (every ``agent_period_steps`` control steps, 1-2 Hz):
        gate open   -> temporary waypoint = position + D * (cos, sin)(yaw + offset(action))
                       (geo.destination_point in geodetic missions), held until the next tick
        gate closed -> no temporary waypoint (or, for ``release_ticks`` more ticks, the
                       last one is kept without consulting the agent)
    the temporary waypoint is held until the next tick, even if the gate closes in
        between: with a 120 deg field of view an obstacle being passed leaves the scan
        while still close, and dropping the waypoint at once hands the vehicle back to
        the mission leg that runs through the obstacle (measured: the rule "turn away
        from the nearest return" collides on agv_square/agv_arena with instant drop,
        completes both when the waypoint is held; see the trainer issue's note)
    active = a temporary waypoint is held
    active   -> LOS along (position at the tick -> temporary waypoint), aggressive heading gains
    inactive -> ILOS/ALOS on the mission leg (integrator frozen while active)
    the path manager keeps tracking mission progress in both modes, so after an
    avoidance the vehicle re-affixes to the original mission leg.

A gate that opens between ticks waits for the next tick (at most one agent period): the
agent is only ever consulted on its own clock, in the simulator and on the vehicle alike.

Observation (Eq. 6), 4 + B values in [0, 1] (B = agent beams, 24):
    [0] theta_1: bearing of the current mission waypoint relative to heading, (theta + pi) / 2 pi
    [1] d_1: distance to it / (DISTANCE_SCALE * max_range), clipped to 1
    [2] theta_2: angle of the nearest LiDAR return relative to heading, theta / fov + 1/2
    [3] d_2: nearest range / max_range
    [4:4+B] L_i: range_i / max_range, beams ascending CCW (right to left)
With a scan history of H (the moving-obstacle issue's motion cue; H = 0 is the paper),
H x B more values follow: the scans of the H previous agent ticks, most recent first,
each normalised as L_i. A history starts filled with the first scan (nothing moved yet).
Normalising by the vehicle's own LiDAR range is what lets one agent serve a 3 m ground
robot and a 15 m vessel (paper 5.2). Pure functions over NumPy or JAX.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import ACTION_OFFSETS_DEG
from ._xp import clip as _clip, namespace, norm2, prepend, scalar_namespace, smallest, wrap_angle
from .geo import action_bearing, destination_point
from .lidar import beam_angles, beam_depression, water_range
from .ilos import ILOS, GuidanceState, Path, guidance_step, los_heading
from .ilos import initial_state as guidance_init
from .pid import FrontseatState, frontseat_init, frontseat_step

# The objective distance saturates at this many LiDAR ranges (60 m ground robot, 300 m vessel).
DISTANCE_SCALE = 20.0
OBS_HEADER = ("theta_goal", "dist_goal", "theta_obstacle", "dist_obstacle")
ACTION_OFFSETS_RAD = tuple(math.radians(a) for a in ACTION_OFFSETS_DEG)
# ``control_step``'s action plus FORCE_OPEN opens the gate at its tick whatever the scan
# reads: the look-ahead check's, where the path follower's course comes too near what
# left the view (``lookahead.check_closed``). The agent's own actions are 0..4.
FORCE_OPEN = len(ACTION_OFFSETS_DEG)


def observation_size(num_beams: int, scan_history: int = 0) -> int:
    return len(OBS_HEADER) + num_beams * (1 + scan_history)


def history_for_width(width: int, num_beams: int) -> int:
    """The scan history H of an observation of ``width`` values (``observation_size``
    inverted); ValueError where no H fits."""
    history, rest = divmod(int(width) - len(OBS_HEADER), int(num_beams))
    if rest or history < 1:
        raise ValueError(f"an observation of {width} values is not Eq. 6 plus whole scans of {num_beams} beams")
    return history - 1


def fix_weight(elapsed, time_constant, xp=None):
    """The weight (in (0, 1]) a GPS fix gets ``elapsed`` s after the last one in a
    complementary filter of time constant ``time_constant`` s; 1 (the fix as it comes)
    where the time constant is 0."""
    xp = xp or namespace(elapsed, time_constant)
    safe = xp.where(time_constant > 0, time_constant, 1.0)
    return xp.where(time_constant > 0, 1.0 - xp.exp(-elapsed / safe), 1.0)


def blend_fix(predicted, fix, elapsed, time_constant, xp=None):
    """The position estimate after a GPS fix: the dead-reckoned ``predicted`` position
    (2,) m moved towards ``fix`` (2,) m by ``fix_weight`` (any shape: the simulator
    blends its (3,) pose errors, the compass's with the GPS's). With exact dead reckoning
    and white fix noise of sigma per axis, the estimate's error is a first-order
    low-pass of the noise: sigma * sqrt(w / (2 - w)) per axis in the steady state
    (w = ``fix_weight``; 0.35 sigma at a 2 s time constant and 2 Hz fixes). Dead
    reckoning that is off by a velocity error e adds about e * time_constant."""
    xp = xp or namespace(predicted, fix)
    # Off, the fix itself (bit for bit; predicted + 1 * (fix - predicted) need not be).
    return xp.where(time_constant > 0, predicted + fix_weight(elapsed, time_constant, xp) * (fix - predicted), fix)


def initial_history(ranges, scan_history: int, xp=None):
    """The history of a first scan (B,): (H, B), every row that scan."""
    xp = xp or namespace(ranges)
    return xp.broadcast_to(ranges, (scan_history,) + ranges.shape[-1:])


def push_history(history, ranges, xp=None):
    """After an agent tick: the tick's scan (B,) becomes the newest row of ``history``
    (H, B), the oldest row drops out."""
    xp = xp or namespace(history, ranges)
    return xp.concatenate([ranges[None], history], axis=0)[: history.shape[0]]


class AutonomyParams(NamedTuple):
    safety_threshold: float = 1.0  # metres: the agent is consulted at or below this range
    waypoint_distance: float = 2.0  # D, metres ahead of the vehicle
    max_range: float = 3.0  # LiDAR range used to normalise the observation, metres
    fov: float = math.radians(120.0)  # agent's field of view, radians
    temp_lookahead: float = 1.0  # LOS lookahead towards a temporary waypoint, metres
    # Agent ticks the last temporary waypoint is still held after the gate closes (the agent
    # is not consulted on them); 0 is Algorithm 1 as printed. With a 120 deg field of view
    # an obstacle being passed leaves the scan while abeam, and the mission leg's LOS then
    # turns the vehicle back across it.
    release_ticks: float = 0.0
    # A longer release where the obstacle is moving: ``closing_release_ticks`` instead of
    # ``release_ticks`` once, at a tick with the gate open, the nearest return closed on the
    # vehicle faster than its own motion explains by more than ``closing_speed`` (m/s;
    # ``closing_speed_estimate``); held until that release ends. inf: off.
    closing_speed: float = math.inf
    closing_release_ticks: float = 0.0
    # Water rejection (the wave-pitched LiDAR): with the IMU's pitch and roll, a return
    # within ``water_tolerance`` of the water's predicted range for its beam reads as no
    # echo; 0 turns it off. attitude_std: the IMU's 1-sigma error (rad) the tolerance allows for.
    water_rejection: float = 1.0
    attitude_std: float = math.radians(0.1)
    # The pose the stack steers by: each GPS fix (and compass reading) blended into the
    # position (heading) dead-reckoned since the last one with weight
    # 1 - exp(-elapsed / fix_time_constant) (``blend_fix``), a complementary filter;
    # 0: every fix and reading taken as it comes (Algorithm 1 as printed).
    fix_time_constant: float = 0.0


class AutonomyState(NamedTuple):
    guidance: GuidanceState
    frontseat: FrontseatState
    temp_start: object  # (2,) metres: where the vehicle was when the temporary waypoint was made
    temp_waypoint: object  # (2,) metres
    has_temp: object  # () bool
    active: object  # () bool, agent in command at the last control step
    closed_ticks: object  # () float: agent ticks since the gate was last open (0 while open)
    # The nearest return at the last agent tick: range m (NO_RETURN_M before the first) and
    # bearing rad (ENU); seconds since that tick; the closing obstacle latched for the release.
    nearest_m: object
    nearest_bearing: object
    since_tick_s: object
    closing: object


def autonomy_init(position, heading, xp=None) -> AutonomyState:
    xp = xp or namespace(position, heading)
    position = xp.asarray(position)
    dtype = position.dtype
    return AutonomyState(
        guidance=guidance_init(xp, dtype),
        frontseat=frontseat_init(xp.asarray(heading, dtype), xp.zeros((), dtype), xp),
        temp_start=position,
        temp_waypoint=position,
        has_temp=xp.asarray(False),
        active=xp.asarray(False),
        closed_ticks=xp.zeros((), dtype),
        nearest_m=xp.asarray(NO_RETURN_M, dtype),
        nearest_bearing=xp.zeros((), dtype),
        since_tick_s=xp.zeros((), dtype),
        closing=xp.asarray(False),
    )


def temporary_waypoint(position, heading, action, distance, xp=None):
    """ENU point ``distance`` metres from ``position`` along heading + offset(action)."""
    xp = xp or namespace(position, heading, action)
    offsets = xp.asarray(ACTION_OFFSETS_RAD)
    bearing = heading + offsets[action]
    return xp.stack([position[0] + distance * xp.cos(bearing), position[1] + distance * xp.sin(bearing)])


def temporary_waypoint_geodetic(lat_deg, lon_deg, compass_heading_deg, action, distance):
    """Geodetic twin (paper Eq. 8-10): (lat, lon) of the temporary waypoint."""
    return destination_point(lat_deg, lon_deg, action_bearing(compass_heading_deg, action), distance)


# The nearest range before any tick: beyond every LiDAR, so no closing speed is estimated.
NO_RETURN_M = 1e9
# Two ticks' nearest returns are one obstacle only within this many radians of each other
# (ENU bearing): a nearer obstacle coming into view is no closing speed.
SAME_OBSTACLE_RAD = math.radians(15.0)


def closing_speed_estimate(previous_m, previous_bearing, nearest_m, nearest_bearing, elapsed_s, speed, heading,
                           max_range, xp=None):
    """How much faster than the vehicle's own motion the nearest return closed between two
    agent ticks, m/s: (r_prev - r) / elapsed - speed cos(bearing relative to heading). A
    return on a still obstacle's nearest point closes at exactly the speed's component
    towards it, so 0 there; an obstacle coming at the vehicle adds its own speed along the
    line of sight. 0 where either tick saw nothing within ``max_range`` or the two returns
    lie more than ``SAME_OBSTACLE_RAD`` apart. Bearings ENU rad, ranges m."""
    xp = xp or namespace(previous_m, nearest_m, speed)
    relative = wrap_angle(nearest_bearing - heading, xp)
    rate = (previous_m - nearest_m) / xp.maximum(elapsed_s, 1e-3) - speed * xp.cos(relative)
    same = xp.abs(wrap_angle(nearest_bearing - previous_bearing, xp)) < SAME_OBSTACLE_RAD
    seen = (previous_m < max_range) & (nearest_m < max_range) & same
    return xp.where(seen, rate, 0.0)


def gate_open(params: AutonomyParams, ranges, xp=None):
    """Algorithm 1's test: the minimum LiDAR range is at or below the safety threshold.
    ``xp`` is accepted for the callers' uniformity."""
    return smallest(ranges) <= params.safety_threshold


def build_observation(params: AutonomyParams, ranges, position, heading, objective, xp=None, history=None):
    """Eq. 6 from a clean agent-resolution scan (B,) metres -> (4 + B,) in [0, 1]; with
    ``history`` (H, B) metres (the previous ticks' scans, newest first) -> (4 + B (1 + H),).

    ``ranges`` must already be finite and within [0, max_range] (see ``resample_scan``).
    Every value is clipped into [0, 1] where it is made, so the whole is in [0, 1].
    """
    xp = xp or namespace(ranges, position, heading, objective)
    hx = scalar_namespace(xp)  # the four header values are scalars
    num_beams = ranges.shape[-1]
    to_goal = objective - position
    theta_goal = wrap_angle(hx.arctan2(to_goal[1], to_goal[0]) - heading, hx)
    dist_goal = norm2(to_goal, hx)
    nearest = ranges.argmin()
    beam_angle = -params.fov / 2 + (nearest + 0.5) * (params.fov / num_beams)
    scaled = _clip(ranges / params.max_range, 0.0, 1.0, xp)
    header = [
        _clip((theta_goal + math.pi) / (2 * math.pi), 0.0, 1.0, hx),
        _clip(dist_goal / (DISTANCE_SCALE * params.max_range), 0.0, 1.0, hx),
        _clip(beam_angle / params.fov + 0.5, 0.0, 1.0, hx),
        scaled[nearest],  # the minimum: clipping keeps the order
    ]
    if history is not None and history.shape[0]:
        past = _clip(history.reshape(-1) / params.max_range, 0.0, 1.0, xp)
        scaled = xp.concatenate([scaled, past.astype(scaled.dtype)])
    return prepend(header, scaled, xp, np.float32)  # the network's input dtype


class ScanDiagnostics(NamedTuple):
    invalid: object  # () int: negative or zero returns treated as no return
    no_return: object  # () int: NaN / inf returns (no echo)
    out_of_fov: object  # () int: beams outside the agent's field of view (ignored)


# Sigmas of the water-rejection window, and its floor (m: the surface is not a plane).
WATER_WINDOW_SIGMAS = 3.0
WATER_WINDOW_FLOOR_M = 0.05


def water_tolerance(predicted, mount_height, range_std, attitude_std, xp=None):
    """Half-width (m) of the window around a predicted water echo ``predicted`` (m) that
    reads as water: 3 sigma of the prediction's error, sqrt(range_std^2 + (r^2 / h
    attitude_std)^2) (d(h / tan e) / de = -h / sin^2 e ~ -r^2 / h), plus a 5 cm floor."""
    xp = xp or namespace(predicted)
    spread = predicted * predicted / mount_height * attitude_std
    return WATER_WINDOW_SIGMAS * xp.sqrt(range_std * range_std + spread * spread) + WATER_WINDOW_FLOOR_M


def water_returns(ranges, offsets, pitch, roll, lidar, autonomy: AutonomyParams, xp=None):
    """Which returns are the water's echo (bool, shape of ``ranges``), for beams at
    ``offsets`` rad from the bow with the IMU's hull ``pitch`` and ``roll`` (rad, REP-103;
    the mount's ``lidar.tilt`` is added). A return nearer than the water's window stays;
    no-echo readings (NaN, inf, >= max range) are never water. Off where
    ``autonomy.water_rejection`` is 0 or the plane's height is infinite (the ground robot)."""
    xp = xp or namespace(ranges, offsets, pitch, roll)
    predicted = water_range(lidar.mount_height, beam_depression(offsets, pitch + lidar.tilt, roll, xp), xp)
    # Beyond the range a water echo reads as none anyway; inf - inf is kept out of the sums.
    near = predicted < lidar.max_range + WATER_WINDOW_FLOOR_M
    predicted = xp.where(near, predicted, 0.0)
    window = water_tolerance(predicted, lidar.mount_height, lidar.noise_std, autonomy.attitude_std, xp)
    echo = ranges < lidar.max_range  # NaN and inf (no echo) are never water
    gap = xp.abs(xp.where(echo, ranges, 0.0) - predicted)
    return (autonomy.water_rejection > 0.5) & near & echo & (gap <= window)


class ScanMemory(NamedTuple):
    """The returns of the last K agent ticks, as points in an odometry frame, newest first
    (the scan memory: where the wave-pitched scan is blind a moment, a buoy seen a tick
    ago is still there). points: (K, B, 2) metres; valid: (K, B) bool (a return)."""

    points: object
    valid: object


def empty_memory(ticks: int, num_beams: int, xp=None, dtype=np.float32) -> ScanMemory:
    xp = xp or np
    return ScanMemory(points=xp.zeros((ticks, num_beams, 2), dtype), valid=xp.zeros((ticks, num_beams), bool))


def remember(memory: ScanMemory, ranges, position, heading, fov, max_range, xp=None) -> ScanMemory:
    """After an agent tick: the tick's returns (B,) metres (the scan after water rejection,
    before any memory) from ``position`` (2,) and ``heading`` rad in the odometry frame
    become the newest row; the oldest row drops out."""
    xp = xp or namespace(ranges, position, heading)
    bearing = heading + beam_angles(ranges.shape[-1], fov, xp)
    points = xp.stack([position[0] + ranges * xp.cos(bearing), position[1] + ranges * xp.sin(bearing)], axis=-1)
    valid = ranges < max_range
    return ScanMemory(points=xp.concatenate([points[None].astype(memory.points.dtype), memory.points])[:-1],
                      valid=xp.concatenate([valid[None], memory.valid])[:-1])


def recall(memory: ScanMemory, ranges, position, heading, fov, max_range, xp=None):
    """The scan (B,) with the remembered returns folded in: each sector the nearer of its
    own range and the remembered points that now lie in it (seen from ``position``,
    ``heading``: the motion since they were seen is compensated)."""
    xp = xp or namespace(ranges, position, heading)
    hx = scalar_namespace(xp)
    num_beams = ranges.shape[-1]
    dx = memory.points[..., 0].reshape(-1) - position[0]
    dy = memory.points[..., 1].reshape(-1) - position[1]
    # In the body frame, so that the bearing needs no wrapping.
    c, s = hx.cos(heading), hx.sin(heading)
    ahead, left = c * dx + s * dy, c * dy - s * dx
    sector = xp.floor((xp.arctan2(left, ahead) + fov / 2) * (num_beams / fov))
    # One-hot over sectors (K B x B values, fewer than the scan's own ray casts); a point
    # outside the field of view or not a return matches no sector. (One ``where`` and the
    # ``min`` method: on the vehicle each NumPy call's dispatch costs more than its work.)
    hits = (sector[:, None] == xp.arange(num_beams, dtype=sector.dtype)[None, :]) & memory.valid.reshape(-1, 1)
    distance = xp.sqrt(ahead * ahead + left * left)
    remembered = xp.where(hits, distance[:, None], max_range).min(axis=0)
    return xp.minimum(ranges, remembered.astype(ranges.dtype))


def scan_sectors(num_raw: int, angle_min, angle_increment, num_beams: int, fov, xp=None):
    """Agent sector (num_raw,) int32 of each raw beam i at angle_min + i * angle_increment
    (rad, CCW, relative to heading); -1 for a beam outside the agent's field of view.
    Depends on the scan geometry only, so the vehicle computes it once per sensor."""
    xp = xp or namespace(angle_min, angle_increment, fov)
    angles = angle_min + angle_increment * xp.arange(num_raw)
    sector = xp.floor((angles + fov / 2) / (fov / num_beams)).astype(np.int32)
    return xp.where((sector >= 0) & (sector < num_beams), sector, -1)


class SectorPlan(NamedTuple):
    """A scan geometry prepared for NumPy resampling (``sector_plan``): the in-FOV raw
    beams grouped by sector, so that one ``np.minimum.reduceat`` takes every minimum."""

    order: np.ndarray  # (M,) int: raw beam indices inside the FOV, sorted by sector
    starts: np.ndarray  # (K,) int: where each non-empty sector begins in ``order``
    filled: np.ndarray  # (K,) int: the sector index of each of those
    out_of_fov: int  # raw beams outside the agent's field of view
    complete: bool  # every sector has at least one raw beam


def sector_plan(sector, num_beams: int) -> SectorPlan:
    """Host-side: ``scan_sectors`` output (N,) -> SectorPlan (computed once per geometry)."""
    sector = np.asarray(sector)
    inside = np.flatnonzero(sector >= 0)
    order = inside[np.argsort(sector[inside], kind="stable")]
    filled, starts = np.unique(sector[order], return_index=True)
    return SectorPlan(order=order, starts=starts, filled=filled, out_of_fov=int(sector.size - inside.size),
                      complete=np.array_equal(filled, np.arange(num_beams)))


def resample_scan(ranges, angle_min, angle_increment, num_beams: int, fov, max_range, sector=None):
    """A real scan of any beam count and field of view -> the agent's ``num_beams`` sectors
    (the vehicle's side of the sensor; NumPy: the simulator casts its sectors directly).

    ranges: (N,) metres; beam i points at angle_min + i * angle_increment (rad, CCW,
    relative to heading). Each agent sector takes the minimum of the raw beams that fall
    in it; NaN/inf mean no return (max_range), values <= 0 are invalid and also treated as
    no return (counted), values beyond max_range are capped. A sector no raw beam falls in
    reads max_range. ``sector``: this geometry's ``sector_plan`` (or ``scan_sectors``) if
    already computed.
    Returns (sector ranges (num_beams,), ScanDiagnostics).
    """
    ranges = np.asarray(ranges)
    n = ranges.shape[-1]
    if sector is None:
        sector = scan_sectors(n, angle_min, angle_increment, num_beams, fov, np)
    # A segmented min over pre-grouped beams in a few NumPy calls: on the vehicle a
    # call's dispatch (~0.5 us) costs more than its arithmetic.
    plan = sector if isinstance(sector, SectorPlan) else sector_plan(sector, num_beams)
    # (Extremes by arg-index: NumPy's argmin/argmax cost a quarter of its min/max.)
    if n and ranges[ranges.argmin()] > 0.0:
        # The usual scan: real returns, and +inf for no echo (ROS REP 117), which the
        # cap below turns into max_range. A NaN, -inf or <= 0 fails ``min > 0``.
        no_return = int(np.count_nonzero(ranges == np.inf)) if ranges[ranges.argmax()] == np.inf else 0
        clean, invalid = ranges, 0
    else:
        capped = np.minimum(ranges, max_range)  # +inf -> max_range; NaN stays NaN
        clean = np.where(capped > 0.0, capped, max_range)  # NaN, -inf and <= 0 -> max_range
        invalid = int(np.count_nonzero((ranges <= 0.0) & (ranges > -np.inf)))
        no_return = int(n - np.count_nonzero(np.isfinite(ranges)))
    diag = ScanDiagnostics(invalid=invalid, no_return=no_return, out_of_fov=plan.out_of_fov)
    if not plan.order.size:  # no raw beam inside the field of view
        return np.full((num_beams,), max_range, dtype=clean.dtype), diag
    minima = np.minimum(np.minimum.reduceat(clean.take(plan.order), plan.starts), max_range)
    if plan.complete:
        return minima, diag
    sectors = np.full((num_beams,), max_range, dtype=clean.dtype)
    sectors[plan.filled] = minima
    return sectors, diag


def objective_waypoint(path: Path, guidance: GuidanceState, xp=None):
    """The mission waypoint currently approached (the agent's objective)."""
    xp = xp or namespace(path, guidance)
    return xp.asarray(path.points)[_clip(guidance.leg, 1, path.count - 1, xp)]


def control_step(kind: str, params, state: AutonomyState, ranges, position, heading, speed, path: Path, action, tick,
                 dt, law: str = ILOS, xp=None):
    """One 10 Hz step of Algorithm 1 + guidance + frontseat.

    kind: static, ``vehicles.DIFF_DRIVE`` or ``vehicles.VESSEL``; params: the vehicle's
    ``presets.VehicleParams`` (its autonomy, guidance and frontseat parts are used).
    ranges: (B,) clean agent-resolution scan; position (2,), heading rad, speed m/s;
    action: () int, the agent's latest decision (used only at a tick with the gate open;
    ``FORCE_OPEN`` + a decision opens the gate at its tick, ``lookahead.check_closed``);
    tick: () bool, an agent prediction instant. Returns (command (2,), new state, info)
    with info = (desired_heading, cross_track_error on the mission leg, active).
    ``xp``: the namespace of the scalar state (default: picked from the arguments; the
    vehicle passes ``_scalar``, with ``ranges`` still a NumPy array).
    """
    autonomy = params.autonomy
    xp = xp or namespace(state, ranges, position, heading, action, tick)
    forced = action >= FORCE_OPEN
    action = action % FORCE_OPEN
    gate = gate_open(autonomy, ranges, xp) | forced
    new_temp = temporary_waypoint(position, heading, action, autonomy.waypoint_distance, xp)
    set_now = tick & gate
    temp_wp = xp.where(set_now, new_temp, state.temp_waypoint)
    temp_start = xp.where(set_now, position, state.temp_start)
    closed_ticks = xp.where(tick, xp.where(gate, 0.0, state.closed_ticks + 1.0), state.closed_ticks)
    nearest = smallest(ranges)
    beams = ranges.shape[-1]  # ``lidar.beam_angles``' sector centre of the nearest beam:
    nearest_bearing = heading - autonomy.fov / 2.0 + (ranges.argmin() + 0.5) * (autonomy.fov / beams)
    since = state.since_tick_s + dt
    fast = closing_speed_estimate(state.nearest_m, state.nearest_bearing, nearest, nearest_bearing, since, speed,
                                  heading, autonomy.max_range, xp) > autonomy.closing_speed
    # Latched at open-gate ticks, kept through the (longer) release, cleared after it.
    closing = xp.where(tick, xp.where(gate, state.closing | fast,
                                      state.closing & (closed_ticks <= autonomy.closing_release_ticks)), state.closing)
    release = xp.where(closing, autonomy.closing_release_ticks, autonomy.release_ticks)
    held = state.has_temp & (closed_ticks <= release)
    has_temp = xp.where(tick, gate | held, state.has_temp)
    active = has_temp

    psi_mission, y_e, guidance = guidance_step(params.guidance, state.guidance, position, path, dt, law,
                                               integrate=xp.logical_not(active), xp=xp)
    psi_temp = los_heading(temp_start, temp_wp, position, autonomy.temp_lookahead, xp)
    desired = xp.where(active, psi_temp, psi_mission)
    command, fs = frontseat_step(kind, params.frontseat, state.frontseat, desired, heading, speed, dt, active, xp=xp)
    new_state = AutonomyState(guidance, fs, temp_start, temp_wp, has_temp, active, closed_ticks,
                              xp.where(tick, nearest, state.nearest_m),
                              xp.where(tick, nearest_bearing, state.nearest_bearing),
                              xp.where(tick, 0.0, since), closing)
    return command, new_state, (desired, xp.abs(y_e), active)
