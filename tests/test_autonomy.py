"""Algorithm 1 gating, temporary waypoints, the Eq. 6 observation and scan resampling."""

import math

import numpy as np
import pytest

from jaxnav import ACTION_OFFSETS_DEG, autonomy, geo, presets
from jaxnav.autonomy import AutonomyParams, build_observation, gate_open, resample_scan
from jaxnav.ilos import Path

A = AutonomyParams(safety_threshold=1.0, waypoint_distance=2.0, max_range=3.0)


def test_gate_opens_at_or_below_the_threshold():
    assert gate_open(A, np.array([3.0, 1.0, 2.0]))
    assert gate_open(A, np.array([3.0, 0.99, 2.0]))
    assert not gate_open(A, np.array([3.0, 1.0001, 2.0]))


@pytest.mark.parametrize("action", range(5))
def test_action_to_waypoint_bearing_enu_and_geodetic(action):
    heading = math.radians(30.0)
    wp = autonomy.temporary_waypoint(np.array([5.0, -2.0]), heading, action, 2.0)
    offset = math.radians(ACTION_OFFSETS_DEG[action])
    np.testing.assert_allclose(wp, [5.0 + 2 * math.cos(heading + offset), -2.0 + 2 * math.sin(heading + offset)],
                               atol=1e-12)
    # Geodetic twin (Eq. 8-10) lands on the same point after ENU conversion, to a millimetre.
    origin = (40.43, -86.86)
    lat, lon = geo.enu_to_geodetic(5.0, -2.0, *origin)
    lat2, lon2 = autonomy.temporary_waypoint_geodetic(lat, lon, geo.yaw_to_compass(heading), action, 2.0)
    east, north = geo.geodetic_to_enu(lat2, lon2, *origin)
    assert math.hypot(east - wp[0], north - wp[1]) < 1e-3


def test_observation_layout_and_bounds():
    rng = np.random.default_rng(0)
    for _ in range(500):
        ranges = rng.uniform(0, 3.0, 24)
        obs = build_observation(A, ranges, rng.uniform(-500, 500, 2), rng.uniform(-10, 10), rng.uniform(-500, 500, 2))
        assert obs.shape == (28,) and np.all((obs >= 0) & (obs <= 1)) and np.all(np.isfinite(obs))
    ranges = np.full(24, 3.0)
    ranges[5] = 0.6
    obs = build_observation(A, ranges, np.zeros(2), 0.0, np.array([0.0, 6.0]))
    assert abs(obs[0] - (math.pi / 2 + math.pi) / (2 * math.pi)) < 1e-9  # goal 90 deg to the left
    assert abs(obs[1] - 6.0 / (autonomy.DISTANCE_SCALE * 3.0)) < 1e-9
    assert abs(obs[2] - (5.5 / 24)) < 1e-9 and abs(obs[3] - 0.2) < 1e-9
    np.testing.assert_allclose(obs[4:], ranges / 3.0)


def test_the_scan_history_follows_eq6_newest_first_under_numpy_and_jax():
    import jax.numpy as jnp

    rng = np.random.default_rng(1)
    scans = [rng.uniform(0.0, 4.0, 24) for _ in range(4)]  # some beyond the 3 m range: clipped
    history = autonomy.initial_history(scans[0], 2, np)
    assert history.shape == (2, 24) and np.array_equal(history, [scans[0], scans[0]])
    for scan in scans[1:]:
        history = autonomy.push_history(history, scan, np)
    np.testing.assert_array_equal(history, [scans[3], scans[2]])  # the oldest dropped out
    position, heading, goal = np.array([1.0, 2.0]), 0.3, np.array([9.0, -4.0])
    obs = build_observation(A, scans[0], position, heading, goal, history=history)
    plain = build_observation(A, scans[0], position, heading, goal)
    assert obs.shape == (autonomy.observation_size(24, 2),) == (76,)
    np.testing.assert_array_equal(obs[:28], plain)
    np.testing.assert_allclose(obs[28:52], np.clip(scans[3] / 3.0, 0, 1), rtol=1e-6)
    np.testing.assert_allclose(obs[52:], np.clip(scans[2] / 3.0, 0, 1), rtol=1e-6)
    traced = build_observation(A, jnp.asarray(scans[0]), jnp.asarray(position), jnp.float32(heading),
                               jnp.asarray(goal), jnp, history=jnp.asarray(history))
    np.testing.assert_allclose(np.asarray(traced), obs, atol=1e-6)
    pushed = autonomy.push_history(jnp.asarray(history), jnp.asarray(scans[1]), jnp)
    np.testing.assert_allclose(np.asarray(pushed), [scans[1], scans[3]], rtol=1e-6)
    # No history: nothing appended, and the width gives the history back.
    assert autonomy.push_history(np.zeros((0, 24)), scans[0], np).shape == (0, 24)
    assert [autonomy.history_for_width(autonomy.observation_size(24, h), 24) for h in range(4)] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="not Eq. 6 plus whole scans"):
        autonomy.history_for_width(30, 24)


def test_resample_a_1081_beam_270_degree_scan():
    n, fov_raw = 1081, math.radians(270.0)
    inc = fov_raw / (n - 1)
    raw = np.full(n, 10.0)
    angles = -fov_raw / 2 + inc * np.arange(n)
    raw[np.abs(angles - math.radians(10.0)) < math.radians(1.0)] = 1.2  # an obstacle 10 deg left
    raw[np.abs(angles + math.radians(100.0)) < math.radians(2.0)] = 0.3  # outside the agent FOV
    raw[500:505] = np.nan
    raw[600:602] = np.inf
    raw[700:703] = -1.0
    raw[710] = 0.0
    sectors, diag = resample_scan(raw, -fov_raw / 2, inc, 24, math.radians(120.0), 3.0)
    assert sectors.shape == (24,)
    assert int(diag.invalid) == 4 and int(diag.no_return) == 7
    expected = np.full(24, 3.0)
    expected[14] = 1.2  # sector 14 spans [10, 15) degrees
    expected[13] = 1.2  # the 1-degree band reaches 9 degrees, inside sector 13 [5, 10)
    np.testing.assert_allclose(sectors, expected)
    # The agent-resolution scan of the same world through the full stack stays in [0, 1].
    obs = build_observation(A, sectors, np.zeros(2), 0.0, np.array([5.0, 0.0]))
    assert np.all((obs >= 0) & (obs <= 1))


def test_control_step_arms_and_drops_the_temporary_waypoint():
    preset = presets.AGV
    path = Path(points=np.array([[0.0, 0.0], [20.0, 0.0]]), count=np.int32(2))
    state = autonomy.autonomy_init(np.zeros(2), 0.0)
    near = np.full(24, 3.0)
    near[12] = 0.8
    far = np.full(24, 3.0)
    # Algorithm 1 as printed: the waypoint goes at the first tick with the gate closed.
    vehicle = preset.params
    args = (preset.kind, vehicle._replace(autonomy=vehicle.autonomy._replace(release_ticks=0.0)))
    _, s, (_, _, active) = autonomy.control_step(*args, state, near, np.zeros(2), 0.0, 0.5, path, 0, False, 0.1)
    assert not active and not s.has_temp  # gate open between ticks: wait for the tick
    _, s, (desired, _, active) = autonomy.control_step(*args, s, near, np.zeros(2), 0.0, 0.5, path, 0, True, 0.1)
    assert active and s.has_temp
    np.testing.assert_allclose(s.temp_waypoint, [2 * math.cos(math.radians(80)), 2 * math.sin(math.radians(80))])
    assert abs(desired - math.radians(80.0)) < 1e-9  # LOS straight at the temporary waypoint
    _, s, (desired, _, active) = autonomy.control_step(*args, s, far, np.zeros(2), 0.0, 0.5, path, 0, False, 0.1)
    assert active and s.has_temp  # the gate closed between ticks: the waypoint is held to the next tick
    assert abs(desired - math.radians(80.0)) < 1e-9
    _, s, (desired, _, active) = autonomy.control_step(*args, s, far, np.zeros(2), 0.0, 0.5, path, 0, True, 0.1)
    assert not active and not s.has_temp and desired == 0.0  # at the tick: re-affixed to the mission leg


@pytest.mark.parametrize("release_ticks", [1, 2])
def test_release_ticks_hold_the_last_waypoint_without_consulting_the_agent(release_ticks):
    preset = presets.AGV
    path = Path(points=np.array([[0.0, 0.0], [20.0, 0.0]]), count=np.int32(2))
    near = np.full(24, 3.0)
    near[12] = 0.8
    far = np.full(24, 3.0)
    vehicle = preset.params
    args = (preset.kind, vehicle._replace(autonomy=vehicle.autonomy._replace(release_ticks=float(release_ticks))))
    step = lambda s, ranges, action: autonomy.control_step(*args, s, ranges, np.zeros(2), 0.0, 0.5, path, action,
                                                           True, 0.1)
    _, s, (_, _, active) = step(autonomy.autonomy_init(np.zeros(2), 0.0), near, 0)
    assert active and s.closed_ticks == 0
    held = s.temp_waypoint.copy()
    for k in range(1, release_ticks + 1):
        # The gate is closed; the action given (4: the other way) must not be taken.
        _, s, (desired, _, active) = step(s, far, 4)
        assert active and s.closed_ticks == k
        np.testing.assert_array_equal(s.temp_waypoint, held)
        assert abs(desired - math.radians(80.0)) < 1e-9
    _, s, (desired, _, active) = step(s, far, 4)
    assert not active and desired == 0.0  # handed back to the mission leg
    # The gate opening again consults the agent at once and restarts the count.
    _, s, (_, _, active) = step(s, near, 4)
    assert active and s.closed_ticks == 0
    np.testing.assert_allclose(s.temp_waypoint, [2 * math.cos(math.radians(-80)), 2 * math.sin(math.radians(-80))])


def test_scan_memory_moves_remembered_returns_with_the_vehicle():
    """A return remembered from one pose lands, seen from the next, in the sector and at
    the range plain geometry gives (a loop over points); NumPy and JAX agree; the memory
    never hides a nearer return of the present scan and forgets after K ticks."""
    import jax.numpy as jnp

    fov, max_range, beams = math.radians(120.0), 15.0, 24
    angles = autonomy.beam_angles(beams, fov)
    first = np.full(beams, max_range)
    first[[5, 12, 20]] = [6.0, 9.0, 4.0]
    memory = autonomy.remember(autonomy.empty_memory(2, beams, np, np.float64), first, np.array([1.0, 2.0]), 0.3,
                               fov, max_range)
    position, heading = np.array([2.0, 2.5]), 0.45
    now = np.full(beams, max_range)
    now[0] = 2.0
    merged = autonomy.recall(memory, now, position, heading, fov, max_range)
    expected = now.copy()
    for i in (5, 12, 20):
        point = np.array([1.0, 2.0]) + first[i] * np.array([math.cos(0.3 + angles[i]), math.sin(0.3 + angles[i])])
        rel = point - position
        bearing = math.atan2(rel[1], rel[0]) - heading
        sector = math.floor((bearing + fov / 2) / (fov / beams))
        if 0 <= sector < beams:
            expected[sector] = min(expected[sector], math.hypot(*rel))
    np.testing.assert_allclose(merged, expected, atol=1e-12)
    assert np.sum(merged < max_range) == 4
    jax_memory = autonomy.ScanMemory(jnp.asarray(memory.points, jnp.float32), jnp.asarray(memory.valid))
    got = autonomy.recall(jax_memory, jnp.asarray(now, jnp.float32), jnp.asarray(position, jnp.float32),
                          jnp.float32(heading), fov, max_range)
    np.testing.assert_allclose(np.asarray(got), expected, atol=1e-4)
    # Two more ticks of clear scans: the returns are forgotten.
    clear = np.full(beams, max_range)
    for _ in range(2):
        memory = autonomy.remember(memory, clear, position, heading, fov, max_range)
    np.testing.assert_array_equal(autonomy.recall(memory, clear, position, heading, fov, max_range), clear)


def test_the_closing_speed_is_what_the_vehicles_own_motion_does_not_explain():
    # A still point 1.2 m away at 30 deg off the bow, the vehicle at 0.5 m/s for 0.5 s:
    # the range shrinks by 0.5 x 0.5 x cos 30 deg (to first order), so nothing is left;
    # the same point coming at the vehicle at 0.3 m/s adds 0.3 m/s.
    heading, bearing, speed, dt = 0.4, 0.4 + math.radians(30.0), 0.5, 0.5
    own = speed * dt * math.cos(math.radians(30.0))
    estimate = lambda prev, now, b_prev=bearing: autonomy.closing_speed_estimate(prev, b_prev, now, bearing, dt, speed,
                                                                                 heading, 3.0, np)
    assert abs(estimate(1.2 + own, 1.2)) < 1e-12
    assert abs(estimate(1.2 + own + 0.3 * dt, 1.2) - 0.3) < 1e-12
    # The same geometry cast exactly: a point target (tiny circle) at 30 deg, the vehicle
    # driven 0.25 m along its heading: the closing speed is the second-order remainder only.
    target = np.array([1.2 * math.cos(bearing), 1.2 * math.sin(bearing)])
    moved = speed * dt * np.array([math.cos(heading), math.sin(heading)])
    before, after = 1.2, float(np.linalg.norm(target - moved))
    b_after = math.atan2(*(target - moved)[::-1])
    rate = autonomy.closing_speed_estimate(before, bearing, after, b_after, dt, speed, heading, 3.0, np)
    assert abs(rate) < 0.03  # (1 - cos) terms of a 6 deg bearing change
    # Nothing seen at either tick, or two returns 20 deg apart (another obstacle): no estimate.
    assert estimate(1e9, 1.2) == 0.0 and estimate(1.5, 3.0) == 0.0
    assert estimate(1.9, 1.2, bearing + math.radians(20.0)) == 0.0


def _ticks(params, scans, speed=0.5):
    """Agent ticks (every control step a tick) on the given clean scans (24,), the vehicle
    still at the origin heading east: -> list of (has_temp, closing) after each."""
    path = Path(points=np.array([[0.0, 0.0], [20.0, 0.0]]), count=np.int32(2))
    state, out = autonomy.autonomy_init(np.zeros(2), 0.0), []
    for ranges in scans:
        _, state, _ = autonomy.control_step(presets.AGV.kind, params, state, ranges, np.zeros(2), 0.0, speed, path, 0,
                                            True, 0.5)
        out.append((bool(state.has_temp), bool(state.closing)))
    return out


def _scan(centre_range):
    ranges = np.full(24, 3.0)
    ranges[12] = centre_range
    return ranges


def test_an_obstacle_closing_holds_the_waypoint_for_the_closing_release():
    """The ground robot's preset: release 1 tick, 3 for an obstacle closing 0.2 m/s faster
    than the robot's own motion. Ticks 0.5 s apart, the robot reports 0.5 m/s."""
    params = presets.AGV.params
    assert params.autonomy.closing_speed == 0.2 and params.autonomy.closing_release_ticks == 3.0
    far = np.full(24, 3.0)
    # Dead ahead, closing 0.5 m/s faster than the robot (1.0 m/s over 0.5 s: 0.5 m a tick),
    # then out of view: the waypoint is kept for 3 ticks, then handed back.
    coming = _ticks(params, [_scan(1.2), _scan(0.7)] + [far] * 5)
    assert coming[1] == (True, True)
    assert [held for held, _ in coming[2:]] == [True, True, True, False, False]
    assert not coming[-1][1]  # cleared after its release
    # A still obstacle (closing at the robot's own 0.25 m a tick): the usual 1 tick.
    still = _ticks(params, [_scan(1.2), _scan(0.95)] + [far] * 5)
    assert not any(closing for _, closing in still)
    assert [held for held, _ in still[2:]] == [True, False, False, False, False]
    # inf (the vessels' presets): never latched.
    vessel_like = params._replace(autonomy=params.autonomy._replace(closing_speed=math.inf))
    assert not any(closing for _, closing in _ticks(vessel_like, [_scan(1.2), _scan(0.2)] + [far] * 3))
    assert math.isinf(presets.get_preset("wamv").params.autonomy.closing_speed)


def test_the_closing_release_is_the_same_under_jax():
    import jax
    import jax.numpy as jnp

    params = presets.AGV.params
    path = Path(points=jnp.array([[0.0, 0.0], [20.0, 0.0]]), count=jnp.int32(2))
    step = jax.jit(lambda s, r: autonomy.control_step(presets.AGV.kind, params, s, r, jnp.zeros(2), 0.0, 0.5, path, 0,
                                                      True, 0.5)[1])
    state = autonomy.autonomy_init(jnp.zeros(2), 0.0)
    held = []
    for ranges in [_scan(1.2), _scan(0.7)] + [np.full(24, 3.0)] * 5:
        state = step(state, jnp.asarray(ranges, jnp.float32))
        held.append(bool(state.has_temp))
    assert held == [True, True, True, True, True, False, False]


def test_the_gps_filter_is_a_first_order_low_pass_of_the_fix_noise():
    """With exact dead reckoning the estimate's error after each fix is e_k = e_{k-1} +
    w (n_k - e_{k-1}): scipy's first-order IIR filter of the fix errors (the first fix
    taken as it comes), to 1e-12 m; its steady-state spread is sigma sqrt(w / (2 - w))
    (3 % on 200 k fixes). Off (time constant 0), the fix itself, bit for bit."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 1.5, (200_000, 2))
    truth = np.cumsum(np.full((200_000, 2), 0.75), axis=0)  # 1.5 m/s diagonal at 2 Hz
    elapsed, time_constant = 0.5, 2.0
    weight = autonomy.fix_weight(elapsed, time_constant)
    assert weight == pytest.approx(1.0 - math.exp(-0.25), abs=1e-15)
    estimate = truth[0] + noise[0]
    errors = [estimate - truth[0]]
    for k in range(1, 2_000):
        predicted = estimate + (truth[k] - truth[k - 1])
        estimate = autonomy.blend_fix(predicted, truth[k] + noise[k], elapsed, time_constant)
        errors.append(estimate - truth[k])
    reference, _ = lfilter([weight], [1.0, weight - 1.0], noise[1:2_000], axis=0,
                           zi=(1.0 - weight) * noise[:1])
    np.testing.assert_allclose(np.array(errors[1:]), reference, atol=1e-9)
    steady = lfilter([weight], [1.0, weight - 1.0], noise, axis=0)[1_000:]
    np.testing.assert_allclose(steady.std(axis=0), 1.5 * math.sqrt(weight / (2.0 - weight)), rtol=0.03)
    fix = np.array([0.1, 0.7])
    assert np.array_equal(autonomy.blend_fix(np.array([3.0, -2.0]), fix, elapsed, 0.0), fix)
    assert autonomy.fix_weight(elapsed, 0.0) == 1.0


def test_the_vessels_filter_their_gps_and_the_ground_robot_does_not():
    for name in ("wamv", "otter", "bream"):
        assert presets.get_preset(name).params.autonomy.fix_time_constant == presets.VESSEL_FIX_TIME_CONSTANT_S
    assert presets.get_preset("agv").params.autonomy.fix_time_constant == 0.0


def test_a_forced_action_opens_the_gate_at_its_tick_only_under_numpy_and_jax():
    """``FORCE_OPEN`` + an action at a tick with nothing in range arms that action's
    waypoint as an open gate would; between ticks it changes nothing, and the next tick
    without it drops the waypoint (release 0). JAX steps the same."""
    import jax.numpy as jnp

    vehicle = presets.AGV.params
    params = vehicle._replace(autonomy=vehicle.autonomy._replace(release_ticks=0.0))
    path = Path(points=np.array([[0.0, 0.0], [20.0, 0.0]]), count=np.int32(2))
    far = np.full(24, 3.0)
    forced = autonomy.FORCE_OPEN + 4  # -80 deg
    for xp in (np, jnp):
        state = autonomy.autonomy_init(xp.zeros(2), 0.0)
        step = lambda s, a, tick: autonomy.control_step(presets.AGV.kind, params, s, xp.asarray(far), xp.zeros(2),  # noqa: E731
                                                       0.0, 0.5, path, a, tick, 0.1)
        _, s, (_, _, active) = step(state, forced, False)
        assert not bool(active) and not bool(s.has_temp)  # between ticks: nothing
        _, s, (desired, _, active) = step(state, forced, True)
        assert bool(active) and float(s.closed_ticks) == 0.0
        np.testing.assert_allclose(np.asarray(s.temp_waypoint), [2 * math.cos(math.radians(-80)),
                                                                 2 * math.sin(math.radians(-80))], atol=1e-6)
        assert abs(float(desired) - math.radians(-80.0)) < 1e-6
        _, held, (_, _, active) = step(s, forced, False)
        assert bool(active) and np.allclose(np.asarray(held.temp_waypoint), np.asarray(s.temp_waypoint))
        _, s, (_, _, active) = step(held, 4, True)
        assert not bool(active) and float(s.closed_ticks) == 1.0
