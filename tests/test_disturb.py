"""Randomised episodes: each disturbance moves what it names, within its bound, and nothing else."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav.disturb import DEFAULT_DISTURBANCES, disturbance_params, perturb_layout, uniform_disc
from jaxnav.scenarios import Disturbances, parse_scenario
from jaxnav.sim import scenario_inputs

SCENARIO = parse_scenario({
    "name": "mixed", "waypoints": [[0, 0], [10, 0], [10, 10]], "bounds": [-5, -5, 15, 15], "wind": [1.0, 0.0],
    "obstacles": [{"type": "circle", "center": [5, 0.5], "radius": 0.3},
                  {"type": "circle", "center": [8, 5], "radius": 0.3, "velocity": [0.0, 0.2]},
                  {"type": "box", "center": [10, 5], "size": [0.6, 0.4], "velocity": [0.1, 0.0]},
                  {"type": "polygon", "points": [[3, 3], [4, 3], [3, 4]]}]})
N = 256


def _draw(**jitter):
    world, _, env, position, heading = scenario_inputs(SCENARIO, 4, 16, 4)
    d = disturbance_params(SCENARIO, 16, Disturbances(**jitter))
    keys = jax.random.split(jax.random.key(3), N)
    draw = jax.jit(jax.vmap(perturb_layout, (0, None, None, None, None, None)))
    out = jax.tree.map(np.asarray, draw(keys, d, world, env, position, heading))
    return (world, env, position, heading), out


def _moved(a, b):
    return np.linalg.norm(np.asarray(b) - np.asarray(a), axis=-1)


def test_zero_jitter_leaves_the_layout_exact():
    (world, env, position, heading), (w, e, p, h) = _draw()
    for name in ("circle_center", "circle_velocity", "seg_start", "seg_end", "seg_velocity"):
        np.testing.assert_array_equal(getattr(w, name), np.broadcast_to(getattr(world, name),
                                                                        getattr(w, name).shape))
    np.testing.assert_array_equal(p, np.broadcast_to(position, p.shape))
    np.testing.assert_array_equal(h, np.full(N, heading))
    np.testing.assert_array_equal(e.wind, np.broadcast_to(env.wind, e.wind.shape))


def test_start_jitter_moves_the_first_pose_within_its_radius_and_nothing_else():
    (world, env, position, heading), (w, e, p, h) = _draw(start_jitter_m=1.0, start_heading_jitter_deg=10.0)
    r = _moved(position, p)
    assert r.max() <= 1.0 + 1e-6 and r.max() > 0.9 and np.unique(r).size == N
    # Uniform in the disc: half the draws within 1/sqrt(2) of the centre (binomial, 256 draws).
    assert abs(np.mean(r < 1 / np.sqrt(2)) - 0.5) < 0.1
    dh = h - heading
    assert np.abs(dh).max() <= np.radians(10.0) + 1e-6 and np.abs(dh).max() > np.radians(9.0)
    np.testing.assert_array_equal(w.circle_center, np.broadcast_to(world.circle_center, w.circle_center.shape))
    np.testing.assert_array_equal(w.seg_start, np.broadcast_to(world.seg_start, w.seg_start.shape))


def test_obstacle_jitter_moves_each_shape_as_one_and_never_the_walls():
    (world, *_), (w, *_) = _draw(obstacle_jitter_m=0.5)
    circle = _moved(world.circle_center[:2], w.circle_center[:, :2])
    assert circle.max() <= 0.5 + 1e-6 and circle.min() > 0.0
    offset = w.seg_start - world.seg_start
    np.testing.assert_allclose(w.seg_end - world.seg_end, offset, atol=1e-5)
    # Box: slots 0-3, triangle 4-6, walls 7-10; each shape's edges share one offset.
    for group in (slice(0, 4), slice(4, 7)):
        np.testing.assert_allclose(offset[:, group], offset[:, group.start:group.start + 1].repeat(
            group.stop - group.start, axis=1), atol=1e-5)
        assert np.linalg.norm(offset[:, group.start], axis=-1).max() <= 0.5 + 1e-5
    assert not np.allclose(offset[:, 0], offset[:, 4])
    np.testing.assert_array_equal(offset[:, 7:], 0.0)


def test_speed_jitter_reaches_only_moving_obstacles_and_wind_current_move_within_their_discs():
    (world, env, *_), (w, e, *_) = _draw(obstacle_speed_jitter=0.1, wind_jitter=2.0, current_jitter=0.2)
    dv = _moved(world.circle_velocity, w.circle_velocity)
    assert np.all(dv[:, 0] == 0.0) and dv[:, 1].max() <= 0.1 + 1e-6 and dv[:, 1].min() > 0.0
    seg_dv = _moved(world.seg_velocity, w.seg_velocity)
    assert seg_dv[:, :4].max() <= 0.1 + 1e-6 and seg_dv[:, :4].min() > 0.0  # the moving box
    np.testing.assert_array_equal(seg_dv[:, 4:], 0.0)  # static triangle, walls
    assert _moved(env.wind, e.wind).max() <= 2.0 + 1e-5 and _moved(env.current, e.current).max() <= 0.2 + 1e-6
    assert _moved(env.wind, e.wind).max() > 1.5


def test_defaults_per_domain_and_the_scenario_block_wins():
    assert disturbance_params(SCENARIO, 16).start_jitter == np.float32(DEFAULT_DISTURBANCES["agv"].start_jitter_m)
    own = parse_scenario(dict(SCENARIO.to_dict(), disturbances={"start_jitter_m": 2.5}))
    d = disturbance_params(own, 16)
    assert d.start_jitter == np.float32(2.5) and d.wind_jitter == 0.0
    for domain in ("agv", "asv"):
        assert 0 < DEFAULT_DISTURBANCES[domain].start_jitter_m <= 5.0
        assert 0 < DEFAULT_DISTURBANCES[domain].start_heading_jitter_deg <= 10.0


def test_uniform_disc_is_uniform_in_area():
    points = np.asarray(uniform_disc(jax.random.key(0), jnp.float32(2.0), (20000,)))
    r = np.linalg.norm(points, axis=-1)
    assert r.max() <= 2.0
    # P(r < 2 q) = q^2 for a uniform disc; binomial sd at 20k draws is under 0.004.
    for q in (0.25, 0.5, 0.75):
        assert abs(np.mean(r < 2 * q) - q * q) < 0.015


def test_a_dynamics_spread_draws_each_episodes_vehicle_and_none_leaves_the_model():
    _, (_, e, _, _) = _draw(dynamics_spread=0.2)
    scale = np.asarray(e.dynamics_scale)
    assert scale.shape == (N, 3) and scale.min() >= 0.8 and scale.max() <= 1.2
    np.testing.assert_allclose(scale.mean(0), 1.0, atol=0.025)
    assert len(np.unique(scale[:, 0])) == N  # every episode its own
    _, (_, calm, _, _) = _draw(wind_jitter=1.0)
    assert calm.dynamics_scale is None  # no multiplication at all: the model's own program
