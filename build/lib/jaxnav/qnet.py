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


def input_width(weights) -> int:
    """The observation size the network reads (its first layer's fan-in)."""
    first = weights["hidden_0/kernel"] if depth(weights) else weights[
        "value/kernel" if is_dueling(weights) else "head/kernel"]
    return int(first.shape[0])


def is_dueling(weights) -> bool:
    return "value/kernel" in weights


def layers(weights):
    """The network as ((kernel, bias) of each hidden ReLU layer, ..., head) with head
    ``("plain", kernel, bias)`` or ``("dueling", value_kernel, value_bias, adv_kernel,
    adv_bias)``. Computed once per weight set by a caller that runs many forward passes
    (the vehicle): the names need not be looked up again on every decision."""
    hidden = tuple((weights[f"hidden_{i}/kernel"], weights[f"hidden_{i}/bias"]) for i in range(depth(weights)))
    if is_dueling(weights):
        head = ("dueling", weights["value/kernel"], weights["value/bias"], weights["advantage/kernel"],
                weights["advantage/bias"])
    else:
        head = ("plain", weights["head/kernel"], weights["head/bias"])
    return hidden, head


def q_values(weights, obs, xp=None, prepared=None):
    """obs (..., D) float32 -> Q-values (..., A). ``prepared``: ``layers(weights)``, if
    the caller keeps it (then ``weights`` is not read)."""
    hidden, head = prepared if prepared is not None else layers(weights)
    xp = xp or namespace(hidden, head, obs)
    h = obs
    for kernel, bias in hidden:
        h = xp.maximum(h @ kernel + bias, 0.0)
    if head[0] == "dueling":
        _, value_kernel, value_bias, advantage_kernel, advantage_bias = head
        value = h @ value_kernel + value_bias
        advantage = h @ advantage_kernel + advantage_bias
        return value + advantage - xp.mean(advantage, axis=-1, keepdims=True)
    return h @ head[1] + head[2]


def flatten_flax_params(params) -> dict:
    """Flax ``{'params': {'hidden_0': {'kernel', 'bias'}, ...}}`` -> the flat dict above."""
    inner = params.get("params", params)
    return {f"{layer}/{name}": value for layer, leaves in inner.items() for name, value in leaves.items()}
