"""A third array namespace for one vehicle: Python floats for scalars, ``Vec2`` for the
(2,) ENU vectors.

The guidance, PID, Algorithm 1 and geodesy functions are written over ``xp`` (see
``_xp``). On the vehicle they process one state of a handful of scalars, where every
NumPy call is a ufunc dispatch of ~0.5-1 us on a 0-d array while ``math`` takes
~50 ns: under NumPy a decision made ~260 such calls, 215 us of the 221 us it took
(``benchmarks/onboard_latency.py``). This module gives those same functions a
namespace of ``math`` built-ins, so the onboard runtime runs them unchanged and in
double precision. Vectors of beams (scan resampling, the observation's ranges, the
Q-network) stay NumPy.

Covers exactly the operations those functions use; everything follows NumPy's
semantics on scalars (``minimum``/``maximum`` propagate NaN, ``mod`` takes the divisor's
sign, ``where`` picks without short-circuit concerns since both sides are plain values).
"""

from __future__ import annotations

import math
import operator

import numpy as np

sin, cos, arctan, arctan2, arcsin = math.sin, math.cos, math.atan, math.atan2, math.asin
sqrt, exp, hypot, radians, degrees = math.sqrt, math.exp, math.hypot, math.radians, math.degrees
abs = abs  # noqa: A001 - the namespace exposes the builtin under NumPy's name


_new = tuple.__new__  # builds a Vec2 without a Python-level __new__ frame (half the cost)


class Vec2(tuple):
    """An immutable (x, y) with NumPy-like arithmetic: elementwise with another Vec2,
    broadcast with a scalar. Indexing is the tuple's own (``_xp.dot2`` knows Vec2). The
    operators are written out rather than generated around ``operator.add`` and kin: that
    would add a C call per component on the vehicle's per-decision path."""

    __slots__ = ()
    shape = (2,)
    ndim = 1
    dtype = np.dtype(np.float64)
    # NumPy scalars defer to Vec2's own operators (np.float64 * Vec2 stays a Vec2).
    __array_ufunc__ = None

    def __new__(cls, x, y):
        return tuple.__new__(cls, (x, y))

    def __add__(self, other):
        x, y = self
        if isinstance(other, tuple):
            ox, oy = other
            return _new(Vec2, (x + ox, y + oy))
        return _new(Vec2, (x + other, y + other))

    __radd__ = __add__

    def __sub__(self, other):
        x, y = self
        if isinstance(other, tuple):
            ox, oy = other
            return _new(Vec2, (x - ox, y - oy))
        return _new(Vec2, (x - other, y - other))

    def __rsub__(self, other):
        x, y = self
        if isinstance(other, tuple):
            ox, oy = other
            return _new(Vec2, (ox - x, oy - y))
        return _new(Vec2, (other - x, other - y))

    def __mul__(self, other):
        x, y = self
        if isinstance(other, tuple):
            ox, oy = other
            return _new(Vec2, (x * ox, y * oy))
        return _new(Vec2, (x * other, y * other))

    __rmul__ = __mul__

    def __truediv__(self, other):
        x, y = self
        if isinstance(other, tuple):
            ox, oy = other
            return _new(Vec2, (x / ox, y / oy))
        return _new(Vec2, (x / other, y / other))

    def __neg__(self):
        x, y = self
        return _new(Vec2, (-x, -y))

    def __array__(self, dtype=None, copy=None):
        return np.array(tuple(self), dtype=dtype or np.float64)


def minimum(a, b):
    # NaN propagates from either side, as np.minimum.
    return a if a <= b or a != a else b


def maximum(a, b):
    return a if a >= b or a != a else b


def clip(x, lo, hi):
    """max-then-min, as ``_xp.clip`` (NaN propagates; lo > hi gives hi)."""
    return minimum(maximum(x, lo), hi)


# Python's float modulo takes the divisor's sign, as np.mod; operator's are C calls.
mod = operator.mod
logical_not = operator.not_


def where(condition, if_true, if_false):
    return if_true if condition else if_false


def stack(values, axis=0):
    if len(values) == 2:
        return _new(Vec2, values) if type(values) is tuple else _new(Vec2, tuple(values))
    return tuple(values)


def _kind(dtype):
    return None if dtype is None else np.dtype(dtype).kind


def asarray(value, dtype=None):
    if dtype is None and isinstance(value, tuple):
        return value
    kind = _kind(dtype)
    if isinstance(value, (tuple, list, np.ndarray)):
        if isinstance(value, np.ndarray) and value.ndim == 0:
            return asarray(value.item(), dtype)
        items = tuple(asarray(v, dtype) for v in value)
        return Vec2(*items) if len(items) == 2 and not isinstance(items[0], tuple) else items
    if kind in ("i", "u"):
        return int(value)
    if kind == "b":
        return bool(value)
    if isinstance(value, (bool, int)) and kind is None:
        return value
    return float(value)


def zeros(shape, dtype=None):
    kind = _kind(dtype)
    zero = False if kind == "b" else 0 if kind in ("i", "u") else 0.0
    if shape == () or shape is None:
        return zero
    if tuple(shape) == (2,):
        return _new(Vec2, (zero, zero))
    raise ValueError(f"the scalar namespace holds scalars and (2,) vectors, not shape {shape}")


def zeros_like(value):
    return Vec2(0.0, 0.0) if isinstance(value, tuple) else 0.0 * value
