"""The brax adapter: brax's own training wrappers drive it; actions map to the five offsets."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("brax")

from brax.envs.wrappers import training  # noqa: E402

from jaxnav.brax_env import BraxNavEnv, continuous_to_index  # noqa: E402


def test_continuous_actions_map_to_the_nearest_heading_offset():
    a = jnp.array([[-1.0], [-0.6], [-0.4], [0.0], [0.3], [0.6], [1.0], [5.0]])
    np.testing.assert_array_equal(continuous_to_index(a), [4, 3, 3, 2, 1, 1, 0, 0])


def test_brax_training_wrappers_vmap_truncate_and_auto_reset():
    env = training.wrap(BraxNavEnv("agv"), episode_length=6, action_repeat=1)
    reset = jax.jit(env.reset)
    step = jax.jit(env.step)
    # brax's wrappers take raw uint32 keys (they read the batch shape as rng.shape[:-1]).
    state = reset(jax.random.split(jax.random.PRNGKey(0), 3))
    assert state.obs.shape == (3, 28)
    first = np.asarray(state.obs)
    dones = []
    for t in range(6):
        actions = jax.random.uniform(jax.random.key(t + 1), (3, 1), minval=-1.0, maxval=1.0)
        state = step(state, actions)
        obs = np.asarray(state.obs)
        assert np.all(np.isfinite(obs)) and obs.min() >= 0.0 and obs.max() <= 1.0
        dones.append(np.asarray(state.done))
    # The episode wrapper ends every episode at 6 decisions (as a truncation) and the
    # auto-reset wrapper puts each env back on its first state.
    np.testing.assert_array_equal(dones[-1], 1.0)
    np.testing.assert_array_equal(state.info["truncation"], 1.0)
    np.testing.assert_allclose(state.obs, first)


def test_integer_action_is_the_navenv_decision():
    env = BraxNavEnv("agv")
    state = jax.jit(env.reset)(jax.random.key(4))
    after = jax.jit(env.step)(state, jnp.int32(0))
    k_step, _ = jax.random.split(state.info["rng"])
    obs, _, reward, *_ = jax.jit(env.nav.step_env)(k_step, state.pipeline_state, jnp.int32(0), env.params)
    np.testing.assert_allclose(after.obs, obs, atol=1e-6)
    np.testing.assert_allclose(after.reward, reward, atol=1e-5)


def test_importing_the_adapter_prints_nothing():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import jaxnav.brax_env"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout == "", out.stdout


def test_wrap_for_training_truncates_at_the_env_limit_and_draws_fresh_layouts():
    from jaxnav.brax_env import wrap_for_training

    nav = BraxNavEnv("agv")
    nav.params = nav.params.replace(max_control_steps=jnp.int32(15))  # 3 decisions
    nav.decision_limit = 3
    env = wrap_for_training(nav)
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(1), 4))
    first_layout = np.asarray(state.pipeline_state.path.points)
    step = jax.jit(env.step)
    for t in range(3):
        state = step(state, jnp.zeros((4, 1)))
    # The env's own limit reaches the agent as a truncation, not a termination ...
    np.testing.assert_array_equal(state.done, 1.0)
    np.testing.assert_array_equal(state.info["truncation"], 1.0)
    # ... and the next episodes start on fresh layouts, not on each env's first one.
    assert not np.allclose(np.asarray(state.pipeline_state.path.points), first_layout)
    assert int(np.asarray(state.pipeline_state.time).max()) == 0


def test_brax_ppo_trains_on_the_adapter_through_wrap_for_training():
    """brax's own PPO (``wrap_env_fn=wrap_for_training``, bootstrapping through the episode
    limit) runs a few iterations and returns a policy of the adapter's action size."""
    from brax.training.agents.ppo import train as ppo

    from jaxnav.brax_env import wrap_for_training

    if not hasattr(jax, "device_put_replicated"):
        # brax 0.14's PPO still calls jax.device_put_replicated, which JAX 0.10 removed:
        # its drop-in replacement for the one CPU device (stacked copies).
        jax.device_put_replicated = lambda x, devices: jax.tree.map(
            lambda a: jnp.stack([jnp.asarray(a)] * len(devices)), x)
    progress = []
    make_policy, params, metrics = ppo.train(
        environment=BraxNavEnv("agv"), num_timesteps=320, episode_length=20, wrap_env_fn=wrap_for_training,
        num_envs=8, batch_size=8, num_minibatches=2, unroll_length=5, num_updates_per_batch=1, num_evals=2,
        num_eval_envs=4, bootstrap_on_timeout=True, seed=0, progress_fn=lambda step, m: progress.append(step))
    assert progress[-1] >= 320 and np.isfinite(float(metrics["eval/episode_reward"]))
    action, _ = make_policy(params, deterministic=True)(jnp.zeros((28,)), jax.random.key(0))
    assert action.shape == (1,) and 0 <= int(continuous_to_index(action)) <= 4
