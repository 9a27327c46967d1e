"""The look-ahead check (``jaxnav.lookahead``) against independent references: its plans'
futures against the simulator's own rollouts, its batched clearance against
``world.footprint_clearance`` one pose at a time, its gate against ``lidar.scan``, the
plans' vessels side by side against one at a time, its choices on hand-made encounters,
and the NumPy (vehicle) and JAX (simulator) runs against each other."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import lookahead as LA
from jaxnav import lidar
from jaxnav.env import NavEnv
from jaxnav.pid import frontseat_init
from jaxnav.presets import get_preset
from jaxnav.scenarios import parse_scenario
from jaxnav.tracking import empty_tracks, return_points, track_step
from jaxnav.vehicles import VESSEL, VehicleState, vessel_step
from jaxnav.world import World, footprint_clearance, pack_world

RNG = np.random.default_rng(7)


def obstacles(circles=(), segments=()):
    """Obstacles from [(centre, radius, velocity)] and [(start, end, velocity)] (float64)."""
    c = list(circles) or [((1e3, 1e3), 0.1, (0.0, 0.0))]
    s = list(segments) or [((1e3, 1e3), (1e3, 1e3 + 1), (0.0, 0.0))]
    return LA.Obstacles(
        circle_center=np.array([x[0] for x in c], float), circle_radius=np.array([x[1] for x in c], float),
        circle_velocity=np.array([x[2] for x in c], float), circle_valid=np.array([bool(circles)] * len(c)),
        seg_start=np.array([x[0] for x in s], float), seg_end=np.array([x[1] for x in s], float),
        seg_velocity=np.array([x[2] for x in s], float), seg_valid=np.array([bool(segments)] * len(s)))


def start_of(pose, speed, vehicle="agv", leg_end=(100.0, 0.0), release=1.0):
    return LA.Start(pose=np.asarray(pose, float), velocity=np.array([speed, 0.0, 0.0]),
                    frontseat=frontseat_init(pose[2], speed, np), current=np.zeros(2),
                    leg_start=np.zeros(2), leg_end=np.asarray(leg_end, float), y_int=np.float64(0.0),
                    release_ticks=np.float64(release))


def test_plans_hold_each_action_one_two_or_every_tick_then_go_straight():
    p = LA.plans(10)
    assert p.shape == (13, 10) and p.dtype == np.int32
    assert sorted(set(p[:, 0])) == [0, 1, 2, 3, 4]
    for row in p:
        held = np.argmax(row != row[0]) if np.any(row != row[0]) else len(row)
        assert held in (1, 2, 10) and np.all(row[held:] == 2)
    assert LA.default_horizon("diff_drive", 5, 0.1) == 20 and LA.default_horizon(VESSEL, 5, 0.1) == 20
    assert LA.default_horizon("diff_drive", 10, 0.1) == 10  # a slower agent: fewer ticks, the same 10 s


@pytest.mark.parametrize("vehicle, horizon, tolerance", [("agv", 4, 1e-3), ("wamv", 6, 0.03)])
def test_predicted_futures_are_the_simulators_with_the_gate_held_open(vehicle, horizon, tolerance):
    """A vehicle at cruise on a clear straight leg, every plan through the real
    environment (``ask_always``: the agent commands every tick) and through ``predict``
    with the gate held open (an infinite threshold): the same poses, to 1e-3 m for the
    ground robot, to 3 cm over 3 s for the WAM-V (one RK4 stage a step where the
    simulator takes two)."""
    env = NavEnv(vehicle, builtins=[])
    domain = "agv" if vehicle == "agv" else "asv"
    scenario = parse_scenario({"name": "line", "domain": domain, "vehicle": vehicle, "waypoints": [[0, 0], [300, 0]],
                               "obstacles": []})
    params = env.make_params(ask_always=1.0, max_control_steps=5000)
    _, state = env.reset_to(jax.random.key(0), params, *env.scenario_arrays(scenario))
    step = jax.jit(lambda k, s, a: env.step_env(k, s, a, params)[1])
    for i in range(20):
        state = step(jax.random.key(i), state, jnp.int32(2))
    actions = LA.plans(horizon)
    preset = get_preset(vehicle).params
    always = preset._replace(autonomy=preset.autonomy._replace(safety_threshold=math.inf))
    vehicle = state.sim.vehicle
    start = LA.Start(pose=np.asarray(vehicle.pose, np.float64), velocity=np.asarray(vehicle.velocity, np.float64),
                     frontseat=jax.tree.map(lambda x: np.float64(x), state.sim.autonomy.frontseat),
                     current=np.zeros(2), leg_start=np.zeros(2), leg_end=np.array([300.0, 0.0]),
                     y_int=np.float64(0.0), release_ticks=np.float64(1.0))
    for ticks in (1, horizon):
        _, _, end = LA.predict(env.kind, always, start, obstacles(), actions[:, :ticks], env.agent_period_steps,
                               0.1, np)
        for plan, action_row in enumerate(actions):
            s = state
            for t in range(ticks):
                s = step(jax.random.key(100 + t), s, jnp.int32(action_row[t]))
            np.testing.assert_allclose(end[:, plan], np.asarray(s.sim.vehicle.pose[:2]), atol=tolerance)


@pytest.mark.parametrize("centre, radius", [((30.0, 6.0), 4.0), ((30.0, -5.0), 3.0)])
def test_predicted_futures_are_the_simulators_with_algorithm_1s_gate(centre, radius):
    """The WAM-V meeting one buoy on its leg, from the tick its gate first opens: every
    plan through the real environment (its gate read off the scan, released as the
    preset says) and through ``predict`` (its gate off ``gate_range``). A plan the
    simulator runs clear ends where predicted, to 0.1 m over 10 s (the nearest-surface
    gate this replaced closed early on the turns away and missed by 0.5-2.9 m, README
    session 40); one it runs into the buoy is predicted to collide, within 0.2 s."""
    env = NavEnv("wamv", builtins=[])
    scenario = parse_scenario({"name": "buoy", "domain": "asv", "vehicle": "wamv", "waypoints": [[0, 0], [300, 0]],
                               "obstacles": [{"type": "circle", "center": list(centre), "radius": radius}]})
    params = env.make_params(ask_always=0.0, max_control_steps=5000)
    _, state = env.reset_to(jax.random.key(0), params, *env.scenario_arrays(scenario))
    step = jax.jit(lambda k, s, a: env.step_env(k, s, a, params)[1])
    gate = float(params.vehicle.autonomy.safety_threshold)
    for i in range(200):
        if float(state.ranges.min()) <= gate:
            break
        state = step(jax.random.key(i), state, jnp.int32(2))
    horizon = LA.default_horizon(env.kind, env.agent_period_steps, 0.1)
    actions = LA.plans(horizon)
    preset = jax.tree.map(np.asarray, get_preset("wamv").params)
    vehicle, auto, world = state.sim.vehicle, state.sim.autonomy, state.sim.world
    f64 = lambda x: np.asarray(x, np.float64)  # noqa: E731
    start = LA.Start(pose=f64(vehicle.pose), velocity=f64(vehicle.velocity),
                     frontseat=jax.tree.map(f64, auto.frontseat), current=np.zeros(2), leg_start=np.zeros(2),
                     leg_end=np.array([300.0, 0.0]), y_int=f64(auto.guidance.y_int),
                     release_ticks=f64(preset.autonomy.release_ticks))
    obs = LA.Obstacles(f64(world.circle_center), f64(world.circle_radius), f64(world.circle_velocity),
                       np.asarray(world.circle_valid), f64(world.seg_start), f64(world.seg_end),
                       f64(world.seg_velocity), np.asarray(world.seg_valid))
    _, hit, end = LA.predict(env.kind, preset, start, obs, actions, env.agent_period_steps, 0.1, np)
    outcomes = set()
    for plan, action_row in enumerate(actions):
        s = state
        for t in range(horizon):
            s = step(jax.random.key(100 + t), s, jnp.int32(action_row[t]))
            if bool(s.metrics.collided):  # an ended episode is not stepped on
                break
        if bool(s.metrics.collided):
            outcomes.add("hit")
            assert hit[plan] == pytest.approx(0.1 * float(s.metrics.length - state.metrics.length), abs=0.2)
        else:
            outcomes.add("clear")
            assert hit[plan] >= LA.NO_HIT
            np.testing.assert_allclose(end[:, plan], np.asarray(s.sim.vehicle.pose[:2]), atol=0.1)
    assert outcomes == {"hit", "clear"}  # the buoy is met: both kinds of plan are tested


def test_vessels_side_by_side_step_as_one_at_a_time():
    """``vehicles.vessel_step`` over a plan axis (3, P) equals P separate steps."""
    params = get_preset("wamv").params.dynamics
    count = 5
    pose = RNG.normal(size=(3, count))
    nu = RNG.normal(size=(3, count)) * np.array([[1.0], [0.3], [0.2]])
    command = RNG.uniform(-200, 400, size=(2, count))
    current = np.array([0.2, -0.1])
    together = vessel_step(params, VehicleState(pose, nu), command, np.zeros(2), current, 0.1)
    for i in range(count):
        alone = vessel_step(params, VehicleState(pose[:, i], nu[:, i]), command[:, i], np.zeros(2), current, 0.1)
        np.testing.assert_allclose(together.pose[:, i], alone.pose, rtol=0, atol=1e-12)
        np.testing.assert_allclose(together.velocity[:, i], alone.velocity, rtol=0, atol=1e-12)


def _world_of(obs: LA.Obstacles, time_s: float) -> World:
    circles = [(*(c + time_s * v), r, 0.0, 0.0) for c, r, v, ok in zip(obs.circle_center, obs.circle_radius,
                                                                       obs.circle_velocity, obs.circle_valid) if ok]
    segments = [(*(a + time_s * v), *(b + time_s * v)) for a, b, v, ok in zip(
        obs.seg_start, obs.seg_end, obs.seg_velocity, obs.seg_valid) if ok]
    return pack_world(circles, segments, max(len(circles), 1), max(len(segments), 1), np.float64)


@pytest.mark.parametrize("half_length", [0.0, 1.25])
def test_batched_clearance_equals_world_footprint_clearance(half_length):
    obs = obstacles(circles=[((2.0, 1.0), 0.5, (0.1, -0.2)), ((-1.0, 3.0), 0.3, (0.0, 0.0))],
                    segments=[((0.0, -2.0), (3.0, -1.0), (0.0, 0.3)), ((4.0, 0.0), (4.0, 2.0), (-0.2, 0.0))])
    poses = np.stack([RNG.uniform(-2, 5, 40), RNG.uniform(-3, 4, 40), RNG.uniform(-np.pi, np.pi, 40)])
    for time_s in (0.0, 1.7):
        got = LA.plan_clearance(obs, poses, time_s, half_length, np)
        world = _world_of(obs, time_s)
        want = [footprint_clearance(world, poses[:, i], half_length, np) for i in range(poses.shape[1])]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_gate_range_is_the_agents_scan_of_the_moved_obstacles_from_each_pose():
    """``gate_range`` of moving circles and segments from 40 poses at once equals
    ``lidar.scan``'s smallest range (the agent's 24 beams over the autonomy's field of
    view) of the same obstacles moved on, one pose at a time, to 1e-9 m; beyond the
    range it reads far."""
    params = get_preset("wamv").params
    autonomy = params.autonomy
    lidar_params = params.lidar._replace(fov=autonomy.fov, max_range=autonomy.max_range)
    obs = obstacles(circles=[((6.0, 2.0), 1.5, (0.3, -0.2)), ((-4.0, 7.0), 0.6, (0.0, 0.0))],
                    segments=[((2.0, -8.0), (9.0, -5.0), (0.0, 0.4)), ((12.0, 0.0), (12.0, 6.0), (-0.5, 0.0))])
    poses = np.stack([RNG.uniform(-6, 10, 40), RNG.uniform(-8, 8, 40), RNG.uniform(-np.pi, np.pi, 40)])
    for time_s in (0.0, 3.5):
        got = LA.gate_range(obs, poses, time_s, autonomy, np)
        world = _world_of(obs, time_s)
        want = np.array([lidar.scan(world, poses[:2, i], poses[2, i], lidar_params, 24).min() for i in range(40)])
        want = np.where(want < autonomy.max_range, want, 1e9)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    assert np.any(got < 1e8) and np.any(got >= 1e8)


def test_gate_nearest_reads_what_the_scan_reads_for_circles_in_view():
    """``gate_nearest`` (the ground robot's predicted gate): circles whose nearest point
    lies well inside the view read as the 720-beam scan's smallest range (to the scan's
    angular resolution); one behind reads far. The vessels read beams, the ground robot
    its nearest surface (``CheckScale.gate``)."""
    params = get_preset("agv").params
    params = params._replace(lidar=params.lidar._replace(max_range=5.0))
    autonomy = params.autonomy._replace(max_range=5.0)
    for centre, radius in (((1.5, 0.2), 0.3), ((2.0, -0.6), 0.5), ((0.9, 0.4), 0.2)):
        obs = obstacles(circles=[(centre, radius, (0.0, 0.0))])
        reading = LA.gate_nearest(obs, np.zeros((3, 1)), 0.0, autonomy, np)[0]
        world = pack_world([(*centre, radius, 0.0, 0.0)], [], 1, 1, np.float64)
        scanned = lidar.scan(world, np.zeros(2), 0.0, params.lidar, 720).min()
        assert reading == pytest.approx(float(scanned), abs=2e-3)
    behind = obstacles(circles=[((-1.0, 0.0), 0.3, (0.0, 0.0))])
    assert LA.gate_nearest(behind, np.zeros((3, 1)), 0.0, autonomy, np)[0] >= 1e8
    assert LA.check_scale("diff_drive").gate == "nearest" and LA.check_scale(VESSEL).gate == "beams"


def test_gate_range_sees_a_wide_obstacles_flank_after_its_nearest_point_left_the_view():
    """A 4 m circle whose nearest point lies 70 deg off the bow, outside the 120 deg view,
    while its flank reaches into it: the scan, and so the gate, still reads it (the old
    nearest-surface proxy read far there, and the predicted gate closed where the
    simulator's stays open)."""
    autonomy = get_preset("wamv").params.autonomy
    bearing, distance, radius = math.radians(70.0), 8.0, 4.0
    obs = obstacles(circles=[((distance * math.cos(bearing), distance * math.sin(bearing)), radius, (0.0, 0.0))])
    reading = LA.gate_range(obs, np.zeros((3, 1)), 0.0, autonomy, np)[0]
    assert distance - radius < reading < autonomy.safety_threshold


def test_check_overrides_straight_into_an_oncoming_obstacle_and_keeps_a_clear_choice():
    params = get_preset("agv").params
    oncoming = obstacles(circles=[((2.6, 0.0), 0.3, (-0.2, 0.0))])
    start = start_of((0.0, 0.0, 0.0), 0.5)
    action, overridden = LA.check_action("diff_drive", params, LA.LookaheadParams(), start, oncoming, 2,
                                         np.array([100.0, 0.0]), 10, 5, 0.1, np)
    assert overridden and action != 2
    # The action it chose keeps its margin on the same prediction.
    gap, hit, _ = LA.predict("diff_drive", params, start, oncoming, LA.plans(10), 5, 0.1, np)
    assert not np.any((LA.plans(10)[:, 0] == 2) & (hit >= LA.NO_HIT) & (gap >= 0.2))
    assert np.any((LA.plans(10)[:, 0] == action) & (hit >= LA.NO_HIT) & (gap >= 0.2))
    # An obstacle off to the left leaves a turn to starboard alone.
    aside = obstacles(circles=[((1.2, 1.0), 0.2, (0.0, 0.0))])
    action, overridden = LA.check_action("diff_drive", params, LA.LookaheadParams(), start, aside, 3,
                                         np.array([100.0, 0.0]), 10, 5, 0.1, np)
    assert not overridden and action == 3


def test_jax_runs_the_check_as_numpy_does():
    params = get_preset("wamv").params
    obs = obstacles(circles=[((9.0, 0.5), 1.0, (-0.5, 0.0))], segments=[((12.0, -4.0), (12.0, -1.0), (0.0, 0.2))])
    start = start_of((0.0, 0.0, 0.05), 1.5, "wamv", leg_end=(200.0, 0.0))
    want = LA.check_action(VESSEL, params, LA.LookaheadParams(), start, obs, 2, np.array([200.0, 0.0]), 20, 5, 0.1,
                           np)
    gap_np, hit_np, end_np = LA.predict(VESSEL, params, start, obs, LA.plans(20), 5, 0.1, np)
    f32 = lambda t: jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if np.asarray(x).dtype.kind == "f"  # noqa: E731
                                 else jnp.asarray(x), t)
    jparams, jstart, jobs = f32(params), f32(start), f32(obs)
    got = jax.jit(lambda s, o: LA.check_action(VESSEL, jparams, LA.LookaheadParams(), s, o, jnp.int32(2),
                                               jnp.array([200.0, 0.0]), 20, 5, 0.1, jnp))(jstart, jobs)
    assert int(got[0]) == int(want[0]) and bool(got[1]) == bool(want[1])
    gap, hit, end = jax.jit(lambda s, o: LA.predict(VESSEL, jparams, s, o, jnp.asarray(LA.plans(20)), 5, 0.1,
                                                    jnp))(jstart, jobs)
    np.testing.assert_allclose(np.asarray(end), end_np, atol=2e-3)
    np.testing.assert_allclose(np.asarray(gap), gap_np, atol=2e-3)
    assert np.array_equal(np.asarray(hit) >= LA.NO_HIT, hit_np >= LA.NO_HIT)


def test_perceived_world_is_the_tracked_circle_and_the_box_faces():
    """A buoy and a box scanned by 120 beams: the buoy as its circle (centre and radius to
    1 cm), the box as faces whose ends lie on its edges, the nearest first."""
    fov, beams, max_range = math.radians(120.0), 120, 10.0
    params = get_preset("agv").params.lidar._replace(max_range=max_range)
    box = [(4.0, -1.5, 4.0, -0.5), (4.0, -0.5, 5.0, -0.5), (5.0, -0.5, 5.0, -1.5), (5.0, -1.5, 4.0, -1.5)]
    world = pack_world([(3.0, 1.0, 0.4, 0.0, 0.0)], box, 1, 4, np.float64)
    ranges = lidar.scan(world, np.zeros(2), 0.0, params, beams)
    offsets = lidar.beam_angles(beams, fov, np)
    points, valid = return_points(np.asarray(ranges, np.float64), np.zeros(2), 0.0, offsets, max_range, np)
    tracks, _, clusters = track_step(empty_tracks(beams, np, np.float64), points, valid, 0.5, 1.0, 12, 0.01, np)
    obs = LA.perceived_world(points, valid, clusters, np.zeros(2), 4, np)
    def on_box(p):
        return min(footprint_clearance(pack_world([], [e], 1, 1, np.float64), np.r_[p, 0.0], 0.0, np) for e in box)

    fits = np.flatnonzero(obs.circle_valid & (obs.circle_radius > LA.RETURN_RADIUS_M))
    assert len(fits) == 1
    np.testing.assert_allclose(obs.circle_center[fits[0]], [3.0, 1.0], atol=0.01)
    assert obs.circle_radius[fits[0]] == pytest.approx(0.4, abs=0.01)
    # The box: its front face, and a return of its far face that the beams leave alone.
    faces = np.flatnonzero(obs.seg_valid)
    assert 1 <= len(faces) <= 2
    for i in faces:
        assert on_box(obs.seg_start[i]) < 0.02 and on_box(obs.seg_end[i]) < 0.02
    for i in np.flatnonzero(obs.circle_valid & (obs.circle_radius == LA.RETURN_RADIUS_M)):
        assert on_box(obs.circle_center[i]) < 0.02


def test_a_cluster_as_a_chain_of_returns_never_lies_behind_the_surface_seen():
    """A box and a wall 0.5 m behind its corner, joined into one cluster at the vessels'
    0.6 m gap: the chain (``shape="polyline"``) passes through every return of the
    cluster (1e-9 m) and links only neighbouring returns (each link's ends on a true
    surface, 1 cm), where two faces cut a corner and leave returns over 0.3 m in front of
    them, the vehicle's side; NumPy's compacted links are JAX's unmasked ones."""
    fov, beams, max_range = math.radians(120.0), 120, 15.0
    params = get_preset("wamv").params.lidar._replace(max_range=max_range, mount_height=float("inf"))
    box = [(6.0, -1.0, 6.0, 1.0), (6.0, 1.0, 8.0, 1.0), (8.0, 1.0, 8.0, -1.0), (8.0, -1.0, 6.0, -1.0)]
    wall = [(6.5, 1.0, 6.5, 5.0)]
    edges = box + wall
    world = pack_world([], edges, 1, 5, np.float64)
    ranges = np.asarray(lidar.scan(world, np.zeros(2), 0.0, params, beams), np.float64)
    offsets = lidar.beam_angles(beams, fov, np)
    points, valid = return_points(ranges, np.zeros(2), 0.0, offsets, max_range, np)
    scale = LA.check_scale(VESSEL)
    assert scale.shape == "polyline"

    def world_of(shape, xp):
        tracks = empty_tracks(beams, xp, xp.float64 if xp is np else jnp.float32)
        _, _, clusters = track_step(tracks, xp.asarray(points), xp.asarray(valid), 0.5, 1.0, 12, 0.01, xp,
                                    scale.cluster_gap_m, scale.fit_max_radius_m)
        return LA.perceived_world(xp.asarray(points), xp.asarray(valid), clusters, xp.zeros(2), 8, xp, shape)

    def off_links(obs):  # each return's distance to the nearest valid link (N,)
        s, e = np.asarray(obs.seg_start)[np.asarray(obs.seg_valid)], np.asarray(obs.seg_end)[np.asarray(obs.seg_valid)]
        p = points[valid]
        return np.min(LA._to_segment(p[:, :1], p[:, 1:], s[:, 0], s[:, 1], e[:, 0], e[:, 1], np), axis=1)

    def on_surface(p):
        return min(footprint_clearance(pack_world([], [e], 1, 1, np.float64), np.r_[p, 0.0], 0.0, np) for e in edges)

    chain = world_of("polyline", np)
    assert chain.seg_valid.all() and len(chain.seg_valid) == valid.sum() - 1  # one cluster, every link kept
    assert off_links(chain).max() < 1e-9
    for a, b in zip(chain.seg_start, chain.seg_end):
        assert on_surface(a) < 0.01 and on_surface(b) < 0.01 and np.linalg.norm(b - a) < scale.cluster_gap_m
    assert off_links(world_of("faces", np)).max() > 0.3
    traced = world_of("polyline", jnp)
    kept = np.asarray(traced.seg_valid)
    np.testing.assert_allclose(np.asarray(traced.seg_start)[kept], chain.seg_start, atol=1e-4)
    np.testing.assert_allclose(np.asarray(traced.seg_end)[kept], chain.seg_end, atol=1e-4)
    with pytest.raises(ValueError, match="shape"):
        world_of("hull", np)


def test_remembered_returns_are_the_nearest_out_of_view_ones_of_the_last_decisions():
    """``remember`` keeps the newest K scans, the oldest dropped; ``with_remembered`` adds
    the ``count`` nearest valid remembered returns whose bearing lies outside the view as
    static 5 cm discs, against a plain loop over every point (NumPy and JAX alike)."""
    depth, beams, count, fov = 3, 6, 4, math.radians(120.0)
    memory = (np.zeros((depth, beams, 2)), np.zeros((depth, beams), bool))
    scans = [(RNG.uniform(-5, 5, (beams, 2)), RNG.uniform(size=beams) < 0.8) for _ in range(depth + 1)]
    for points, valid in scans:
        memory = LA.remember(*memory, points, valid)
    np.testing.assert_array_equal(memory[0][0], scans[-1][0])
    np.testing.assert_array_equal(memory[1][-1], scans[1][1])  # the first scan dropped
    pose = np.array([0.3, -0.2, 0.7])
    expected = []
    for points, valid in scans[1:]:
        for (x, y), ok in zip(points, valid):
            bearing = math.atan2(y - pose[1], x - pose[0]) - pose[2]
            bearing = math.atan2(math.sin(bearing), math.cos(bearing))
            if ok and abs(bearing) > fov / 2:
                expected.append(math.hypot(x - pose[0], y - pose[1]))
    expected = sorted(expected)[:count]
    base = obstacles(circles=[((9.0, 9.0), 0.4, (0.1, 0.0))])
    for xp in (np, jnp):
        mem = tuple(xp.asarray(m) for m in memory)
        out = LA.with_remembered(base._replace(**{k: xp.asarray(v) for k, v in base._asdict().items()}), *mem,
                                 xp.asarray(pose), fov, count, xp)
        centers, valid = np.asarray(out.circle_center[1:]), np.asarray(out.circle_valid[1:])
        assert valid.sum() == len(expected) and np.asarray(out.circle_valid[0])
        got = np.sort(np.hypot(centers[valid, 0] - pose[0], centers[valid, 1] - pose[1]))
        np.testing.assert_allclose(got, expected, atol=1e-5)
        np.testing.assert_allclose(np.asarray(out.circle_radius[1:]), LA.RETURN_RADIUS_M)
        np.testing.assert_array_equal(np.asarray(out.circle_velocity[1:]), 0.0)


def test_remembered_returns_coast_at_their_tracks_velocity():
    """With their velocities and ages, remembered returns are placed where a constant
    velocity has carried them since (position + age * velocity, 1e-6 m), move on at it, and
    are chosen by where they are now: a return seen in view 2 s ago whose track carried it
    abeam counts; still, it would not. ``remember`` shifts the velocities with the points."""
    fov = math.radians(120.0)
    points = np.array([[[3.0, 0.0], [-2.0, 0.0]]])  # seen ahead (in view now) and astern (out of view)
    valid = np.array([[True, True]])
    velocity = np.array([[[0.0, 3.0], [0.0, 0.0]]])  # the one ahead crossing to port at 3 m/s
    pose = np.array([0.0, 0.0, 0.0])
    none = obstacles()
    still = LA.with_remembered(none, points, valid, pose, fov, 2, np)
    np.testing.assert_allclose(still.circle_center[-2:][still.circle_valid[-2:]], [[-2.0, 0.0]])
    for xp in (np, jnp):
        moved = LA.with_remembered(none._replace(**{k: xp.asarray(v) for k, v in none._asdict().items()}),
                                   xp.asarray(points), xp.asarray(valid), xp.asarray(pose), fov, 2, xp,
                                   xp.asarray(velocity), 2.0)
        centers, ok = np.asarray(moved.circle_center[-2:]), np.asarray(moved.circle_valid[-2:])
        assert ok.all()  # (3, 6) lies 63 deg off the bow: out of a 120-deg view
        got = {tuple(np.round(c, 6)) for c in centers}
        assert got == {(3.0, 6.0), (-2.0, 0.0)}
        np.testing.assert_allclose(np.sort(np.asarray(moved.circle_velocity[-2:])[:, 1]), [0.0, 3.0], atol=1e-6)
    shifted = LA.remember(points, valid, points[0] + 1.0, valid[0], np, velocity, velocity[0] + 1.0)
    assert len(shifted) == 3
    np.testing.assert_allclose(shifted[2][0], velocity[0] + 1.0)


def test_a_remembered_return_beside_the_hull_stops_a_turn_into_it():
    """A return seen earlier now lies abeam to port, outside the view: a hard port turn
    sweeps through it. Without the memory the check lets the agent's port turn stand; with
    the remembered disc it replaces it."""
    params = get_preset("agv").params
    start = start_of((0.0, 0.0, 0.0), 0.5)
    none = obstacles()
    memory = (np.array([[[0.3, 0.6]]]), np.array([[True]]))
    beside = LA.with_remembered(none, *memory, start.pose, params.lidar.fov, 1)
    assert beside.circle_valid[-1]
    check = LA.LookaheadParams()
    alone, overridden = LA.check_action("diff_drive", params, check, start, none, 0, np.array([20.0, 0.0]), 10, 5,
                                        0.1)
    assert int(alone) == 0 and not overridden
    action, overridden = LA.check_action("diff_drive", params, check, start, beside, 0, np.array([20.0, 0.0]), 10,
                                         5, 0.1)
    assert overridden and int(action) != 0


def test_the_drift_estimate_settles_on_the_current_across_the_heading_and_water_velocity_inverts_it():
    """A hull holding its heading in a steady current: the estimate approaches the current's
    part across the heading as 1 - exp(-t / tau), and ``water_velocity`` less a known
    current gives back the body velocity that ``vehicles.ground_velocity`` was made from."""
    from jaxnav.vehicles import ground_velocity

    heading, current = 0.6, np.array([0.3, -0.1])
    state = VehicleState(pose=np.array([0.0, 0.0, heading]), velocity=np.array([1.2, 0.15, 0.0]))
    ground = ground_velocity(state, current)
    u, v = LA.water_velocity(ground, heading, current)
    np.testing.assert_allclose([u, v], [1.2, 0.15], atol=1e-12)
    across = np.array([-math.sin(heading), math.cos(heading)])
    steady = ground_velocity(state._replace(velocity=np.array([1.2, 0.0, 0.0])), current)
    estimate = np.zeros(2)
    for _ in range(40):
        estimate = LA.drift_estimate(estimate, steady, heading, 0.5)
    share = 1.0 - math.exp(-20.0 / LA.DRIFT_TIME_CONSTANT_S)
    np.testing.assert_allclose(estimate, share * (current @ across) * across, atol=1e-12)


@pytest.mark.parametrize("vehicle", ["wamv", "bream"])
def test_steady_leeway_is_the_sway_a_hull_settles_at_in_a_wind_and_leaves_the_current_to_the_drift(vehicle):
    """A hull holding its heading (a PD loop on its thrusters' difference) in a steady wind
    and current, integrated by ``vehicles.vessel_step`` for 300 s until it settles (the
    WAM-V's linear sway damping, BREAM's quadratic too): ``steady_leeway`` of its wind and
    velocity over ground is its sway through the water (closed form against the integrated
    model, to 1e-6 m/s), and the drift estimate less it settles on the current's part
    across the heading alone (without it, on the current and the leeway: 0.4-1 m/s off)."""
    from jaxnav.vehicles import ground_velocity, vessel_step

    dynamics = get_preset(vehicle).params.dynamics
    wind, current = np.array([3.0, -8.0]), np.array([0.2, -0.1])
    state = VehicleState(pose=np.array([0.0, 0.0, 0.7]), velocity=np.zeros(3))
    for _ in range(3000):
        turn = 200.0 * (0.7 - state.pose[2]) - 100.0 * state.velocity[2]
        state = vessel_step(dynamics, state, np.array([60.0 - turn, 60.0 + turn]), wind, current, 0.1)
    assert abs(state.velocity[2]) < 1e-9  # settled
    heading = state.pose[2]
    ground = ground_velocity(state, current)
    across = np.array([-math.sin(heading), math.cos(heading)])
    leeway = LA.steady_leeway(dynamics, wind, ground, heading)
    np.testing.assert_allclose(leeway, state.velocity[1] * across, atol=1e-6)
    assert abs(state.velocity[1]) > 0.1  # the wind does push the hull sideways
    with_leeway, without = np.zeros(2), np.zeros(2)
    for _ in range(2000):  # 1,000 s: 50 time constants
        with_leeway = LA.drift_estimate(with_leeway, ground, heading, 0.5, leeway=leeway)
        without = LA.drift_estimate(without, ground, heading, 0.5)
    np.testing.assert_allclose(with_leeway, (current @ across) * across, atol=1e-6)
    assert np.linalg.norm(without - (current @ across) * across) > 0.1


def test_current_filter_is_the_regularised_least_squares_of_its_readings_when_the_current_holds(monkeypatch):
    """With no wander the Kalman filter's estimate and covariance are those of batch least
    squares on every reading so far, with its prior as a Tikhonov term (an independent
    closed form, to 1e-12): the cross-heading readings of 30 headings and a leeway taken out."""
    monkeypatch.setattr(LA, "CURRENT_WANDER_MPS", 0.0)
    rng = np.random.default_rng(3)
    headings = rng.uniform(-math.pi, math.pi, 30)
    grounds = rng.normal(0.0, 1.0, (30, 2))
    leeways = rng.normal(0.0, 0.2, (30, 2))
    estimate, covariance = LA.current_prior(np, np.float64)
    rows, readings = [], []
    for heading, ground, leeway in zip(headings, grounds, leeways):
        estimate, covariance = LA.current_filter(estimate, covariance, ground, heading, 0.5, np, leeway)
        across = np.array([-math.sin(heading), math.cos(heading)])
        rows.append(across)
        readings.append(across @ (ground - leeway))
    a, z = np.array(rows), np.array(readings)
    information = np.eye(2) / LA.CURRENT_PRIOR_MPS ** 2 + a.T @ a / LA.LATERAL_READING_MPS ** 2
    np.testing.assert_allclose(covariance, np.linalg.inv(information), atol=1e-12)
    np.testing.assert_allclose(estimate, np.linalg.solve(information, a.T @ z / LA.LATERAL_READING_MPS ** 2),
                               atol=1e-12)


def test_current_filter_knows_the_whole_current_after_a_turn_where_the_drift_average_forgets_it():
    """A WAM-V (``vehicles.vessel_step``, a PD loop on its heading) holds one heading for
    200 s in a 0.39 m/s current, turns 90 deg and holds the new one for 60 s. The current
    filter, read every 0.5 s from the velocity over ground, then has the current whole to
    0.05 m/s; ``drift_estimate`` has only the new heading's cross part, with what the first
    leg told decayed (more than 0.2 m/s off; 0.29 measured)."""
    from jaxnav.vehicles import ground_velocity, vessel_step

    dynamics = get_preset("wamv").params.dynamics
    current, wind = np.array([0.3, -0.25]), np.zeros(2)
    state = VehicleState(pose=np.array([0.0, 0.0, 0.2]), velocity=np.zeros(3))
    average = np.zeros(2)
    estimate, covariance = LA.current_prior(np, np.float64)
    for step in range(2600):
        target = 0.2 if step < 2000 else 0.2 + math.pi / 2
        turn = 200.0 * math.remainder(target - state.pose[2], math.tau) - 100.0 * state.velocity[2]
        state = vessel_step(dynamics, state, np.array([60.0 - turn, 60.0 + turn]), wind, current, 0.1)
        if step % 5 == 4:
            ground, heading = ground_velocity(state, current), state.pose[2]
            # The hull's own sway is part of each reading, as it is on the water.
            average = LA.drift_estimate(average, ground, heading, 0.5)
            estimate, covariance = LA.current_filter(estimate, covariance, ground, heading, 0.5, np)
    assert np.linalg.norm(estimate - current) < 0.05  # 0.042: the hull's sway in the turn read as current
    assert np.linalg.norm(average - current) > 0.2
    assert np.all(np.linalg.eigvalsh(covariance) > 0)


@pytest.mark.parametrize("known", [True, False])
def test_predicted_futures_in_a_wind_are_the_simulators_where_the_wind_is_known(known):
    """The WAM-V at cruise on a clear leg in a 10 m/s quartering wind and a 0.3 m/s current,
    every plan through the real environment and through ``predict`` with the gate held
    open, from the true velocity and current: given the wind (``Start.wind``) the plans end
    within 0.1 m of the simulator's over 6 s; without it (session 43's model) they miss by
    more than 0.5 m (session 44: the oracle's rule on that model collided in 53 of 300
    ``wind_current`` episodes, against the agent's 51 alone)."""
    wind, current = [6.0, 8.0], [0.0, -0.3]
    env = NavEnv("wamv", builtins=[])
    scenario = parse_scenario({"name": "line", "domain": "asv", "vehicle": "wamv", "waypoints": [[0, 0], [300, 0]],
                               "obstacles": [], "wind": wind, "current": current})
    params = env.make_params(ask_always=1.0, max_control_steps=5000)
    _, state = env.reset_to(jax.random.key(0), params, *env.scenario_arrays(scenario))
    step = jax.jit(lambda k, s, a: env.step_env(k, s, a, params)[1])
    for i in range(20):
        state = step(jax.random.key(i), state, jnp.int32(2))
    horizon = 6
    actions = LA.plans(horizon)
    preset = get_preset("wamv").params
    always = preset._replace(autonomy=preset.autonomy._replace(safety_threshold=math.inf))
    vehicle = state.sim.vehicle
    f64 = lambda x: np.asarray(x, np.float64)  # noqa: E731
    start = LA.Start(pose=f64(vehicle.pose), velocity=f64(vehicle.velocity),
                     frontseat=jax.tree.map(f64, state.sim.autonomy.frontseat), current=f64(current),
                     leg_start=np.zeros(2), leg_end=np.array([300.0, 0.0]),
                     y_int=f64(state.sim.autonomy.guidance.y_int), release_ticks=np.float64(1.0),
                     wind=f64(wind) if known else None)
    _, _, end = LA.predict(env.kind, always, start, obstacles(), actions, env.agent_period_steps, 0.1, np)
    worst = 0.0
    for plan, action_row in enumerate(actions):
        s = state
        for t in range(horizon):
            s = step(jax.random.key(100 + t), s, jnp.int32(action_row[t]))
        worst = max(worst, float(np.linalg.norm(end[:, plan] - np.asarray(s.sim.vehicle.pose[:2]))))
    assert worst < 0.1 if known else worst > 0.5


def test_where_no_plan_keeps_the_margin_a_clear_proposal_stands_only_when_deferring(monkeypatch):
    """The decision rule alone, on made-up plan outcomes (``predict`` replaced): every plan
    but one of the proposal's (action 1) collides or keeps less than the margin. The
    proposal's clear plan keeps 0.05 m, another action's 0.1 m. Without deferring the check
    takes the wider plan; with it the proposal stands. A proposal whose every plan collides
    gives way either way."""
    horizon = 10
    first = LA.plans(horizon)[:, 0]
    gap = np.where(first == 1, 0.05, np.where(first == 3, 0.1, -1.0))
    gap[np.flatnonzero(first == 1)[1:]] = -1.0  # one clear plan of the proposal's
    hit = np.where(gap > 0, LA.NO_HIT, 2.0)
    monkeypatch.setattr(LA, "predict", lambda *a, **k: (gap, hit, np.zeros((2, first.size))))
    params = get_preset("agv").params
    start = start_of((0.0, 0.0, 0.0), 0.5)
    goal = np.array([20.0, 0.0])
    decide = lambda proposal, defer: LA.check_action(  # noqa: E731
        "diff_drive", params, LA.LookaheadParams(defer_when_tight=defer), start, obstacles(), proposal, goal,
        horizon, 5, 0.1)
    assert [int(a) for a in decide(1, 0.0)] == [3, 1]
    assert [int(a) for a in decide(1, 1.0)] == [1, 0]
    assert [int(a) for a in decide(0, 1.0)] == [3, 1]


def test_the_three_vehicle_readings_rebuild_the_velocity_over_ground():
    """``read_velocity``: whatever the reading, its surge and sway through the water plus its
    current give back the velocity over ground; "sway" of a hull in still water is its body
    velocity, "ground" has no sway, "drift" keeps the given estimate as the current."""
    from jaxnav.vehicles import ground_velocity

    heading = -1.1
    state = VehicleState(pose=np.array([0.0, 0.0, heading]), velocity=np.array([0.9, -0.2, 0.0]))
    ground = ground_velocity(state, np.zeros(2))
    drift = np.array([0.05, 0.1])
    for reading in ("ground", "sway", "drift"):
        surge, sway, current = LA.read_velocity(reading, ground, heading, drift)
        rebuilt = ground_velocity(state._replace(velocity=np.array([surge, sway, 0.0])), current)
        np.testing.assert_allclose(rebuilt, ground, atol=1e-12, err_msg=reading)
    np.testing.assert_allclose(LA.read_velocity("sway", ground, heading, drift)[:2], [0.9, -0.2], atol=1e-12)
    assert LA.read_velocity("ground", ground, heading, drift)[1] == 0.0
    np.testing.assert_array_equal(LA.read_velocity("drift", ground, heading, drift)[2], drift)


def test_the_path_followers_course_counts_only_until_the_gate_would_open():
    """A WAM-V on its leg towards a buoy 12 m ahead, the gate closed at the start: with a
    2 m threshold the hull (bow 2.45 m from the LiDAR) touches the buoy before the gate
    opens, so ``mission_course`` reports the collision (the hull at 1.5 m/s closes the
    8.55 m in 5.7 s) and ``check_closed`` opens the gate for the plan that collides latest
    (none keeps clear: the 2 m gate closes after the first tick and hands the hull back to
    the leg); with
    the preset's 10 m threshold the gate opens at 10 m first, so nothing counts. A buoy
    off the course is no reason to open it."""
    params = get_preset("wamv").params
    tight = params._replace(autonomy=params.autonomy._replace(safety_threshold=2.0))
    start = start_of((0.0, 0.0, 0.0), 1.5, "wamv", leg_end=(200.0, 0.0))
    ahead = obstacles(circles=[((12.0, 0.0), 1.0, (0.0, 0.0))])
    objective = np.array([200.0, 0.0])
    gap, hit, _ = LA.mission_course(VESSEL, tight, start, ahead, 20, 5, 0.1, np)
    assert 5.0 <= hit <= 6.5 and gap <= 0.0
    action, forced = LA.check_closed(VESSEL, tight, LA.LookaheadParams(margin_m=1.0), start, ahead, objective, 20, 5,
                                     0.1, np)
    assert forced and action >= LA.FORCE_OPEN and action - LA.FORCE_OPEN != 2
    gap, plan_hit, _ = LA.predict(VESSEL, tight, start, ahead, LA.plans(20), 5, 0.1, np)
    assert plan_hit[LA.plans(20)[:, 0] == action - LA.FORCE_OPEN].max() == plan_hit.max() > hit
    gap, hit, _ = LA.mission_course(VESSEL, params, start, ahead, 20, 5, 0.1, np)
    assert hit >= LA.NO_HIT and 6.5 < gap < 7.5  # counted only for the first second, before the gate opens
    assert not LA.check_closed(VESSEL, params, LA.LookaheadParams(margin_m=1.0), start, ahead, objective, 20, 5, 0.1,
                               np)[1]
    aside = obstacles(circles=[((8.0, 9.0), 1.0, (0.0, 0.0))])
    assert not LA.check_closed(VESSEL, tight, LA.LookaheadParams(margin_m=1.0), start, aside, objective, 20, 5, 0.1,
                               np)[1]
    # JAX runs it as NumPy does.
    f32 = lambda t: jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if np.asarray(x).dtype.kind == "f"  # noqa: E731
                                 else jnp.asarray(x), t)
    got = jax.jit(lambda s, o: LA.check_closed(VESSEL, f32(tight), LA.LookaheadParams(margin_m=1.0), s, o,
                                               jnp.asarray(objective, jnp.float32), 20, 5, 0.1, jnp))(
        f32(start), f32(ahead))
    assert int(got[0]) == int(action) and bool(got[1])


def test_per_beam_memory_keeps_each_beams_newest_return_out_of_view():
    """``with_remembered(per_beam=True)``: of two remembered scans (newest first), each beam
    offers its newest return that lies out of view now, so a beam seen in view last tick
    offers the tick before's; the nearest of the K scans' returns pick otherwise (here the
    same spot twice). NumPy and JAX alike."""
    fov = math.radians(120.0)
    points = np.array([[[-2.0, 0.5], [3.0, 0.0], [0.0, 0.0]], [[-2.0, 1.0], [-3.0, 0.0], [-1.0, -2.0]]])
    valid = np.array([[True, True, False], [True, True, True]])
    pose = np.zeros(3)
    for xp in (np, jnp):
        got = LA.with_remembered(jax.tree.map(xp.asarray, obstacles()), xp.asarray(points), xp.asarray(valid),
                                 xp.asarray(pose), fov, 3, xp, per_beam=True)
        picked = np.asarray(got.circle_center[-3:])[np.asarray(got.circle_valid[-3:])]
        assert {tuple(p) for p in picked.tolist()} == {(-2.0, 0.5), (-3.0, 0.0), (-1.0, -2.0)}
    nearest = LA.with_remembered(obstacles(), points, valid, pose, fov, 3, np)
    assert {tuple(p) for p in nearest.circle_center[-3:].tolist()} == {(-2.0, 0.5), (-2.0, 1.0), (-1.0, -2.0)}


def test_the_vehicle_skips_the_closed_gates_course_only_where_nothing_can_reach_it():
    """``check_closed`` on NumPy predicts nothing where every obstacle is out of reach
    (``_out_of_reach``: farther than both can close at twice the cruise speed and its own
    over the horizon). Wherever it says so, the course it skips keeps the margin."""
    params = get_preset("wamv").params
    start = start_of((0.0, 0.0, 0.3), 1.5, "wamv", leg_end=(200.0, -20.0))
    rng = np.random.default_rng(11)
    skipped = 0
    for _ in range(40):
        centre = rng.uniform(-40, 40, 2)
        velocity = rng.uniform(-0.5, 0.5, 2)
        end = centre + rng.uniform(-3, 3, 2)
        world = obstacles(circles=[(tuple(centre), 1.0, tuple(velocity))],
                          segments=[(tuple(centre + 2.0), tuple(end + 2.0), tuple(velocity))])
        if LA._out_of_reach(params, start, world, 10.0, 1.0):
            skipped += 1
            assert LA.mission_course(VESSEL, params, start, world, 20, 5, 0.1, np)[0] >= 1.0
            assert not LA.check_closed(VESSEL, params, LA.LookaheadParams(margin_m=1.0), start, world,
                                       np.array([200.0, -20.0]), 20, 5, 0.1, np)[1]
    assert 5 <= skipped <= 35
    assert LA._out_of_reach(params, start, obstacles(), 10.0, 1.0)  # an empty world


def test_the_courses_grace_counts_the_ticks_after_the_gate_would_open():
    """The buoy 12 m ahead of the WAM-V with the preset's 10 m gate (above: nothing counts
    after the first second): ``grace_ticks`` 2 counts a second more (the gap 1.5 m/s x 1 s
    narrower, still clear), a grace over the horizon counts the whole course and meets the
    buoy as the tight gate's course does; 0 is the course as before, bit for bit."""
    params = get_preset("wamv").params
    start = start_of((0.0, 0.0, 0.0), 1.5, "wamv", leg_end=(200.0, 0.0))
    ahead = obstacles(circles=[((12.0, 0.0), 1.0, (0.0, 0.0))])
    none = LA.mission_course(VESSEL, params, start, ahead, 20, 5, 0.1, np)
    assert [float(x) for x in LA.mission_course(VESSEL, params, start, ahead, 20, 5, 0.1, np, 0.0)[:2]] == \
        [float(none[0]), float(none[1])]
    gap, hit, _ = LA.mission_course(VESSEL, params, start, ahead, 20, 5, 0.1, np, 2.0)
    assert hit >= LA.NO_HIT and none[0] - 1.8 < gap < none[0] - 1.2
    gap, hit, _ = LA.mission_course(VESSEL, params, start, ahead, 20, 5, 0.1, np, 40.0)
    assert 5.0 <= hit <= 6.5 and gap <= 0.0
    wide = LA.LookaheadParams(margin_m=1.0, course_grace_ticks=40.0)
    assert LA.check_closed(VESSEL, params, wide, start, ahead, np.array([200.0, 0.0]), 20, 5, 0.1, np)[1]
    # JAX (float32) runs the grace and the carried plans as NumPy does.
    f32 = lambda t: jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if np.asarray(x).dtype.kind == "f"  # noqa: E731
                                 else jnp.asarray(x), t)
    got = jax.jit(lambda p, s, o: LA.mission_course(VESSEL, p, s, o, 20, 5, 0.1, jnp, 2.0))(
        f32(params), f32(start), f32(ahead))
    np.testing.assert_allclose(float(got[0]), float(LA.mission_course(VESSEL, params, start, ahead, 20, 5, 0.1, np,
                                                                      2.0)[0]), atol=1e-3)
    tight = params._replace(autonomy=params.autonomy._replace(safety_threshold=2.0))
    want = LA.predict(VESSEL, tight, start, ahead, LA.plans(20), 5, 0.1, np, forced_ticks=8.0)
    got = jax.jit(lambda p, s, o: LA.predict(VESSEL, p, s, o, jnp.asarray(LA.plans(20)), 5, 0.1, jnp,
                                             forced_ticks=8.0))(f32(tight), f32(start), f32(ahead))
    np.testing.assert_allclose(np.asarray(got[0]), want[0], atol=1e-3)
    np.testing.assert_array_equal(np.asarray(got[1]) < LA.NO_HIT, want[1] < LA.NO_HIT)


def test_plans_carried_through_a_closed_gate_are_plans_with_the_gate_held_open():
    """``predict``'s forced_ticks: for that many ticks the plan's actions are taken whatever
    the predicted gate. Over the whole horizon that is the gate held open (an infinite
    threshold), to the last bit; 1 is the plans as before. With the WAM-V's 2 m gate and
    the buoy ahead, no plan of one forced tick keeps clear (the gate closes and hands the
    hull back to the leg), while a turn carried for 8 ticks does, and ``check_closed``
    with ``closed_hold_ticks`` 8 opens the gate for one that clears."""
    params = get_preset("wamv").params
    tight = params._replace(autonomy=params.autonomy._replace(safety_threshold=2.0))
    always = params._replace(autonomy=params.autonomy._replace(safety_threshold=math.inf))
    start = start_of((0.0, 0.0, 0.0), 1.5, "wamv", leg_end=(200.0, 0.0))
    ahead = obstacles(circles=[((12.0, 0.0), 1.0, (0.0, 0.0))])
    actions = LA.plans(20)
    held = LA.predict(VESSEL, tight, start, ahead, actions, 5, 0.1, np, forced_ticks=20.0)
    opened = LA.predict(VESSEL, always, start, ahead, actions, 5, 0.1, np)
    for a, b in zip(held, opened):
        np.testing.assert_array_equal(a, b)
    default = LA.predict(VESSEL, tight, start, ahead, actions, 5, 0.1, np)
    for a, b in zip(default, LA.predict(VESSEL, tight, start, ahead, actions, 5, 0.1, np, forced_ticks=1.0)):
        np.testing.assert_array_equal(a, b)
    assert np.all(default[1] < LA.NO_HIT)
    gap8, hit8, _ = LA.predict(VESSEL, tight, start, ahead, actions, 5, 0.1, np, forced_ticks=8.0)
    assert np.any((hit8 >= LA.NO_HIT) & (gap8 >= 1.0))
    check = LA.LookaheadParams(margin_m=1.0, closed_hold_ticks=8.0)
    action, forced = LA.check_closed(VESSEL, tight, check, start, ahead, np.array([200.0, 0.0]), 20, 5, 0.1, np)
    chosen = actions[:, 0] == action - LA.FORCE_OPEN
    assert forced and np.any(chosen & (hit8 >= LA.NO_HIT) & (gap8 >= 1.0))
