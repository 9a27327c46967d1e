"""Batched evaluation under jit: rollouts of a policy (or none) on scenarios and
procedural layouts, randomised or nominal, summarised as rates with intervals.

Over N episodes: ``success`` and ``mission_completed`` are the share of episodes that
completed the mission (success: without a collision); ``collisions`` the number of
episodes that collided, ``collision_rate`` their share, ``timeout_rate`` the share that
did neither within the time limit; ``success_ci95`` and ``collision_ci95`` Wilson 95 %
intervals; ``waypoints_reached``, ``sim_time_s``, ``distance_m`` are means per episode;
``mean_xte_m`` = sum of |y_e| over all control steps / number of steps,
``mean_xte_active_m`` the same over agent-in-command steps (0 when never active),
``max_xte_m`` the largest |y_e|; ``active_fraction`` = agent-in-command steps / steps.

Episodes differ: each draws its scenario's disturbances (start, obstacles, wind,
current; ``disturb``) and sensor noise from its own key; ``nominal`` switches every draw
off. The agent is consulted as on the vehicle: only while the gate is open (Algorithm
1), greedy (no exploration), dropout off. ``weights=None`` follows the mission with no agent.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import AGENT_BEAMS, CONTROL_DT_S
from . import generator as G
from . import lookahead as LA
from .autonomy import gate_open, history_for_width, objective_waypoint
from .ilos import active_leg
from .lidar import DEFAULT_FOV_RAD, beam_angles, scan
from .tracking import empty_tracks, track_step
from .disturb import disturbance_params, perturb_layout
from .env import EpisodeMetrics, NavEnv
from .vec import VecEnv
from .qnet import input_width, q_values
from .scenarios import BASE_SIZES, load_scenario, size_bucket
from .vehicles import VESSEL, ground_velocity
from .world import point_segment_distance


class EvalError(ValueError):
    """A scenario or command line the evaluator cannot run; the message names the problem."""


# Two-sided 95 % normal quantile, for Wilson score intervals.
Z95 = 1.959963984540054
# The evaluator runs its batch through the broad phase only from this many episodes: at
# 500 (robustness suite, 2-core CPU) it cut runtime by 0-10 % (AGV 1.05 -> 0.9 s, WAM-V
# 9.0 -> 9.7 s per condition) and cost 11-20 s of compile per program.
BROADPHASE_MIN_EPISODES = 4096


def wilson_interval(successes: int, trials: int, z: float = Z95) -> list:
    """Wilson score interval [low, high] of a binomial proportion (95 % by default);
    [0, 1] with no trials."""
    if trials <= 0:
        return [0.0, 1.0]
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    # At 0 or n successes the bound is exactly 0 or 1 (the formula leaves rounding residue).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return [low, high]


def _reset_episodes(env: NavEnv, episodes: int, key, params, layout, batched: bool):
    """The evaluator's episodes reset (``make_evaluator``'s layouts) -> (obs, state, the loop's key)."""
    k_reset, k_loop = jax.random.split(key)
    reset_keys = jax.random.split(k_reset, episodes)
    if layout is None:
        obs, state = jax.vmap(env.reset, (0, None))(reset_keys, params)
    else:
        axis = 0 if batched else None
        reset = jax.vmap(env.reset_to, (0, None, axis, axis, axis, axis, axis))
        obs, state = reset(reset_keys, params, *layout)
    return obs, state, k_loop


def make_evaluator(vec: VecEnv, episodes: int):
    """-> jitted ``run(weights|None, key, params, layout, max_decisions, batched) -> EpisodeMetrics``
    batched over episodes.

    weights: flat Q-network dict (jnp) or None (no agent); layout: ``env.scenario_arrays``
    (one layout for every episode), the same with a leading episode axis (``batched``
    True: one layout per episode) or None (each episode draws its own procedural layout).
    The loop stops when every episode is done (while_loop), so short missions are cheap.
    """
    env = vec.env

    def run(weights, key, params, layout, max_decisions, batched):
        obs, state, k_loop = _reset_episodes(env, episodes, key, params, layout, batched)
        step = vec.batch_step_env  # vmapped step_env; broad phase from vec.broadphase_min_envs (bit-identical)

        def act(o):
            if weights is None:
                return jnp.full(o.shape[:1], 2, jnp.int32)
            return jnp.argmax(q_values(weights, o, jnp), axis=-1).astype(jnp.int32)

        def cond(carry):
            _, _, done, t, _ = carry
            return (~jnp.all(done)) & (t < max_decisions)

        def body(carry):
            obs, state, done, t, key = carry
            key, k = jax.random.split(key)
            new_obs, new_state, _, terminated, truncated, _ = step(jax.random.split(k, episodes), state, act(obs),
                                                                  params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            state = jax.tree.map(keep, state, new_state)
            obs = keep(obs, new_obs)
            return obs, state, done | terminated | truncated, t + 1, key

        init = (obs, state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop)
        _, state, _, _, _ = jax.lax.while_loop(cond, body, init)
        return state.metrics

    return jax.jit(run, static_argnames="batched")


class CheckConfig(NamedTuple):
    """The look-ahead check of the agent's choices (``jaxnav.lookahead``) in evaluation.

    beams: the LiDAR beams over its scan that the tracker reads (0: one a degree, a real
    LiDAR's spacing; the agent's own 24 over 120 deg track too coarsely, README);
    scan_fov_deg: that scan's field of view about the bow (0: ``lookahead.check_scale``'s
    of the vehicle's kind; 120: the agent's own); horizon: agent
    ticks predicted (0: ``lookahead.default_horizon`` of the vehicle); margin_m: the
    clearance a plan must keep (< 0: ``lookahead.check_scale`` of the vehicle's kind);
    obstacles: the nearest tracked clusters checked against; track_memory: decisions the
    tracker's filter averages over; max_fit_residual_m: a return this far off its
    cluster's circle makes the cluster faces (a box's corner fits some circle); velocity:
    how a vessel's model reads its velocity over ground (the GPS's), as ``onboard.Autonomy(check_velocity=...)`` does:
    - ``"drift"``: less a current estimated from the velocity across the heading
      (``lookahead.drift_estimate``), the rest in the body frame as surge and sway;
    - ``"current"``: the same, the current from a Kalman filter that keeps what earlier
      headings told (``lookahead.current_filter``);
    - ``"sway"``: all of it in the body frame as surge and sway, no current;
    - ``"ground"`` (session 26's): the speed along the heading as surge, no sway, the rest a
      steady current;
    - ``"truth"``: the simulator's velocity through the water and its current, a
      diagnostic no vehicle has.
    batch: episodes checked side by side, only those whose gate is open (0: a quarter of
    the episodes; the figures do not depend on it); memory: decisions of returns kept (0:
    none), of which the ``remembered`` nearest outside the present view count as static
    discs (``lookahead.with_remembered``); defer_when_tight:
    ``LookaheadParams.defer_when_tight``; world: what the plans are checked against,
    ``"perceived"`` (the tracker's primitives, as on the vehicle), ``"true_velocity"``
    (the same shapes at their true obstacles' velocities, a diagnostic), ``"truth_seen"``
    (the true obstacles the present scan hits, whole), ``"truth_remembered"`` (those hit
    in the last ``memory`` decisions, whole, where they are now: a perfect object memory)
    or ``"truth"`` (the
    simulator's obstacles whole at their true velocities, a diagnostic no vehicle has; the
    memory then adds nothing); cluster_gap_m, fit_max_radius_m: ``tracking.track_step``'s
    gap and max_radius (0: ``lookahead.check_scale`` of the vehicle's kind); shape:
    ``lookahead.perceived_world``'s (``""``: the kind's); closed (None: the kind's
    ``lookahead.CheckScale.closed``, on for every kind): at a decision with the gate
    closed (and no waypoint kept through the release), the path follower's course checked
    too, the gate opened where it comes within the margin out of the view
    (``lookahead.check_closed``); match_chains (None: the kind's
    ``lookahead.CheckScale.match_chains``, on for every kind): the tracks' velocities
    measured on their returns (``tracking.chain_displacement``), not on their centres;
    trust_face_centres, measure_births (None: the kind's; every kind trusts face centres, no
    kind measures births): ``tracking.track_step``'s; course_grace_ticks,
    closed_hold_ticks (< 0: the kind's ``lookahead.CheckScale``'s):
    the same fields of ``lookahead.LookaheadParams``; wind (vessels): ``"none"`` (the
    plans feel none: its push is read as the drift), ``"truth"`` (the episode's wind,
    as a perfect weather station would give it: the plans feel it, ``lookahead.Start.wind``,
    and the drift estimate leaves out the leeway it causes, ``lookahead.steady_leeway``) or
    ``"station"`` (the same from a station with errors: each episode's readings scaled by
    1 + ``wind_speed_error`` N(0, 1) and turned by ``wind_direction_error_deg`` N(0, 1),
    its calibration and the hull's flow distortion, plus ``wind_reading_noise`` m/s of white
    noise per axis at each decision; the scale also stands for an error in the hull's wind
    coefficients, which the force grows with as the speed squared).
    The tracker's
    scan is the level, noise-free plane of ``lidar.scan``, its returns placed in the
    dead-reckoned frame (``NavEnv._odometry``: free of GPS noise, as the vehicle tracks)."""

    beams: int = 0
    scan_fov_deg: float = 0.0
    horizon: int = 0
    margin_m: float = -1.0
    obstacles: int = 8
    track_memory: int = 12
    max_fit_residual_m: float = 0.01
    velocity: str = "drift"
    batch: int = 0
    memory: int = LA.MEMORY_TICKS
    remembered: int = LA.REMEMBERED_RETURNS
    defer_when_tight: bool = False
    world: str = "perceived"
    cluster_gap_m: float = 0.0
    fit_max_radius_m: float = 0.0
    shape: str = ""
    closed: bool | None = None
    match_chains: bool | None = None
    trust_face_centres: bool | None = None
    measure_births: bool | None = None
    course_grace_ticks: float = -1.0
    closed_hold_ticks: float = -1.0
    wind: str = "none"
    wind_speed_error: float = 0.1
    wind_direction_error_deg: float = 10.0
    wind_reading_noise: float = 0.3


VELOCITY_READINGS = LA.VELOCITY_READINGS + ("truth",)
CHECK_WORLDS = ("perceived", "true_velocity", "truth_seen", "truth_remembered", "truth")
CHECK_WINDS = ("none", "truth", "station")
SEEN_WITHIN_M = 0.02  # a return this near a true primitive's surface hit it (``truth_seen``)


class StationErrors(NamedTuple):
    """A weather station's per-episode errors (``CheckConfig.wind`` ``"station"``): speed
    scale (E,), the cosine and sine of its direction error (E,), and the key of its
    readings' white noise."""

    scale: object
    cos_turn: object
    sin_turn: object
    noise_key: object


def station_errors(key, episodes: int, check: CheckConfig) -> StationErrors:
    """Each episode's station errors: scale 1 + ``wind_speed_error`` N(0, 1) (at least 0),
    direction ``wind_direction_error_deg`` N(0, 1), counter-clockwise positive."""
    k_scale, k_turn, k_noise = jax.random.split(key, 3)
    scale = jnp.maximum(1.0 + check.wind_speed_error * jax.random.normal(k_scale, (episodes,)), 0.0)
    turn = math.radians(check.wind_direction_error_deg) * jax.random.normal(k_turn, (episodes,))
    return StationErrors(scale, jnp.cos(turn), jnp.sin(turn), k_noise)


def station_wind(errors: StationErrors, wind, decision, noise_sigma: float):
    """(E, 2) m/s ENU: the station's reading of the episodes' true ``wind`` (E, 2) at
    ``decision`` (an int, one noise draw per decision): turned, scaled, plus white noise
    of ``noise_sigma`` m/s per axis."""
    c, s = errors.cos_turn, errors.sin_turn
    turned = jnp.stack([c * wind[:, 0] - s * wind[:, 1], s * wind[:, 0] + c * wind[:, 1]], -1)
    noise = noise_sigma * jax.random.normal(jax.random.fold_in(errors.noise_key, decision), wind.shape)
    return (errors.scale[:, None] * turned + noise).astype(wind.dtype)


def _true_obstacles(world, true_pose, pose) -> LA.Obstacles:
    """The simulator's obstacles carried into the frame the check plans in (``pose`` is the
    vehicle there, ``true_pose`` in the world): a rigid motion of every primitive."""
    turn = pose[2] - true_pose[2]
    c, s = jnp.cos(turn), jnp.sin(turn)
    rotation = jnp.stack([jnp.stack([c, -s]), jnp.stack([s, c])])
    place = lambda p: pose[:2] + (p - true_pose[:2]) @ rotation.T  # noqa: E731
    return LA.Obstacles(circle_center=place(world.circle_center), circle_radius=world.circle_radius,
                        circle_velocity=world.circle_velocity @ rotation.T, circle_valid=world.circle_valid,
                        seg_start=place(world.seg_start), seg_end=place(world.seg_end),
                        seg_velocity=world.seg_velocity @ rotation.T, seg_valid=world.seg_valid)


def _to_primitives(truth: LA.Obstacles, points):
    """Each point's (N, 2) signed distance to every circle's surface (N, C) (negative
    inside) and its distance to every segment (N, S), m; masks not applied."""
    to_circle = jnp.sqrt(jnp.sum((points[:, None] - truth.circle_center[None]) ** 2, -1)) - truth.circle_radius
    return to_circle, jax.vmap(lambda q: point_segment_distance(q, truth.seg_start, truth.seg_end))(points)


def _seen_only(truth: LA.Obstacles, points, valid) -> LA.Obstacles:
    """The true obstacles the scan's returns ``points`` (B, 2) hit, whole: a circle or a
    segment within ``SEEN_WITHIN_M`` of a return, and the segments joined to a hit one
    through one or two shared ends (the rest of its box or triangle)."""
    to_circle, to_segment = _to_primitives(truth, points)
    circle_hit = jnp.any(valid[:, None] & (jnp.abs(to_circle) <= SEEN_WITHIN_M), 0)
    seen = jnp.any(valid[:, None] & (to_segment <= SEEN_WITHIN_M), 0) & truth.seg_valid
    ends = jnp.stack([truth.seg_start, truth.seg_end], 1)  # (S, 2 ends, 2)
    gap = jnp.sqrt(jnp.sum((ends[:, None, :, None] - ends[None, :, None, :]) ** 2, -1))  # (S, S, 2, 2)
    joined = jnp.any(gap < 1e-4, (-1, -2)) & truth.seg_valid[:, None] & truth.seg_valid[None, :]
    for _ in range(2):
        seen = seen | jnp.any(joined & seen[None, :], 1)
    return truth._replace(circle_valid=truth.circle_valid & circle_hit, seg_valid=seen)


def _at_true_velocities(obstacles: LA.Obstacles, world, true_pose, pose) -> LA.Obstacles:
    """The perceived primitives each at the velocity of the true obstacle primitive nearest
    it (a circle's centre, a segment's midpoint): the tracker's shapes with its velocity
    error removed, a diagnostic."""
    truth = _true_obstacles(world, true_pose, pose)

    def velocity_near(points):  # (N, 2) -> (N, 2)
        to_circle, to_segment = _to_primitives(truth, points)
        to_circle = jnp.where(truth.circle_valid, to_circle, jnp.inf)
        to_segment = jnp.where(truth.seg_valid, to_segment, jnp.inf)
        circle, segment = jnp.argmin(to_circle, -1), jnp.argmin(to_segment, -1)
        use_circle = jnp.take_along_axis(to_circle, circle[:, None], -1)[:, 0] <= jnp.take_along_axis(
            to_segment, segment[:, None], -1)[:, 0]
        return jnp.where(use_circle[:, None], truth.circle_velocity[circle], truth.seg_velocity[segment])

    return obstacles._replace(circle_velocity=velocity_near(obstacles.circle_center),
                              seg_velocity=velocity_near(0.5 * (obstacles.seg_start + obstacles.seg_end)))

# EpisodeMetrics and, per episode, the decisions the check overrode and those it saw
# (gate open at the decision), and the index of the last of each (-1: none), which tells
# a collision that follows the check's choice from one long after it.
CheckedMetrics = NamedTuple("CheckedMetrics", [(f, object) for f in EpisodeMetrics._fields]
                            + [("check_overridden", object), ("check_consulted", object),
                               ("check_last_overridden", object), ("check_last_consulted", object),
                               ("check_forced", object), ("check_last_forced", object)])


def make_checked_evaluator(vec: VecEnv, episodes: int, check: CheckConfig):
    """``make_evaluator`` with the agent's greedy action checked at each decision
    (``lookahead.check_action`` against the obstacles ``tracking.track_step`` holds) ->
    the same ``run``, returning ``CheckedMetrics``. Needs an agent (weights not None)."""
    capacity = min(int(check.batch), episodes) if check.batch > 0 else max(1, -(-episodes // 4))
    if check.wind not in CHECK_WINDS:
        raise EvalError(f"CheckConfig.wind must be one of {', '.join(CHECK_WINDS)}, got {check.wind!r}")
    station_settings = (("wind_speed_error", check.wind_speed_error),
                        ("wind_direction_error_deg", check.wind_direction_error_deg),
                        ("wind_reading_noise", check.wind_reading_noise))
    for name, value in station_settings:
        if not (math.isfinite(float(value)) and float(value) >= 0):
            raise EvalError(f"CheckConfig.{name} must be a finite number >= 0, got {value!r}")
    if check.velocity not in VELOCITY_READINGS:
        raise EvalError(f"CheckConfig.velocity must be one of {', '.join(VELOCITY_READINGS)}, got {check.velocity!r}")
    if check.world not in CHECK_WORLDS:
        raise EvalError(f"CheckConfig.world must be one of {', '.join(CHECK_WORLDS)}, got {check.world!r}")
    if check.shape and check.shape not in LA.SHAPES:
        raise EvalError(f"CheckConfig.shape must be one of {', '.join(LA.SHAPES)} (or '' for the vehicle "
                        f"kind's), got {check.shape!r}")
    if not 0.0 <= float(check.scan_fov_deg) <= 360.0:
        raise EvalError(f"CheckConfig.scan_fov_deg must lie in (0, 360] (0: the vehicle kind's), "
                        f"got {check.scan_fov_deg}")
    if int(check.beams) < 0:
        raise EvalError(f"CheckConfig.beams must be >= 0 (0: one a degree of the scan), got {check.beams}")
    if int(check.batch) < 0:
        raise EvalError(f"CheckConfig.batch must be >= 0 (0: a quarter of the episodes), got {check.batch}")
    env = vec.env
    kind = env.kind
    horizon = check.horizon or LA.default_horizon(kind, env.agent_period_steps, CONTROL_DT_S)
    scale = LA.check_scale(kind)
    margin = scale.margin_m if check.margin_m < 0 else check.margin_m
    gap = check.cluster_gap_m or scale.cluster_gap_m
    max_radius = check.fit_max_radius_m or scale.fit_max_radius_m
    shape = check.shape or scale.shape
    closed = scale.closed if check.closed is None else bool(check.closed)
    match_chains = scale.match_chains if check.match_chains is None else bool(check.match_chains)
    trust_face_centres = (scale.trust_face_centres if check.trust_face_centres is None
                          else bool(check.trust_face_centres))
    measure_births = scale.measure_births if check.measure_births is None else bool(check.measure_births)
    scan_fov = math.radians(float(check.scan_fov_deg or scale.scan_fov_deg))
    beams = int(check.beams) or max(1, int(round(math.degrees(scan_fov))))
    wide_as_agent = abs(scan_fov - DEFAULT_FOV_RAD) < 1e-9  # the agent's own view: the params' leaf as it is
    check_params = LA.LookaheadParams(
        margin_m=margin, obstacles=check.obstacles, defer_when_tight=float(check.defer_when_tight),
        course_grace_ticks=scale.course_grace_ticks if check.course_grace_ticks < 0 else check.course_grace_ticks,
        closed_hold_ticks=scale.closed_hold_ticks if check.closed_hold_ticks < 0 else check.closed_hold_ticks)

    depth = max(int(check.memory), 1)

    def perceive(state, tracks, memory, params):
        # The LiDAR's whole scan, where the agent reads its front (Eq. 6); what lies out of
        # this view is what the memory stands for.
        lidar = params.vehicle.lidar
        if not wide_as_agent:
            lidar = lidar._replace(fov=jnp.asarray(scan_fov, jnp.float32))
        # The dead-reckoned frame the vehicle tracks in (free of GPS noise; its heading the compass's).
        position, heading = env._odometry(state.sim, state.nav_error)
        pose = jnp.concatenate([position, jnp.reshape(heading, (1,))])
        true_pose = state.sim.vehicle.pose
        ranges = scan(state.sim.world, true_pose[:2], true_pose[2], lidar, beams)
        bearing = pose[2] + beam_angles(beams, lidar.fov, jnp)
        points = pose[:2] + ranges[:, None] * jnp.stack([jnp.cos(bearing), jnp.sin(bearing)], -1)
        valid = ranges < lidar.max_range
        period_s = env.agent_period_steps * CONTROL_DT_S
        max_speed = 2.0 * params.vehicle.frontseat.cruise_speed
        tracks, return_velocity, clusters = track_step(tracks, points, valid, period_s, max_speed,
                                                       check.track_memory, check.max_fit_residual_m, jnp, gap,
                                                       max_radius, match_chains, trust_face_centres,
                                                       measure_births)
        obstacles = LA.perceived_world(points, valid, clusters, pose[:2], check.obstacles, jnp, shape)
        if check.world == "true_velocity":  # before the remembered returns, which stand still
            obstacles = _at_true_velocities(obstacles, state.sim.world, true_pose, pose)
        closed_world = obstacles
        if check.world in ("truth", "truth_seen", "truth_remembered"):
            obstacles = _true_obstacles(state.sim.world, true_pose, pose)
            if check.world == "truth_seen":
                obstacles = _seen_only(obstacles, points, valid)
            if check.world == "truth_remembered":  # what a perfect object memory would hold
                hit = _seen_only(obstacles, points, valid)
                since_circle = jnp.where(hit.circle_valid, 0, memory[3] + 1)
                since_seg = jnp.where(hit.seg_valid, 0, memory[4] + 1)
                memory = memory[:3] + (since_circle, since_seg)
                obstacles = obstacles._replace(circle_valid=obstacles.circle_valid & (since_circle < depth),
                                               seg_valid=obstacles.seg_valid & (since_seg < depth))
            closed_world = obstacles
        elif check.memory:
            # With the gate closed what left the view moves on: its returns coast at their
            # tracks' velocities (static, they cost the plans of an open gate, README).
            age = period_s * jnp.arange(1, memory[0].shape[0] + 1, dtype=points.dtype)[:, None]
            closed_world = LA.with_remembered(obstacles, memory[0], memory[1], pose, lidar.fov,
                                              LA.CLOSED_REMEMBERED, jnp, memory[2], age, per_beam=True)
            obstacles = LA.with_remembered(obstacles, memory[0], memory[1], pose, lidar.fov, check.remembered, jnp)
            memory = LA.remember(memory[0], memory[1], points, valid, jnp, memory[2], return_velocity) + memory[3:]
        return tracks, memory, obstacles, closed_world, pose

    def checked_action(state, obstacles, pose, ground, drift, proposal, params):
        start, objective = check_start(state, pose, ground, drift, params)
        return LA.check_action(kind, params.vehicle, check_params, start, obstacles, proposal, objective, horizon,
                               env.agent_period_steps, CONTROL_DT_S, jnp)

    def closed_action(state, obstacles, pose, ground, drift, proposal, params):
        start, objective = check_start(state, pose, ground, drift, params)
        return LA.check_closed(kind, params.vehicle, check_params, start, obstacles, objective, horizon,
                               env.agent_period_steps, CONTROL_DT_S, jnp)

    def course_gap(state, obstacles, pose, ground, drift, params):
        start, _ = check_start(state, pose, ground, drift, params)
        return LA.mission_course(kind, params.vehicle, start, obstacles, horizon, env.agent_period_steps,
                                 CONTROL_DT_S, jnp, check_params.course_grace_ticks)[0]

    def check_start(state, pose, ground, drift, params):
        """(lookahead.Start, objective (2,)) of one episode, in the tracker's frame."""
        vehicle = state.sim.vehicle
        speed, current = vehicle.velocity[0], jnp.zeros(2, pose.dtype)
        sway = jnp.zeros_like(speed)
        if kind == VESSEL and check.velocity == "truth":
            speed, sway, current = vehicle.velocity[0], vehicle.velocity[1], state.env.current
        elif kind == VESSEL:  # as the vehicle reads its GPS's velocity over ground
            speed, sway, current = LA.read_velocity(check.velocity, ground, pose[2], drift, jnp)
        auto = state.sim.autonomy
        # The mission's points as the tracker's frame sees them (the autonomy steers by its estimate).
        to_odometry = pose[:2] - env.estimated_pose(state)[:2]
        leg_start, leg_end = active_leg(state.path, auto.guidance.leg, jnp)
        limits = params.vehicle.autonomy
        start = LA.Start(pose=pose, velocity=jnp.stack([speed, sway, vehicle.velocity[2]]),
                         frontseat=auto.frontseat, current=current, leg_start=leg_start + to_odometry,
                         leg_end=leg_end + to_odometry, y_int=auto.guidance.y_int,
                         release_ticks=jnp.where(auto.closing, limits.closing_release_ticks, limits.release_ticks),
                         wind=state.env.wind if kind == VESSEL and check.wind != "none" else None)
        objective = objective_waypoint(state.path, state.sim.autonomy.guidance, jnp) + to_odometry
        return start, objective

    def checked_where(checked, consulted, state, obstacles, pose, ground, drift, proposal, params):
        """(action, overridden) (E,): ``checked`` (``checked_action`` or ``closed_action``)
        run on the ``consulted`` episodes only, ``capacity`` at a time (the gate is open in
        a few of them at any decision, and the check's plans cost far more than a step);
        the others keep their proposal."""
        order = jnp.argsort(~consulted, stable=True)  # the consulted first
        passes = (jnp.sum(consulted) + capacity - 1) // capacity

        def one_pass(i, carry):
            action, overridden = carry
            # The last pass may start early and redo some: the same inputs give the same outputs.
            rows = jax.lax.dynamic_slice(order, (jnp.minimum(i * capacity, episodes - capacity),), (capacity,))
            pick = lambda tree: jax.tree.map(lambda a: a[rows], tree)  # noqa: E731
            taken, replaced = jax.vmap(checked, (0, 0, 0, 0, 0, 0, None))(
                pick(state), pick(obstacles), pose[rows], ground[rows], drift[rows], proposal[rows], params)
            return action.at[rows].set(taken), overridden.at[rows].set(replaced)

        return jax.lax.fori_loop(0, passes, one_pass, (proposal, jnp.zeros(episodes, bool)))

    def run(weights, key, params, layout, max_decisions, batched):
        obs, state, k_loop = _reset_episodes(env, episodes, key, params, layout, batched)
        step = vec.batch_step_env
        tracks = jax.vmap(lambda _: empty_tracks(beams, jnp, jnp.float32))(jnp.arange(episodes))
        never = jnp.iinfo(jnp.int32).max // 2  # decisions since a true primitive was hit (``truth_remembered``)
        memory = (jnp.zeros((episodes, depth, beams, 2), jnp.float32),
                  jnp.zeros((episodes, depth, beams), bool), jnp.zeros((episodes, depth, beams, 2),
                                                                           jnp.float32),
                  jnp.full(state.sim.world.circle_valid.shape, never, jnp.int32),
                  jnp.full(state.sim.world.seg_valid.shape, never, jnp.int32))
        counts = jnp.zeros((3, episodes), jnp.int32)
        station = None
        if kind == VESSEL and check.wind == "station":
            # Its own keys, so the episodes' other draws stay those of the truth's run.
            k_loop, k_station = jax.random.split(k_loop)
            station = station_errors(k_station, episodes, check)

        def cond(carry):
            return (~jnp.all(carry[2])) & (carry[3] < max_decisions)

        def body(carry):
            obs, state, done, t, key, tracks, memory, (drift, drift_cov), counts, last = carry
            key, k = jax.random.split(key)
            tracks, memory, obstacles, closed_world, pose = jax.vmap(perceive, (0, 0, 0, None))(state, tracks, memory,
                                                                                               params)
            proposal = jnp.argmax(q_values(weights, obs, jnp), axis=-1).astype(jnp.int32)
            consulted = jax.vmap(lambda r: gate_open(params.vehicle.autonomy, r))(state.ranges) & ~done
            # The velocity over ground a GPS reports, read once a decision for the drift and the check.
            ground = jax.vmap(ground_velocity)(state.sim.vehicle, state.env.current)
            # What the check reads of the episodes (the steps below run the true ``state``).
            seen = state
            if station is not None:
                seen = state.replace(env=state.env._replace(
                    wind=station_wind(station, state.env.wind, t, check.wind_reading_noise)))
            if kind == VESSEL and check.velocity in LA.ESTIMATED_DRIFT:
                leeway = None
                if check.wind != "none":
                    leeway = jax.vmap(LA.steady_leeway, (None, 0, 0, 0))(params.vehicle.dynamics, seen.env.wind,
                                                                          ground, pose[:, 2])
                drift, drift_cov = jax.vmap(functools.partial(LA.update_drift, check.velocity),
                                            (0, 0, 0, 0, None, None, 0))(
                    drift, drift_cov, ground, pose[:, 2], env.agent_period_steps * CONTROL_DT_S, jnp, leeway)
            action, overridden = checked_where(checked_action, consulted, seen, obstacles, pose, ground, drift,
                                               proposal, params)
            action = jnp.where(consulted, action, proposal)
            forced = jnp.zeros(episodes, bool)
            if closed:  # the path follower's course first, the plans only where it collides
                auto, limits = state.sim.autonomy, params.vehicle.autonomy
                # A tick that keeps the last waypoint (the release) is left to it.
                holding = auto.has_temp & (auto.closed_ticks + 1.0 <= jnp.where(
                    auto.closing, limits.closing_release_ticks, limits.release_ticks))
                idle = ~consulted & ~done & ~holding
                gap = jax.vmap(course_gap, (0, 0, 0, 0, 0, None))(seen, closed_world, pose, ground, drift, params)
                flagged = idle & (gap < check_params.margin_m)
                opened, forced = checked_where(closed_action, flagged, seen, closed_world, pose, ground, drift,
                                               proposal, params)
                forced = flagged & forced
                action = jnp.where(forced, opened, action)
            events = jnp.stack([consulted & overridden, consulted, forced])
            counts = counts + events.astype(jnp.int32)
            last = jnp.where(events, t, last)
            new_obs, new_state, _, terminated, truncated, _ = step(jax.random.split(k, episodes), state, action,
                                                                  params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            state = jax.tree.map(keep, state, new_state)
            obs = keep(obs, new_obs)
            return (obs, state, done | terminated | truncated, t + 1, key, tracks, memory, (drift, drift_cov), counts,
                    last)

        # The water's motion the vessels' check assumes, and (``"current"``) its filter's covariance.
        drift0, cov0 = LA.current_prior(jnp, jnp.float32)
        init = (obs, state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop, tracks, memory,
                (jnp.broadcast_to(drift0, (episodes, 2)), jnp.broadcast_to(cov0, (episodes, 2, 2))), counts,
                counts - 1)
        _, state, _, _, _, _, _, _, counts, last = jax.lax.while_loop(cond, body, init)
        return CheckedMetrics(*state.metrics, counts[0], counts[1], last[0], last[1], counts[2], last[2])

    return jax.jit(run, static_argnames="batched")


def outcomes(metrics) -> np.ndarray:
    """Per-episode outcome (N,) of str: 'collision', 'success' (mission completed without
    one) or 'timeout' (neither, within the time limit)."""
    collided = np.asarray(metrics.collided)
    completed = np.asarray(metrics.completed)
    return np.where(collided, "collision", np.where(completed, "success", "timeout"))


def summarize(metrics, dt: float) -> dict:
    m = {k: np.asarray(v) for k, v in metrics._asdict().items()}
    episodes = int(m["length"].shape[0])
    steps = max(int(m["length"].sum()), 1)
    active = int(m["active_steps"].sum())
    outcome = outcomes(metrics)
    successes, collisions = int((outcome == "success").sum()), int(m["collided"].sum())
    return {
        "episodes": episodes,
        "success": successes / episodes,
        "success_ci95": wilson_interval(successes, episodes),
        "collisions": collisions,
        "collision_rate": collisions / episodes,
        "collision_ci95": wilson_interval(collisions, episodes),
        "timeout_rate": float((outcome == "timeout").mean()),
        "waypoints_reached": float(m["waypoints"].mean()),
        "mission_completed": float(m["completed"].mean()),
        "mean_xte_m": float(m["xte_sum"].sum() / steps),
        "mean_xte_active_m": float(m["xte_active_sum"].sum() / active) if active else 0.0,
        "max_xte_m": float(m["xte_max"].max()),
        "sim_time_s": float(m["length"].mean() * dt),
        "distance_m": float(m["distance"].mean()),
        "active_fraction": float(active / steps),
        "mean_return": float(m["ret"].mean()),
        **({"check_overridden_share": float(m["check_overridden"].sum() / max(int(m["check_consulted"].sum()), 1)),
            "check_consulted": int(m["check_consulted"].sum()),
            "check_forced": int(m["check_forced"].sum())} if "check_consulted" in m else {}),
    }


def episode_records(metrics, dt: float, **fields) -> list:
    """One dict per episode: ``fields`` (scenario, seed...), episode index, outcome,
    mean and max |XTE| (m), waypoints reached, simulated time (s), distance (m)."""
    m = {k: np.asarray(v) for k, v in metrics._asdict().items()}
    outcome = outcomes(metrics)
    return [dict(fields, episode=i, outcome=str(outcome[i]),
                 mean_xte_m=float(m["xte_sum"][i] / max(int(m["length"][i]), 1)),
                 max_xte_m=float(m["xte_max"][i]), waypoints_reached=int(m["waypoints"][i]),
                 time_s=float(m["length"][i] * dt), distance_m=float(m["distance"][i]))
            for i in range(outcome.shape[0])]


# A procedural episode's default limit (300 s), also the shortest validation episode.
PROCEDURAL_STEPS = 3000


class ProceduralBatch(NamedTuple):
    """``Evaluator.procedural_batch``: env, its compiled ``make_evaluator`` run, EnvParams,
    the decision limit, the episodes' key and their layouts (None: drawn in the program)."""

    env: NavEnv
    run: object
    params: object
    decisions: int
    key: jax.Array
    layout: object


class Evaluator:
    """Compiled evaluators of one vehicle and episode count, one per padded size
    (``size_bucket``); reuse it across scenarios and policies."""

    def __init__(self, vehicle: str, episodes: int = 4, num_beams: int = AGENT_BEAMS, agent_period_steps: int = 5,
                 agent_always: bool = False, scan_memory: int | None = None,
                 fix_time_constant: float | None = None, check: CheckConfig | None = None):
        """agent_always: the agent commands at every decision (as in training with
        ``ask_always``) instead of only while the gate is open; scan_memory: agent ticks
        of returns the scan keeps (``NavEnv(scan_memory=K)``; None: the preset's);
        fix_time_constant: the GPS and compass filter's, s (``AutonomyParams``; None: the
        preset's, 0: off); check: the agent's actions checked by ``lookahead`` (None: as
        the agent chooses them)."""
        self.check = check
        self.scan_memory = None if scan_memory is None else int(scan_memory)
        self.fix_time_constant = None if fix_time_constant is None else float(fix_time_constant)
        self.vehicle = vehicle
        self.agent_always = bool(agent_always)
        self.episodes = int(episodes)
        self.num_beams, self.agent_period_steps = int(num_beams), int(agent_period_steps)
        self._sized = {}
        self.env, self._run = self._for_sizes(BASE_SIZES)

    def _for_sizes(self, sizes, weights=None, sensor_model=False):
        """-> (env, run) padded to ``sizes`` (circles, segments, waypoints), observing as
        ``weights`` read (the scan history their input width implies), with or without the
        boat's sensor model, built once."""
        history = 0 if weights is None else history_for_width(input_width(weights), self.num_beams)
        checked = self.check is not None and weights is not None
        key = (sizes, history, bool(sensor_model), checked)
        if key not in self._sized:
            circles, segments, waypoints = sizes
            env = NavEnv(self.vehicle, num_beams=self.num_beams, agent_period_steps=self.agent_period_steps,
                         builtins=[], max_circles=circles, max_segments=segments, max_waypoints=waypoints,
                         scan_history=history, sensor_model=sensor_model, scan_memory=self.scan_memory)
            vec = VecEnv(env, broadphase_min_envs=BROADPHASE_MIN_EPISODES)
            self._sized[key] = (env, make_checked_evaluator(vec, self.episodes, self.check) if checked
                                else make_evaluator(vec, self.episodes))
        return self._sized[key]

    def sizes_for(self, scenario, at_least=BASE_SIZES) -> tuple:
        """The padded sizes ``rollout`` uses for ``scenario``: its bucket, raised to ``at_least``."""
        return tuple(max(a, b) for a, b in zip(size_bucket(scenario), at_least))

    def _params(self, env, weights, max_steps: int, lidar_noise=(0.0, 0.0), sensors=None, **overrides):
        """-> (EnvParams for episodes of ``max_steps`` control steps, their decision count).
        sensors: a scenario's ``Sensors`` for the sensor model's numbers (mount, GPS,
        compass, IMU, water rejection); None keeps the preset's and no pose noise."""
        vehicle = env.preset.params
        autonomy = vehicle.autonomy
        if self.fix_time_constant is not None:
            autonomy = autonomy._replace(fix_time_constant=self.fix_time_constant)
        if weights is None:
            # No agent: the gate can never open.
            autonomy = autonomy._replace(safety_threshold=-1.0)
        lidar_params = vehicle.lidar._replace(noise_std=float(lidar_noise[0]), dropout_prob=float(lidar_noise[1]))
        if sensors is not None:
            if sensors.lidar_height_m is not None:
                lidar_params = lidar_params._replace(mount_height=float(sensors.lidar_height_m))
            lidar_params = lidar_params._replace(tilt=math.radians(sensors.lidar_tilt_deg))
            # The rejection window allows for the IMU the scenario gives (at least the preset's).
            autonomy = autonomy._replace(
                water_rejection=float(sensors.water_rejection),
                attitude_std=max(float(autonomy.attitude_std), math.radians(sensors.imu_noise_std_deg)))
            overrides = dict(overrides, gps_noise_std=float(sensors.gps_noise_std_m),
                             compass_noise_std=math.radians(sensors.compass_noise_std_deg),
                             imu_noise_std=math.radians(sensors.imu_noise_std_deg))
        params = env.make_params(ask_always=float(self.agent_always and weights is not None),
                                    max_control_steps=max_steps,
                                    vehicle=vehicle._replace(autonomy=autonomy, lidar=lidar_params), **overrides)
        return params, -(-max_steps // env.agent_period_steps)

    def rollout(self, weights, scenario, seed: int = 0, nominal: bool = False, disturbances=None,
                sizes=BASE_SIZES):
        """Run ``episodes`` episodes of ``scenario`` -> host EpisodeMetrics (arrays (N,)).

        Randomised (the default): episode i draws its start, obstacles, wind, current
        (``disturbances``, else the scenario's block, else ``disturb.DEFAULT_DISTURBANCES``
        of its domain) and the scenario's sensor noise from its own key. ``nominal``:
        no random draw at all, every episode the scenario as written, noise-free.
        sizes: the smallest padding to use (a suite pads every scenario alike, so that
        one compiled program serves them all).
        """
        sensors = scenario.sensors
        sensor_model = uses_sensor_model(scenario)
        env, run = self._for_sizes(self.sizes_for(scenario, sizes), weights, sensor_model)
        noise = (0.0, 0.0) if nominal else (sensors.lidar_noise_std_m, sensors.lidar_dropout)
        # Nominal: the mount, sea state and rejection as written, every noise off.
        model = None
        if sensor_model:
            model = sensors if not nominal else dataclasses.replace(
                sensors, gps_noise_std_m=0.0, compass_noise_std_deg=0.0, imu_noise_std_deg=0.0)
        params, decisions = self._params(env, weights, int(math.ceil(scenario.time_limit_s / CONTROL_DT_S)), noise,
                                         model)
        try:
            layout = env.scenario_arrays(scenario)
        except ValueError as err:
            raise EvalError(f"scenario {scenario.name!r} does not fit the evaluator: {err}") from None
        w = _device_weights(weights)
        key = jax.random.key(seed)
        if not nominal:
            world, path, env_arrays, position, heading = layout
            jitter = jax.tree.map(jnp.asarray, disturbance_params(scenario, env.max_segments, disturbances))
            keys = jax.random.split(jax.random.fold_in(key, DISTURBANCE_STREAM), self.episodes)
            world, env_arrays, position, heading = _perturb_batch()(keys, jitter, world, env_arrays, position, heading)
            path = jax.tree.map(lambda x: jnp.broadcast_to(x, (self.episodes,) + x.shape), path)
            layout = (world, path, env_arrays, position, heading)
        return jax.device_get(run(w, key, params, layout, jnp.int32(decisions), batched=not nominal))

    def evaluate(self, weights, scenario, seed: int = 0, nominal: bool = False, disturbances=None) -> dict:
        """``rollout`` summarised: DESIGN.md's keys, rates with Wilson 95 % intervals."""
        return self.result(scenario, self.rollout(weights, scenario, seed, nominal, disturbances), seed, nominal)

    def result(self, scenario, metrics, seed: int, nominal: bool) -> dict:
        """One scenario's result row: its name, the vehicle, seed, nominal and ``summarize``'s keys."""
        return {"scenario": scenario.name, "vehicle": self.env.preset.name, "nominal": bool(nominal), "seed": seed,
                **summarize(metrics, CONTROL_DT_S)}

    def procedural_batch(self, weights, seed: int = 0, max_control_steps: int = PROCEDURAL_STEPS,
                         lidar_noise=(0.0, 0.0), sizes=None, **overrides) -> "ProceduralBatch":
        """The episodes ``rollout_procedural`` runs, for callers that drive them with another
        policy (``benchmarks/encounter_oracle.py``, ``benchmarks/collision_anatomy.py``):
        the same env, params, key and layouts. ``weights`` {} arms the gate as an agent
        does, without a network (the observation then has no scan history)."""
        env, run = self._for_sizes(BASE_SIZES if sizes is None else tuple(sizes), weights or None)
        params, decisions = self._params(env, weights, int(max_control_steps), lidar_noise,
                                         generator_prob=1.0, **overrides)
        key = jax.random.key(seed)
        layout = None
        if sizes is not None:
            keys = jax.random.split(jax.random.fold_in(key, PROCEDURAL_STREAM), self.episodes)
            layout = _layout_batch(env)(keys, params)
        return ProceduralBatch(env, run, params, decisions, key, layout)

    def rollout_procedural(self, weights, seed: int = 0, max_control_steps: int = PROCEDURAL_STEPS,
                           lidar_noise=(0.0, 0.0),
                           sizes=None, **overrides):
        """``episodes`` procedural layouts (``generator``), each drawn from its episode's key
        -> host EpisodeMetrics. overrides: EnvParams fields (generator, max_wind, ...).

        sizes None: layouts drawn inside the evaluator's program (model selection);
        otherwise drawn apart, from their own key stream (``PROCEDURAL_STREAM``), and run
        by the program padded to ``sizes`` that scenarios share.
        """
        batch = self.procedural_batch(weights, seed, max_control_steps, lidar_noise, sizes, **overrides)
        return jax.device_get(batch.run(_device_weights(weights), batch.key, batch.params, batch.layout,
                                        jnp.int32(batch.decisions), batched=batch.layout is not None))

    def validation_steps(self, generator=None) -> int:
        """Control steps a validation episode may last: 3,000 (300 s), or twice the time the
        generator's longest loop takes at the vehicle's cruise speed where that is longer.
        A vessel's 45-80 m course is up to 453 m: 603 s for the WAM-V, 755 s for the BREAM
        at 1.2 m/s. At 300 s a BREAM run validated 0.0 at every chunk, and model selection
        kept its first, barely trained checkpoint."""
        generator = self.env.default_params.generator if generator is None else generator
        length = G.max_mission_length(generator, self.env.num_legs)
        cruise = float(self.env.preset.params.frontseat.cruise_speed)
        return max(PROCEDURAL_STEPS, math.ceil(2.0 * length / cruise / CONTROL_DT_S))

    def validate(self, weights, seed: int = 0, max_control_steps: int | None = None, generator=None) -> dict:
        """Success rate and mean |XTE| (m, every control step) over ``episodes`` procedural
        layouts (never the built-ins; ``generator``: training's GeneratorParams, default the
        vehicle's): the trainer's model selection, kept apart from the built-in missions it
        reports on. ``max_control_steps`` None: ``validation_steps``."""
        if max_control_steps is None:
            max_control_steps = self.validation_steps(generator)
        extra = {} if generator is None else {"generator": generator}
        metrics = self.rollout_procedural(weights, seed, max_control_steps, max_wind=0.0, max_current=0.0, **extra)
        result = summarize(metrics, CONTROL_DT_S)
        return {"success": result["success"], "mean_xte_m": result["mean_xte_m"]}


def uses_sensor_model(scenario) -> bool:
    """The scenario asks for the boat's sensors (waves, a mount, GPS or compass noise) or
    has an obstacle of finite height (only the wave-pitched scan can pass over it)."""
    return scenario.sensors.sea_state or any(o.height_m is not None for o in scenario.obstacles)


def _device_weights(weights):
    """Flat Q-network weights as device arrays (None: no agent)."""
    return None if weights is None else {k: jnp.asarray(v) for k, v in weights.items()}


@functools.cache
def shared_evaluator(vehicle: str, episodes: int, num_beams: int = AGENT_BEAMS, agent_period_steps: int = 5,
                     agent_always: bool = False, scan_memory: int | None = None,
                     fix_time_constant: float | None = None, check: CheckConfig | None = None) -> Evaluator:
    """One ``Evaluator`` per configuration in this process, so that every caller (CLI,
    suite, trainer, tests) reuses its compiled programs."""
    return Evaluator(vehicle, episodes, num_beams, agent_period_steps, agent_always, scan_memory, fix_time_constant,
                     check)


# Key streams of the evaluation's disturbance and procedural-layout draws, apart from the
# episodes' own keys (which the nominal run and model selection use as before), and
# from training (keys split from the seed's) and model selection (seed + 12345).
DISTURBANCE_STREAM = 0xD157
PROCEDURAL_STREAM = 0x5017E


@functools.cache
def _layout_batch(env):
    """Jitted vmapped ``env.random_layout`` over episode keys, one per env."""
    return jax.jit(jax.vmap(env.random_layout, (0, None)))


@functools.cache
def _perturb_batch():
    """The jitted per-episode draw (vmapped ``disturb.perturb_layout``), compiled once."""
    return jax.jit(jax.vmap(perturb_layout, (0, None, None, None, None, None)))


def evaluate_builtins(weights, vehicle: str, names, episodes: int = 4, seed: int = 0, evaluator=None) -> list:
    evaluator = evaluator or shared_evaluator(vehicle, episodes)
    return [evaluator.evaluate(weights, load_scenario("builtin:" + n), seed) for n in names]
