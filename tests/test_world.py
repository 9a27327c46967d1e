"""World primitives: clearance against shapely distances, drift, padding."""

import numpy as np
from shapely.geometry import Point

from jaxnav.world import advance, clearance, collides, pack_world

from .reference import world_geometry
from .test_lidar import random_world


def test_clearance_matches_shapely_distance_outside_obstacles():
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(5):
        world = random_world(rng)
        geom = world_geometry(world)
        for p in rng.uniform(-7, 7, (40, 2)):
            ref = geom.distance(Point(*p))
            got = clearance(world, p)
            if ref > 0:  # shapely reports 0 inside a disc; ours is negative there
                worst = max(worst, abs(got - ref))
            else:
                assert got <= 1e-6
    assert worst < 1e-5


def test_collision_touches_each_primitive_kind():
    world = pack_world([(5.0, 0.0, 1.0, 0, 0)], [(0.0, 3.0, 2.0, 3.0)], 2, 2, np.float64)
    assert collides(world, np.array([3.75, 0.0]), 0.3)
    assert not collides(world, np.array([3.6, 0.0]), 0.3)
    assert collides(world, np.array([1.0, 2.75]), 0.3)
    assert not collides(world, np.array([1.0, 2.6]), 0.3)


def test_moving_circles_advance_and_padding_is_ignored():
    world = pack_world([(0.0, 0.0, 1.0, 0.5, -0.25)], [], 3, 2, np.float64)
    moved = advance(world, 2.0)
    np.testing.assert_allclose(moved.circle_center[0], [1.0, -0.5])
    assert clearance(world, np.array([0.0, 100.0])) == 99.0  # masked slots at the origin don't count
