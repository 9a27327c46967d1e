"""LiDAR ray casting against shapely's exact geometry (tolerance 1e-5 m, float64)."""

import math

import numpy as np

from jaxnav import lidar
from jaxnav.world import bounds_segments, box_segments, pack_world, polygon_segments

from .reference import ray_range, ray_range_3d, world_geometry

TOL = 1e-5


def _compare(world, origin, heading, params, beams=24):
    ranges = lidar.scan(world, np.asarray(origin, float), heading, params, beams)
    geom = world_geometry(world)
    angles = heading + lidar.beam_angles(beams, params.fov)
    ref = np.array([ray_range(geom, origin, a, params.max_range) for a in angles])
    np.testing.assert_allclose(ranges, ref, atol=TOL)
    return ranges


def test_beam_layout_is_sector_centres_over_120_degrees():
    angles = lidar.beam_angles(24, math.radians(120.0))
    assert angles.shape == (24,)
    np.testing.assert_allclose(np.diff(angles), math.radians(5.0))
    np.testing.assert_allclose([angles[0], angles[-1]], [math.radians(-57.5), math.radians(57.5)])


def test_nothing_hit_returns_max_range():
    world = pack_world([], [], 4, 4, np.float64)
    params = lidar.LidarParams(max_range=3.0)
    np.testing.assert_array_equal(lidar.scan(world, np.zeros(2), 0.3, params), np.full(24, 3.0))
    # Obstacles behind the sensor are not seen either.
    world = pack_world([(-2.0, 0.0, 0.5, 0, 0)], [(-1.0, -5.0, -1.0, 5.0)], 4, 4, np.float64)
    np.testing.assert_array_equal(lidar.scan(world, np.zeros(2), 0.0, params), np.full(24, 3.0))


def test_circle_hit_analytic():
    world = pack_world([(2.0, 0.0, 0.5, 0, 0)], [], 2, 2, np.float64)
    d = lidar.cast_rays(world, np.zeros(2), np.array([[1.0, 0.0]]), 15.0)
    assert abs(d[0] - 1.5) < 1e-12


def test_ray_starting_inside_circle_reads_zero():
    world = pack_world([(0.2, 0.0, 0.5, 0, 0)], [], 2, 2, np.float64)
    ranges = _compare(world, (0.0, 0.0), 0.0, lidar.LidarParams(max_range=3.0))
    np.testing.assert_array_equal(ranges, 0.0)


def test_tangent_ray_touches_circle():
    # Beam straight ahead along +x; circle of radius 1 centred at (2, 1) is tangent at (2, 0).
    world = pack_world([(2.0, 1.0, 1.0, 0, 0)], [], 2, 2, np.float64)
    d = lidar.cast_rays(world, np.zeros(2), np.array([[1.0, 0.0]]), 3.0)
    assert abs(d[0] - 2.0) < 1e-6
    # Just beyond tangency it misses.
    world = pack_world([(2.0, 1.0 + 1e-6, 1.0, 0, 0)], [], 2, 2, np.float64)
    d = lidar.cast_rays(world, np.zeros(2), np.array([[1.0, 0.0]]), 3.0)
    assert d[0] == 3.0


def test_parallel_and_collinear_segments():
    params = lidar.LidarParams(max_range=5.0)
    d = np.array([[1.0, 0.0]])
    parallel = pack_world([], [(0.0, 1.0, 4.0, 1.0)], 2, 2, np.float64)
    assert lidar.cast_rays(parallel, np.zeros(2), d, 5.0)[0] == 5.0
    collinear = pack_world([], [(2.0, 0.0, 4.0, 0.0)], 2, 2, np.float64)
    assert abs(lidar.cast_rays(collinear, np.zeros(2), d, 5.0)[0] - 2.0) < 1e-12
    reversed_ = pack_world([], [(4.0, 0.0, 2.5, 0.0)], 2, 2, np.float64)
    assert abs(lidar.cast_rays(reversed_, np.zeros(2), d, 5.0)[0] - 2.5) < 1e-12
    on_it = pack_world([], [(-1.0, 0.0, 1.0, 0.0)], 2, 2, np.float64)
    assert lidar.cast_rays(on_it, np.zeros(2), d, 5.0)[0] == 0.0
    _compare(parallel, (0.0, 0.0), 0.0, params)


def test_hit_exactly_at_max_range():
    d = np.array([[1.0, 0.0]])
    wall = pack_world([], [(3.0, -1.0, 3.0, 1.0)], 2, 2, np.float64)
    assert lidar.cast_rays(wall, np.zeros(2), d, 3.0)[0] == 3.0
    circle = pack_world([(4.0, 0.0, 1.0, 0, 0)], [], 2, 2, np.float64)
    assert lidar.cast_rays(circle, np.zeros(2), d, 3.0)[0] == 3.0
    beyond = pack_world([(4.0, 0.0, 0.5, 0, 0)], [], 2, 2, np.float64)
    assert lidar.cast_rays(beyond, np.zeros(2), d, 3.0)[0] == 3.0


def random_world(rng):
    """8 circles, enclosing walls, 3 random boxes and a triangle (36 primitives)."""
    circles = [(*rng.uniform(-6, 6, 2), rng.uniform(0.1, 1.0), 0, 0) for _ in range(8)]
    segments = bounds_segments((-7, -7, 7, 7))
    for _ in range(3):
        segments += box_segments(rng.uniform(-6, 6, 2), rng.uniform(0.2, 1.5, 2), rng.uniform(-3, 3))
    segments += polygon_segments([(1, 1), (2, 1.2), (1.5, 2.5)])
    return pack_world(circles, segments, 8, 32, np.float64)


def test_many_primitives_random_worlds_against_shapely():
    rng = np.random.default_rng(1)
    for _ in range(12):
        params = lidar.LidarParams(max_range=float(rng.choice([3.0, 15.0])),
                                   fov=math.radians(float(rng.choice([120.0, 270.0]))))
        _compare(random_world(rng), rng.uniform(-5, 5, 2), float(rng.uniform(-3, 3)), params, 48)


def test_batch_equals_single_under_jit_vmap():
    import jax
    import jax.numpy as jnp

    rng = np.random.default_rng(2)
    worlds = [pack_world([(*rng.uniform(-3, 3, 2), 0.5, 0, 0) for _ in range(4)],
                         box_segments(rng.uniform(-3, 3, 2), (1.0, 0.5), 0.3), 4, 4) for _ in range(16)]
    batched = jax.tree.map(lambda *xs: jnp.stack(xs), *worlds)
    origins = jnp.asarray(rng.uniform(-1, 1, (16, 2)), jnp.float32)
    headings = jnp.asarray(rng.uniform(-3, 3, 16), jnp.float32)
    params = lidar.LidarParams(max_range=3.0)
    fn = jax.jit(jax.vmap(lambda w, o, h: lidar.scan(w, o, h, params)))
    out = fn(batched, origins, headings)
    for i in range(16):
        single = lidar.scan(worlds[i], np.asarray(origins[i], np.float64), float(headings[i]),
                            params._replace(max_range=3.0))
        np.testing.assert_allclose(out[i], single, atol=2e-5)


def test_sensor_effects_noise_and_dropout():
    import jax
    import jax.numpy as jnp

    ranges = jnp.full((10000,), 2.0)
    params = lidar.LidarParams(max_range=3.0, noise_std=0.05, dropout_prob=0.1, dropout_nan=1.0)
    out = np.asarray(lidar.apply_sensor_effects(jax.random.key(0), ranges, params))
    dropped = np.isnan(out)
    assert 0.08 < dropped.mean() < 0.12
    assert abs(np.std(out[~dropped]) - 0.05) < 0.005 and abs(np.mean(out[~dropped]) - 2.0) < 0.005
    out_max = np.asarray(lidar.apply_sensor_effects(jax.random.key(0), ranges, params._replace(dropout_nan=0.0)))
    np.testing.assert_array_equal(out_max[dropped], 3.0)
    off = lidar.apply_sensor_effects(jax.random.key(1), ranges, lidar.LidarParams(max_range=3.0))
    np.testing.assert_array_equal(off, ranges)


def test_jax_unrolled_and_dense_casts_match_shapely():
    """Under XLA a world of <= UNROLL_MAX_PRIMITIVES slots is cast unrolled over its
    primitives, a larger one as dense arrays: both against shapely (float32, 1e-4 m),
    with the special cases (parallel, collinear, sensor on a segment, inside a circle)."""
    import jax
    import jax.numpy as jnp

    from jaxnav._xp import UNROLL_MAX_PRIMITIVES

    rng = np.random.default_rng(3)
    small = lambda: pack_world([(*rng.uniform(-4, 4, 2), rng.uniform(0.2, 1.0), 0, 0) for _ in range(3)] +
                               [(0.0, 0.0, 0.3, 0, 0)],
                               bounds_segments((-5, -5, 5, 5)) + box_segments(rng.uniform(-4, 4, 2), (1.0, 0.6), 0.4)
                               + [(-1.0, 0.0, 1.0, 0.0), (2.0, 0.0, 4.0, 0.0), (0.0, 1.0, 4.0, 1.0)], 4, 16,
                               np.float64)
    cast = jax.jit(lambda w, o, h: lidar.scan(w, o, h, lidar.LidarParams(max_range=6.0), 48))
    for make, dense in ((small, False), (lambda: random_world(rng), True)):
        for _ in range(6):
            world = make()
            assert (world.max_circles + world.max_segments > UNROLL_MAX_PRIMITIVES) == dense
            origin = rng.uniform(-3, 3, 2) if dense else rng.choice([rng.uniform(-3, 3, 2), np.zeros(2)])
            heading = float(rng.choice([rng.uniform(-3, 3), 0.0]))
            got = cast(jax.tree.map(lambda x: jnp.asarray(x, jnp.float32 if x.dtype.kind == "f" else x.dtype), world),
                       jnp.asarray(origin, jnp.float32), jnp.float32(heading))
            geom = world_geometry(world)
            angles = heading + lidar.beam_angles(48, lidar.DEFAULT_FOV_RAD)
            ref = np.array([ray_range(geom, origin, a, 6.0) for a in angles])
            np.testing.assert_allclose(got, ref, atol=1e-4)


def _heighted_world(rng, circles=8, dtype=np.float64, max_circles=8, max_segments=32):
    """Random circles (some low buoys, some tall), walls and boxes with random heights."""
    circles = [(*rng.uniform(-6, 6, 2), rng.uniform(0.1, 1.0), 0, 0) for _ in range(circles)]
    heights = [float(rng.choice([rng.uniform(0.05, 1.0), 1e6])) for _ in circles]
    segments = bounds_segments((-7, -7, 7, 7))
    for _ in range(3):
        segments += box_segments(rng.uniform(-6, 6, 2), rng.uniform(0.2, 1.5, 2), rng.uniform(-3, 3))
    seg_heights = [None] * 4 + [float(h) for h in np.repeat(rng.uniform(0.05, 1.0, 3), 4)]
    return pack_world(circles, segments, max_circles, max_segments, dtype, heights, seg_heights)


def _compare_3d(world, origin, heading, params, pitch, roll, beams, cast=None, atol=1e-9):
    cast = cast or (lambda: lidar.scan(world, np.asarray(origin, float), heading, params, beams, (pitch, roll)))
    offsets = lidar.beam_angles(beams, params.fov)
    depression = lidar.beam_depression(offsets, pitch, roll)
    ref = [ray_range_3d(world, origin, params.mount_height, heading + a, e, params.max_range)
           for a, e in zip(offsets, depression)]
    np.testing.assert_allclose(np.asarray(cast(), float), ref, atol=atol)


def test_wave_pitched_scan_against_3d_surfaces():
    """The band-filtered planar cast equals explicit 3-D ray / water plane / cylinder wall
    and top disc / wall rectangle intersection (float64, 1e-9 m), over random worlds,
    mount heights and attitudes of up to 8 degrees."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        params = lidar.LidarParams(max_range=float(rng.choice([3.0, 15.0])), mount_height=float(rng.uniform(0.1, 1.5)))
        pitch, roll = np.radians(rng.uniform(-8, 8, 2))
        _compare_3d(_heighted_world(rng), rng.uniform(-5, 5, 2), float(rng.uniform(-3, 3)), params, pitch, roll, 48)


def test_wave_pitched_scan_analytic_cases():
    params = lidar.LidarParams(max_range=15.0, mount_height=0.3)
    empty = pack_world([], [], 2, 2, np.float64)
    # Bow down 2 degrees: the bow beam meets the water at h / tan(2 deg) = 8.59 m.
    bow = lidar.scan(empty, np.zeros(2), 0.0, params, 2 * 12, (math.radians(2.0), 0.0))
    expected = 0.3 / np.tan(math.radians(2.0) * np.cos(lidar.beam_angles(24, params.fov)))
    np.testing.assert_allclose(bow, np.minimum(expected, 15.0), rtol=1e-12)
    # A 0.35 m buoy 8 m ahead (the beams at +-2.5 deg meet it at 7.63 m): bow up 2 degrees
    # they are 0.57 m high there, over it; level, or bow down 1 degree (0.17 m high there,
    # the water at 17 m), they see it where the level scan does.
    buoy = pack_world([(8.0, 0.0, 0.5, 0, 0)], [], 2, 2, np.float64, [0.35])
    level = lidar.scan(buoy, np.zeros(2), 0.0, params, 24)[11:13]
    assert abs(level.min() - 7.634) < 1e-3
    for pitch_deg, ahead in ((-2.0, [15.0, 15.0]), (0.0, level), (1.0, level)):
        ranges = lidar.scan(buoy, np.zeros(2), 0.0, params, 24, (math.radians(pitch_deg), 0.0))
        np.testing.assert_allclose(ranges[11:13], ahead, atol=1e-12)
    # Bow down 2 deg, the buoy 0.2 m high at 6 m: the beam passes over its near side
    # (0.3 - 5.5 tan 2 = 0.108... below the top? 0.108 < 0.2, so it hits the wall at 5.5 m);
    # a 0.05 m buoy is passed over and the beam drops onto its top at (0.3 - 0.05) / tan 2 = 7.16 m,
    # beyond its far side (6.5 m): water at 8.59 m instead.
    for top, ahead in ((0.2, 5.5), (0.05, 0.3 / math.tan(math.radians(2.0)))):
        world = pack_world([(6.0, 0.0, 0.5, 0, 0)], [], 2, 2, np.float64, [top])
        bow_beam = lidar.scan(world, np.zeros(2), 0.0, params._replace(fov=1e-6), 1, (math.radians(2.0), 0.0))
        np.testing.assert_allclose(bow_beam[0], ahead, atol=1e-9)
    # The level ideal plane (inf height) of the ground robot is the 2-D scan, bit for bit.
    ideal = lidar.LidarParams(max_range=3.0)
    world = _heighted_world(np.random.default_rng(8))
    np.testing.assert_array_equal(lidar.scan(world, np.zeros(2), 0.4, ideal, 24, (0.05, -0.03)),
                                  lidar.scan(world, np.zeros(2), 0.4, ideal, 24))


def test_wave_pitched_scan_under_jit_unrolled_and_dense():
    """The JAX casts (unrolled for a small world, dense for a large one), float32, against
    the 3-D reference within 1e-3 m."""
    import jax

    from jaxnav._xp import UNROLL_MAX_PRIMITIVES

    rng = np.random.default_rng(9)
    params = lidar.LidarParams(max_range=15.0, mount_height=0.3)
    cast = jax.jit(lambda w, o, h, att: lidar.scan(w, o, h, params, 48, att))
    for circles, max_c, max_s in ((3, 3, 16), (8, 8, 32)):
        world = _heighted_world(rng, circles, np.float32, max_c, max_s)
        assert (world.max_circles + world.max_segments > UNROLL_MAX_PRIMITIVES) == (max_s == 32)
        for _ in range(6):
            origin, heading = rng.uniform(-4, 4, 2), float(rng.uniform(-3, 3))
            pitch, roll = np.radians(rng.uniform(-4, 4, 2))
            _compare_3d(world, origin, heading, params, pitch, roll, 48, atol=1e-3,
                        cast=lambda: cast(world, np.float32(origin), np.float32(heading),
                                          (np.float32(pitch), np.float32(roll))))
