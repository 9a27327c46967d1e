"""Scenario loading, validation errors, built-ins and the world they pack into."""

import dataclasses
import json

import numpy as np
import pytest

from jaxnav import geo
from jaxnav.scenarios import BUILTINS, ScenarioError, builtin_names, load_scenario, parse_scenario
from jaxnav.world import TALL

BASE = {"waypoints": [[0, 0], [10, 0], [10, 10]]}


def with_(**kw):
    out = dict(BASE)
    out.update(kw)
    return out


@pytest.mark.parametrize("raw, message", [
    (with_(colour="red"), "unknown key 'colour'"),
    ({"loop": True}, "missing required key 'waypoints'"),
    (with_(waypoints=[[0, 0]]), "waypoints: needs at least 2 points"),
    (with_(waypoints=[[0, 0], [0, 0], [1, 1]]), r"waypoints\[1\]: duplicate"),
    (with_(waypoints=[[0, 0], ["a", 1]]), r"waypoints\[1\]\[0\]: expected a number"),
    (with_(waypoints=[[0, 0], [float("nan"), 1]]), "must be finite"),
    (with_(waypoints=[[0, 0], [float("inf"), 1]]), "must be finite"),
    (with_(loop="yes"), "loop: expected true or false"),
    (with_(laps=0), "laps: expected an integer >= 1"),
    (with_(laps=1.5), "laps: expected an integer"),
    (with_(frame="geodetic"), "origin: required when frame is 'geodetic'"),
    (with_(frame="utm"), "frame: expected"),
    (with_(domain="air"), "domain: expected"),
    (with_(vehicle="wamv"), "does not belong to domain 'agv'"),
    (with_(obstacles=[{"type": "circle", "center": [1, 1], "radius": -1}]), r"obstacles\[0\].radius: must be > 0"),
    (with_(obstacles=[{"type": "circle", "center": [1, 1]}]), r"obstacles\[0\]: missing required key 'radius'"),
    (with_(obstacles=[{"type": "box", "center": [1, 1], "size": [1, -2]}]), r"obstacles\[0\].size\[1\]: must be > 0"),
    (with_(obstacles=[{"type": "star", "center": [1, 1]}]), r"obstacles\[0\].type"),
    (with_(obstacles=[{"type": "circle", "center": [1, 1], "radius": 1, "spin": 2}]), "unknown key 'spin'"),
    (with_(obstacles=[{"type": "polygon", "points": [[0, 0], [2, 2], [2, 0], [0, 2]]}]), "self-intersecting"),
    (with_(obstacles=[{"type": "polygon", "points": [[0, 0], [1, 1], [2, 2]]}]), "degenerate"),
    (with_(obstacles=[{"type": "polygon", "points": [[0, 0], [1, 1]]}]), "at least 3 points"),
    (with_(obstacles={"type": "circle"}), "obstacles: expected a list"),
    (with_(bounds=[0, 0, -1, 5]), "bounds: expected"),
    (with_(wind=[1.0]), "wind: expected a list of 2"),
    (with_(time_limit_s=0), "time_limit_s: must be > 0"),
    (with_(start={"position": [0, 0], "speed": 1}), "start: unknown key 'speed'"),
    ([1, 2], "expected a JSON object"),
    (with_(sensors=[1]), "sensors: expected an object"),
    (with_(sensors={"lidar_noise": 0.1}), "sensors: unknown key 'lidar_noise'"),
    (with_(sensors={"lidar_noise_std_m": -0.1}), "sensors.lidar_noise_std_m: must be >= 0"),
    (with_(sensors={"lidar_noise_std_m": "big"}), "sensors.lidar_noise_std_m: expected a number"),
    (with_(sensors={"lidar_dropout": 1.5}), r"sensors.lidar_dropout: must be in \[0, 1\]"),
    (with_(sensors={"lidar_dropout": float("inf")}), "sensors.lidar_dropout: must be finite"),
    (with_(sensors={"waves": {"pitch_amplitude_deg": 4, "roll_amplitude_deg": 2, "period_s": 0}}),
     "sensors.waves.period_s: must be > 0"),
    (with_(sensors={"waves": {"pitch_amplitude_deg": -4, "roll_amplitude_deg": 2, "period_s": 3}}),
     "sensors.waves.pitch_amplitude_deg: must be >= 0"),
    (with_(sensors={"waves": {"pitch_amplitude_deg": 4, "period_s": 3}}),
     "sensors.waves: missing required key 'roll_amplitude_deg'"),
    (with_(sensors={"waves": {"pitch_amplitude_deg": 50, "roll_amplitude_deg": 2, "period_s": 3}}),
     "sensors.waves: amplitudes must be < 45 degrees"),
    (with_(sensors={"lidar_height_m": 0.0}), "sensors.lidar_height_m: must be > 0"),
    (with_(sensors={"lidar_tilt_deg": 60.0}), "sensors.lidar_tilt_deg: must be within"),
    (with_(sensors={"gps_noise_std_m": -1.0}), "sensors.gps_noise_std_m: must be >= 0"),
    (with_(sensors={"compass_noise_std_deg": float("nan")}), "sensors.compass_noise_std_deg: must be finite"),
    (with_(sensors={"water_rejection": 1}), "sensors.water_rejection: expected true or false"),
    (with_(disturbances="lots"), "disturbances: expected an object"),
    (with_(disturbances={"start_jitter": 1.0}), "disturbances: unknown key 'start_jitter'"),
    (with_(disturbances={"wind_jitter": -1.0}), "disturbances.wind_jitter: must be >= 0"),
    (with_(disturbances={"obstacle_jitter_m": True}), "disturbances.obstacle_jitter_m: expected a number"),
    (with_(disturbances={"dynamics_spread": 1.0}), "disturbances.dynamics_spread: must be < 1"),
    (with_(obstacles=[{"type": "circle", "center": [1, 1], "radius": 1, "height_m": -0.4}]),
     r"obstacles\[0\].height_m: must be > 0"),
    (with_(obstacles=[{"type": "polygon", "points": [[0, 0], [1, 0], [0, 1]], "velocity": [1]}]),
     r"obstacles\[0\].velocity: expected a list of 2"),
])
def test_malformed_scenarios_name_the_key(raw, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(raw)


def test_file_errors(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{\"waypoints\": [[0, 0], [1, ")
    with pytest.raises(ScenarioError, match="not valid JSON"):
        load_scenario(bad)
    nan = tmp_path / "nan.json"
    nan.write_text('{"waypoints": [[0, 0], [NaN, 1]]}')
    with pytest.raises(ScenarioError, match="non-finite number NaN"):
        load_scenario(nan)
    with pytest.raises(ScenarioError, match="unknown built-in scenario 'nope'"):
        load_scenario("builtin:nope")


def test_full_file_roundtrip(tmp_path):
    raw = {
        "name": "asv_rect", "domain": "asv", "vehicle": "wamv", "frame": "enu", "origin": [40.43, -86.86],
        "waypoints": [[0, 0], [100, 0], [100, 60], [0, 60]], "loop": True, "laps": 2,
        "start": {"position": [0, 0], "heading_deg": 0},
        "obstacles": [
            {"type": "circle", "center": [50, 1], "radius": 0.6},
            {"type": "circle", "center": [20, 30], "radius": 2.0, "velocity": [0.3, 0.0]},
            {"type": "box", "center": [100, 30], "size": [0.35, 0.35], "yaw_deg": 0},
            {"type": "polygon", "points": [[10, 10], [12, 10], [11, 13]]},
        ],
        "bounds": [-20, -20, 120, 80], "wind": [0.0, -5.0], "current": [0.0, 0.0], "time_limit_s": 900,
    }
    path = tmp_path / "s.json"
    path.write_text(json.dumps(raw))
    sc = load_scenario(path)
    assert sc.num_circles == 2 and sc.num_segments == 4 + 3 + 4
    assert sc.mission_waypoints().shape == (9, 2)  # two closed laps of 4 legs
    world = sc.world(4, 16)
    assert world.circle_valid.sum() == 2 and world.seg_valid.sum() == 11
    np.testing.assert_allclose(world.circle_velocity[1], [0.3, 0.0])
    again = parse_scenario(sc.to_dict())
    assert again.waypoints == sc.waypoints and again.obstacles == sc.obstacles
    with pytest.raises(ScenarioError, match="only 1 circle slots"):
        sc.world(1, 16)


def test_sea_state_block_parses_and_round_trips():
    block = {"lidar_height_m": 0.3, "lidar_tilt_deg": -1.0, "gps_noise_std_m": 1.0, "compass_noise_std_deg": 2.0,
             "imu_noise_std_deg": 0.2, "water_rejection": False,
             "waves": {"pitch_amplitude_deg": 2.0, "roll_amplitude_deg": 1.5, "period_s": 2.5}}
    sc = parse_scenario(with_(sensors=block))
    s = sc.sensors
    assert (s.lidar_height_m, s.lidar_tilt_deg, s.gps_noise_std_m, s.compass_noise_std_deg) == (0.3, -1.0, 1.0, 2.0)
    assert s.waves == (2.0, 1.5, 2.5) and not s.water_rejection and s.sea_state
    assert sc.to_dict()["sensors"] == block
    assert parse_scenario(sc.to_dict()).sensors == s
    assert not parse_scenario(with_(sensors={"lidar_noise_std_m": 0.03})).sensors.sea_state


def test_sensor_and_disturbance_blocks_and_moving_shapes():
    raw = with_(sensors={"lidar_noise_std_m": 0.03, "lidar_dropout": 0.02},
                disturbances={"start_jitter_m": 1.0, "wind_jitter": 0.5},
                obstacles=[{"type": "box", "center": [5, 1], "size": [1, 1], "velocity": [0.0, -0.2],
                            "height_m": 0.4},
                           {"type": "circle", "center": [8, 0], "radius": 0.5},
                           {"type": "polygon", "points": [[2, 5], [3, 5], [2, 6]], "velocity": [0.1, 0.0]}],
                bounds=[-5, -5, 15, 15])
    sc = parse_scenario(raw)
    assert sc.sensors.lidar_noise_std_m == 0.03 and sc.sensors.lidar_dropout == 0.02
    assert sc.disturbances.start_jitter_m == 1.0 and sc.disturbances.wind_jitter == 0.5
    assert sc.disturbances.obstacle_jitter_m == 0.0
    assert sc.obstacles[0].height_m == 0.4 and sc.obstacles[1].height_m is None
    assert parse_scenario(BASE).disturbances is None  # the evaluator's domain default applies
    world = sc.world(4, 16)
    # Heights reach the world: the box's 4 edges are 0.4 m, the rest tall.
    np.testing.assert_allclose(world.seg_height[:4], 0.4)
    assert (world.seg_height[4:] == TALL).all() and (world.circle_height == TALL).all()
    # The box's 4 edges and the triangle's 3 drift with their obstacle; the walls stand.
    np.testing.assert_allclose(world.seg_velocity[:4], [[0.0, -0.2]] * 4)
    np.testing.assert_allclose(world.seg_velocity[4:7], [[0.1, 0.0]] * 3)
    np.testing.assert_array_equal(world.seg_velocity[7:], 0.0)
    np.testing.assert_array_equal(sc.obstacle_groups(16), [0] * 4 + [1] * 3 + [-1] * 9)
    again = parse_scenario(sc.to_dict())
    assert again == dataclasses.replace(sc, start_heading_deg=again.start_heading_deg, name=again.name)


def test_waypoint_count_follows_laps():
    for loop in (False, True):
        for laps in (1, 3):
            sc = parse_scenario(with_(loop=loop, laps=laps))
            assert sc.num_waypoints == len(sc.mission_waypoints())


def test_geodetic_frame_is_converted_about_the_origin():
    origin = (40.43, -86.86)
    lat, lon = geo.enu_to_geodetic(np.array([0.0, 100.0, 100.0]), np.array([0.0, 0.0, 60.0]), *origin)
    raw = {"frame": "geodetic", "origin": list(origin), "domain": "asv",
           "waypoints": [[float(a), float(b)] for a, b in zip(lat, lon)],
           "obstacles": [{"type": "circle", "center": [float(lat[1]), float(lon[1])], "radius": 1.0}]}
    sc = parse_scenario(raw)
    np.testing.assert_allclose(sc.waypoints, [[0, 0], [100, 0], [100, 60]], atol=1e-6)
    np.testing.assert_allclose(sc.obstacles[0].center, [100, 0], atol=1e-6)
    assert sc.vehicle == "wamv"
    assert abs(sc.start_heading_deg - 0.0) < 1e-6


def test_builtins_cover_the_paper_missions():
    names = builtin_names()
    for name in ["agv_square", "agv_arena", "asv_course", "asv_lake", "asv_triangle"]:
        assert name in names and name + "_clear" in names
        sc = load_scenario("builtin:" + name)
        clear = load_scenario("builtin:" + name + "_clear")
        assert len(sc.obstacles) > 0 and len(clear.obstacles) == 0
        assert clear.waypoints == sc.waypoints
    square = load_scenario("builtin:agv_square")
    assert square.waypoints == ((0, 0), (40, 0), (40, 40), (0, 40)) and square.loop
    assert all(o.kind == "box" and o.size == (0.35, 0.35) for o in square.obstacles)
    course = load_scenario("builtin:asv_course")
    assert course.wind == (0.0, -5.0) and all(o.radius == 4.0 for o in course.obstacles)
    lake = load_scenario("builtin:asv_lake")
    xs = [p[0] for p in lake.waypoints]
    ys = [p[1] for p in lake.waypoints]
    assert max(xs) - min(xs) == 100 and max(ys) - min(ys) == 60 and lake.num_circles == 8
    triangle = load_scenario("builtin:asv_triangle")
    assert any(o.velocity != (0.0, 0.0) for o in triangle.obstacles)
    arena = load_scenario("builtin:agv_arena")
    kinds = {o.kind for o in arena.obstacles}
    assert kinds == {"circle", "box", "polygon"} and arena.bounds is not None


def test_builtin_obstacles_leave_the_waypoints_clear():
    from jaxnav.world import clearance

    for name in builtin_names():
        sc = load_scenario("builtin:" + name)
        world = sc.world(16, 64, np.float64)
        for wp in sc.waypoints:
            assert clearance(world, np.asarray(wp, float)) > 1.0, (name, wp)
        assert set(BUILTINS[name]) <= {"name", "domain", "vehicle", "waypoints", "obstacles", "loop", "laps",
                                      "bounds", "wind", "time_limit_s", "origin", "description"}
