"""The Q-network forward pass, written once over an array namespace.

Training uses the Flax module ``jaxnav.dqn.QNetwork``; the onboard runtime runs this
function on the exported weights with NumPy. ``tests/test_dqn.py`` checks that both give
the same Q-values. Weights are a flat dict of arrays named as the export writes them:

    hidden_{i}/kernel (in, out), hidden_{i}/bias (out,)      ReLU layers, i = 0 .. depth-1
    head/kernel (H, A), head/bias (A,)                       plain head, or
    value/kernel (H, 1), value/bias (1,), advantage/kernel (H, A), advantage/bias (A,)
                                                             dueling head: V + A - mean(A)

Dropout is a training-time regulariser only; inference is the deterministic network.
"""

from __future__ import annotations

from ._xp import namespace


def depth(weights) -> int:
    count = 0
    while f"hidden_{count}/kernel" in weights:
        count += 1
    return count


def is_dueling(weights) -> bool:
    return "value/kernel" in weights


def q_values(weights, obs, xp=None):
    """obs (..., D) float32 -> Q-values (..., A)."""
    xp = xp or namespace(weights, obs)
    h = obs
    for i in range(depth(weights)):
        h = xp.maximum(h @ weights[f"hidden_{i}/kernel"] + weights[f"hidden_{i}/bias"], 0.0)
    if is_dueling(weights):
        value = h @ weights["value/kernel"] + weights["value/bias"]
        advantage = h @ weights["advantage/kernel"] + weights["advantage/bias"]
        return value + advantage - xp.mean(advantage, axis=-1, keepdims=True)
    return h @ weights["head/kernel"] + weights["head/bias"]


def flatten_flax_params(params) -> dict:
    """Flax ``{'params': {'hidden_0': {'kernel', 'bias'}, ...}}`` -> the flat dict above."""
    inner = params.get("params", params)
    return {f"{layer}/{name}": value for layer, leaves in inner.items() for name, value in leaves.items()}
