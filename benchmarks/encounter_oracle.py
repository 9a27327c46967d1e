"""Are the suite's moving-obstacle encounters avoidable within the agent's action set?

An oracle replaces the Q-network: at each decision where the agent is consulted (the
gate open, Algorithm 1 unchanged), it simulates every candidate plan with the true
simulator (``NavEnv.step_env``: the same LiDAR, guidance, PID and dynamics, the obstacles'
true velocities) over ``--horizon`` decisions and takes the first action of the best one.
A plan is one of the five actions held for 1, 2 or all ``horizon`` decisions, then
straight (S). Score: a plan that collides loses (earlier is worse); among the rest, the
larger clearance (capped at ``--safe-clearance`` m) wins, then progress to the objective.

It sees what no agent sees (the future, exactly), so its collision rate is a lower bound
of what this action set and gate allow on the same episodes (same layouts and keys as
``jaxnav.evaluate --suite robustness``): what is left over is the encounters' own
unavoidability, the rest is the agent's to learn.

``--world`` swaps what the plans are simulated against (the vehicle's stack stays the
true one): the true world frozen or cut to the LiDAR's range, or worlds perceived from
the scans (below), to measure what a model-predictive check on a vehicle would need.
``--agent POLICY`` makes the search that check: the policy's greedy action stands unless
every plan starting with it collides (or, with ``--check-margin``, comes nearer than that).

    python -m benchmarks.encounter_oracle --conditions agv:crossing,agv:head_on --episodes 1000 --json OUT
    python -m benchmarks.encounter_oracle --conditions agv:crossing --episodes 200 --horizon 10 --world perceived
    python -m benchmarks.encounter_oracle --conditions agv:crossing --episodes 200 --horizon 10 \
        --world perceived-tracked --filtered 12 --shapes --beams 120 --agent P.npz --check-margin 0.2
"""

from __future__ import annotations

import argparse
import json
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import CONTROL_DT_S
from jaxnav import suite as S
from jaxnav.autonomy import gate_open, objective_waypoint
from jaxnav.evaluator import shared_evaluator, summarize
from jaxnav.lidar import beam_angles, scan
from jaxnav.lookahead import plans as lookahead_plans
from jaxnav.policy_file import agent_period_steps, load_policy
from jaxnav.qnet import q_values
from jaxnav.vehicles import VESSEL
from jaxnav.tracking import cluster_circles, cluster_faces, empty_tracks, scan_clusters, track_step
from jaxnav.world import TALL, World, footprint_clearance, point_segment_distance

# What the plans are simulated against (``--world``): ``true``; ``frozen`` (every obstacle
# still where it is); ``in-range`` (less what lies beyond the LiDAR's range at the decision:
# whole shapes, true velocities); ``seen`` (only the primitives the decision's scan hit,
# whole, true velocities); ``seen-clipped`` (the same with each face cut to the stretch
# its returns span); or the decision's own returns, each a small disc: still
# (``perceived-still``), at the velocity to its nearest return of the previous decision
# (``perceived``), at its cluster's centroid velocity (``perceived-tracked``), or at the true
# velocity of the obstacle it lies on (``perceived-true-velocity``: what is seen, perfectly
# tracked). The perceived worlds are what a model-predictive check on a vehicle could use.
WORLDS = ("true", "frozen", "in-range", "seen", "seen-clipped", "perceived", "perceived-still", "perceived-tracked",
          "perceived-true-velocity")
POINT_RADIUS_M = 0.05  # a return's disc: beams 5 deg apart leave gaps no footprint passes


class Perception(NamedTuple):
    """What the plans are simulated against (``--world`` and its options; ``main``'s help)."""

    world: str = "true"
    max_speed: float = 0.5
    depth: float = 0.0
    memory: int = 1
    connect: float = 0.0
    baseline: int = 1
    beams: int = 0
    inflate: bool = False
    fit: bool = False
    edges: bool = False
    filtered: int = 0
    shapes: bool = False
    fit_residual: float | None = None
    hulls: bool = False
    faces: bool = False


def scan_points(env, params, state, beams: int = 0):
    """The decision's returns as ENU points (B, 2) from the pose the autonomy sees, and
    their validity (B,) (a return nearer than the LiDAR's range). ``beams`` > 0: a finer
    noise-free scan of that many beams over the same field of view instead of the agent's
    (a real LiDAR has about 120 beams there, the agent 24)."""
    lidar_params = params.vehicle.lidar
    pose = env.estimated_pose(state)
    ranges = state.ranges
    if beams:
        true_pose = state.sim.vehicle.pose
        ranges = scan(state.sim.world, true_pose[:2], true_pose[2], lidar_params, beams)
    bearing = pose[2] + beam_angles(ranges.shape[-1], lidar_params.fov, jnp)
    points = pose[:2] + ranges[:, None] * jnp.stack([jnp.cos(bearing), jnp.sin(bearing)], -1)
    return points, ranges < lidar_params.max_range


def within_range(world: World, position, max_range):
    """The world less the primitives wholly beyond ``max_range`` m of ``position`` (2,)."""
    to_circle = jnp.linalg.norm(world.circle_center - position, axis=-1) - world.circle_radius
    to_segment = point_segment_distance(position, world.seg_start, world.seg_end)
    return world._replace(circle_valid=world.circle_valid & (to_circle <= max_range),
                          seg_valid=world.seg_valid & (to_segment <= max_range))


def cluster_centres(points, valid):
    """``jaxnav.tracking.cluster_circles`` less the radii: (cluster id, centre, present, edge)."""
    cluster, centre, present, edge, _, _ = cluster_circles(points, valid)
    return cluster, centre, present, edge


def tracked_velocity(points, valid, previous, previous_valid, period_s: float, max_speed: float,
                     fit: bool = False, edges: bool = False):
    """(B, 2) m/s: each return at its cluster's velocity, the centroid's displacement to the
    nearest previous centroid within ``max_speed * period_s``; still where none is, or where
    either cluster touches the field of view's edge. ``fit``: the clusters' fitted centres
    (``cluster_centres``) instead of their centroids; ``edges``: clusters at the field of
    view's edge tracked too."""
    clusters = cluster_centres if fit else scan_clusters
    cluster, centroid, present, edge = clusters(points, valid)
    _, old_centroid, old_present, old_edge = clusters(previous, previous_valid)
    gap = centroid[:, None, :] - old_centroid[None, :, :]
    distance = jnp.where(old_present[None, :], jnp.linalg.norm(gap, axis=-1), jnp.inf)
    nearest = jnp.argmin(distance, axis=1)
    matched = present & (jnp.min(distance, axis=1) <= max_speed * period_s)
    if not edges:
        matched = matched & ~edge & ~old_edge[nearest]
    velocity = jnp.where(matched[:, None], gap[jnp.arange(points.shape[0]), nearest] / period_s, 0.0)
    return velocity[cluster]


def _primitive_under(world: World, points):
    """For each point (B, 2): whether the primitive nearest it (the one it lies on) is a
    circle (B,), and the nearest circle's and segment's indices (B,), (B,)."""
    to_circle = jnp.abs(jnp.linalg.norm(points[:, None, :] - world.circle_center[None], axis=-1)
                        - world.circle_radius[None])
    to_circle = jnp.where(world.circle_valid[None], to_circle, jnp.inf)
    to_segment = jax.vmap(lambda p: point_segment_distance(p, world.seg_start, world.seg_end))(points)
    to_segment = jnp.where(world.seg_valid[None], to_segment, jnp.inf)
    on_circle = jnp.min(to_circle, axis=1) <= jnp.min(to_segment, axis=1)
    return on_circle, jnp.argmin(to_circle, axis=1), jnp.argmin(to_segment, axis=1)


def true_velocity(world: World, points):
    """(B, 2) m/s: the velocity of the primitive nearest each point (the one it lies on)."""
    on_circle, circle, segment = _primitive_under(world, points)
    return jnp.where(on_circle[:, None], world.circle_velocity[circle], world.seg_velocity[segment])


def seen_primitives(world: World, points, valid, under=None):
    """The world less every primitive no return (``points`` (B, 2), ``valid`` (B,)) lies on:
    whole shapes, true velocities, of exactly what the scan saw. ``under``: the points'
    ``_primitive_under``, where the caller has it."""
    on_circle, circle, segment = _primitive_under(world, points) if under is None else under
    circles = jnp.zeros(world.circle_valid.shape, bool).at[circle].max(valid & on_circle)
    segments = jnp.zeros(world.seg_valid.shape, bool).at[segment].max(valid & ~on_circle)
    return world._replace(circle_valid=world.circle_valid & circles, seg_valid=world.seg_valid & segments)


def seen_clipped(world: World, points, valid):
    """``seen_primitives`` with every segment cut to the stretch its returns span (the
    projections of its returns onto it): a face only as far as the scan saw it, whole
    circles. What the returns' chain lacks against the whole face is its ends."""
    under = _primitive_under(world, points)
    seen = seen_primitives(world, points, valid, under)
    on_circle, _, segment = under
    on_segment = valid & ~on_circle
    direction = world.seg_end - world.seg_start
    length2 = jnp.maximum(jnp.sum(direction * direction, axis=-1), 1e-12)
    t = jnp.sum((points - world.seg_start[segment]) * direction[segment], axis=-1) / length2[segment]
    slots = world.seg_valid.shape[0]
    lo = jax.ops.segment_min(jnp.where(on_segment, t, jnp.inf), segment, slots)
    hi = jax.ops.segment_max(jnp.where(on_segment, t, -jnp.inf), segment, slots)
    lo, hi = jnp.clip(jnp.where(jnp.isfinite(lo), lo, 0.0), 0.0, 1.0), jnp.clip(jnp.where(jnp.isfinite(hi), hi, 1.0),
                                                                                  0.0, 1.0)
    return seen._replace(seg_start=world.seg_start + lo[:, None] * direction,
                         seg_end=world.seg_start + hi[:, None] * direction)


def nearest_return_velocity(points, valid, previous, previous_valid, period_s: float, max_speed: float):
    """(B, 2) m/s: each return at the velocity from its nearest return of the previous
    decision, if one lies within ``max_speed * period_s``; still otherwise."""
    gap = points[:, None, :] - previous[None, :, :]
    distance = jnp.where(previous_valid[None, :], jnp.linalg.norm(gap, axis=-1), jnp.inf)
    nearest = jnp.argmin(distance, axis=1)
    matched = jnp.min(distance, axis=1) <= max_speed * period_s
    return jnp.where(matched[:, None], gap[jnp.arange(points.shape[0]), nearest] / period_s, 0.0)


def perceived_world(points, valid, velocity, origin, depth: float = 0.0, connect: float = 0.0, beams: int = 0,
                    spread: float = 0.0):
    """Discs at the returns (N, 2), moving at ``velocity`` (N, 2) m/s. ``depth`` > 0: each
    return also a segment that long behind it along its beam (from ``origin`` (2,)), moving
    with it: the body the scan cannot see behind an obstacle's near face. ``connect`` > 0:
    neighbouring returns of the first ``beams`` (the current scan) nearer each other than
    that also joined by a segment, moving at their mean velocity (the surface between the
    beams, which the plans' own simulated scans must hit). ``spread`` > 0 (rad): each disc
    grows by its range times half that angle, the width an obstacle can hide between two
    beams ``spread`` apart."""
    count = points.shape[0]
    velocity = velocity.astype(points.dtype)
    if depth > 0.0:
        ray = points - origin
        behind = points + depth * ray / jnp.maximum(jnp.linalg.norm(ray, axis=-1, keepdims=True), 1e-6)
        segments = dict(seg_start=points, seg_end=behind, seg_valid=valid, seg_velocity=velocity,
                        seg_height=jnp.full((count,), TALL, points.dtype))
    else:
        segments = dict(seg_start=jnp.zeros((1, 2), points.dtype), seg_end=jnp.zeros((1, 2), points.dtype),
                        seg_valid=jnp.zeros((1,), bool), seg_velocity=jnp.zeros((1, 2), points.dtype),
                        seg_height=jnp.full((1,), TALL, points.dtype))
    if connect > 0.0:
        a, b = points[:beams - 1], points[1:beams]
        joined = valid[:beams - 1] & valid[1:beams] & (jnp.linalg.norm(b - a, axis=-1) <= connect)
        extra = dict(seg_start=a, seg_end=b, seg_valid=joined,
                     seg_velocity=0.5 * (velocity[:beams - 1] + velocity[1:beams]),
                     seg_height=jnp.full((beams - 1,), TALL, points.dtype))
        segments = {k: jnp.concatenate([segments[k], extra[k]]) for k in segments}
    radius = POINT_RADIUS_M + 0.5 * spread * jnp.linalg.norm(points - origin, axis=-1)
    return World(circle_center=points, circle_radius=radius.astype(points.dtype),
                 circle_velocity=velocity, circle_valid=valid,
                 circle_height=jnp.full((count,), TALL, points.dtype), **segments)


def fitted_circles_moving(points, valid, velocity, max_residual: float | None = None):
    """Each return's cluster id (B,), and per cluster id (B,): its returns' mean ``velocity``
    (B, 2), fitted centre, radius, and whether it is a fitted circle (``with_fitted_circles``'
    ``circles``)."""
    cluster, centre, present, _, radius, fitted = cluster_circles(points, valid, max_residual)
    beams = points.shape[0]
    w = valid.astype(points.dtype)
    count = jax.ops.segment_sum(w, cluster, beams)
    mean = jax.ops.segment_sum(velocity * w[:, None], cluster, beams) / jnp.maximum(count, 1.0)[:, None]
    return cluster, mean, centre, radius, fitted & present


def with_fitted_circles(world: World, valid, circles, hulls: bool = False, faces: bool = False):
    """A perceived world whose current returns (the first B discs, ``valid`` (B,)) on a
    fitted circle are replaced by that circle, whole: ``circles`` = each return's cluster id
    (B,) and per cluster id (B,) (velocity (B, 2), centre (B, 2), radius (B,), fitted (B,)),
    from ``track_step`` or ``fitted_circles_moving``. ``hulls``: every other cluster too, as
    the disc about its centroid that holds all its returns. ``faces``: every other cluster
    of two returns or more as its faces (``jaxnav.tracking.cluster_faces``), at the cluster's velocity."""
    cluster, velocity, centre, radius, fitted = circles
    beams = valid.shape[0]
    if faces:
        points = world.circle_center[:beams]
        a, b, c, d, one, two = cluster_faces(points, valid, cluster)
        one, two = one & ~fitted, two & ~fitted
        on_face = one[cluster] & valid
        dtype = world.seg_start.dtype
        world = world._replace(
            circle_valid=world.circle_valid.at[:beams].set(world.circle_valid[:beams] & ~on_face),
            seg_start=jnp.concatenate([world.seg_start, a.astype(dtype), c.astype(dtype)]),
            seg_end=jnp.concatenate([world.seg_end, b.astype(dtype), d.astype(dtype)]),
            seg_valid=jnp.concatenate([world.seg_valid, one, two]),
            seg_velocity=jnp.concatenate([world.seg_velocity, velocity.astype(dtype), velocity.astype(dtype)]),
            seg_height=jnp.concatenate([world.seg_height, jnp.full((2 * beams,), TALL, dtype)]))
    if hulls:
        points = world.circle_center[:beams]
        reach = jnp.linalg.norm(points - centre[cluster], axis=-1)
        extent = jax.ops.segment_max(jnp.where(valid, reach, 0.0), cluster, beams) + POINT_RADIUS_M
        present = jnp.zeros(beams, bool).at[cluster].max(valid)
        radius = jnp.where(fitted, radius, extent)
        fitted = present
    on_fitted = fitted[cluster]
    keep = world.circle_valid.at[:beams].set(world.circle_valid[:beams] & ~on_fitted)
    dtype = world.circle_center.dtype
    return world._replace(
        circle_center=jnp.concatenate([world.circle_center, centre.astype(dtype)]),
        circle_radius=jnp.concatenate([world.circle_radius, radius.astype(dtype)]),
        circle_velocity=jnp.concatenate([world.circle_velocity, velocity.astype(dtype)]),
        circle_valid=jnp.concatenate([keep, fitted]),
        circle_height=jnp.concatenate([world.circle_height, jnp.full((beams,), TALL, dtype)]))


def plans(horizon: int) -> jnp.ndarray:
    """(P, horizon) int32 action sequences: each action held 1, 2 or ``horizon`` decisions, then S
    (``jaxnav.lookahead.plans``, the shipped check's)."""
    return jnp.asarray(lookahead_plans(horizon))


# With a rule tolerance, the first action's preference among plans that score alike:
# straight, then starboard (-40, -80 deg), then port, as COLREGs would have a vessel turn.
RULE_RANK = jnp.asarray([4, 3, 0, 1, 2], jnp.float32)  # by action index (offsets +80 ... -80 deg)


def make_oracle(env, params, horizon: int, safe_clearance: float, rule_tolerance: float | None = None,
                check_margin: float = 0.0):
    """-> act(key, state) -> the first action of the best plan. ``rule_tolerance``: among
    the plans within it of the best score, the first action ``RULE_RANK`` prefers (then
    the better score), so that alike states get alike decisions (labels that are a
    function of the state for ``oracle_imitation.py``). ``check_margin`` (m): a checked
    proposal (``act``'s ``proposal``) stands only if a plan starting with it keeps at least
    that clearance, not merely no collision."""
    candidates = plans(horizon)
    half_length = params.vehicle.dynamics.half_length if env.kind == VESSEL else 0.0
    radius = params.vehicle.dynamics.radius

    def score(key, state, plan):
        def body(s, xs):
            a, t = xs
            s2 = env.step_env(jax.random.fold_in(key, t), s, a, params)[1]
            gap = footprint_clearance(s2.sim.world, s2.sim.vehicle.pose, half_length, jnp) - radius
            return s2, (s2.metrics.collided, gap)

        final, (collided, gap) = jax.lax.scan(body, state, (plan, jnp.arange(plan.shape[0])))
        hit = jnp.any(collided)
        first_hit = jnp.argmax(collided)
        goal = objective_waypoint(final.path, final.sim.autonomy.guidance, jnp)
        progress = -jnp.linalg.norm(goal - final.sim.vehicle.pose[:2])
        safe = jnp.minimum(jnp.min(gap), safe_clearance)
        return jnp.where(hit, -1e3 + 10.0 * first_hit, 10.0 * safe + 0.01 * progress), ~hit & (jnp.min(gap) >= check_margin)

    def act(key, state, world=None, proposal=None):
        if world is not None:  # plans simulated against another world than the true one
            state = state.replace(sim=state.sim._replace(world=world))
        scores, clear = jax.vmap(score, (None, None, 0))(key, state, candidates)
        if proposal is not None:
            # A check of another policy's action: kept while some plan starting with it
            # collides with nothing over the horizon (keeping ``check_margin``), else the
            # best plan's first action.
            safe = jnp.any((candidates[:, 0] == proposal) & clear)
            return jnp.where(safe, proposal, candidates[jnp.argmax(scores), 0])
        if rule_tolerance is None:
            return candidates[jnp.argmax(scores), 0]
        near = scores >= jnp.max(scores) - rule_tolerance
        ranked = jnp.where(near, -1e4 * RULE_RANK[candidates[:, 0]] + scores, -jnp.inf)
        return candidates[jnp.argmax(ranked), 0]

    return act


def run_condition(cond, episodes: int, seed: int, horizon: int, safe_clearance: float,
                  perception: Perception = Perception(), circles_only: bool = False, agent=None,
                  check_margin: float = 0.0):
    """agent: (weights, agent period in control steps) of a policy whose greedy actions the
    search checks (``make_oracle``'s ``proposal``) instead of choosing every action itself."""
    # The suite's own episodes; {} arms the gate as an agent does.
    overrides = dict(cond.overrides)
    if circles_only:
        overrides["generator"] = overrides["generator"]._replace(box_prob=0.0, triangle_prob=0.0)
    weights, period = agent if agent is not None else ({}, 5)
    batch = shared_evaluator(cond.vehicle, episodes, agent_period_steps=period).procedural_batch(
        weights, seed, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, S.SUITE_SIZES, **overrides)
    network = jax.tree.map(jnp.asarray, weights) if agent is not None else None
    env, params, decisions, key, layout = batch.env, batch.params, batch.decisions, batch.key, batch.layout
    act = make_oracle(env, params, horizon, safe_clearance, check_margin=check_margin)
    period_s = env.agent_period_steps * float(params.dt)
    (world_kind, max_speed, depth, memory, connect, baseline, beams, inflate, fit, edges, filtered, shapes,
     fit_residual, hulls, faces) = perception

    @jax.jit
    def run(key, layout):
        k_reset, k_loop = jax.random.split(key)
        reset = jax.vmap(env.reset_to, (0, None, 0, 0, 0, 0, 0))
        obs, state = reset(jax.random.split(k_reset, episodes), params, *layout)

        points, valid = jax.vmap(scan_points, (None, None, 0, None))(env, params, state, beams)

        rows = max(memory - 1, 1)
        seen0 = (jnp.zeros((episodes, rows) + points.shape[1:], points.dtype),
                 jnp.zeros((episodes, rows) + points.shape[1:], points.dtype),
                 jnp.zeros((episodes, rows) + valid.shape[1:], bool))

        tracks0 = jax.vmap(lambda _: empty_tracks(points.shape[1], jnp, points.dtype))(jnp.arange(episodes))

        def cond_fn(carry):
            _, done, t, _, _, _, _, _, _ = carry
            return (~jnp.all(done)) & (t < decisions)

        def body(carry):
            state, done, t, key, (past, past_valid), seen, tracks, errors, obs = carry
            key, k_step, k_plan = jax.random.split(key, 3)
            points, valid = jax.vmap(scan_points, (None, None, 0, None))(env, params, state, beams)
            if world_kind == "true":
                world = None
            elif world_kind == "frozen":
                world = state.sim.world._replace(circle_velocity=jnp.zeros_like(state.sim.world.circle_velocity),
                                                 seg_velocity=jnp.zeros_like(state.sim.world.seg_velocity))
            elif world_kind == "in-range":
                world = jax.vmap(within_range, (0, 0, None))(state.sim.world, jax.vmap(env.estimated_pose)(state)[:, :2],
                                                            params.vehicle.lidar.max_range)
            elif world_kind == "seen":
                world = jax.vmap(seen_primitives)(state.sim.world, points, valid)
            elif world_kind == "seen-clipped":
                world = jax.vmap(seen_clipped)(state.sim.world, points, valid)
            else:
                truth = jax.vmap(true_velocity)(state.sim.world, points)
                if world_kind == "perceived-true-velocity":
                    velocity = truth
                    if shapes:  # each fitted circle at its returns' mean true velocity
                        circles = jax.vmap(fitted_circles_moving, (0, 0, 0, None))(points, valid, velocity,
                                                                                  fit_residual)
                elif world_kind == "perceived-tracked" and filtered:
                    tracks, velocity, circles = jax.vmap(track_step, (0, 0, 0, None, None, None, None))(
                        tracks, points, valid, period_s, max_speed, filtered, fit_residual)
                elif world_kind == "perceived-tracked":
                    # Against the scan ``baseline`` decisions back: a longer baseline, less jitter.
                    velocity = jax.vmap(tracked_velocity, (0, 0, 0, 0, None, None, None, None))(
                        points, valid, past[:, -1], past_valid[:, -1], baseline * period_s, max_speed, fit, edges)
                elif world_kind == "perceived":
                    velocity = jax.vmap(nearest_return_velocity, (0, 0, 0, 0, None, None))(
                        points, valid, past[:, 0], past_valid[:, 0], period_s, max_speed)
                else:
                    velocity = jnp.zeros_like(points)
                # How far the estimate is from the truth, over the returns on moving obstacles.
                moving = valid & (jnp.linalg.norm(truth, axis=-1) > 1e-3) & ~done[:, None]
                miss = jnp.linalg.norm(velocity - truth, axis=-1)
                errors = errors.at[:4].add(jnp.stack([
                    jnp.sum(moving), jnp.sum(jnp.where(moving, miss, 0.0)),
                    jnp.sum(moving & (jnp.linalg.norm(velocity, axis=-1) == 0)),
                    jnp.sum(jnp.where(moving, jnp.linalg.norm(truth, axis=-1), 0.0))]).astype(errors.dtype))
                origin = jax.vmap(env.estimated_pose)(state)[:, :2]
                now = (points, velocity, valid)
                planned = now
                if memory > 1:
                    # The returns of the previous decisions too, each carried along at its
                    # velocity to where it is now.
                    planned = tuple(jnp.concatenate([a, b.reshape((episodes, -1) + a.shape[2:])], axis=1)
                                    for a, b in zip(now, seen))
                spread = params.vehicle.lidar.fov / points.shape[1] if inflate else 0.0
                world = jax.vmap(perceived_world, (0, 0, 0, 0, None, None, None, None))(
                    planned[0], planned[2], planned[1], origin, depth, connect, points.shape[1], spread)
                if shapes:
                    # The fitted circles whole, at their tracks' velocities, in place of their returns.
                    world = jax.vmap(with_fitted_circles, (0, 0, 0, None, None))(world, valid, circles, hulls, faces)
                if memory > 1:
                    seen = tuple(jnp.concatenate([a[:, None], b], axis=1)[:, :-1] for a, b in zip(now, seen))
                    seen = (seen[0] + period_s * seen[1],) + seen[1:]
            if network is None:
                action = jax.vmap(act)(jax.random.split(k_plan, episodes), state, world)
            else:
                proposal = jnp.argmax(q_values(network, obs, jnp), axis=-1).astype(jnp.int32)
                action = jax.vmap(act)(jax.random.split(k_plan, episodes), state, world, proposal)
                consulted = jax.vmap(lambda r: gate_open(params.vehicle.autonomy, r))(state.ranges) & ~done
                errors = errors.at[4:].add(jnp.stack([jnp.sum(consulted & (action != proposal)),
                                                      jnp.sum(consulted)]).astype(errors.dtype))
            obs, new_state, _, terminated, truncated, _ = jax.vmap(env.step_env, (0, 0, 0, None))(
                jax.random.split(k_step, episodes), state, action, params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            past = jnp.concatenate([points[:, None], past], axis=1)[:, :-1]
            past_valid = jnp.concatenate([valid[:, None], past_valid], axis=1)[:, :-1]
            return (jax.tree.map(keep, state, new_state), done | terminated | truncated, t + 1, key,
                    (past, past_valid), seen, tracks, errors, obs)

        # The first decision has no previous returns: everything reads as still.
        state, _, _, _, _, _, _, errors, _ = jax.lax.while_loop(
            cond_fn, body, (state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop,
                            (jnp.repeat(points[:, None], baseline, 1), jnp.zeros((episodes, baseline) + valid.shape[1:],
                                                                                  bool)), seen0, tracks0,
                            jnp.zeros(6), obs))
        return state.metrics, errors

    metrics, errors = jax.device_get(run(key, layout))
    count, miss, still, speed, overridden, checked = (float(x) for x in errors)
    diagnostics = {"returns_on_moving_obstacles": int(count), "mean_velocity_error_m_s": miss / max(count, 1),
                   "share_read_as_still": still / max(count, 1), "mean_true_speed_m_s": speed / max(count, 1)}
    if agent is not None:
        diagnostics["checked_decisions"] = int(checked)
        diagnostics["share_overridden"] = overridden / max(checked, 1)
    return metrics, diagnostics


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--conditions", default="agv:crossing,agv:head_on,agv:overtaking,agv:drifting")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=6, help="decisions simulated ahead (0.5 s each)")
    ap.add_argument("--safe-clearance", type=float, default=0.5, help="m of clearance beyond which plans tie")
    ap.add_argument("--world", choices=WORLDS, default="true", help="what the plans are simulated against")
    ap.add_argument("--max-speed", type=float, default=0.5,
                    help="m/s: the fastest obstacle motion the perceived world matches returns over")
    ap.add_argument("--depth", type=float, default=0.0,
                    help="m: a perceived return also a segment this long behind it along its beam")
    ap.add_argument("--memory", type=int, default=1,
                    help="decisions of returns a perceived world holds (1: the current scan's)")
    ap.add_argument("--connect", type=float, default=0.0,
                    help="m: neighbouring perceived returns nearer than this joined by a segment")
    ap.add_argument("--baseline", type=int, default=1,
                    help="decisions back the perceived-tracked world measures its clusters' motion over")
    ap.add_argument("--beams", type=int, default=0,
                    help="perceived worlds: returns of a finer scan of this many beams (0: the agent's 24)")
    ap.add_argument("--inflate", action="store_true",
                    help="perceived worlds: each disc as wide as the gap between beams at its range")
    ap.add_argument("--fit", action="store_true",
                    help="perceived-tracked: follow circles fitted to the clusters, not their centroids")
    ap.add_argument("--edges", action="store_true",
                    help="perceived-tracked: track clusters at the field of view's edge too")
    ap.add_argument("--filtered", type=int, default=0, metavar="K",
                    help="perceived-tracked: a tracker over decisions (fitted centres, constant-velocity "
                         "least-squares gains over up to K measurements) instead of two scans")
    ap.add_argument("--shapes", action="store_true",
                    help="perceived-tracked --filtered and perceived-true-velocity: the fitted circles whole "
                         "instead of their returns")
    ap.add_argument("--hulls", action="store_true",
                    help="--shapes: clusters that are no circle (boxes' faces and corners) as the disc about "
                         "their centroid that holds all their returns")
    ap.add_argument("--faces", action="store_true",
                    help="--shapes: clusters that are no circle as their faces, at most two segments through "
                         "their first, farthest-off and last returns, in place of their returns")
    ap.add_argument("--circles-only", action="store_true",
                    help="the conditions' layouts with circles only (no boxes or triangles): other episodes")
    ap.add_argument("--fit-residual", type=float, default=None, metavar="M",
                    help="a fitted circle that some return of its cluster lies farther than M from is no circle")
    ap.add_argument("--agent", default=None, metavar="POLICY",
                    help="a policy file whose greedy actions the search only checks: kept unless every plan "
                         "starting with one collides over the horizon (a model-predictive safety check)")
    ap.add_argument("--check-margin", type=float, default=0.0, metavar="M",
                    help="--agent: the action stands only if a plan starting with it keeps M m of clearance")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.shapes and not (args.world == "perceived-true-velocity" or (args.world == "perceived-tracked"
                                                                        and args.filtered)):
        ap.error("--shapes needs --world perceived-true-velocity, or perceived-tracked with --filtered K")
    if (args.hulls or args.faces) and not args.shapes:
        ap.error("--hulls and --faces need --shapes")
    if args.hulls and args.faces:
        ap.error("--hulls and --faces are two ways to draw the same clusters: give one")
    agent = None
    if args.agent:
        weights, manifest = load_policy(args.agent)
        agent = (weights, agent_period_steps(manifest))
    perception = Perception(*(getattr(args, name) for name in Perception._fields))
    rows = []
    for cond in S.select("agv", [c for c in args.conditions.split(",") if c]):
        if cond.kind != "procedural":
            continue
        start = time.perf_counter()
        metrics, diagnostics = run_condition(cond, args.episodes, args.seed, args.horizon, args.safe_clearance,
                                                perception, args.circles_only, agent, args.check_margin)
        row = {"condition": f"{cond.domain}:{cond.name}", "vehicle": cond.vehicle,
               "policy": f"{args.agent} checked by the oracle" if args.agent else "oracle",
               **perception._asdict(), "circles_only": args.circles_only,
               "check_margin": args.check_margin, "horizon": args.horizon, "safe_clearance": args.safe_clearance,
               **summarize(metrics, CONTROL_DT_S), "wall_s": round(time.perf_counter() - start, 1),
               # Which episodes, to set beside another policy's on the same layouts.
               "collided_episodes": np.flatnonzero(np.asarray(metrics.collided)).tolist()}
        if diagnostics["returns_on_moving_obstacles"] or args.agent:
            row["diagnostics"] = diagnostics
        rows.append(row)
        print(json.dumps({k: row[k] for k in ("condition", "episodes", "collisions", "collision_ci95",
                                              "success", "timeout_rate", "mean_xte_m", "wall_s", "diagnostics")
                          if k in row}), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": "python -m benchmarks.encounter_oracle", "args": vars(args), "rows": rows}, f,
                      indent=1)


if __name__ == "__main__":
    main()
