"""Procedural layouts: jit/vmap, determinism, and the passability guarantee."""

import jax
import numpy as np

from jaxnav import generator as G
from jaxnav.world import clearance


def _layouts(params, n=64, seed=0):
    keys = jax.random.split(jax.random.key(seed), n)
    return jax.jit(jax.vmap(lambda k: G.generate(k, params)))(keys)


def test_same_key_same_layout_and_keys_differ():
    a = _layouts(G.GeneratorParams(), 4, seed=1)
    b = _layouts(G.GeneratorParams(), 4, seed=1)
    np.testing.assert_array_equal(a.world.circle_center, b.world.circle_center)
    assert not np.allclose(a.waypoints[0], a.waypoints[1])


def test_layouts_are_passable():
    for params in (G.GeneratorParams(), G.GeneratorParams.for_vessel()):
        layouts = _layouts(params, 64)
        footprint = params.min_gap / 2
        assert layouts.world.circle_valid.any() and layouts.world.seg_valid[:, 4:].any()
        for i in range(64):
            world = jax.tree.map(lambda x: np.asarray(x[i], np.float64), layouts.world)
            wps = np.asarray(layouts.waypoints[i], np.float64)
            # Waypoints are clear by at least half the gap.
            for wp in wps:
                assert clearance(world, wp) > footprint - 1e-4
            # Along every leg there is a lateral offset (within the obstacle band) that is
            # free: sample the leg and check one side or the other is open by the footprint.
            for a, b in zip(wps, np.roll(wps, -1, axis=0)):
                along = (b - a) / np.linalg.norm(b - a)
                normal = np.array([-along[1], along[0]])
                band = params.max_lateral + params.obstacle_max_radius + footprint
                for s in np.linspace(0.0, 1.0, 60):
                    p = a + s * (b - a)
                    open_sides = [clearance(world, p + o * normal) > footprint * 0.999 for o in (-band, 0.0, band)]
                    assert any(open_sides), (i, s)


def test_obstacle_sizes_within_params():
    params = G.GeneratorParams()
    layouts = _layouts(params, 32)
    r = np.asarray(layouts.world.circle_radius)[np.asarray(layouts.world.circle_valid)]
    assert r.min() >= 0.05 and r.max() <= params.obstacle_max_radius + 1e-6
    seg = np.asarray(layouts.world.seg_end - layouts.world.seg_start)
    lengths = np.linalg.norm(seg, axis=-1)[:, 4:][np.asarray(layouts.world.seg_valid)[:, 4:]]
    assert lengths.max() <= 2 * params.obstacle_max_radius + 1e-5
