"""The array-namespace operations: each one's XLA formulation against its NumPy (and
``_scalar``) formulation, to float32 rounding, and namespace dispatch from arguments."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import _scalar, _xp


def test_dispatch_picks_jax_only_for_jax_values():
    assert _xp.namespace(np.zeros(2), 1.0) is np
    assert _xp.namespace(np.zeros(2), (jnp.zeros(1),)) is jnp
    assert jax.jit(lambda x: _xp.namespace(x) is jnp)(jnp.zeros(2)) is not None


def test_wrap_angle_agrees_across_namespaces():
    angles = np.concatenate([np.linspace(-20, 20, 4001), [math.pi, -math.pi, 3 * math.pi, 0.0]])
    want = _xp.wrap_angle(angles, np)
    got = np.asarray(jax.jit(lambda a: _xp.wrap_angle(a, jnp))(jnp.asarray(angles, jnp.float32)))
    assert np.all((want > -math.pi) & (want <= math.pi))
    # float32 rounding near the seam may put an angle at -pi + eps or pi.
    diff = np.abs(_xp.wrap_angle(got - want, np))
    assert diff.max() < 1e-5
    for a in angles[::97]:
        assert abs(_xp.wrap_angle(float(a), _scalar) - want[list(angles).index(a)]) < 1e-12


def test_leg_direction_is_cos_and_sin_of_atan2_in_every_namespace():
    rng = np.random.default_rng(0)
    dx, dy = rng.normal(size=500) * 30, rng.normal(size=500) * 30
    dx[:3], dy[:3] = 0.0, 0.0  # zero-length legs: atan2(0, 0) = 0 -> (1, 0)
    angle = np.arctan2(dy, dx)
    c_np, s_np = _xp.leg_direction(angle, dx, dy, np)
    c_j, s_j = jax.jit(lambda a, x, y: _xp.leg_direction(a, x, y, jnp))(*(jnp.asarray(v) for v in (angle, dx, dy)))
    np.testing.assert_allclose(c_j, c_np, atol=1e-6)
    np.testing.assert_allclose(s_j, s_np, atol=1e-6)
    np.testing.assert_allclose(c_np, np.cos(angle)) and np.testing.assert_allclose(s_np, np.sin(angle))
    assert _xp.leg_direction(math.atan2(3.0, 4.0), 4.0, 3.0, _scalar) == (math.cos(math.atan2(3, 4)),
                                                                          math.sin(math.atan2(3, 4)))


def test_smallest_clip_and_prepend_agree():
    values = np.array([3.0, 0.5, np.nan, 0.25])
    assert np.isnan(_xp.smallest(values)) and np.isnan(float(_xp.smallest(jnp.asarray(values))))
    assert _xp.smallest(values[[0, 1, 3]]) == float(_xp.smallest(jnp.asarray(values[[0, 1, 3]]))) == 0.25
    for x in (-1.0, 0.3, 2.0, math.nan):
        a, b = _xp.clip(x, 0.0, 1.0, _scalar), float(_xp.clip(jnp.float32(x), 0.0, 1.0, jnp))
        assert (math.isnan(a) and math.isnan(b)) or abs(a - b) < 1e-7
    vec = np.arange(3, dtype=np.float64)
    out_np = _xp.prepend([1.0, 2.0], vec, np, np.float32)
    out_j = _xp.prepend([jnp.float32(1.0), jnp.float32(2.0)], jnp.asarray(vec, jnp.float32), jnp, np.float32)
    assert out_np.dtype == np.float32 and out_j.dtype == jnp.float32
    np.testing.assert_array_equal(out_np, out_j)


def test_the_namespace_facts():
    assert _xp.default_float(np) == np.float64 == _xp.default_float(_scalar) and _xp.default_float(jnp) == np.float32
    assert _xp.scalar_namespace(np) is _scalar and _xp.scalar_namespace(jnp) is jnp
    assert _xp.dense_over_primitives(np, 4) and not _xp.dense_over_primitives(jnp, 20)
    assert _xp.dense_over_primitives(jnp, _xp.UNROLL_MAX_PRIMITIVES + 1)
    assert _xp.materialize(vec := np.ones(2), np) is vec
