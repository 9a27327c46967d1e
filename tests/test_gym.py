"""The Gymnasium adapters: gymnasium's environment checker passes, the ids are registered,
seeding follows Gymnasium, integer-like actions of any shape, an rgb_array top view, and
the native vector env through ``gymnasium.make_vec``."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import jaxnav.gym  # noqa: E402,F401 - registers the ids


def test_check_env_and_seeding():
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("jaxnav/Nav-v0", vehicle="agv", render_mode="rgb_array").unwrapped
    check_env(env, skip_render_check=True)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    for action in (2, np.int64(2), np.array([[2]]), np.array(2.0)):
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs) and np.isfinite(reward)
    for bad in (7, 1.5, np.array([1, 2]), "2"):
        with pytest.raises(ValueError, match="action must be an integer in 0..4"):
            env.step(bad)
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3 and image.std() > 0
    # Unseeded copies draw their seeds from entropy: they differ. (Their generators, not
    # their first observations: two draws of the same built-in start alike, ~2 % of runs.)
    c, d = jaxnav.gym.JaxNavGymEnv("agv"), jaxnav.gym.JaxNavGymEnv("agv")
    c.reset(), d.reset()
    assert c.np_random.bit_generator.state != d.np_random.bit_generator.state


def test_make_vec_steps_every_env_and_reports_final_observations():
    envs = gymnasium.make_vec("jaxnav/Nav-v0", num_envs=4, vehicle="agv",
                              params=None, num_legs=2, builtins=[])
    assert isinstance(envs, jaxnav.gym.JaxNavVectorEnv)
    envs.params = envs.params.replace(max_control_steps=10)  # 2 decisions: episodes end in the loop
    obs, _ = envs.reset(seed=0)
    again, _ = envs.reset(seed=0)
    np.testing.assert_array_equal(obs, again)
    assert obs.shape == (4, 28) and envs.action_space.shape == (4,)
    ended = False
    for t in range(3):
        obs, reward, terminated, truncated, info = envs.step(np.full(4, 2))
        assert obs.shape == (4, 28) and reward.shape == (4,) and np.all(np.isfinite(reward))
        done = terminated | truncated
        np.testing.assert_array_equal(info["_final_obs"], done)
        if done.any():
            ended = True
            assert np.all(np.isfinite(info["final_obs"][done]))
    assert ended
    with pytest.raises(ValueError, match=r"actions must be \(4,\) integers"):
        envs.step(np.full(3, 2))
