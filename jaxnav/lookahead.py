"""A look-ahead check of the agent's choice against tracked obstacles (a model-predictive
safety layer; beyond the paper, whose agent is the DQN alone, so off unless asked).

At an agent tick with Algorithm 1's gate open the agent proposes one of the five actions.
The check predicts where each of 13 plans takes the vehicle over the next ``horizon``
agent ticks (each action held for 1, 2 or every tick, then straight ahead): with the
vehicle's own stack from the state the autonomy sees: at each tick Algorithm 1's gate
(read off the predicted obstacles: the agent's 24 beams cast at them, ``gate_range``, or
their nearest surface in view, ``gate_nearest``, by kind), the temporary waypoint
(``autonomy.temporary_waypoint``) and its release once the gate closes, the LOS heading to
it or the path follower's ILOS heading along the mission leg, the frontseat's PID loops
(switched gains as in ``autonomy.control_step``) and the vehicle's dynamics
(``vehicles``; one RK4 stage a step for a vessel, where the simulator takes two).
Each obstacle the tracker holds moves on at its track's velocity (``perceived_world``:
fitted circles whole, other clusters as their faces or, on vessels, the chain of their
returns, single returns as small discs), and
the nearest returns of the last ticks that now lie outside the view stand still where they
were seen (``with_remembered``: beside and behind the hull, where the scan is blind). The
proposal stands while some plan that starts with it keeps ``margin_m`` of clearance over
the horizon; otherwise the best plan's first action replaces it (plans that collide rank
by how late they do; the others by their clearance, capped at ``safe_clearance_m``, then
by how near their end lies to the objective). The check also runs at ticks with the
gate closed (``CheckScale.closed``, every kind), where the agent has no say
(``check_closed``): the path follower's course predicted, and the gate opened for the
best plan where that course comes within the margin (of what left the view above all:
each beam's newest remembered return, coasted).

The oracle of ``benchmarks/encounter_oracle.py --agent`` measured what such a check
buys with the full simulator as its model (README, "The search as a check of the agent's
choice"). This one needs no simulated LiDAR, so that the vehicle can run it: written once
over an array namespace like the autonomy tier, the plans side by side along the last
axis of every array (``pose`` (3, P) ...), so that NumPy runs them as one vectorised loop
and JAX as one fori_loop, the same code. A vessel's plans start from its velocity over
ground less a drift estimated from it (``drift_estimate``, ``water_velocity``), and the
wind where the vessel measures it (``Start.wind``; otherwise the wind's push is taken for
the water's ``current``). Not modelled: mission legs beyond the start's, the ILOS
integral's growth.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import AGENT_BEAMS
from ._xp import is_traced, namespace, wrap_angle
from .autonomy import FORCE_OPEN, temporary_waypoint
from .ilos import leg_geometry, lookahead_distance, los_heading
from .lidar import _circle_t, _segment_t, beam_angles
from .pid import FrontseatState, PIDState, frontseat_step
from .tracking import CLUSTER_GAP_M, FIT_MAX_RADIUS_M, _segment_extreme, _segment_sum, _set, cluster_faces
from .vehicles import VESSEL, VehicleState, vessel_step, wind_forces
from .vehicles import step as vehicle_step

# Remembered returns out of view the check counts (``with_remembered``), from this many
# agent ticks back: the WAM-V's static layouts collided 10 times in 1,000 without it, 4 with
# 10 ticks or 20 (README, "The check's blind sides and its velocity reading").
REMEMBERED_RETURNS = 16
MEMORY_TICKS = 10
# With the gate closed (``check_closed``), each beam's newest remembered return out of view,
# coasted at its track's velocity, this many of the nearest: a receding box's face.
CLOSED_REMEMBERED = 32
RETURN_RADIUS_M = 0.05  # a lone return's disc (the oracle's): beams 5 deg apart leave no gap a hull passes
NO_HIT = 1e9  # a plan's collision time when it never collides, s


class LookaheadParams(NamedTuple):
    """The check's numbers (pytree leaves: vmappable). horizon: agent ticks predicted is a
    static argument of ``check_action`` instead (it sets the loop's length)."""

    margin_m: float = 0.2  # clearance a plan must keep for the proposal to stand
    safe_clearance_m: float = 0.5  # clearance beyond which plans rank alike
    obstacles: int = 8  # tracked clusters the plans are checked against (the nearest); static
    # Where no plan keeps the margin, a proposal with a plan that does not collide stands
    # (1.0) instead of giving way to the plan a few centimetres wider (0.0).
    defer_when_tight: float = 0.0
    # With the gate closed (``check_closed``): agent ticks of the path follower's course
    # that still count once its predicted gate opens (``mission_course``; 0: none, the
    # agent and the check take over there), and ticks each plan's actions are carried
    # through a closed gate (1: its first; the check opens the gate again at each tick
    # where the course stays flagged).
    course_grace_ticks: float = 0.0
    closed_hold_ticks: float = 1.0


# How far ahead the plans run: 10 s for the vessels, the oracle's (benchmarks/encounter_oracle.py;
# wind_current collided in 3 of 400 at 10 s), and 10 s for the ground robot too: the oracle's
# 5 s does not reach the path follower turning the robot back into an obstacle that left the
# view (ground crossing against the true world 11 -> 1 of 1,000; README, session 34).
HORIZON_S = {"diff_drive": 10.0, VESSEL: 10.0}


class CheckScale(NamedTuple):
    """What sizes a vehicle kind's check: the tracker's cluster gap and widest fitted circle
    (``tracking.track_step``'s gap and max_radius, m), the clearance a plan keeps (m), how
    a cluster with no circle is drawn (``perceived_world``'s shape), whether ticks with
    the gate closed are checked too (``check_closed``) and whether the tracks' velocities
    are measured on their returns (``tracking.track_step``'s match_chains,
    trust_face_centres and measure_births); with the gate closed,
    ``LookaheadParams.course_grace_ticks`` and ``closed_hold_ticks``; scan_fov_deg: the
    field of view (deg, about the bow) of the scan the check's tracker reads, the LiDAR's
    whole scan where the agent reads its front 120 deg (Eq. 6); gate: how ``predict``
    reads Algorithm 1's gate off the predicted obstacles (``GATES``: the agent's beams,
    ``gate_range``, or the nearest surface, ``gate_nearest``)."""

    cluster_gap_m: float
    fit_max_radius_m: float
    margin_m: float
    shape: str = "faces"
    closed: bool = False
    match_chains: bool = False
    trust_face_centres: bool = False
    measure_births: bool = False
    course_grace_ticks: float = 0.0
    closed_hold_ticks: float = 1.0
    scan_fov_deg: float = 120.0
    gate: str = "beams"


# Vessels: returns up to 0.6 m apart one cluster (a face 15 m off), circles to 5 m (their
# buoys), a 1.0 m margin, clusters as chains of returns. Two faces instead cost the WAM-V's
# static layouts 7 collisions of 1,000 against the chains' 4 (README, "The check's
# perceived world on the water", sessions 28-29). The closed gate checked on vessels (README,
# session 30) and since session 35 on the ground robot: there the path follower turned the
# robot back into an obstacle it was overtaking, beside it out of view (ground overtaking
# 33 -> 20 of 1,000, p = 0.0002; no ground row worse). Velocities
# measured on the returns with a face's centre kept along the face: WAM-V crossing 101 ->
# 67 of 1,000, head-on 42 -> 23 of the first 300, static 4 -> 2 (README, sessions 31-32);
# on the ground robot no row changed significantly at a 5 s horizon (crossing 26 -> 19,
# overtaking 33 -> 36); at 10 s, crossing 17 -> 10 (19 -> 10 against 5 s, p = 0.049), so
# the ground robot measures them too since session 34 (README).
# The closed gate's course counted 2 ticks past its predicted gate opening: WAM-V head-on
# 84 -> 74 of 1,000 (p = 0.006), the first 300 crossings 23 -> 21, static and drifting
# unchanged (README, session 33).
# Both kinds' trackers read the LiDAR's whole 270 deg scan (the paper's Hokuyo UTM-30LX-EW,
# on the robot and the boat alike), not the agent's 120: what draws level beside the vehicle
# stays in view (ground overtaking 20 -> 4 of 1,000, p = 0.0015, session 37; WAM-V head-on
# 74 -> 57 of 1,000, p = 0.0046, session 38; README).
# The predicted gate read off the agent's beams on the vessels (session 40: WAM-V head-on 15 ->
# 9 of the first 300, p = 0.07; with the true world and the oracle's rule 14 -> 5, the oracle
# 4); the nearest surface on the ground robot, where the beams measured worse (crossing 1 -> 3,
# overtaking 4 -> 8 of 1,000; not significant, cause not established: its perceived world draws
# single returns as 5 cm discs, which beams 5 deg apart can pass between; README, session 40).
CHECK_SCALE = {"diff_drive": CheckScale(CLUSTER_GAP_M, FIT_MAX_RADIUS_M, 0.2, closed=True, match_chains=True,
                                        trust_face_centres=True, scan_fov_deg=270.0, gate="nearest"),
               VESSEL: CheckScale(0.6, 5.0, 1.0, "polyline", closed=True, match_chains=True,
                                  trust_face_centres=True, course_grace_ticks=2.0, scan_fov_deg=270.0)}


def check_scale(kind: str) -> CheckScale:
    """``CHECK_SCALE`` of vehicle ``kind`` (the ground robot's for a kind it does not name)."""
    return CHECK_SCALE.get(kind, CHECK_SCALE["diff_drive"])


def default_horizon(kind: str, period_steps: int, dt: float) -> int:
    """Agent ticks the plans of vehicle ``kind`` run for (``HORIZON_S``)."""
    return max(1, int(round(HORIZON_S.get(kind, 5.0) / (period_steps * dt))))


def plans(horizon: int) -> np.ndarray:
    """(P, horizon) int32 action sequences: each of the five actions held 1, 2 or
    ``horizon`` ticks, then straight (action 2); straight itself once. P = 13 for
    ``horizon`` >= 3."""
    rows = []
    for action in range(5):
        for hold in sorted({1, 2, horizon}):
            if action == 2 and hold != horizon:
                continue
            rows.append([action if t < hold else 2 for t in range(horizon)])
    return np.asarray(rows, np.int32)


# ------------------------------------------------------------------ the perceived world

class Obstacles(NamedTuple):
    """Moving primitives the plans are checked against, ENU: circles (C,) and segments (S,)."""

    circle_center: object  # (C, 2) m
    circle_radius: object  # (C,) m
    circle_velocity: object  # (C, 2) m/s
    circle_valid: object  # (C,) bool
    seg_start: object  # (S, 2) m
    seg_end: object  # (S, 2) m
    seg_velocity: object  # (S, 2) m/s
    seg_valid: object  # (S,) bool


SHAPES = ("faces", "polyline")  # ``perceived_world``'s shapes of a cluster with no circle


def perceived_world(points, valid, clusters, position, count: int, xp=None, shape: str = "faces") -> Obstacles:
    """The ``count`` nearest clusters of a decision's returns as moving primitives.

    points (B, 2), valid (B,): the returns (``tracking.return_points``); clusters:
    ``tracking.track_step``'s per-cluster output (cluster id (B,), velocity (B, 2), centre
    (B, 2), radius (B,), fitted circle (B,)); position (2,): the vehicle's. A fitted circle
    is taken whole; another cluster of two returns or more as its faces
    (``tracking.cluster_faces``), a lone return as a ``RETURN_RADIUS_M`` disc; all at the
    cluster's track velocity. -> Obstacles with C = 2 count circles (fits, then lone
    returns) and S = 2 count segments. shape ``"polyline"``: a cluster with no circle as
    the chain of its neighbouring returns instead (S = B - 1 under JAX, the links there are
    under NumPy), never behind the surface seen however the cluster bends (two faces cut
    the corners of a cluster that joins two objects, or an arc wider than a fit takes)."""
    xp = xp or namespace(points, valid)
    cluster, velocity, centre, radius, fitted = clusters
    runs = centre.shape[0]
    a, b, c, d, one, two = cluster_faces(points, valid, cluster, xp)
    one, two = one & ~fitted, two & ~fitted
    present = _segment_sum(valid.astype(points.dtype), cluster, runs, xp) > 0
    lone = present & ~fitted & ~one  # its one return is the first face's start, ``a``
    # The nearest clusters by their nearest return (a face's centre can lie far off).
    reach = xp.sqrt((points[:, 0] - position[0]) ** 2 + (points[:, 1] - position[1]) ** 2)
    nearest = _segment_extreme(xp.where(valid, reach, xp.inf), cluster, runs, xp, smallest=True)
    order = xp.argsort(xp.where(present, nearest, xp.inf))[:count]
    taken = present[order]
    dtype = points.dtype
    if shape == "polyline":
        chosen = _set(xp.zeros(runs, bool), order, taken, xp) & ~fitted  # ``taken``: present already
        link = valid[1:] & valid[:-1] & (cluster[1:] == cluster[:-1]) & chosen[cluster[:-1]]
        seg_start, seg_end, seg_velocity, seg_valid = points[:-1], points[1:], velocity[cluster[:-1]], link
        if not is_traced(xp):  # the vehicle checks only the links there are (a real LiDAR has ~1,000 beams)
            keep = xp.flatnonzero(link) if link.any() else xp.zeros(1, int)  # one masked row: never empty
            seg_start, seg_end, seg_velocity, seg_valid = (seg_start[keep], seg_end[keep], seg_velocity[keep],
                                                           link[keep])
    elif shape == "faces":
        seg_start, seg_end = xp.concatenate([a[order], c[order]]), xp.concatenate([b[order], d[order]])
        seg_velocity = xp.concatenate([velocity[order], velocity[order]])
        seg_valid = xp.concatenate([taken & one[order], taken & two[order]])
    else:
        raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    return Obstacles(
        circle_center=xp.concatenate([centre[order], a[order]]).astype(dtype),
        circle_radius=xp.concatenate([radius[order], xp.full((order.shape[0],), RETURN_RADIUS_M,
                                                               dtype)]).astype(dtype),
        circle_velocity=xp.concatenate([velocity[order], velocity[order]]).astype(dtype),
        circle_valid=xp.concatenate([taken & fitted[order], taken & lone[order]]),
        seg_start=seg_start.astype(dtype), seg_end=seg_end.astype(dtype), seg_velocity=seg_velocity.astype(dtype),
        seg_valid=seg_valid)


def remember(memory_points, memory_valid, points, valid, xp=None, memory_velocity=None, velocity=None):
    """The returns of the last K decisions, the newest first: (K, B, 2) m and (K, B) bool
    with this decision's ``points`` (B, 2) / ``valid`` (B,) in front, the oldest dropped.
    In the frame the tracker works in (dead-reckoned), where a static obstacle stays put.
    With ``memory_velocity`` (K, B, 2) and ``velocity`` (B, 2) m/s (each return's track's,
    ``tracking.track_step``'s), their memory too, the third of the tuple returned."""
    xp = xp or namespace(memory_points, points)
    shift = lambda memory, newest: xp.concatenate([newest[None].astype(memory.dtype), memory[:-1]])  # noqa: E731
    kept = (shift(memory_points, points), shift(memory_valid, valid))
    return kept if memory_velocity is None else kept + (shift(memory_velocity, velocity),)


def with_remembered(obstacles: Obstacles, memory_points, memory_valid, pose, fov, count: int,
                    xp=None, memory_velocity=None, memory_age_s=None, per_beam: bool = False) -> Obstacles:
    """``obstacles`` and the ``count`` nearest remembered returns (``remember``'s, before
    this decision's) that lie outside the field of view about ``pose`` (3,) now, as
    ``RETURN_RADIUS_M`` discs: what the scan no longer shows beside and behind the hull,
    which a plan turning back would otherwise sweep through unseen. Inside the view the
    present scan stands for itself. Static where they were seen; with ``memory_velocity``
    (K, B, 2) m/s and ``memory_age_s`` (s, broadcast to ``memory_valid``'s (K, B): how long
    ago each was seen) coasted on at their track's velocity since, and moving on at it.
    per_beam: only each beam's newest remembered return out of view is a candidate (the
    nearest of K scans are otherwise one corner seen K times, where the face beside it is
    what a turning hull meets). -> Obstacles with ``count`` more circles."""
    xp = xp or namespace(memory_points, pose)
    moving = memory_velocity is not None
    velocity = memory_velocity if moving else xp.zeros_like(memory_points)
    points = memory_points
    if moving:
        age = xp.broadcast_to(xp.asarray(memory_age_s, memory_points.dtype), memory_valid.shape)
        points = memory_points + age[..., None] * velocity
    unseen = memory_valid & ~_in_view(points[..., 0] - pose[0], points[..., 1] - pose[1], pose[2], fov, xp)
    if per_beam:  # (K, B) -> (B,): the first (newest) row each beam has one in
        newest = xp.argmax(unseen, axis=0)
        pick = lambda a: xp.take_along_axis(a, newest.reshape((1, -1) + (1,) * (a.ndim - 2)), 0)[0]  # noqa: E731
        points, velocity, unseen = pick(points), pick(velocity), xp.any(unseen, axis=0)
    flat, flat_velocity, unseen = points.reshape((-1, 2)), velocity.reshape((-1, 2)), unseen.reshape((-1,))
    count = min(int(count), flat.shape[0])
    dx, dy = flat[:, 0] - pose[0], flat[:, 1] - pose[1]
    reach = xp.where(unseen, dx * dx + dy * dy, xp.inf)
    order = _smallest(reach, count, xp)
    dtype = obstacles.circle_center.dtype
    return obstacles._replace(
        circle_center=xp.concatenate([obstacles.circle_center, flat[order].astype(dtype)]),
        circle_radius=xp.concatenate([obstacles.circle_radius, xp.full((count,), RETURN_RADIUS_M, dtype)]),
        circle_velocity=xp.concatenate([obstacles.circle_velocity, flat_velocity[order].astype(dtype)]),
        circle_valid=xp.concatenate([obstacles.circle_valid, unseen[order]]))


def _smallest(values, count: int, xp):
    """Indices (count,) of the ``count`` smallest of ``values`` (N,), nearest first: a
    partial selection (a full sort of K scans' returns at every decision of every episode
    is most of the memory's cost under JAX)."""
    if is_traced(xp):
        import jax  # only reached under JAX: the vehicle never imports it

        return jax.lax.top_k(-values, count)[1]
    if count >= values.shape[0]:
        return xp.argsort(values, kind="stable")[:count]
    part = xp.argpartition(values, count)[:count]
    return part[xp.argsort(values[part], kind="stable")]


# ------------------------------------------------------------------ the vessel's velocity

# The water's drift is steady; a hull's sway lasts a turn. A vessel's residual across its
# heading, averaged this long, is taken for the current (``drift_estimate``).
DRIFT_TIME_CONSTANT_S = 20.0


def drift_estimate(estimate, ground_velocity, heading, elapsed_s, xp=None, leeway=None):
    """The water's motion (2,) m/s ENU as the vessel can estimate it from a GPS velocity over
    ground (2,) and its compass ``heading`` (rad): the part of the velocity across the
    heading, less the hull's own ``leeway`` through the water where the wind is known
    (``steady_leeway``, (2,) ENU), averaged with time constant ``DRIFT_TIME_CONSTANT_S``
    (weight 1 - exp(-elapsed / tau)) into ``estimate``. Only that part: along the heading, a
    current and the hull's own speed look alike without a log."""
    xp = xp or namespace(estimate, ground_velocity)
    across = xp.stack([-xp.sin(heading), xp.cos(heading)])
    lateral = (ground_velocity[0] * across[0] + ground_velocity[1] * across[1]) * across
    if leeway is not None:
        lateral = lateral - leeway
    weight = 1.0 - xp.exp(-elapsed_s / DRIFT_TIME_CONSTANT_S)
    return estimate + weight * (lateral - estimate)


# The current filter (``current_filter``): the current's spread per axis before any reading;
# how far it may wander, m/s per sqrt(s); a reading's own error, the hull's sway in turns
# and the GPS velocity's noise. Their ratio gives a steady gain of about 0.025 a 0.5 s
# decision on the heading's cross axis, the 20 s of ``drift_estimate``.
CURRENT_PRIOR_MPS = 0.3
CURRENT_WANDER_MPS = 0.007
LATERAL_READING_MPS = 0.2


def current_prior(xp=None, dtype=None):
    """The current filter's start: estimate (2,) m/s ENU zero, covariance (2, 2)."""
    xp = xp or np
    return xp.zeros(2, dtype), CURRENT_PRIOR_MPS ** 2 * xp.eye(2, dtype=dtype)


def current_filter(estimate, covariance, ground_velocity, heading, elapsed_s, xp=None, leeway=None):
    """The water's motion (2,) m/s ENU and its covariance (2, 2), a Kalman filter on a
    current that wanders slowly in ENU: each reading is the velocity over ground (2,) across
    the compass ``heading`` (rad), less the hull's ``leeway`` where the wind is known
    (``steady_leeway``, (2,) ENU), as in ``drift_estimate``. Unlike that average, a reading
    moves only the cross axis of the heading it was taken on, so what earlier headings told
    of the current along this one is kept: after a turn the filter knows the current whole.
    -> (estimate (2,), covariance (2, 2))."""
    xp = xp or namespace(estimate, ground_velocity)
    across = xp.stack([-xp.sin(heading), xp.cos(heading)])
    lateral = ground_velocity[0] * across[0] + ground_velocity[1] * across[1]
    if leeway is not None:
        lateral = lateral - (leeway[0] * across[0] + leeway[1] * across[1])
    covariance = covariance + (CURRENT_WANDER_MPS ** 2 * elapsed_s) * xp.eye(2, dtype=covariance.dtype)
    spread = covariance @ across
    gain = spread / (across @ spread + LATERAL_READING_MPS ** 2)
    estimate = estimate + gain * (lateral - across @ estimate)
    covariance = covariance - gain[:, None] * spread[None, :]
    return estimate, 0.5 * (covariance + covariance.T)


ESTIMATED_DRIFT = ("drift", "current")  # the velocity readings that keep an estimate of the water's motion


def update_drift(reading: str, estimate, covariance, ground_velocity, heading, elapsed_s, xp=None, leeway=None):
    """One reading of the water's motion as ``reading`` (one of ``ESTIMATED_DRIFT``) keeps it:
    ``drift_estimate`` (the covariance passed through) or ``current_filter``. The simulator's
    check and the vehicle's update it alike. -> (estimate (2,), covariance (2, 2))."""
    if reading == "drift":
        return drift_estimate(estimate, ground_velocity, heading, elapsed_s, xp, leeway), covariance
    return current_filter(estimate, covariance, ground_velocity, heading, elapsed_s, xp, leeway)


def steady_leeway(dynamics, wind, ground_velocity, heading, xp=None):
    """The sway through the water (2,) m/s ENU, across the ``heading`` (rad), at which a
    vessel's linear and quadratic sway damping balance the wind's side force
    (``vehicles.wind_forces`` on the wind (2,) m/s ENU relative to the velocity over ground
    (2,) m/s ENU): the part of its drift across the heading that is its own, not the
    water's. Without it a known wind counts twice in the plans, once as the current the
    drift estimate took it for and once as the force (a 10 m/s beam wind holds a WAM-V at
    1.0 m/s of sway)."""
    xp = xp or namespace(wind, ground_velocity)
    c, s = xp.cos(heading), xp.sin(heading)
    ground_body = xp.stack([c * ground_velocity[0] + s * ground_velocity[1],
                            -s * ground_velocity[0] + c * ground_velocity[1]])
    force = wind_forces(dynamics, heading, ground_body, wind, xp)[1]  # the simulator's side force
    linear, quadratic = dynamics.damping_linear[1], dynamics.damping_quadratic[1]
    # |v| solves quadratic v^2 + linear v = |force|: the positive root, written to stay finite at quadratic = 0.
    speed = 2.0 * xp.abs(force) / (linear + xp.sqrt(linear * linear + 4.0 * quadratic * xp.abs(force)))
    return xp.sign(force) * speed * xp.stack([-s, c])


def water_velocity(ground_velocity, heading, drift, xp=None):
    """(surge, sway) m/s through the water the plans start from: the velocity over ground
    less the estimated ``drift`` (``drift_estimate``), in the body frame."""
    xp = xp or namespace(ground_velocity, drift)
    c, s = xp.cos(heading), xp.sin(heading)
    rx, ry = ground_velocity[0] - drift[0], ground_velocity[1] - drift[1]
    return c * rx + s * ry, -s * rx + c * ry


VELOCITY_READINGS = ("ground", "sway", "drift", "current")  # ``read_velocity``'s


def read_velocity(reading: str, ground_velocity, heading, drift, xp=None):
    """(surge, sway, current (2,)) a vessel's plans start from, from its velocity over
    ground (2,) m/s ENU and ``heading`` (rad), as ``reading`` has it: ``"drift"`` (less the
    ``drift_estimate``), ``"current"`` (less the ``current_filter``'s estimate), ``"sway"``
    (all of it through the water) or ``"ground"`` (the speed along the heading, no sway, the
    rest a steady current). The simulator's check and the vehicle's read it alike."""
    xp = xp or namespace(ground_velocity, drift)
    if reading in ESTIMATED_DRIFT:
        surge, sway = water_velocity(ground_velocity, heading, drift, xp)
        return surge, sway, drift
    surge, sway = water_velocity(ground_velocity, heading, xp.zeros_like(drift), xp)
    if reading == "sway":
        return surge, sway, xp.zeros_like(drift)
    along = xp.stack([xp.cos(heading), xp.sin(heading)])
    return surge, xp.zeros_like(surge), ground_velocity - surge * along


# ------------------------------------------------------------------ clearance over plans

def _to_segment(px, py, ax, ay, bx, by, xp):
    """Distance from points (px, py) to segments a-b, all broadcast together."""
    ex, ey = bx - ax, by - ay
    rx, ry = px - ax, py - ay
    t = xp.clip((rx * ex + ry * ey) / xp.maximum(ex * ex + ey * ey, 1e-12), 0.0, 1.0)
    gx, gy = rx - t * ex, ry - t * ey
    return xp.sqrt(gx * gx + gy * gy)


def _cross(ox, oy, px, py, qx, qy):
    return (px - ox) * (qy - oy) - (py - oy) * (qx - ox)


def _moved(obstacles: Obstacles, time_s):
    """The primitives moved on by ``time_s``, as columns (N, 1) to broadcast against the
    plans: circle centres x, y; segment starts x, y; segment ends x, y."""
    column = lambda points, velocity, axis: (points[:, axis] + time_s * velocity[:, axis])[:, None]  # noqa: E731
    return (column(obstacles.circle_center, obstacles.circle_velocity, 0),
            column(obstacles.circle_center, obstacles.circle_velocity, 1),
            column(obstacles.seg_start, obstacles.seg_velocity, 0),
            column(obstacles.seg_start, obstacles.seg_velocity, 1),
            column(obstacles.seg_end, obstacles.seg_velocity, 0), column(obstacles.seg_end, obstacles.seg_velocity, 1))


def plan_clearance(obstacles: Obstacles, pose, time_s, half_length, xp):
    """Clearance (P,) m from the footprint's spine at ``pose`` (3, P) to the obstacles
    moved on by ``time_s``: a point for a disc (``half_length`` 0), else the hull's
    spine (``world.footprint_clearance``'s geometry). Masked primitives count as far."""
    cx, cy, sx0, sy0, sx1, sy1 = _moved(obstacles, time_s)
    hx, hy = half_length * xp.cos(pose[2]), half_length * xp.sin(pose[2])
    ax, ay, bx, by = pose[0] - hx, pose[1] - hy, pose[0] + hx, pose[1] + hy  # (P,) each: stern, bow
    to_circle = _to_segment(cx, cy, ax, ay, bx, by, xp) - obstacles.circle_radius[:, None]  # (C, P)
    spine_ends = xp.minimum(_to_segment(ax, ay, sx0, sy0, sx1, sy1, xp), _to_segment(bx, by, sx0, sy0, sx1, sy1, xp))
    segment_ends = xp.minimum(_to_segment(sx0, sy0, ax, ay, bx, by, xp), _to_segment(sx1, sy1, ax, ay, bx, by, xp))
    ends = xp.minimum(spine_ends, segment_ends)
    crossing = ((_cross(ax, ay, bx, by, sx0, sy0) * _cross(ax, ay, bx, by, sx1, sy1) < 0.0)
                & (_cross(sx0, sy0, sx1, sy1, ax, ay) * _cross(sx0, sy0, sx1, sy1, bx, by) < 0.0))
    to_segment = xp.where(crossing, 0.0, ends)  # (S, P)
    far = 1e9
    return xp.minimum(xp.min(xp.where(obstacles.circle_valid[:, None], to_circle, far), axis=0),
                      xp.min(xp.where(obstacles.seg_valid[:, None], to_segment, far), axis=0))


# ------------------------------------------------------------------ the plans' futures

class Start(NamedTuple):
    """What the autonomy knows of the vehicle at the tick (scalars and (2,)/(3,) arrays)."""

    pose: object  # (3,) x, y m, yaw rad: the pose it steers by
    velocity: object  # (3,) u, v m/s, r rad/s body frame (relative to the water for a vessel)
    frontseat: FrontseatState  # its PID loops' state
    current: object  # (2,) m/s ENU: the water's motion it assumes (0 where it has none)
    leg_start: object  # (2,) m: the mission leg the path follower steers along once the gate closes
    leg_end: object  # (2,) m
    y_int: object  # () m: the ILOS integral (held over the horizon)
    release_ticks: object  # () agent ticks the last temporary waypoint is held once the gate closes
    wind: object = None  # (2,) m/s ENU: the true wind on a vessel's hull (None: none modelled)


def _fori(count: int, body, carry, xp):
    """``for i in range(count): carry = body(i, carry)``: NumPy's loop or JAX's fori_loop."""
    if xp is np:
        for i in range(count):
            carry = body(i, carry)
        return carry
    import jax  # a JAX value exists, so JAX is loaded already

    return jax.lax.fori_loop(0, count, body, carry)


def predict(kind: str, params, start: Start, obstacles: Obstacles, actions, period_steps: int, dt: float,
            xp=None, from_closed: bool = False, grace_ticks=0.0, forced_ticks=1.0):
    """Each plan of ``actions`` (P, H) run from ``start`` for H agent ticks of
    ``period_steps`` control steps of ``dt`` s -> (each plan's smallest clearance less the
    footprint radius (P,) m, its first collision time (P,) s or ``NO_HIT``, its final
    position (2, P) m). params: the vehicle's ``presets.VehicleParams``. from_closed
    (static): the start's tick has the gate closed and no temporary waypoint (the path
    follower steers), and only what comes before the predicted gate first opens counts,
    and ``grace_ticks`` agent ticks after: from then on the agent and the check choose
    again. forced_ticks (not from_closed): the agent ticks from the start on which the
    plan's action is taken whatever the predicted gate (the check holds it open)."""
    xp = xp or namespace(start.pose, actions)
    count = actions.shape[0]
    dtype = start.pose.dtype
    ones = xp.ones((count,), dtype)
    wide = lambda v: v[:, None] * ones  # (k,) -> (k, P)  # noqa: E731
    autonomy, frontseat = params.autonomy, params.frontseat
    radius = params.dynamics.radius
    half_length = params.dynamics.half_length if kind == VESSEL else 0.0
    wind = xp.zeros((2,), dtype) if start.wind is None else xp.asarray(start.wind, dtype)
    fs0 = FrontseatState(*(PIDState(*(xp.asarray(f, dtype) * ones for f in pid)) for pid in start.frontseat))
    vehicle = VehicleState(pose=wide(start.pose), velocity=wide(start.velocity))
    ticks = xp.asarray(actions).T  # (H, P)

    guidance = params.guidance
    reading = GATES[check_scale(kind).gate]

    def control_step(n, carry, temp_start, temp_wp, has_temp, counts):
        """Control step ``n`` within a tick whose gate is decided: guidance, PID, dynamics."""
        vehicle, fs, gap, hit = carry
        position, heading = vehicle.pose[:2], vehicle.pose[2]
        psi_temp = los_heading(temp_start, temp_wp, position, autonomy.temp_lookahead, xp)
        desired = xp.where(has_temp, psi_temp, _mission_heading(guidance, start, position, xp))
        speed = _speed_along_heading(kind, vehicle, start.current, xp)
        command, fs = frontseat_step(kind, frontseat, fs, desired, heading, speed, dt, has_temp, xp=xp)
        if kind == VESSEL:  # one RK4 stage a step (the simulator takes two): half the vehicle's cost
            vehicle = vessel_step(params.dynamics, vehicle, command, wind, start.current, dt, substeps=1)
        else:
            vehicle = vehicle_step(kind, params.dynamics, vehicle, command, wind, start.current, dt)
        time_s = (n + 1) * dt
        clear = plan_clearance(obstacles, vehicle.pose, time_s, half_length, xp) - radius
        if from_closed:
            clear = xp.where(counts, clear, 1e9)
        hit = xp.where((clear <= 0.0) & (hit >= NO_HIT), time_s, hit)
        return vehicle, fs, xp.minimum(gap, clear), hit

    def tick_body(k, carry):
        vehicle, fs, temp_start, temp_wp, has_temp, closed, gap, hit, opened = carry
        action = ticks[k]
        position, heading = vehicle.pose[:2], vehicle.pose[2]
        # Algorithm 1 as ``autonomy.control_step`` runs it at the tick, its gate read off
        # the agent's scan of the predicted obstacles; open at the check's own tick.
        gate = reading(obstacles, vehicle.pose, k * period_steps * dt, autonomy, xp) <= autonomy.safety_threshold
        gate = gate if from_closed else (k < forced_ticks) | gate
        counts = None
        if from_closed:  # ticks since the predicted gate first opened, 0 before it does
            opened = xp.where((opened > 0.0) | gate, opened + 1.0, opened)
            counts = opened <= grace_ticks
        fresh = temporary_waypoint(position, heading, action, autonomy.waypoint_distance, xp)
        temp_wp = xp.where(gate, fresh, temp_wp)
        temp_start = xp.where(gate, position, temp_start)
        closed = xp.where(gate, 0.0, closed + 1.0)
        has_temp = gate | (has_temp & (closed <= start.release_ticks))
        steps = lambda j, c: control_step(k * period_steps + j, c, temp_start, temp_wp, has_temp, counts)  # noqa: E731
        vehicle, fs, gap, hit = _fori(period_steps, steps, (vehicle, fs, gap, hit), xp)
        return vehicle, fs, temp_start, temp_wp, has_temp, closed, gap, hit, opened

    carry = (vehicle, fs0, wide(start.pose[:2]), wide(start.pose[:2]), xp.full((count,), not from_closed),
             xp.zeros((count,), dtype), xp.full((count,), 1e9, dtype), xp.full((count,), NO_HIT, dtype),
             xp.zeros((count,), dtype))
    vehicle, _, _, _, _, _, gap, hit, _ = _fori(ticks.shape[0], tick_body, carry, xp)
    return gap, hit, vehicle.pose[:2]


def _mission_heading(guidance, start: Start, position, xp):
    """The path follower's heading (``ilos.guidance_step``'s ILOS law on the start's leg,
    its integral held): what steers once the temporary waypoint is let go."""
    pi_h, y_e, _ = leg_geometry(start.leg_start, start.leg_end, position, xp)
    delta = lookahead_distance(guidance, y_e, xp)
    return wrap_angle(pi_h - xp.arctan((y_e + guidance.kappa * start.y_int) / delta), xp)


def gate_range(obstacles: Obstacles, pose, time_s, autonomy, xp, num_beams: int = AGENT_BEAMS):
    """(P,) m: the smallest range the agent's scan (``num_beams`` beams over
    ``autonomy.fov``, what Algorithm 1's gate reads) would return from each pose (3, P) of
    the obstacles moved on by ``time_s``; 1e9 where nothing lies within ``autonomy.max_range``.
    The beams themselves, not the nearest surface's bearing: a hull turning away from a
    wide obstacle still sees its flank after its nearest point has left the view, and
    the simulator's gate stays open there (WAM-V head-on, README session 40)."""
    cx, cy, ax, ay, bx, by = (v[:, :, None] for v in _moved(obstacles, time_s))  # (N, 1, 1)
    angle = pose[2][None, :] + beam_angles(num_beams, autonomy.fov, xp)[:, None]  # (B, P)
    dx, dy = xp.cos(angle)[None], xp.sin(angle)[None]  # (1, B, P)
    px, py = pose[0], pose[1]
    t_circle = _circle_t(dx, dy, cx - px, cy - py, obstacles.circle_radius[:, None, None],
                         obstacles.circle_valid[:, None, None], xp)
    t_segment = _segment_t(dx, dy, ax - px, ay - py, bx - ax, by - ay, obstacles.seg_valid[:, None, None], xp)
    nearest = xp.minimum(xp.min(t_circle, axis=(0, 1)), xp.min(t_segment, axis=(0, 1)))
    return xp.where(nearest <= autonomy.max_range, nearest, 1e9)


def gate_nearest(obstacles: Obstacles, pose, time_s, autonomy, xp):
    """(P,) m: ``gate_range``'s reading from the nearest predicted obstacle surface instead
    of beams: each primitive counts where its nearest point lies inside the view, at that
    distance; 1e9 beyond ``autonomy.max_range``. The ground robot's predicted gate
    (``CheckScale.gate``; README, session 40)."""
    px, py, yaw = pose[0], pose[1], pose[2]
    cx, cy, ax, ay, bx, by = _moved(obstacles, time_s)
    dx, dy = cx - px, cy - py
    centre = xp.sqrt(dx * dx + dy * dy)
    to_circle = centre - obstacles.circle_radius[:, None]
    circle_seen = _in_view(dx, dy, yaw, autonomy.fov, xp) & obstacles.circle_valid[:, None]
    ex, ey = bx - ax, by - ay
    t = xp.clip(((px - ax) * ex + (py - ay) * ey) / xp.maximum(ex * ex + ey * ey, 1e-12), 0.0, 1.0)
    nx, ny = ax + t * ex - px, ay + t * ey - py
    to_segment = xp.sqrt(nx * nx + ny * ny)
    segment_seen = _in_view(nx, ny, yaw, autonomy.fov, xp) & obstacles.seg_valid[:, None]
    far = 1e9
    nearest = xp.minimum(xp.min(xp.where(circle_seen, to_circle, far), axis=0),
                         xp.min(xp.where(segment_seen, to_segment, far), axis=0))
    return xp.where(nearest <= autonomy.max_range, nearest, far)


GATES = {"beams": gate_range, "nearest": gate_nearest}  # ``CheckScale.gate``


def _in_view(dx, dy, yaw, fov, xp):
    """Whether the direction (dx, dy) lies within ``fov`` about ``yaw`` (body-frame bearing)."""
    c, s = xp.cos(yaw), xp.sin(yaw)
    return xp.abs(xp.arctan2(c * dy - s * dx, c * dx + s * dy)) <= 0.5 * fov


def _speed_along_heading(kind, vehicle: VehicleState, current, xp):
    """``sim.speed_over_ground``: what the speed loop holds."""
    if kind != VESSEL:
        return vehicle.velocity[0]
    c, s = xp.cos(vehicle.pose[2]), xp.sin(vehicle.pose[2])
    u, v = vehicle.velocity[0], vehicle.velocity[1]
    return c * (c * u - s * v + current[0]) + s * (s * u + c * v + current[1])


def mission_course(kind: str, params, start: Start, obstacles: Obstacles, horizon: int, period_steps: int,
                   dt: float, xp=None, grace_ticks=0.0):
    """The path follower's course from ``start``, a tick with the gate closed, until
    ``grace_ticks`` agent ticks after the predicted gate opens or the horizon ends:
    ``predict(..., from_closed=True)`` of one plan -> (its smallest clearance () m, its
    first collision time () s or ``NO_HIT``, its final position (2,) m)."""
    xp = xp or namespace(start.pose)
    gap, hit, end = predict(kind, params, start, obstacles, xp.full((1, horizon), 2, xp.int32), period_steps, dt,
                            xp, from_closed=True, grace_ticks=grace_ticks)
    return gap[0], hit[0], end[:, 0]


def check_closed(kind: str, params, check: LookaheadParams, start: Start, obstacles: Obstacles, objective,
                 horizon: int, period_steps: int, dt: float, xp=None):
    """The look-ahead check at a tick with the gate closed, where the agent has no say:
    the action that opens the gate (() int32, ``autonomy.FORCE_OPEN`` + the best plan's
    first action) and whether it does (() bool). It does only where the path follower's
    course (``mission_course``) comes within ``margin_m`` of an obstacle before the gate
    would open (one beside or behind the hull, out of the scan's view; ``course_grace_ticks``
    after) and the best plan (its actions carried through the closed gate for
    ``closed_hold_ticks``) ranks above that course. objective (2,): as ``check_action``'s."""
    xp = xp or namespace(start.pose, objective)
    if not is_traced(xp) and _out_of_reach(params, start, obstacles, horizon * period_steps * dt, check.margin_m):
        return np.int32(FORCE_OPEN + 2), False  # the vehicle: nothing it could meet, no prediction
    course_gap, course_hit, course_end = mission_course(kind, params, start, obstacles, horizon, period_steps, dt, xp,
                                                        check.course_grace_ticks)
    if not is_traced(xp) and course_gap >= check.margin_m:  # the vehicle: no plans where the course is clear
        return np.int32(FORCE_OPEN + 2), False
    candidates = xp.asarray(plans(horizon))
    gap, hit, end = predict(kind, params, start, obstacles, candidates, period_steps, dt, xp,
                            forced_ticks=check.closed_hold_ticks)
    score = _plan_score(check, gap, hit, end, objective, xp)
    best = xp.argmax(score)
    course = _plan_score(check, course_gap, course_hit, course_end[:, None], objective, xp)
    forced = (course_gap < check.margin_m) & (score[best] > course[0])
    return (candidates[best, 0] + FORCE_OPEN).astype(xp.int32), forced


def _out_of_reach(params, start: Start, obstacles: Obstacles, horizon_s: float, margin_m: float) -> bool:
    """Whether no obstacle can come within ``margin_m`` of the hull in ``horizon_s`` (NumPy):
    every valid primitive farther from the start than both can close at twice the cruise
    speed and the primitive's own, plus the footprint."""
    dynamics = params.dynamics
    reach = getattr(dynamics, "half_length", 0.0) + dynamics.radius + margin_m
    closing = 2.0 * params.frontseat.cruise_speed + np.abs(start.current).sum()
    position = start.pose[:2]
    near = []
    if obstacles.circle_valid.any():
        ok = obstacles.circle_valid
        gap = np.linalg.norm(obstacles.circle_center[ok] - position, axis=1) - obstacles.circle_radius[ok]
        near.append(gap - horizon_s * (closing + np.linalg.norm(obstacles.circle_velocity[ok], axis=1)))
    if obstacles.seg_valid.any():
        ok = obstacles.seg_valid
        a, b = obstacles.seg_start[ok], obstacles.seg_end[ok]
        gap = _to_segment(position[0], position[1], a[:, 0], a[:, 1], b[:, 0], b[:, 1], np)
        near.append(gap - horizon_s * (closing + np.linalg.norm(obstacles.seg_velocity[ok], axis=1)))
    return not near or float(min(n.min() for n in near)) > reach


def _plan_score(check: LookaheadParams, gap, hit, end, objective, xp):
    """(P,): plans that collide rank by how late they do, below every clear plan; clear
    plans by their clearance capped at ``safe_clearance_m``, then by how near their end
    (2, P) lies to ``objective`` (2,)."""
    progress = -xp.sqrt((end[0] - objective[0]) ** 2 + (end[1] - objective[1]) ** 2)
    return xp.where(hit < NO_HIT, -1e3 + 10.0 * hit, 10.0 * xp.minimum(gap, check.safe_clearance_m) + 0.01 * progress)


def check_action(kind: str, params, check: LookaheadParams, start: Start, obstacles: Obstacles, proposal,
                 objective, horizon: int, period_steps: int, dt: float, xp=None):
    """The action to take (() int32) and whether it overrides ``proposal`` (() bool).
    objective (2,): the mission waypoint the vehicle heads for (ties between clear plans)."""
    xp = xp or namespace(start.pose, proposal)
    candidates = xp.asarray(plans(horizon))
    gap, hit, end = predict(kind, params, start, obstacles, candidates, period_steps, dt, xp)
    collides = hit < NO_HIT
    score = _plan_score(check, gap, hit, end, objective, xp)
    first = candidates[:, 0]
    mine = (first == proposal) & ~collides
    tight = ~xp.any(~collides & (gap >= check.margin_m))
    stands = xp.any(mine & (gap >= check.margin_m)) | ((check.defer_when_tight > 0.5) & tight & xp.any(mine))
    best = first[xp.argmax(score)]
    action = xp.where(stands, proposal, best).astype(xp.int32)
    return action, action != proposal
