"""Procedural layouts: jit/vmap, determinism, and the passability guarantee."""

import jax
import numpy as np

from jaxnav import generator as G
from jaxnav.world import clearance


# Params are traced arguments and every test draws 64 layouts: one compiled program.
_GENERATE = jax.jit(jax.vmap(G.generate, (0, None)))


def _layouts(params, n=64, seed=0):
    return _GENERATE(jax.random.split(jax.random.key(seed), n), params)


def test_same_key_same_layout_and_keys_differ():
    a = _layouts(G.GeneratorParams(), seed=1)
    b = _layouts(G.GeneratorParams(), seed=1)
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
    layouts = _layouts(params)
    r = np.asarray(layouts.world.circle_radius)[np.asarray(layouts.world.circle_valid)]
    assert r.min() >= 0.05 and r.max() <= params.obstacle_max_radius + 1e-6
    seg = np.asarray(layouts.world.seg_end - layouts.world.seg_start)
    lengths = np.linalg.norm(seg, axis=-1)[:, 4:][np.asarray(layouts.world.seg_valid)[:, 4:]]
    assert lengths.max() <= 2 * params.obstacle_max_radius + 1e-5


def _nominal_positions(waypoints, times, speed):
    """(T, 2) where a vehicle driving the closed mission at ``speed`` from waypoint 0 is at ``times``."""
    loop = np.concatenate([waypoints, waypoints[:1]])
    lengths = np.linalg.norm(np.diff(loop, axis=0), axis=-1)
    ends = np.cumsum(lengths)
    travelled = np.minimum(speed * np.asarray(times), ends[-1])
    leg = np.minimum(np.searchsorted(ends, travelled), len(lengths) - 1)
    fraction = (travelled - (ends[leg] - lengths[leg])) / lengths[leg]
    return loop[leg] + (loop[leg + 1] - loop[leg]) * fraction[:, None]


def test_encounters_meet_the_vehicle_on_its_leg_from_within_view():
    base = G.GeneratorParams(walls_prob=0.0, encounter_speed=0.2, vehicle_speed=0.5)
    for kind in ("crossing_prob", "head_on_prob", "overtaking_prob"):
        params = base._replace(**{kind: 1.0})
        layouts = _layouts(params, seed=4)
        met = 0
        for i in range(16):
            w = jax.tree.map(lambda x: np.asarray(x[i], np.float64), layouts.world)
            wps = np.asarray(layouts.waypoints[i], np.float64)
            moving = np.asarray(layouts.world.circle_valid[i]) & (np.linalg.norm(w.circle_velocity, axis=-1) > 0)
            times = np.linspace(0.0, 200.0, 4001)
            vehicle = _nominal_positions(wps, times, 0.5)
            for c, v in zip(w.circle_center[moving], w.circle_velocity[moving]):
                assert abs(np.linalg.norm(v) - 0.2) < 1e-5
                gaps = np.linalg.norm(c + v * times[:, None] - vehicle, axis=-1)
                t_meet = times[int(np.argmin(gaps))]
                # They meet (within the obstacle band's lateral offset), after at most the
                # allowed travel, and the obstacle is in view 4 s before.
                assert gaps.min() <= params.max_lateral + 0.02, (kind, i, gaps.min())
                assert 0.2 * t_meet <= params.encounter_max_travel + 0.1
                before = max(t_meet - 4.0, 0.0)
                p0, p1 = _nominal_positions(wps, [before, before + 0.1], 0.5)
                heading = p1 - p0
                to_obstacle = c + v * before - p0
                bearing = np.degrees(np.arctan2(heading[0] * to_obstacle[1] - heading[1] * to_obstacle[0],
                                                heading @ to_obstacle))
                assert abs(bearing) < 60.0, (kind, i, bearing)  # inside the 120 deg field of view
                met += 1
        assert met >= 8, (kind, met)
    # Polygons move too, their edges as one.
    layouts = _layouts(base._replace(crossing_prob=1.0, box_prob=1.0), seed=5)
    seg_v = np.asarray(layouts.world.seg_velocity)[np.asarray(layouts.world.seg_valid)]
    assert (np.linalg.norm(seg_v, axis=-1) > 0).mean() > 0.3


def test_no_encounters_leave_the_layout_as_before():
    a = _layouts(G.GeneratorParams(), seed=2)
    b = _layouts(G.GeneratorParams(encounter_speed=0.3, vehicle_speed=0.7), seed=2)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.world.seg_velocity, 0.0)


def test_max_mission_length_bounds_every_loop_and_is_reached():
    """The analytic bound (equal chords at the largest radius) holds over 4 x 64 layouts,
    and the loops drawn at the largest radius come within 3 % of it."""
    for params in (G.GeneratorParams(), G.GeneratorParams.for_vessel()):
        bound = G.max_mission_length(params)
        for fixed in (False, True):
            drawn = params._replace(min_radius=params.max_radius) if fixed else params
            wps = np.asarray(_layouts(drawn, seed=5)[0], np.float64)
            loops = np.linalg.norm(np.roll(wps, -1, axis=1) - wps, axis=-1).sum(axis=1)
            assert loops.max() <= bound * (1 + 1e-6)
            if fixed:
                assert loops.max() >= 0.97 * bound, (loops.max(), bound)
    assert G.max_mission_length(G.GeneratorParams.for_vessel()) == 4 * 2 * 80.0 * np.sin(np.pi / 4)
