"""The environment's broad phase: bit compaction against NumPy, the near world against
brute force, and batch decisions through it bit-identical to the full world, on the
fast path and on the fallback."""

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
    params = env.default_params()
    _, state = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(jax.random.key(3), 64), params)
    world, points = state.sim.world, state.sim.vehicle.pose[:, :2]
    reach, horizon = 4.0, 0.5
    near, complete = jax.jit(jax.vmap(lambda w, p: near_world(w, p, reach, horizon, 4, 16)))(world, points)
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


@pytest.mark.parametrize("vehicle,slots", [("agv", (4, 16)), ("agv", (1, 1)), ("wamv", (4, 16))])
def test_batch_decisions_through_the_broad_phase_equal_the_full_world(vehicle, slots):
    """12 decisions of 32 envs with random actions: every output of ``batch_step_env``
    equals vmapped ``step_env`` exactly. (1, 1) slots overflow in some env at most
    decisions, so the batch fallback is what runs there."""
    env = NavEnv(vehicle, broadphase_slots=slots, broadphase_min_envs=1)
    params = env.default_params()
    n = 32
    _, state = jax.jit(jax.vmap(env.reset, (0, None)))(jax.random.split(jax.random.key(0), n), params)

    @jax.jit
    def both(keys, state, actions):
        through = env.batch_step_env(keys, state, actions, params)
        full = jax.vmap(env.step_env, (0, 0, 0, None))(keys, state, actions, params)
        exact = jax.vmap(lambda *x: env._step_env(*x, params, True)[1])(keys, state, actions)
        return through, full, exact

    exact_share = []
    for t in range(12):
        k_a, k_s = jax.random.split(jax.random.key(10 + t))
        actions = jax.random.randint(k_a, (n,), 0, 5)
        got, want, exact = both(jax.random.split(k_s, n), state, actions)
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
            np.testing.assert_array_equal(a, b)
        exact_share.append(float(np.mean(exact)))
        state = want[1]  # envs that finished keep stepping (no reset): still a valid comparison
    if slots == (1, 1):
        assert min(exact_share) < 1.0  # the fallback ran
    else:
        assert np.mean(exact_share) > 0.95  # the broad phase ran
