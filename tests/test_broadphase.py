"""The broad phase: bit compaction against NumPy and the near world against brute force
(batch decisions through it: ``test_vec``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav.broadphase import first_true, near_world
from jaxnav.env import NavEnv
from jaxnav.world import point_segment_distance


@pytest.mark.parametrize("size,k", [(16, 4), (40, 16), (40, 40), (70, 5), (1, 1)])
def test_first_true_is_numpys_flatnonzero(size, k):
    rng = np.random.default_rng(size * 100 + k)
    f = jax.jit(jax.vmap(lambda m: first_true(m, k)))
    masks = rng.uniform(size=(300, size)) < rng.uniform(0, 1, (300, 1))
    masks[0], masks[1] = False, True
    index, used, overflow = map(np.asarray, f(jnp.asarray(masks)))
    for mask, idx, u, over in zip(masks, index, used, overflow):
        want = np.flatnonzero(mask)
        n = min(len(want), k)
        assert np.array_equal(idx[:n], want[:n]) and u[:n].all() and not u[n:].any()
        assert np.all(idx[n:] == size - 1) and bool(over) == (len(want) > k)


def test_near_world_holds_every_primitive_within_reach():
    env = NavEnv("agv")
    params = env.default_params
    _, state = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(jax.random.key(3), 64), params)
    world, points = state.sim.world, state.sim.vehicle.pose[:, :2]
    reach, horizon = 4.0, 0.5
    near, complete, source = jax.jit(jax.vmap(lambda w, p: near_world(w, p, reach, horizon, 4, 16)))(world, points)
    for i in range(64):
        w = jax.tree.map(lambda x: np.asarray(x[i]), world)
        p = np.asarray(points[i])
        d_c = np.linalg.norm(w.circle_center - p, axis=1) - w.circle_radius - np.linalg.norm(
            w.circle_velocity, axis=1) * horizon
        d_s = np.asarray(point_segment_distance(p, w.seg_start, w.seg_end))
        want_c = {tuple(c) for c in w.circle_center[w.circle_valid & (d_c <= reach)]}
        want_s = {tuple(np.r_[a, b]) for a, b, v, d in zip(w.seg_start, w.seg_end, w.seg_valid, d_s)
                  if v and d <= reach}
        got_c = {tuple(c) for c, v in zip(np.asarray(near.circle_center[i]), np.asarray(near.circle_valid[i])) if v}
        got_s = {tuple(np.r_[a, b]) for a, b, v in zip(np.asarray(near.seg_start[i]), np.asarray(near.seg_end[i]),
                                                        np.asarray(near.seg_valid[i])) if v}
        assert bool(complete[i]) == (len(want_c) <= 4 and len(want_s) <= 16)
        if complete[i]:
            assert got_c == want_c and got_s == want_s
        # Each used slot is the full world's slot its source names.
        ic, is_ = np.asarray(source[0][i]), np.asarray(source[1][i])
        used_c, used_s = np.asarray(near.circle_valid[i]), np.asarray(near.seg_valid[i])
        np.testing.assert_array_equal(np.asarray(near.circle_center[i])[used_c], w.circle_center[ic[used_c]])
        np.testing.assert_array_equal(np.asarray(near.seg_start[i])[used_s], w.seg_start[is_[used_s]])
