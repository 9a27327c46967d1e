"""The Q-network forward pass (what the vehicle runs) against the network written out by
hand in NumPy, for a plain and a dueling head, under NumPy and JAX, with prepared layers."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import qnet


def _weights(dueling: bool, rng):
    w = {"hidden_0/kernel": rng.normal(size=(28, 16)), "hidden_0/bias": rng.normal(size=16),
         "hidden_1/kernel": rng.normal(size=(16, 8)), "hidden_1/bias": rng.normal(size=8)}
    if dueling:
        w.update({"value/kernel": rng.normal(size=(8, 1)), "value/bias": rng.normal(size=1),
                  "advantage/kernel": rng.normal(size=(8, 5)), "advantage/bias": rng.normal(size=5)})
    else:
        w.update({"head/kernel": rng.normal(size=(8, 5)), "head/bias": rng.normal(size=5)})
    return {k: v.astype(np.float32) for k, v in w.items()}


@pytest.mark.parametrize("dueling", [False, True])
def test_forward_pass_equals_the_network_written_out(dueling):
    rng = np.random.default_rng(int(dueling))
    w = _weights(dueling, rng)
    obs = rng.uniform(size=(7, 28)).astype(np.float32)
    h = np.maximum(obs.astype(np.float64) @ w["hidden_0/kernel"] + w["hidden_0/bias"], 0)
    h = np.maximum(h @ w["hidden_1/kernel"] + w["hidden_1/bias"], 0)
    if dueling:
        adv = h @ w["advantage/kernel"] + w["advantage/bias"]
        want = h @ w["value/kernel"] + w["value/bias"] + adv - adv.mean(-1, keepdims=True)
    else:
        want = h @ w["head/kernel"] + w["head/bias"]
    assert qnet.depth(w) == 2 and qnet.is_dueling(w) == dueling
    np.testing.assert_allclose(qnet.q_values(w, obs, np), want, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(qnet.q_values(w, obs[0], np, prepared=qnet.layers(w)), want[0], rtol=1e-4,
                               atol=1e-4)
    got = qnet.q_values({k: jnp.asarray(v) for k, v in w.items()}, jnp.asarray(obs), jnp)
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-4, atol=1e-4)
