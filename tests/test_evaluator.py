"""The evaluator: randomised episodes that differ, the same seed that repeats, nominal runs
equal to the deterministic figures of before, Wilson intervals, and no fixed size caps."""

import dataclasses
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import CONTROL_DT_S
from jaxnav import generator as G
from jaxnav.env import NavEnv
from jaxnav.evaluator import episode_records, shared_evaluator, summarize, wilson_interval
from jaxnav.policy_file import load_policy
from jaxnav.qnet import q_values
from jaxnav.scenarios import Disturbances, load_scenario, parse_scenario, size_bucket

DATA = os.path.join(os.path.dirname(__file__), "data")
# Written by the evaluator before randomised episodes existed (commit a9eb9a9, seed 0,
# 4 episodes of the noise-free replay), for the seed-0 default agent in data/.
BEFORE = {"agv_square": {"episodes": 4, "success": 1.0, "collisions": 0, "waypoints_reached": 4.0,
                         "mission_completed": 1.0, "mean_xte_m": 0.05070623382925987,
                         "mean_xte_active_m": 0.36449337005615234, "max_xte_m": 0.9345932006835938,
                         "sim_time_s": 329.6, "distance_m": 161.44891357421875,
                         "active_fraction": 0.04550970873786408, "mean_return": 4766.70947265625}}


@pytest.fixture(scope="module")
def agent():
    return load_policy(os.path.join(DATA, "agv_policy_s0.npz"))[0]


@pytest.fixture(scope="module")
def evaluator():
    return shared_evaluator("agv", 4)


@pytest.mark.parametrize("k, n, expected", [
    # By hand: centre (p + z^2/2n) / (1 + z^2/n), half-width z sqrt(p(1-p)/n + z^2/4n^2) / (1 + z^2/n).
    (0, 10, (0.0, 3.841459 / 13.841459)),  # 0 of n: upper bound z^2 / (n + z^2)
    (10, 10, (10 / 13.841459, 1.0)),
    (5, 10, (0.236593, 0.763407)),
    (1, 4, (0.045586, 0.699358)),
    (3, 1000, (0.001021, 0.008783)),
])
def test_wilson_interval_matches_a_hand_calculation(k, n, expected):
    np.testing.assert_allclose(wilson_interval(k, n), expected, atol=2e-6)


def test_nominal_equals_the_deterministic_figures_of_before(evaluator, agent):
    result = evaluator.evaluate(agent, load_scenario("builtin:agv_square"), seed=0, nominal=True)
    before = BEFORE["agv_square"]
    for key, value in before.items():
        # Bit for bit on the machine that wrote them; 1e-6 allows another CPU's XLA code.
        assert result[key] == pytest.approx(value, rel=1e-6, abs=0), key
    assert result["collision_ci95"] == wilson_interval(0, 4) and result["timeout_rate"] == 0.0


def test_zero_jitter_randomised_equals_nominal_exactly(evaluator, agent):
    scenario = load_scenario("builtin:agv_square")
    nominal = evaluator.rollout(agent, scenario, seed=0, nominal=True)
    still = evaluator.rollout(agent, scenario, seed=0, disturbances=Disturbances())
    for a, b in zip(nominal, still):
        np.testing.assert_array_equal(a, b)


def test_seeds_differ_episodes_differ_and_the_same_seed_repeats(evaluator, agent):
    scenario = load_scenario("builtin:agv_square")
    a = evaluator.rollout(agent, scenario, seed=0)
    b = evaluator.rollout(agent, scenario, seed=0)
    c = evaluator.rollout(agent, scenario, seed=1)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert np.unique(np.asarray(a.xte_sum)).size == 4  # four different missions, not one replayed
    assert not np.array_equal(a.xte_sum, c.xte_sum)


def test_nominal_equals_the_single_env_mdp_step_by_step(evaluator, agent):
    # An independent loop over NavEnv.reset_to / step_env of one env, greedy on q_values,
    # on a short leg with a box on it (the agent takes over).
    scenario = parse_scenario({"name": "box_on_leg", "waypoints": [[0, 0], [8, 0]], "time_limit_s": 60,
                               "obstacles": [{"type": "box", "center": [4.0, 0.1], "size": [0.4, 0.4]}]})
    batched = summarize(evaluator.rollout(agent, scenario, seed=0, nominal=True), 0.1)
    env = NavEnv("agv", builtins=[])
    params = env.make_params(ask_always=0.0, max_control_steps=int(math.ceil(scenario.time_limit_s / 0.1)))
    step = jax.jit(env.step_env)
    obs, state = env.reset_to(jax.random.key(0), params, *env.scenario_arrays(scenario))
    weights = {k: jax.numpy.asarray(v) for k, v in agent.items()}
    done = False
    while not done:
        action = jax.numpy.argmax(q_values(weights, obs, jax.numpy)).astype(jax.numpy.int32)
        obs, state, _, terminated, truncated, _ = step(jax.random.key(1), state, action, params)
        done = bool(terminated | truncated)
    single = summarize(jax.tree.map(lambda x: np.asarray(x)[None], state.metrics), 0.1)
    assert single["active_fraction"] > 0
    for key in ("mean_xte_m", "max_xte_m", "sim_time_s", "distance_m", "waypoints_reached", "success",
                "active_fraction"):
        assert batched[key] == single[key], key


def test_per_episode_records_and_outcomes(evaluator, agent):
    metrics = evaluator.rollout(agent, load_scenario("builtin:agv_square"), seed=3)
    records = episode_records(metrics, 0.1, scenario="agv_square", seed=3)
    summary = summarize(metrics, 0.1)
    assert [r["episode"] for r in records] == [0, 1, 2, 3]
    assert {r["outcome"] for r in records} <= {"success", "collision", "timeout"}
    assert sum(r["outcome"] == "success" for r in records) / 4 == summary["success"]
    assert np.mean([r["time_s"] for r in records]) == pytest.approx(summary["sim_time_s"])
    assert summary["success"] + summary["collision_rate"] + summary["timeout_rate"] == pytest.approx(1.0)


def test_a_three_lap_mission_among_sixty_obstacles_evaluates(agent):
    rng = np.random.default_rng(0)
    # 60 posts off a 3-lap 20 m square, and a wall box: more than the base sizes hold.
    posts = [{"type": "circle", "center": [float(x), float(y)], "radius": 0.15}
             for x, y in rng.uniform(-15, 35, size=(200, 2)) if min(abs(x), abs(x - 20), abs(y), abs(y - 20)) > 1.5][:60]
    assert len(posts) == 60
    raw = {"name": "clutter_laps", "waypoints": [[0, 0], [20, 0], [20, 20], [0, 20]], "loop": True, "laps": 3,
           "obstacles": posts, "bounds": [-20, -20, 40, 40], "time_limit_s": 600}
    scenario = parse_scenario(raw)
    assert scenario.num_waypoints == 13 and size_bucket(scenario) == (64, 40, 20)
    result = shared_evaluator("agv", 4).evaluate(agent, scenario, seed=0)
    assert result["episodes"] == 4 and result["waypoints_reached"] > 4  # into the second lap at least
    assert dataclasses.replace(scenario, laps=1).num_waypoints == 5


def test_validation_lasts_long_enough_for_a_vessel_to_finish_its_longest_loops(evaluator):
    """Model selection's episodes: a BREAM following the mission alone around open loops
    at the generator's largest radius (up to 453 m, 377 s at its 1.2 m/s) finishes them
    all within ``validation_steps`` and none within the 3,000 steps (300 s) every vehicle
    had before; the ground robot keeps 3,000."""
    bream = shared_evaluator("bream", 4)
    loops = bream.env.default_params.generator._replace(min_radius=80.0, occupancy=0.0, walls_prob=0.0)
    steps = bream.validation_steps(loops)
    assert steps == math.ceil(2 * G.max_mission_length(loops) / 1.2 / 0.1) == 7543
    assert bream.validate(None, generator=loops)["success"] == 1.0
    assert bream.validate(None, generator=loops, max_control_steps=3000)["success"] == 0.0
    assert evaluator.validation_steps() == 3000


def test_the_gps_filter_override_reaches_the_episodes_params():
    """``fix_time_constant``: None keeps the preset's (2 s on a vessel), a number replaces it."""
    from jaxnav import presets
    from jaxnav.evaluator import Evaluator

    for override, expected in ((None, presets.VESSEL_FIX_TIME_CONSTANT_S), (0.0, 0.0), (5.0, 5.0)):
        evaluator = Evaluator("bream", 2, fix_time_constant=override)
        params, _ = evaluator._params(evaluator.env, None, 100)
        assert float(params.vehicle.autonomy.fix_time_constant) == expected


def test_the_check_turns_a_straight_only_agent_away_from_an_oncoming_obstacle(agent):
    """An agent that always says straight ahead (every weight 0 but the head's bias) meets a
    buoy coming down its leg at 0.2 m/s: alone it collides in every episode; with its
    choices checked (``CheckConfig``: tracked from a 120-beam scan, predicted 10 s ahead) it
    completes the mission in every one, and the rows say how often the check stepped in."""
    from jaxnav.evaluator import CheckConfig, Evaluator

    straight = {k: np.zeros_like(v) for k, v in agent.items()}
    straight["head/bias"] = np.array([0.0, 0.0, 1.0, 0.0, 0.0], np.float32)
    scenario = parse_scenario({"name": "oncoming", "domain": "agv", "waypoints": [[0, 0], [14, 0]],
                               "obstacles": [{"type": "circle", "center": [7.0, 0.0], "radius": 0.3,
                                              "velocity": [-0.2, 0.0]}], "time_limit_s": 120})
    alone = Evaluator("agv", 3).evaluate(straight, scenario, nominal=True)
    assert alone["collisions"] == 3 and "check_consulted" not in alone
    # Randomised episodes (their starts and the buoy jittered), checked one at a time
    # (the default batch of 3) and all together: the figures may not depend on it.
    one, together = (Evaluator("agv", 3, check=CheckConfig(batch=b)).rollout(straight, scenario, seed=1)
                     for b in (0, 3))
    for field in one._fields:
        np.testing.assert_array_equal(getattr(one, field), getattr(together, field), err_msg=field)
    checked = summarize(one, CONTROL_DT_S)
    assert checked["collisions"] == 0 and checked["success"] == 1.0
    assert checked["check_consulted"] > 0 and 0.0 < checked["check_overridden_share"] <= 1.0


def test_the_true_world_diagnostic_keeps_every_obstacle_where_the_vehicle_sees_it():
    """``CheckConfig(world="truth")`` hands the check the simulator's obstacles in the frame
    it plans in (the compass's heading, an offset position): each primitive's range and
    bearing from the vehicle, and its velocity relative to the heading, are those of the true
    world (plane geometry, 1e-5); an unknown world or shape, a scan's field of view or beam
    count out of range are refused by name."""
    from jaxnav.evaluator import CheckConfig, EvalError, _at_true_velocities, _true_obstacles, make_checked_evaluator
    from jaxnav.world import pack_world

    world = pack_world([(3.0, 1.0, 0.4, 0.2, -0.1)], [(5.0, -2.0, 6.0, 2.0, 0.0, 0.3)], 2, 2)
    true_pose = np.array([1.0, -0.5, 0.3], np.float32)
    pose = np.array([-4.0, 7.0, 0.3 + 0.25], np.float32)  # a 0.25 rad compass error
    seen = _true_obstacles(world, true_pose, pose)

    def polar(vector, heading):  # (range, bearing from the heading) of a (2,) vector
        vector = np.asarray(vector, np.float64)
        return np.array([np.hypot(*vector), np.angle(np.exp(1j * (np.arctan2(vector[1], vector[0]) - heading)))])

    for ours, truth in ((seen.circle_center, world.circle_center), (seen.seg_start, world.seg_start),
                        (seen.seg_end, world.seg_end)):
        np.testing.assert_allclose(polar(np.asarray(ours)[0] - pose[:2], pose[2]),
                                   polar(truth[0] - true_pose[:2], true_pose[2]), atol=1e-5)
    for ours, truth in ((seen.circle_velocity, world.circle_velocity), (seen.seg_velocity, world.seg_velocity)):
        np.testing.assert_allclose(polar(np.asarray(ours)[0], pose[2]), polar(truth[0], true_pose[2]), atol=1e-5)
    np.testing.assert_array_equal(seen.circle_valid, world.circle_valid)
    np.testing.assert_array_equal(seen.seg_valid, world.seg_valid)
    np.testing.assert_array_equal(seen.circle_radius, world.circle_radius)
    # ``world="true_velocity"``: perceived primitives (here a disc on the buoy's rim and a
    # face along the wall) take the velocity of the true primitive nearest them.
    from jaxnav.lookahead import Obstacles

    rim = np.asarray(seen.circle_center)[0] + np.array([0.4, 0.0], np.float32)
    face = np.asarray(seen.seg_start)[:1], np.asarray(seen.seg_end)[:1]
    zero = np.zeros((1, 2), np.float32)
    perceived = Obstacles(rim[None], np.array([0.05], np.float32), zero, np.array([True]), face[0], face[1], zero,
                          np.array([True]))
    moved = _at_true_velocities(perceived, world, true_pose, pose)
    np.testing.assert_allclose(moved.circle_velocity[0], np.asarray(seen.circle_velocity)[0], atol=1e-6)
    np.testing.assert_allclose(moved.seg_velocity[0], np.asarray(seen.seg_velocity)[0], atol=1e-6)
    # ``world="truth_seen"``: a return on one face of a box keeps the whole box (its edges
    # joined end to end), and neither the wall nor the buoy that no return touches.
    from jaxnav.evaluator import _seen_only
    from jaxnav.world import box_segments

    box = box_segments((4.0, 0.0), (1.0, 2.0), 0.0)
    scene = pack_world([(0.0, 5.0, 0.5, 0.0, 0.0)], box + [(-9.0, -9.0, -9.0, 9.0)], 2, 6)
    truth = _true_obstacles(scene, np.zeros(3, np.float32), np.zeros(3, np.float32))
    face_x = min(min(a[0], a[2]) for a in box)
    points = np.array([[face_x, 0.3], [face_x, -0.2], [0.0, 0.0]], np.float32)
    kept = _seen_only(truth, points, np.array([True, True, False]))
    assert not bool(np.asarray(kept.circle_valid)[0])
    np.testing.assert_array_equal(np.asarray(kept.seg_valid), [True] * 4 + [False, False])
    with pytest.raises(EvalError, match="CheckConfig.world"):
        make_checked_evaluator(None, 1, CheckConfig(world="oracle"))
    with pytest.raises(EvalError, match="CheckConfig.shape"):
        make_checked_evaluator(None, 1, CheckConfig(shape="hull"))
    with pytest.raises(EvalError, match="CheckConfig.scan_fov_deg"):
        make_checked_evaluator(None, 1, CheckConfig(scan_fov_deg=400.0))
    with pytest.raises(EvalError, match="CheckConfig.beams"):
        make_checked_evaluator(None, 1, CheckConfig(beams=-1))
    with pytest.raises(EvalError, match="CheckConfig.wind"):
        make_checked_evaluator(None, 1, CheckConfig(wind="anemometer"))
    with pytest.raises(EvalError, match="CheckConfig.wind_speed_error must be a finite number >= 0"):
        make_checked_evaluator(None, 1, CheckConfig(wind="station", wind_speed_error=-0.1))


def test_station_wind_reading_is_the_true_wind_turned_scaled_and_noisy_as_configured():
    """``CheckConfig(wind="station")``: with no errors the reading is the truth exactly;
    the per-episode scale and direction errors and the readings' noise have the
    configured spreads (20,000 episodes: each sample sigma within 3 %), and a turn is
    counter-clockwise (the ENU frame's, a 90 deg error turning an east wind north)."""
    from jaxnav.evaluator import CheckConfig, StationErrors, station_errors, station_wind

    n = 20_000
    wind = jnp.tile(jnp.array([[6.0, -2.0]], jnp.float32), (n, 1))
    exact = station_errors(jax.random.PRNGKey(0), n, CheckConfig(wind="station", wind_speed_error=0.0,
                                                                 wind_direction_error_deg=0.0))
    np.testing.assert_array_equal(np.asarray(station_wind(exact, wind, 3, 0.0)), np.asarray(wind))
    errors = station_errors(jax.random.PRNGKey(1), n, CheckConfig(wind="station", wind_speed_error=0.1,
                                                                  wind_direction_error_deg=10.0))
    turn = np.degrees(np.arctan2(np.asarray(errors.sin_turn), np.asarray(errors.cos_turn)))
    assert abs(np.std(np.asarray(errors.scale)) / 0.1 - 1) < 0.03 and abs(np.mean(errors.scale) - 1) < 0.003
    assert abs(np.std(turn) / 10.0 - 1) < 0.03
    read = np.asarray(station_wind(errors, wind, 0, 0.0))
    np.testing.assert_allclose(np.hypot(read[:, 0], read[:, 1]), np.asarray(errors.scale) * np.hypot(6.0, 2.0),
                               rtol=1e-5)
    heading_error = np.degrees(np.arctan2(read[:, 1], read[:, 0]) - np.arctan2(-2.0, 6.0))
    np.testing.assert_allclose(heading_error, turn, atol=1e-3)
    noisy = np.asarray(station_wind(exact, wind, 5, 0.3)) - np.asarray(wind)
    assert np.all(np.abs(np.std(noisy, 0) / 0.3 - 1) < 0.03)
    again, other = (np.asarray(station_wind(exact, wind, d, 0.3)) - np.asarray(wind) for d in (5, 6))
    np.testing.assert_array_equal(noisy, again)  # one draw per decision, reproducible
    assert abs(np.corrcoef(noisy[:, 0], other[:, 0])[0, 1]) < 0.05  # and fresh at the next
    north = station_wind(StationErrors(jnp.ones(1), jnp.zeros(1), jnp.ones(1), exact.noise_key),
                         jnp.array([[3.0, 0.0]]), 0, 0.0)
    np.testing.assert_allclose(np.asarray(north), [[0.0, 3.0]], atol=1e-6)
