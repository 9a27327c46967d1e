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


def test_moving_segments_advance_together_and_walls_stand():
    world = pack_world([], [(0.0, 0.0, 1.0, 0.0, 0.2, 0.1), (5.0, 5.0, 5.0, 6.0)], 1, 3, np.float64)
    moved = advance(world, 2.0)
    np.testing.assert_allclose(moved.seg_start[0], [0.4, 0.2])
    np.testing.assert_allclose(moved.seg_end[0], [1.4, 0.2])
    np.testing.assert_array_equal(moved.seg_start[1], [5.0, 5.0])
    np.testing.assert_array_equal(moved.seg_end[1], [5.0, 6.0])
    # Clearance from a point 1 m above the moved edge's middle.
    assert abs(clearance(moved, np.array([0.9, 1.2])) - 1.0) < 1e-12


def test_hull_clearance_matches_shapely_segment_distance():
    """The capsule footprint's spine against shapely's LineString distances, NumPy and
    jitted float32, including spines that enter circles (negative) or cross walls (0)."""
    import jax
    import jax.numpy as jnp
    from shapely.geometry import LineString

    from jaxnav.world import segment_clearance

    rng = np.random.default_rng(0)
    jitted = jax.jit(segment_clearance)
    worst_np = worst_jax = 0.0
    crossings = inside = 0
    for _ in range(200):
        circles = [(*rng.uniform(-5, 5, 2), rng.uniform(0.2, 1.5), 0, 0) for _ in range(3)]
        segments = [tuple(rng.uniform(-5, 5, 4)) for _ in range(4)]
        world = pack_world(circles, segments, 5, 6, np.float64)  # masked slots too
        a, b = rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
        spine = LineString([a, b])
        to_circles = [spine.distance(Point(c[0], c[1])) - c[2] for c in circles]
        to_segments = [spine.distance(LineString([s[:2], s[2:]])) for s in segments]
        ref = min(to_circles + to_segments)
        crossings += min(to_segments) == 0.0
        inside += min(to_circles) < 0.0
        worst_np = max(worst_np, abs(segment_clearance(world, a, b) - ref))
        got = float(jitted(jax.tree.map(jnp.asarray, world), jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32)))
        worst_jax = max(worst_jax, abs(got - ref))
    assert crossings > 10 and inside > 10  # both special cases were exercised
    assert worst_np < 1e-9 and worst_jax < 1e-4


def test_hull_footprint_is_a_capsule_along_the_heading():
    from jaxnav.world import footprint_clearance

    # A post 3 m north of the origin; a 1 m-radius hull with a 2 m spine half-length.
    world = pack_world([(0.0, 3.0, 0.5, 0, 0)], [], 2, 2, np.float64)
    east = np.array([0.0, 0.0, 0.0])
    north = np.array([0.0, 0.0, np.pi / 2])
    assert abs(footprint_clearance(world, east, 2.0) - 2.5) < 1e-12  # abeam: the beam counts
    assert abs(footprint_clearance(world, north, 2.0) - 0.5) < 1e-12  # ahead: the bow is 2 m closer
    assert footprint_clearance(world, north, 0.0) == clearance(world, np.zeros(2))  # disc
