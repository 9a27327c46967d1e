"""Array-namespace dispatch without importing JAX.

The guidance, control, geodesy and observation math is written once and runs under
``numpy`` on the vehicle and under ``jax.numpy`` in the simulator. A function picks the
namespace from its arguments: if any leaf is a JAX array or tracer, ``jax.numpy``
(imported only then); otherwise ``numpy``. This keeps ``jaxnav.onboard`` free of JAX.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from . import _scalar

PI = math.pi
TWO_PI = 2.0 * math.pi


def _is_jax(value) -> bool:
    module = type(value).__module__
    return module.startswith("jax") or module.startswith("jaxlib")


def _leaves(values):
    for value in values:
        if isinstance(value, (tuple, list)):
            yield from _leaves(value)
        elif isinstance(value, dict):
            yield from _leaves(value.values())
        else:
            yield value


def namespace(*values):
    """Return ``jax.numpy`` if any (nested) argument is a JAX value, else ``numpy``."""
    if "jax" not in sys.modules:
        # No JAX value can exist (the vehicle's case): skip the walk over the arguments,
        # measured as a quarter of an onboard decision.
        return np
    for value in _leaves(values):
        if _is_jax(value):
            import jax.numpy as jnp

            return jnp
    return np


def dot2(a, b):
    """Dot product over a last axis of size 2, written out: XLA's CPU backend runs a
    reduction over a 2-wide axis as a generic reduce, measured ~10x slower than this
    (1 ms per 4096 x 40 distances). Also takes the vehicle's ``_scalar.Vec2`` pairs."""
    if isinstance(a, tuple):
        (ax, ay), (bx, by) = a, b
        return ax * bx + ay * by
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def norm2(v, xp):
    """Euclidean norm over a last axis of size 2 (see ``dot2``)."""
    return xp.sqrt(dot2(v, v))


def clip(x, lo, hi, xp):
    """``xp.clip`` as max-then-min: the same values (NaN propagates), but NumPy's clip on
    scalars costs ~8 us a call against ~1 us for this (measured onboard). The scalar
    namespace's own clip is one call instead of three."""
    if xp is _scalar:
        # np.maximum then np.minimum written out: a NaN on either side propagates.
        x = x if x >= lo or x != x else lo
        return x if x <= hi or x != x else hi
    return xp.minimum(xp.maximum(x, lo), hi)


def wrap_angle(angle, xp=None):
    """Wrap radians to (-pi, pi]; works elementwise on any array namespace."""
    xp = xp or namespace(angle)
    if xp is np or xp is _scalar:
        return PI - xp.mod(PI - angle, TWO_PI)
    # XLA:CPU lowers a float remainder to one scalar fmodf call per element (4.9 ns
    # against 0.5 ns for a vectorised floor, measured at 400k elements): the same
    # remainder by floor, with floor's rounding folded back into [0, 2 pi).
    x = PI - angle
    r = x - TWO_PI * xp.floor(x / TWO_PI)
    r = xp.where(r >= TWO_PI, r - TWO_PI, r)
    r = xp.where(r < 0.0, r + TWO_PI, r)
    return PI - r


def materialize(value, xp):
    """Under JAX, compute ``value`` (any pytree) once and keep it in memory for its
    consumers: XLA otherwise fuses an elementwise chain into every consumer and runs it
    again in each, libm calls (sin, cos, atan2) included, measured as the largest
    fusions of a decision. Identity under NumPy and the scalar namespace."""
    if xp is np or xp is _scalar:
        return value
    import jax

    return jax.lax.optimization_barrier(value)
