"""Batches of envs: decisions through the broad phase bit-identical to the full world (fast
path and fallback), optimistic resets to the finished envs in order, and a mixed batch
equal to each vehicle on its share."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.env import NavEnv
from jaxnav.vec import MixedEnv, VecEnv, agree_all

ENV = NavEnv("agv")
VEC = VecEnv(ENV)
PARAMS = ENV.default_params


# The boat's sensors with every random effect on, the obstacle flicker among them: its
# per-slot draws must hide the same obstacles in the near world as in the full one.
SENSORS = dict(obstacle_flicker=0.3, spurious_echo_prob=0.05, short_sight_prob=0.2, gps_noise_std=1.5,
               compass_noise_std=0.035, imu_noise_std=0.002, max_pitch_amplitude=0.07, max_roll_amplitude=0.035,
               low_obstacle_prob=0.5)


@pytest.mark.parametrize("vehicle,slots,sensors", [("agv", (4, 16), False), ("agv", (1, 1), False),
                                                   ("wamv", (4, 16), False), ("wamv", (4, 16), True)])
def test_batch_decisions_through_the_broad_phase_equal_the_full_world(vehicle, slots, sensors):
    """12 decisions of 32 envs with random actions: every output of ``batch_step_env``
    equals vmapped ``step_env`` exactly. (1, 1) slots overflow in some env at most
    decisions, so the batch fallback is what runs there."""
    vec = VecEnv.make(vehicle, broadphase_slots=slots, broadphase_min_envs=1, sensor_model=sensors)
    env = vec.env
    params = env.default_params
    if sensors:
        lidar = params.vehicle.lidar._replace(noise_std=0.03, dropout_prob=0.02)
        params = params.replace(vehicle=params.vehicle._replace(lidar=lidar),
                                **{k: jnp.float32(v) for k, v in SENSORS.items()})
    n = 32
    _, state = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(jax.random.key(0), n), params)

    @jax.jit
    def both(keys, state, actions):
        through = vec.batch_step_env(keys, state, actions, params)
        full = jax.vmap(env.step_env, (0, 0, 0, None))(keys, state, actions, params)
        exact = jax.vmap(lambda *x: vec._near_step(*x, params)[1])(keys, state, actions)
        return through, full, exact

    exact_share = []
    for t in range(12):
        k_a, k_s = jax.random.split(jax.random.key(10 + t))
        actions = jax.random.randint(k_a, (n,), 0, 5)
        got, want, exact = both(jax.random.split(k_s, n), state, actions)
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
            np.testing.assert_array_equal(a, b)
        exact_share.append(float(np.mean(exact)))
        state = want[1]  # envs that finished keep stepping (no reset): still a valid comparison
    if slots == (1, 1):
        assert min(exact_share) < 1.0  # the fallback ran
    else:
        assert np.mean(exact_share) > 0.95  # the broad phase ran


def test_batch_step_optimistic_resets_go_to_the_finished_envs_in_order():
    num_envs, num_resets = 5, 2
    # Jitted: eager vmap dispatches the reset's primitives one by one (minutes here).
    reset = jax.jit(jax.vmap(ENV.reset, (0, None)))
    obs, state = reset(jax.random.split(jax.random.key(3), num_envs), PARAMS)
    # Envs 0, 2 and 3 hit the time limit on this decision; 1 and 4 go on.
    ending = jnp.array([True, False, True, True, False])
    state = state.replace(time=jnp.where(ending, PARAMS.max_control_steps - 1, 0).astype(jnp.int32))
    actions = jnp.full(num_envs, 2, jnp.int32)
    key = jax.random.key(11)
    out_obs, out_state, _, terminated, truncated, info = jax.jit(VEC.batch_step, static_argnums=4)(
        key, state, actions, PARAMS, num_resets)
    np.testing.assert_array_equal(info["done"], ending)
    # Reference: the same per-env decisions and the same fresh layouts, by hand.
    k_step, k_reset = jax.random.split(key)
    ref_obs, ref_state, *_ = jax.jit(jax.vmap(ENV.step_env, (0, 0, 0, None)))(jax.random.split(k_step, num_envs), state,
                                                                      actions, PARAMS)
    fresh_obs, fresh_state = reset(jax.random.split(k_reset, num_resets), PARAMS)
    expected = {0: ("fresh", 0), 1: ("step", 1), 2: ("fresh", 1), 3: ("fresh", 0), 4: ("step", 4)}
    for i, (source, j) in expected.items():
        want_obs, want_pose = ((fresh_obs[j], fresh_state.sim.vehicle.pose[j]) if source == "fresh" else
                               (ref_obs[j], ref_state.sim.vehicle.pose[j]))
        # Separately compiled programs may round differently (fusion): 1e-6 tolerance.
        np.testing.assert_allclose(out_obs[i], want_obs, atol=1e-6)
        np.testing.assert_allclose(out_state.sim.vehicle.pose[i], want_pose, atol=1e-6)
    np.testing.assert_allclose(info["final_obs"], ref_obs, atol=1e-6)
    assert int(out_state.time[0]) == 0 and int(out_state.time[1]) == int(ref_state.time[1])


def test_mixed_env_is_each_vehicle_on_its_share_of_the_batch():
    mixed = MixedEnv(("agv", "wamv"))
    params = mixed.default_params
    key = jax.random.key(5)
    obs, state = jax.jit(mixed.batch_reset, static_argnums=1)(key, 4, params)
    assert obs.shape == (4, 28) and len(state) == 2
    actions = jnp.array([0, 1, 3, 4], jnp.int32)
    out = jax.jit(mixed.batch_step, static_argnums=4)(jax.random.key(6), state, actions, params, 2)
    keys = jax.random.split(jax.random.key(6), 2)
    for i, env in enumerate(mixed.envs):
        ref = jax.jit(env.batch_step, static_argnums=4)(keys[i], state[i], actions[2 * i:2 * i + 2], params[i], 1)
        np.testing.assert_allclose(out[0][2 * i:2 * i + 2], ref[0], atol=1e-6)
        np.testing.assert_allclose(out[2][2 * i:2 * i + 2], ref[2], atol=1e-4)
        np.testing.assert_allclose(out[1][i].sim.vehicle.pose, ref[1].sim.vehicle.pose, atol=1e-5)
    with pytest.raises(ValueError, match="divisible"):
        mixed.batch_reset(key, 3, params)


def test_agreement_over_a_named_axis_is_the_all_of_it():
    flags = jnp.array([True, True, False])
    agreed = jax.vmap(lambda f: agree_all(f, ("seeds",)), axis_name="seeds")(flags)
    assert not bool(jnp.any(agreed))
    assert bool(jnp.all(jax.vmap(lambda f: agree_all(f, ("seeds",)), axis_name="seeds")(jnp.ones(3, bool))))
