"""The single-env MDP: vmap equals a loop, determinism, compile count, bounds, missions,
collisions, and one scan per decision equal to scanning every control step."""

import functools
import math

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import vehicles as V
from jaxnav.env import NavEnv
from jaxnav.scenarios import load_scenario
from jaxnav.sim import sim_step

ENV = NavEnv("agv")
PARAMS = ENV.default_params
N = 3
RESET = jax.jit(jax.vmap(ENV.reset, (0, None)))  # eager vmap dispatches primitive by primitive


@pytest.fixture(scope="module")
def batched_step():
    return jax.jit(jax.vmap(ENV.step, (0, 0, 0, None)))


def _rollout(step, key, actions):
    keys = jax.random.split(key, N)
    obs, state = RESET(keys, PARAMS)
    out = []
    for t, a in enumerate(actions):
        step_keys = jax.vmap(lambda k: jax.random.fold_in(k, t))(keys)
        obs, state, reward, term, trunc, info = step(step_keys, state, a, PARAMS)
        out.append((obs, reward, term, trunc))
    return out, state


def test_vmap_equals_a_loop_of_single_steps(batched_step):
    keys = jax.random.split(jax.random.key(1), N)
    obs, state = RESET(keys, PARAMS)
    actions = jnp.array([0, 2, 4], jnp.int32)
    b_obs, b_state, b_rew, *_ = batched_step(keys, state, actions, PARAMS)
    single = jax.jit(ENV.step)
    for i in range(N):
        s_i = jax.tree.map(lambda x: x[i], state)
        o, s, r, *_ = single(keys[i], s_i, actions[i], PARAMS)
        np.testing.assert_allclose(o, b_obs[i], atol=1e-5)
        np.testing.assert_allclose(r, b_rew[i], atol=1e-4)
        np.testing.assert_allclose(s.sim.vehicle.pose, b_state.sim.vehicle.pose[i], atol=1e-5)


def test_same_key_same_trajectory_and_one_compile(batched_step):
    actions = [jnp.array([t % 5, (t + 2) % 5, 1], jnp.int32) for t in range(20)]
    def batch_step(keys, state, actions, params):
        return jax.vmap(ENV.step, (0, 0, 0, None))(keys, state, actions, params)

    counted = jax.jit(chex.assert_max_traces(batch_step, n=1))
    a, sa = _rollout(counted, jax.random.key(7), actions)
    b, sb = _rollout(counted, jax.random.key(7), actions)
    for (oa, ra, *_), (ob, rb, *_) in zip(a, b):
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    c, _ = _rollout(batched_step, jax.random.key(8), actions)
    assert not np.allclose(a[-1][0], c[-1][0])


@pytest.mark.parametrize("vehicles", [("agv",), ("wamv", "bream", "otter")])
def test_observations_bounded_and_finite_with_wind_and_noise(vehicles):
    # Each vehicle's own env and params, the params an argument of the program: the three
    # vessels then lower to the same program (checked), compiled once.
    def run(env, key, params):
        obs, state = env.reset(key, params)

        def body(carry, k):
            state = carry
            k_a, k_s = jax.random.split(k)
            action = jax.random.randint(k_a, (), 0, 5)
            obs, state, reward, *_ = env.step(k_s, state, action, params)
            return state, (obs, reward)

        _, (obs_seq, rewards) = jax.lax.scan(body, state, jax.random.split(key, 150))
        return obs_seq, rewards

    keys = jax.random.split(jax.random.key(0), 8)
    compiled = program = None
    for vehicle in vehicles:
        env = NavEnv(vehicle)
        params = env.default_params
        params = params.replace(vehicle=params.vehicle._replace(lidar=params.vehicle.lidar._replace(
            noise_std=0.05, dropout_prob=0.05, dropout_nan=1.0)), max_wind=8.0)
        lowered = jax.jit(jax.vmap(functools.partial(run, env), in_axes=(0, None))).lower(keys, params)
        if compiled is None:
            compiled, program = lowered.compile(), lowered.as_text()
        else:
            assert lowered.as_text() == program, f"{vehicle} lowers to another program than {vehicles[0]}"
        obs, rewards = compiled(keys, params)
        assert obs.shape == (8, 150, env.observation_size)
        assert bool(jnp.all(jnp.isfinite(obs))) and bool(jnp.all((obs >= 0) & (obs <= 1))), vehicle
        assert bool(jnp.all(jnp.isfinite(rewards))), vehicle


def _scenario_episode(env, params, scenario, actions_fn, steps):
    arrays = env.scenario_arrays(scenario)

    def run(key):
        obs, state = env.reset_to(key, params, *arrays)

        def body(carry, k):
            state, obs, done = carry
            obs2, new, reward, term, trunc, info = env.step_env(k, state, actions_fn(obs), params)
            new = jax.tree.map(lambda a, b: jnp.where(done, a, b), state, new)
            return (new, obs2, done | term | trunc), (reward * (~done), term & ~done)

        (state, _, _), (rewards, terms) = jax.lax.scan(body, (state, obs, jnp.bool_(False)),
                                                       jax.random.split(key, steps))
        return state, rewards, terms

    return jax.jit(run)(jax.random.key(0))


def test_mission_following_reaches_every_waypoint_and_metrics_add_up():
    params = PARAMS.replace(ask_always=jnp.float32(0.0))
    scenario = load_scenario("builtin:agv_square_clear")
    state, rewards, terms = _scenario_episode(ENV, params, scenario, lambda obs: jnp.int32(2), 700)
    m = state.metrics
    assert bool(m.completed) and not bool(m.collided) and int(m.waypoints) == 4
    assert int(terms.sum()) == 1
    np.testing.assert_allclose(float(m.ret), float(rewards.sum()), rtol=1e-5)
    assert int(m.length) == int(state.time) and int(m.active_steps) == 0
    assert float(m.xte_sum) / int(m.length) < 0.05


@pytest.mark.parametrize("obstacle", [
    {"type": "circle", "center": [4.0, 0.0], "radius": 0.5},
    {"type": "box", "center": [4.0, 0.0], "size": [0.6, 0.6], "yaw_deg": 10},
    {"type": "polygon", "points": [[4.0, -0.5], [4.6, 0.0], [4.0, 0.5]]},
])
def test_collisions_are_detected_against_each_primitive(obstacle):
    scenario = load_scenario({"waypoints": [[0, 0], [10, 0]], "obstacles": [obstacle]})
    state, rewards, terms = _scenario_episode(ENV, PARAMS, scenario, lambda obs: jnp.int32(2), 60)
    assert bool(state.metrics.collided) and int(terms.sum()) == 1
    assert float(rewards[jnp.argmax(terms)]) == PARAMS.reward_collision
    pose = np.asarray(state.sim.vehicle.pose)
    assert pose[0] < 4.0  # stopped at the surface, no tunnelling through


def test_one_scan_per_decision_equals_scanning_every_control_step():
    """The env casts the LiDAR once per decision (Algorithm 1 reads it only at the tick);
    the closed loop must match ``sim.rollout``, which scans at every control step."""
    from jaxnav.sim import initial_sim_state, rollout

    scenario = load_scenario("builtin:agv_square")
    vehicle = PARAMS.vehicle._replace(lidar=PARAMS.vehicle.lidar._replace(noise_std=0.0, dropout_prob=0.0))
    params = PARAMS.replace(vehicle=vehicle, ask_always=jnp.float32(0.0))
    world, path, env_wind, pos, heading = ENV.scenario_arrays(scenario)
    decisions, period = 80, ENV.agent_period_steps
    # Start beside the first box so that the gate opens; action 1 (40 deg left) throughout.
    start = jnp.array([15.0, 0.0], jnp.float32)
    _, state = ENV.reset_to(jax.random.key(0), params, world, path, env_wind, start, heading)
    step = jax.jit(ENV.step_env)
    poses, active = [], []
    for t in range(decisions):
        _, state, _, term, _, info = step(jax.random.key(t), state, jnp.int32(1), params)
        poses.append(np.asarray(state.sim.vehicle.pose))
        active.append(bool(info["agent_active"]))
        assert not bool(term)
    sim0 = initial_sim_state(world, start, heading)
    _, trace = jax.jit(lambda s: rollout(ENV.kind, vehicle, s, path, env_wind, decisions * period,
                                         policy=lambda obs: jnp.int32(1)))(sim0)
    reference = np.asarray(trace["pose"])[period - 1::period]
    assert sum(active) >= 5  # the agent was really consulted
    np.testing.assert_allclose(np.array(poses), reference, atol=1e-4)


def test_the_scan_history_is_the_previous_decisions_scans_as_the_simulator_keeps_them():
    """With a scan history of 2 the env's observation carries the scans of the two
    previous decisions; a policy that reads them drives the env and ``sim.rollout``
    (which keeps its own history at the agent ticks) along the same path, past an
    obstacle crossing the leg."""
    from jaxnav.onboard.__main__ import crossing_encounter
    from jaxnav.sim import initial_sim_state, rollout

    env = NavEnv("agv", scan_history=2, builtins=[])
    vehicle = PARAMS.vehicle._replace(lidar=PARAMS.vehicle.lidar._replace(noise_std=0.0, dropout_prob=0.0))
    params = env.default_params.replace(vehicle=vehicle, ask_always=jnp.float32(0.0))
    scenario = crossing_encounter(load_scenario("builtin:agv_square_clear"), "agv")
    world, path, env_wind, pos, heading = env.scenario_arrays(scenario)
    mix = jnp.asarray(np.random.default_rng(3).normal(size=(env.observation_size, 5)), jnp.float32)
    policy = lambda obs: jnp.argmax(obs @ mix).astype(jnp.int32)
    obs, state = env.reset_to(jax.random.key(0), params, world, path, env_wind, pos, heading)
    assert obs.shape == (76,) and np.array_equal(obs[28:52], obs[52:]) and np.array_equal(obs[4:28], obs[28:52])
    step = jax.jit(env.step_env)
    decisions, poses, scans = 60, [], [np.asarray(state.ranges)]
    for t in range(decisions):
        obs, state, _, terminated, *_ = step(jax.random.key(t), state, policy(obs), params)
        poses.append(np.asarray(state.sim.vehicle.pose))
        scans.append(np.asarray(state.ranges))
        np.testing.assert_array_equal(np.asarray(state.history), [scans[-2], scans[max(len(scans) - 3, 0)]])
        if terminated:  # this random policy may well meet the obstacle
            break
    assert len(poses) > 30 and len({s.tobytes() for s in scans}) > 10  # the obstacle moves through the scan
    sim0 = initial_sim_state(world, pos, heading)
    _, trace = jax.jit(lambda s: rollout(env.kind, params.vehicle, s, path, env_wind, decisions * 5, policy=policy,
                                         scan_history=2))(sim0)
    reference = np.asarray(trace["pose"])[4::5][: len(poses)]
    # The last decision may end in a collision part-way, where the rollout freezes.
    np.testing.assert_allclose(np.array(poses[:-1]), reference[:-1], atol=1e-4)
    assert np.asarray(trace["active"]).any()


def test_gymnax_wrappers_and_a_purejaxrl_style_loop_run_navenv():
    """gymnax's own LogWrapper(FlattenObservationWrapper(NavEnv)) and a purejaxrl-style loop
    (spaces sized from the env, vmapped reset/step under lax.scan, a policy-gradient update
    on the batch) run, and the wrappers see ``final_observation`` and the episode ends."""
    gymnax_wrappers = pytest.importorskip("gymnax.wrappers.purerl")
    env = NavEnv("agv", builtins=[], num_legs=2)
    params = env.make_params(max_control_steps=25)  # 5 decisions: episodes end inside the loop
    wrapped = gymnax_wrappers.LogWrapper(gymnax_wrappers.FlattenObservationWrapper(env))
    obs_size = wrapped.observation_space(params).shape[0]
    num_actions = env.action_space(params).n
    assert (obs_size, num_actions, env.num_actions) == (28, 5, 5)
    num_envs, steps = 4, 8

    def logits_fn(w, obs):
        return obs @ w

    def rollout(w, key):
        k_reset, k_loop = jax.random.split(key)
        obs, state = jax.vmap(wrapped.reset, (0, None))(jax.random.split(k_reset, num_envs), params)

        def body(carry, k):
            obs, state = carry
            k_act, k_step = jax.random.split(k)
            action = jax.random.categorical(k_act, logits_fn(w, obs))
            next_obs, state, reward, terminated, truncated, info = jax.vmap(wrapped.step, (0, 0, 0, None))(
                jax.random.split(k_step, num_envs), state, action, params)
            return (next_obs, state), (obs, action, reward, terminated | truncated, info["returned_episode"])

        _, trace = jax.lax.scan(body, (obs, state), jax.random.split(k_loop, steps))
        return trace

    def loss(w, trace):
        obs, action, reward, _, _ = trace
        logp = jax.nn.log_softmax(logits_fn(w, obs))
        taken = jnp.take_along_axis(logp, action[..., None], axis=-1)[..., 0]
        return -jnp.mean(taken * (reward - reward.mean()))

    @jax.jit
    def update(w, key):
        trace = rollout(w, key)
        grad = jax.grad(loss)(w, trace)
        return w - 0.01 * grad, trace

    w = jnp.zeros((obs_size, num_actions))
    for i in range(3):
        w, trace = update(w, jax.random.key(i))
    obs, _, reward, done, returned = trace
    assert obs.shape == (steps, num_envs, 28) and bool(jnp.all(jnp.isfinite(reward)))
    assert bool(jnp.any(done)) and bool(jnp.array_equal(done, returned))
    assert float(jnp.abs(w).sum()) > 0.0


def test_the_goal_reward_replaces_the_shaping_term_when_asked():
    from jaxnav.env import decision_reward

    args = (jnp.zeros(2), jnp.float32(0.0), jnp.array([3.0, 4.0]), jnp.float32(10.0))
    shaped = float(decision_reward(PARAMS, *args, jnp.int32(1), jnp.bool_(False)))
    replacing = PARAMS.replace(goal_replaces_shaping=jnp.float32(1.0))
    assert float(decision_reward(replacing, *args, jnp.int32(1), jnp.bool_(False))) == 50.0 < shaped
    # Without a waypoint reached, and on a collision, the two agree.
    for reached, collided in ((0, False), (1, True)):
        assert float(decision_reward(replacing, *args, jnp.int32(reached), jnp.bool_(collided))) == \
            float(decision_reward(PARAMS, *args, jnp.int32(reached), jnp.bool_(collided)))


def test_the_proximity_penalty_is_the_closest_gap_of_each_decision():
    """A straight pass 0.2 m from a post: each decision's reward drops by exactly the
    near-miss penalty of its closest gap, the gap taken from ``sim.rollout``'s poses
    (which knows nothing of rewards); a penalty of 0 changes no reward at all."""
    from jaxnav.sim import initial_sim_state, rollout
    from jaxnav.world import footprint_clearance

    scenario = load_scenario({"waypoints": [[0, 0], [10, 0]],
                              "obstacles": [{"type": "circle", "center": [5.0, 0.8], "radius": 0.3}]})
    base = PARAMS.replace(ask_always=jnp.float32(0.0))
    penalty, margin = 4.0, 1.5
    near = base.replace(proximity_penalty=jnp.float32(penalty), proximity_margin=jnp.float32(margin))
    steps = 60
    _, plain, terms = _scenario_episode(ENV, base, scenario, lambda obs: jnp.int32(2), steps)
    _, penalised, _ = _scenario_episode(ENV, near, scenario, lambda obs: jnp.int32(2), steps)
    _, zero, _ = _scenario_episode(ENV, base.replace(proximity_penalty=jnp.float32(0.0)), scenario,
                                   lambda obs: jnp.int32(2), steps)
    np.testing.assert_array_equal(np.asarray(zero), np.asarray(plain))
    assert int(terms.sum()) == 1  # the mission ends without a collision: every reward is a shaped one

    world, path, env_wind, pos, heading = ENV.scenario_arrays(scenario)
    period = ENV.agent_period_steps
    _, trace = jax.jit(lambda s: rollout(ENV.kind, base.vehicle, s, path, env_wind, steps * period,
                                         policy=lambda obs: jnp.int32(2)))(initial_sim_state(world, pos, heading))
    radius = float(base.vehicle.dynamics.radius)
    gaps = np.array([float(footprint_clearance(world, p, 0.0)) - radius for p in np.asarray(trace["pose"])])
    done_at = int(np.argmax(np.asarray(terms)))
    closest = gaps[:(done_at + 1) * period].reshape(done_at + 1, period).min(axis=1)
    expected = -penalty * np.clip(1.0 - closest / (margin * radius), 0.0, 1.0)
    difference = np.asarray(penalised - plain)[:done_at + 1]
    assert closest.min() < 0.25 and (expected < 0).sum() >= 3  # it did pass close, for several decisions
    np.testing.assert_allclose(difference, expected, atol=2e-4)
    assert np.all(np.asarray(penalised - plain)[done_at + 1:] == 0)


def _lake(name="builtin:asv_lake"):
    return load_scenario(name)


def test_the_sensor_model_with_ideal_sensors_is_the_paper_sim_bit_for_bit():
    """Calm water, tall buoys and no pose noise: the sensor-model env drives the very
    same episode as the paper's level-plane env (an obstacle-reading policy, so any
    difference in a scan would change the path)."""
    scenario = _lake()
    policy = lambda obs: jnp.where(obs[3] < 0.5, jnp.where(obs[2] < 0.5, 1, 3), 2).astype(jnp.int32)
    finals = []
    for model in (False, True):
        env = NavEnv("bream", builtins=[], sensor_model=model)
        state, rewards, _ = _scenario_episode(env, env.default_params.replace(ask_always=jnp.float32(0.0)),
                                              scenario, policy, 80)
        finals.append((state.sim.vehicle.pose, state.metrics, rewards))
    chex.assert_trees_all_equal(finals[0], finals[1])
    assert int(finals[0][1].active_steps) > 0  # the agent did command


def test_gps_and_compass_noise_reach_the_autonomy_not_the_lidar():
    env = NavEnv("bream", builtins=[], sensor_model=True)
    params = env.default_params.replace(gps_noise_std=jnp.float32(1.0), compass_noise_std=jnp.float32(0.035))
    quiet = env.default_params
    arrays = env.scenario_arrays(_lake())
    reset = jax.jit(jax.vmap(env.reset_to, (0, None) + (None,) * 5))
    keys = jax.random.split(jax.random.key(3), 4000)
    obs, state = reset(keys, params, *arrays)
    obs_quiet, state_quiet = reset(keys, quiet, *arrays)
    np.testing.assert_allclose(np.std(np.asarray(state.nav_error), axis=0), [1.0, 1.0, 0.035], rtol=0.05)
    assert np.all(np.asarray(state_quiet.nav_error) == 0.0)
    # The LiDAR reads from the true pose; the goal's bearing and distance from the estimate.
    np.testing.assert_array_equal(state.ranges, state_quiet.ranges)
    assert np.all(obs[:, 4:] == obs_quiet[:, 4:]) and np.mean(np.abs(obs[:, :2] - obs_quiet[:, :2]) > 0) > 0.99


def test_the_water_echo_is_rejected_with_the_imu_attitude():
    """Bow down 3 degrees over open water: the wave-pitched scan meets the water 5.7 m
    ahead; the rejection (on by default) clears it, with or without IMU noise; off, the
    agent sees the water as an obstacle."""
    from jaxnav import lidar

    env = NavEnv("bream", builtins=[], sensor_model=True)
    world, path, environment, position, heading = env.scenario_arrays(_lake("builtin:asv_lake_clear"))
    waves = lidar.Waves(*(jnp.float32(v) for v in (0.0524, 0.0, 3.0, np.pi / 2, 0.0)))
    layout = (world, path, environment._replace(waves=waves), position, heading)
    base = env.default_params
    on = jax.jit(env.reset_to)(jax.random.key(0), base, *layout)[1].ranges
    noisy_imu = base.replace(imu_noise_std=jnp.float32(0.002))
    on_noisy = jax.jit(env.reset_to)(jax.random.key(0), noisy_imu, *layout)[1].ranges
    vehicle = base.vehicle._replace(autonomy=base.vehicle.autonomy._replace(water_rejection=0.0))
    off = jax.jit(env.reset_to)(jax.random.key(0), base.replace(vehicle=vehicle), *layout)[1].ranges
    np.testing.assert_array_equal(on, 15.0)
    np.testing.assert_array_equal(on_noisy, 15.0)
    np.testing.assert_allclose(np.min(off), 0.3 / np.tan(0.0524), rtol=1e-3)


def test_the_randomised_scan_flickers_cuts_short_and_echoes():
    """The training randomisation of the boat's scan (any vehicle): every obstacle hidden
    at flicker 1, the scan cut at a random range at short sight 1,
    a spurious echo on every beam at 1; all off, the scan is the env's own."""
    env = NavEnv("agv", builtins=[], sensor_model=True)
    scenario = load_scenario({"waypoints": [[0, 0], [10, 0]], "bounds": [-2, -2, 12, 2],
                              "obstacles": [{"type": "circle", "center": [2.0, 0.3], "radius": 0.3}]})
    arrays = env.scenario_arrays(scenario)
    reset = jax.jit(lambda p: env.reset_to(jax.random.key(1), p, *arrays)[1].ranges)
    base = env.default_params
    clear = np.asarray(reset(base))
    assert clear.min() < 3.0
    np.testing.assert_array_equal(reset(base.replace(obstacle_flicker=jnp.float32(1.0))), 3.0)
    short = np.asarray(reset(base.replace(short_sight_prob=jnp.float32(1.0))))
    assert np.all((short == clear) | (short == 3.0)) and np.all(short[short < 3.0] <= 3.0)
    echoes = np.asarray(reset(base.replace(spurious_echo_prob=jnp.float32(1.0))))
    assert np.all(echoes <= clear) and np.all(echoes < 3.0)


def test_fresh_layouts_draw_a_sea_state_and_low_buoys():
    env = NavEnv("bream", builtins=[], sensor_model=True)
    params = env.default_params.replace(max_pitch_amplitude=jnp.float32(0.05), max_roll_amplitude=jnp.float32(0.02),
                                        low_obstacle_prob=jnp.float32(1.0))
    _, state = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(jax.random.key(4), 512), params)
    waves = state.env.waves
    assert 0.0 <= float(waves.pitch_amplitude.min()) and float(waves.pitch_amplitude.max()) <= 0.05
    assert abs(float(waves.pitch_amplitude.mean()) - 0.025) < 0.003 and float(waves.roll_amplitude.max()) <= 0.02
    assert float(jnp.std(waves.pitch_phase)) > 1.5  # uniform over the circle: 1.81
    np.testing.assert_allclose(state.sim.world.circle_height, 0.35)
    _, calm = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(jax.random.key(4), 8), env.default_params)
    assert float(jnp.abs(calm.env.waves.pitch_amplitude).max()) == 0.0 and float(calm.sim.world.circle_height.min()) > 1e5


def test_fresh_layouts_draw_the_vehicles_dynamics_and_the_vehicle_obeys_them():
    """A dynamics spread: each fresh layout draws mass, damping and thrust multipliers
    uniform within it (independent, mean 1); the vehicle then moves as the scaled model
    does, the layout and the first scan staying the same. Without one (None, the default)
    the state holds no scale (the paper's sim, its program unchanged)."""
    env = NavEnv("bream", builtins=[])
    params = env.default_params.replace(dynamics_spread=jnp.float32(0.2))
    keys = jax.random.split(jax.random.key(5), 2048)
    obs, state = jax.jit(jax.vmap(env.reset, (0, None)))(keys, params)
    scale = np.asarray(state.env.dynamics_scale)
    assert scale.shape == (2048, 3) and scale.min() >= 0.8 and scale.max() <= 1.2
    np.testing.assert_allclose(scale.mean(0), 1.0, atol=0.01)
    np.testing.assert_allclose(scale.std(0), 0.4 / math.sqrt(12), rtol=0.08)
    assert abs(np.corrcoef(scale.T)[0, 1]) < 0.08
    obs_plain, state_plain = jax.jit(jax.vmap(env.reset, (0, None)))(keys[:8], env.default_params)
    assert state_plain.env.dynamics_scale is None
    np.testing.assert_array_equal(obs[:8], obs_plain)  # the same layouts and scans
    # One control step: the env's scale drives the model scaled by hand (the frontseat's
    # numbers unchanged in both), and differs from the model itself.
    one = jax.tree.map(lambda x: x[0], state)

    def control_step(vehicle, environment):
        return jax.jit(lambda s: sim_step(env.kind, vehicle, s, one.path, environment, jnp.int32(2),
                                          jnp.bool_(False), params.dt)[0].vehicle)(one.sim)

    scaled_by_hand = params.vehicle._replace(dynamics=V.with_dynamics_scale(
        V.VESSEL, params.vehicle.dynamics, one.env.dynamics_scale))
    drawn = control_step(params.vehicle, one.env)
    chex.assert_trees_all_close(drawn, control_step(scaled_by_hand, one.env._replace(dynamics_scale=None)),
                                rtol=1e-6, atol=1e-7)
    nominal = control_step(params.vehicle, one.env._replace(dynamics_scale=None))
    assert np.abs(np.asarray(drawn.velocity - nominal.velocity)).max() > 1e-4


def test_the_gps_filter_low_passes_the_navigation_error_over_decisions():
    """With the sensor model the stack's pose error at each decision is the GPS and
    compass filter's blend of the reading errors (the stack dead-reckons exactly between
    fixes): the errors the same keys draw with the filter off, through scipy's
    first-order IIR filter, to 1e-5 m (rad). The first fix is taken as it comes."""
    from scipy.signal import lfilter

    env = NavEnv("bream", builtins=[], sensor_model=True)
    base = env.default_params.replace(gps_noise_std=jnp.float32(1.0), compass_noise_std=jnp.float32(0.035))
    arrays = env.scenario_arrays(_lake())

    @jax.jit
    def errors(key, params):
        _, state = env.reset_to(key, params, *arrays)

        def body(state, k):
            new = env.step_env(k, state, jnp.int32(2), params)[1]
            return new, new.nav_error

        return jnp.concatenate([state.nav_error[None], jax.lax.scan(body, state, jax.random.split(key, 40))[1]])

    def with_time_constant(seconds):
        autonomy = base.vehicle.autonomy._replace(fix_time_constant=jnp.float32(seconds))
        return base.replace(vehicle=base.vehicle._replace(autonomy=autonomy))

    raw = np.asarray(errors(jax.random.key(5), with_time_constant(0.0)), np.float64)
    filtered = np.asarray(errors(jax.random.key(5), with_time_constant(2.0)), np.float64)
    weight = 1.0 - math.exp(-env.agent_period_steps * float(base.dt) / 2.0)
    reference, _ = lfilter([weight], [1.0, weight - 1.0], raw[1:], axis=0, zi=(1.0 - weight) * raw[:1])
    np.testing.assert_allclose(filtered[1:], reference, atol=1e-5)
    np.testing.assert_array_equal(filtered[0], raw[0])
    assert np.abs(filtered[1:, :2] - raw[1:, :2]).max() > 0.1  # the filter did something
    assert np.abs(filtered[1:, 2] - raw[1:, 2]).max() > 0.005
