"""The Gymnasium adapter passes gymnasium's own environment checker."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")


def test_check_env_and_seeding():
    from gymnasium.utils.env_checker import check_env

    from jaxnav.gym import JaxNavGymEnv

    env = JaxNavGymEnv("agv")
    check_env(env, skip_render_check=True)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, b)
    obs, reward, terminated, truncated, info = env.step(2)
    assert env.observation_space.contains(obs) and np.isfinite(reward)
    with pytest.raises(ValueError, match="action must be an integer in 0..4"):
        env.step(7)
