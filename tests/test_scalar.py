"""The scalar namespace the vehicle runs the shared math under (``jaxnav._scalar``): the
same numbers as NumPy, operation by operation and over whole closed loops of
Algorithm 1 + guidance + PID for every law and vehicle kind."""

import math

import numpy as np
import pytest

from jaxnav import _scalar as sx
from jaxnav import autonomy, geo, presets
from jaxnav._scalar import Vec2
from jaxnav._xp import clip, dot2, norm2, wrap_angle
from jaxnav.ilos import ALOS, ILOS, LAWS, LOS, WORLD_ILOS, Path

EDGES = [-7.5, -math.pi, -1.0, -0.0, 0.0, 1e-300, 0.5, math.pi, 7.5, math.inf, -math.inf, math.nan]


def same(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


@pytest.mark.parametrize("x", EDGES)
@pytest.mark.parametrize("y", EDGES)
def test_elementwise_operations_follow_numpy(x, y):
    with np.errstate(all="ignore"):
        assert same(sx.minimum(x, y), np.minimum(x, y)) and same(sx.maximum(x, y), np.maximum(x, y))
        assert same(clip(x, y, 1.0, sx), clip(np.float64(x), y, 1.0, np))  # lo > hi gives hi in both
        if y != 0.0 and math.isfinite(x) and math.isfinite(y):
            assert same(sx.mod(x, y), np.mod(x, y))
        if math.isfinite(x):
            assert abs(wrap_angle(x, sx) - wrap_angle(np.float64(x), np)) < 1e-15
    assert same(sx.where(x > y, x, y), np.where(x > y, x, y))
    assert sx.logical_not(x > y) == np.logical_not(x > y)


def test_vec2_arithmetic_is_numpy_arithmetic():
    rng = np.random.default_rng(0)
    for a, b, s in zip(rng.normal(size=(50, 2)), rng.normal(size=(50, 2)), rng.normal(size=50)):
        va, vb = Vec2(*a), Vec2(*b)
        for got, want in [(va + vb, a + b), (va - vb, a - b), (va * vb, a * b), (va / vb, a / b), (-va, -a),
                          (va * s, a * s), (s * va, s * a), (va + s, a + s), (s - va, s - a), (va / s, a / s)]:
            assert isinstance(got, Vec2) and same(got, want)
        assert dot2(va, vb) == dot2(a, b) and norm2(va, sx) == norm2(a, np)
    assert same(np.asarray(Vec2(1.0, 2.0)), [1.0, 2.0])
    assert sx.zeros((2,)) == Vec2(0.0, 0.0) and sx.zeros(()) == 0.0 and sx.asarray(1, np.int32) == 1
    with pytest.raises(ValueError, match="shape"):
        sx.zeros((3,))


def test_geodesy_matches_numpy():
    rng = np.random.default_rng(1)
    origin = (40.43, -86.86)
    for east, north, compass in zip(rng.uniform(-3e3, 3e3, 50), rng.uniform(-3e3, 3e3, 50), rng.uniform(0, 360, 50)):
        lat_s = geo.enu_to_geodetic(east, north, *origin, xp=sx)
        lat_n = geo.enu_to_geodetic(np.float64(east), np.float64(north), *origin)
        np.testing.assert_allclose(lat_s, lat_n, rtol=0, atol=1e-12)
        np.testing.assert_allclose(geo.geodetic_to_enu(*lat_s, *origin, xp=sx), geo.geodetic_to_enu(*lat_n, *origin),
                                   rtol=0, atol=1e-8)
        assert abs(geo.compass_to_yaw(compass, xp=sx) - geo.compass_to_yaw(np.float64(compass))) < 1e-14
        assert abs(geo.yaw_to_compass(compass / 57.3, xp=sx) - geo.yaw_to_compass(np.float64(compass / 57.3))) < 1e-12


def _numpy_path(points):
    return Path(points=np.asarray(points, np.float64), count=np.int32(len(points)))


def _scalar_path(points):
    return Path(points=tuple(Vec2(float(x), float(y)) for x, y in points), count=len(points))


@pytest.mark.parametrize("vehicle", ["agv", "wamv"])
@pytest.mark.parametrize("law", LAWS)
def test_closed_loop_of_algorithm_1_guidance_and_pid_matches_numpy(vehicle, law):
    """400 control steps of ``control_step`` from random states, random scans (gate
    opening and closing), random actions and ticks, fed back through a kinematic model:
    the scalar and NumPy runs agree to float rounding (1e-9 m, 1e-9 command units)."""
    assert {LOS, ILOS, ALOS, WORLD_ILOS} == set(LAWS)
    preset = presets.get_preset(vehicle)
    rng = np.random.default_rng(abs(hash((vehicle, law))) % 2**32)
    points = np.cumsum(rng.uniform(-20, 20, (6, 2)), axis=0)
    path_n, path_s = _numpy_path(points), _scalar_path(points)
    position, heading, speed = points[0] + rng.normal(size=2), float(rng.uniform(-3, 3)), 0.5
    state_n = autonomy.autonomy_init(np.asarray(position), heading, np)
    state_s = autonomy.autonomy_init(Vec2(*position), heading, sx)
    args = (preset.kind, preset.params)
    active_steps = 0
    threshold, max_range = preset.params.autonomy.safety_threshold, preset.params.autonomy.max_range
    for k in range(400):
        ranges = np.full(24, max_range)
        if rng.uniform() < 0.5:
            ranges[rng.integers(24)] = rng.uniform(0.1, 2 * threshold)
        action, tick = int(rng.integers(5)), bool(k % 5 == 0)
        cmd_n, state_n, info_n = autonomy.control_step(*args, state_n, ranges, np.asarray(position), heading, speed,
                                                       path_n, np.int32(action), np.bool_(tick), 0.1, law)
        cmd_s, state_s, info_s = autonomy.control_step(*args, state_s, ranges, Vec2(*position), heading, speed,
                                                       path_s, action, tick, 0.1, law, xp=sx)
        np.testing.assert_allclose(cmd_s, cmd_n, rtol=0, atol=1e-9)
        assert abs(info_s[0] - info_n[0]) < 1e-9 and abs(info_s[1] - info_n[1]) < 1e-9
        assert bool(info_s[2]) == bool(info_n[2]) and state_s.guidance.leg == int(state_n.guidance.leg)
        active_steps += bool(info_s[2])
        np.testing.assert_allclose(state_s.temp_waypoint, state_n.temp_waypoint, rtol=0, atol=1e-9)
        np.testing.assert_allclose(state_s.guidance.drift, state_n.guidance.drift, rtol=0, atol=1e-9)
        assert abs(state_s.guidance.y_int - state_n.guidance.y_int) < 1e-9
        assert abs(state_s.guidance.beta_hat - state_n.guidance.beta_hat) < 1e-12
        # A crude unicycle closes the loop: heading follows the command's sign, the
        # vehicle advances, so later steps see states the stack itself produced.
        turn = float(cmd_n[1] if preset.kind == "diff_drive" else cmd_n[1] - cmd_n[0])
        heading = float(wrap_angle(heading + 0.1 * np.clip(turn, -1.0, 1.0), np))
        position = position + 0.1 * 1.5 * np.array([math.cos(heading), math.sin(heading)])
        if state_s.guidance.done:
            break
    assert k > 50 and 0 < active_steps < k  # both modes were exercised


def test_observation_matches_an_independent_formula():
    """Eq. 6 from a Vec2 position/objective (the vehicle's call) against the formula
    written out here with NumPy."""
    rng = np.random.default_rng(3)
    params = presets.WAMV.params.autonomy
    for _ in range(100):
        ranges = rng.uniform(0, params.max_range, 24)
        pos, goal, heading = rng.uniform(-300, 300, 2), rng.uniform(-300, 300, 2), rng.uniform(-4, 4)
        obs = autonomy.build_observation(params, ranges, Vec2(*pos), heading, Vec2(*goal), np)
        bearing = math.atan2(goal[1] - pos[1], goal[0] - pos[0]) - heading
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        k = int(np.argmin(ranges))
        want = [(bearing + math.pi) / (2 * math.pi),
                min(math.dist(goal, pos) / (autonomy.DISTANCE_SCALE * params.max_range), 1.0),
                (-params.fov / 2 + (k + 0.5) * params.fov / 24) / params.fov + 0.5, ranges[k] / params.max_range]
        assert obs.dtype == np.float32 and obs.shape == (28,)
        np.testing.assert_allclose(obs, np.concatenate([want, ranges / params.max_range]), rtol=0, atol=1e-6)
