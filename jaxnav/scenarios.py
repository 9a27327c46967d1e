"""Scenario files (DESIGN.md "Scenario file"), their validation, and the built-in missions.

``load_scenario(source)`` takes a path, ``builtin:NAME`` or a dict and returns a frozen
``Scenario`` in ENU metres (geodetic files are converted about their origin with
``geo``). Every malformed input raises ``ScenarioError`` naming the key and the problem.
Host-side only (plain Python and NumPy); ``Scenario.world`` packs the obstacles into the
padded arrays the simulator uses.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import Any

import numpy as np

from . import DEFAULT_VEHICLE, DOMAINS, VEHICLES, geo
from .world import World, bounds_segments, box_segments, pack_world, polygon_segments

# The paper's episode limit: 6,000 control steps of 0.1 s.
DEFAULT_TIME_LIMIT_S = 600.0

_TOP_KEYS = {
    "name", "domain", "vehicle", "frame", "origin", "waypoints", "loop", "laps", "start",
    "obstacles", "bounds", "wind", "current", "time_limit_s", "description", "sensors", "disturbances",
}
_OBSTACLE_KEYS = {
    "circle": ({"type", "center", "radius"}, {"velocity", "height_m"}),
    "box": ({"type", "center", "size"}, {"yaw_deg", "velocity", "height_m"}),
    "polygon": ({"type", "points"}, {"velocity", "height_m"}),
}
_SENSOR_KEYS = {"lidar_noise_std_m", "lidar_dropout", "lidar_height_m", "lidar_tilt_deg", "gps_noise_std_m",
                "compass_noise_std_deg", "imu_noise_std_deg", "water_rejection", "waves"}
_WAVE_KEYS = {"pitch_amplitude_deg", "roll_amplitude_deg", "period_s"}
_DISTURBANCE_KEYS = ("start_jitter_m", "start_heading_jitter_deg", "obstacle_jitter_m", "obstacle_speed_jitter",
                     "wind_jitter", "current_jitter", "dynamics_spread")


# Padded sizes a scenario is rounded up to (circles, segments, waypoints): the smallest
# bucket is what every built-in fits, and each next one doubles, so a folder of
# scenarios compiles a handful of programs rather than one per file.
BASE_SIZES = (16, 40, 10)


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the key and the problem."""


@dataclasses.dataclass(frozen=True)
class Sensors:
    """How the vehicle's sensors err (the scenario's ``"sensors"`` block; default ideal).

    lidar_noise_std_m: Gaussian range noise per beam (m); lidar_dropout: per-beam
    probability of no echo, in [0, 1]; lidar_height_m: the scan plane above the water
    (None: the vehicle preset's); lidar_tilt_deg: static mount tilt, + = scan plane down
    at the bow; gps_noise_std_m: white noise per axis on each position fix;
    compass_noise_std_deg: white noise on each heading reading; imu_noise_std_deg: white
    noise on the pitch and roll the water rejection reads; water_rejection: whether the
    autonomy drops returns that match the water's echo; waves: (pitch amplitude deg, roll
    amplitude deg, period s) of the hull's motion, or None for calm water.
    """

    lidar_noise_std_m: float = 0.0
    lidar_dropout: float = 0.0
    lidar_height_m: float | None = None
    lidar_tilt_deg: float = 0.0
    gps_noise_std_m: float = 0.0
    compass_noise_std_deg: float = 0.0
    imu_noise_std_deg: float = 0.0
    water_rejection: bool = True
    waves: tuple | None = None

    @property
    def sea_state(self) -> bool:
        """The wave-pitched LiDAR or a noisy pose is asked for (``NavEnv(sensor_model=True)``)."""
        return bool(self.waves or self.lidar_height_m is not None or self.lidar_tilt_deg or self.gps_noise_std_m
                    or self.compass_noise_std_deg)

    def to_dict(self) -> dict:
        """The scenario's ``"sensors"`` block: the keys that differ from ideal."""
        out = {k: v for k, v in dataclasses.asdict(self).items()
               if k not in ("waves", "water_rejection") and v not in (None, 0.0)}
        if not self.water_rejection:
            out["water_rejection"] = False
        if self.waves:
            out["waves"] = dict(zip(("pitch_amplitude_deg", "roll_amplitude_deg", "period_s"), self.waves))
        return out


@dataclasses.dataclass(frozen=True)
class Disturbances:
    """What each randomised evaluation episode redraws (the ``"disturbances"`` block).

    start_jitter_m: start uniform in a disc of this radius (m); start_heading_jitter_deg:
    uniform +-; obstacle_jitter_m: each obstacle's centre uniform in a disc (a box or
    polygon moves as one); obstacle_speed_jitter: m/s, a vector uniform in a disc added
    to each moving obstacle; wind_jitter, current_jitter: m/s, uniform in a disc, added
    to the scenario's wind and current; dynamics_spread: the vehicle's mass, damping and
    thrust each x U(1 - s, 1 + s), s < 1 (``vehicles.with_dynamics_scale``).
    """

    start_jitter_m: float = 0.0
    start_heading_jitter_deg: float = 0.0
    obstacle_jitter_m: float = 0.0
    obstacle_speed_jitter: float = 0.0
    wind_jitter: float = 0.0
    current_jitter: float = 0.0
    dynamics_spread: float = 0.0


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """One obstacle in ENU metres. kind: 'circle' | 'box' | 'polygon'."""

    kind: str
    center: tuple = (0.0, 0.0)
    radius: float = 0.0
    velocity: tuple = (0.0, 0.0)
    size: tuple = (0.0, 0.0)
    yaw_deg: float = 0.0
    points: tuple = ()
    # Top above the water or ground (m); None = tall. Only the wave-pitched LiDAR sees it.
    height_m: float | None = None

    def segments(self) -> list:
        if self.kind == "box":
            return box_segments(self.center, self.size, math.radians(self.yaw_deg))
        if self.kind == "polygon":
            return polygon_segments(self.points)
        return []


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated mission in ENU metres (x east, y north)."""

    name: str
    domain: str
    vehicle: str
    waypoints: tuple  # ((x, y), ...) metres, >= 2
    loop: bool = False
    laps: int = 1
    start_position: tuple = (0.0, 0.0)
    start_heading_deg: float = 0.0  # ENU, CCW from east
    obstacles: tuple = ()
    bounds: tuple | None = None  # (xmin, ymin, xmax, ymax)
    wind: tuple = (0.0, 0.0)  # m/s ENU, direction the air moves toward
    current: tuple = (0.0, 0.0)  # m/s ENU
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    origin: tuple | None = None  # (lat, lon) degrees, for geodetic missions
    description: str = ""
    sensors: Sensors = Sensors()
    disturbances: Disturbances | None = None  # None: the evaluator's default jitter for the domain

    @property
    def num_circles(self) -> int:
        return sum(o.kind == "circle" for o in self.obstacles)

    @property
    def num_segments(self) -> int:
        walls = 4 if self.bounds is not None else 0
        return walls + sum(len(o.segments()) for o in self.obstacles)

    @property
    def num_waypoints(self) -> int:
        """Waypoints actually flown (laps unrolled, closed if looped)."""
        lap = len(self.waypoints) + (1 if self.loop else 0)
        return lap + (self.laps - 1) * (lap - 1 if self.loop else lap)

    def world(self, max_circles: int, max_segments: int, dtype=np.float32) -> World:
        """Pack the obstacles and walls into padded arrays; ScenarioError if too many."""
        circles = [(*o.center, o.radius, *o.velocity) for o in self.obstacles if o.kind == "circle"]
        circle_heights = [o.height_m for o in self.obstacles if o.kind == "circle"]
        segments = [(*s, *o.velocity) for o in self.obstacles for s in o.segments()]
        seg_heights = [o.height_m for o in self.obstacles for _ in o.segments()]
        if self.bounds is not None:
            walls = bounds_segments(self.bounds)
            segments += [(*s, 0.0, 0.0) for s in walls]
            seg_heights += [None] * len(walls)
        try:
            return pack_world(circles, segments, max_circles, max_segments, dtype, circle_heights, seg_heights)
        except ValueError as err:
            raise ScenarioError(f"scenario {self.name!r}: {err}") from None

    def obstacle_groups(self, max_segments: int) -> np.ndarray:
        """(max_segments,) int32: for each segment slot of ``world``, the index of the box or
        polygon it belongs to among the segment obstacles, -1 for walls and empty slots
        (what moves together when an obstacle is jittered)."""
        groups = np.full(max(int(max_segments), 1), -1, np.int32)
        slot = 0
        for index, obstacle in enumerate(o for o in self.obstacles if o.kind != "circle"):
            count = len(obstacle.segments())
            groups[slot:slot + count] = index
            slot += count
        return groups

    def mission_waypoints(self) -> np.ndarray:
        """The waypoint sequence actually flown, (N, 2): laps unrolled, closed if looped."""
        wps = [tuple(w) for w in self.waypoints]
        lap = wps + ([wps[0]] if self.loop else [])
        seq = list(lap)
        for _ in range(self.laps - 1):
            seq += lap[1:] if self.loop else lap
        return np.asarray(seq, dtype=np.float64)

    def to_dict(self) -> dict:
        out = {
            "name": self.name, "domain": self.domain, "vehicle": self.vehicle, "frame": "enu",
            "waypoints": [list(w) for w in self.waypoints], "loop": self.loop, "laps": self.laps,
            "start": {"position": list(self.start_position), "heading_deg": self.start_heading_deg},
            "obstacles": [_obstacle_dict(o) for o in self.obstacles],
            "wind": list(self.wind), "current": list(self.current), "time_limit_s": self.time_limit_s,
        }
        if self.sensors != Sensors():
            out["sensors"] = self.sensors.to_dict()
        if self.disturbances is not None:
            out["disturbances"] = dataclasses.asdict(self.disturbances)
        if self.bounds is not None:
            out["bounds"] = list(self.bounds)
        if self.origin is not None:
            out["origin"] = list(self.origin)
        return out


def _obstacle_dict(o: Obstacle) -> dict:
    if o.kind == "circle":
        out = {"type": "circle", "center": list(o.center), "radius": o.radius}
    elif o.kind == "box":
        out = {"type": "box", "center": list(o.center), "size": list(o.size), "yaw_deg": o.yaw_deg}
    else:
        out = {"type": "polygon", "points": [list(p) for p in o.points]}
    out["velocity"] = list(o.velocity)
    if o.height_m is not None:
        out["height_m"] = o.height_m
    return out


# ---------------------------------------------------------------- validation helpers


def _number(value, key: str, *, positive=False, non_negative=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{key}: must be finite, got {value}")
    if positive and value <= 0:
        raise ScenarioError(f"{key}: must be > 0, got {value}")
    if non_negative and value < 0:
        raise ScenarioError(f"{key}: must be >= 0, got {value}")
    return value


def _vector(value, key: str, length: int = 2, **kw) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ScenarioError(f"{key}: expected a list of {length} numbers, got {value!r}")
    return tuple(_number(v, f"{key}[{i}]", **kw) for i, v in enumerate(value))


def _points(value, key: str, minimum: int) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"{key}: expected a list of [x, y] points, got {type(value).__name__}")
    if len(value) < minimum:
        raise ScenarioError(f"{key}: needs at least {minimum} points, got {len(value)}")
    return tuple(_vector(p, f"{key}[{i}]") for i, p in enumerate(value))


def _check_keys(obj: dict, allowed: set, where: str, required: set = frozenset()):
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")
    missing = sorted(required - set(obj))
    if missing:
        raise ScenarioError(f"{where}: missing required key {missing[0]!r}")


def _segments_cross(p1, p2, p3, p4) -> bool:
    """Proper or touching intersection of segments p1p2 and p3p4."""

    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-12 else (1 if v > 0 else -1)

    def on_segment(a, b, c):
        return min(a[0], b[0]) - 1e-12 <= c[0] <= max(a[0], b[0]) + 1e-12 and min(a[1], b[1]) - 1e-12 <= c[1] <= max(a[1], b[1]) + 1e-12

    o1, o2, o3, o4 = orient(p1, p2, p3), orient(p1, p2, p4), orient(p3, p4, p1), orient(p3, p4, p2)
    if o1 != o2 and o3 != o4:
        return True
    return (o1 == 0 and on_segment(p1, p2, p3)) or (o2 == 0 and on_segment(p1, p2, p4)) or (
        o3 == 0 and on_segment(p3, p4, p1)) or (o4 == 0 and on_segment(p3, p4, p2))


def _check_polygon(points: tuple, key: str):
    n = len(points)
    for i in range(n):
        if points[i] == points[(i + 1) % n]:
            raise ScenarioError(f"{key}: degenerate polygon (repeated vertex {i})")
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue  # adjacent edges share a vertex
            if _segments_cross(points[i], points[(i + 1) % n], points[j], points[(j + 1) % n]):
                raise ScenarioError(f"{key}: self-intersecting polygon (edges {i} and {j} cross)")
    area = 0.5 * sum(points[i][0] * points[(i + 1) % n][1] - points[(i + 1) % n][0] * points[i][1] for i in range(n))
    if abs(area) < 1e-9:
        raise ScenarioError(f"{key}: degenerate polygon (zero area)")


def _parse_obstacle(raw, key: str, to_enu) -> Obstacle:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{key}: expected an object, got {type(raw).__name__}")
    kind = raw.get("type")
    if kind not in _OBSTACLE_KEYS:
        raise ScenarioError(f"{key}.type: expected one of {sorted(_OBSTACLE_KEYS)}, got {kind!r}")
    required, optional = _OBSTACLE_KEYS[kind]
    _check_keys(raw, required | optional, key, required)
    velocity = _vector(raw.get("velocity", [0.0, 0.0]), f"{key}.velocity")
    height = _number(raw["height_m"], f"{key}.height_m", positive=True) if "height_m" in raw else None
    if kind == "circle":
        return Obstacle("circle", center=to_enu(_vector(raw["center"], f"{key}.center")),
                        radius=_number(raw["radius"], f"{key}.radius", positive=True), velocity=velocity,
                        height_m=height)
    if kind == "box":
        return Obstacle("box", center=to_enu(_vector(raw["center"], f"{key}.center")),
                        size=_vector(raw["size"], f"{key}.size", positive=True),
                        yaw_deg=_number(raw.get("yaw_deg", 0.0), f"{key}.yaw_deg"), velocity=velocity,
                        height_m=height)
    points = tuple(to_enu(p) for p in _points(raw["points"], f"{key}.points", 3))
    _check_polygon(points, f"{key}.points")
    center = tuple(float(c) for c in np.mean(np.asarray(points), axis=0))
    return Obstacle("polygon", points=points, center=center, velocity=velocity, height_m=height)


def _block(raw, key: str) -> dict:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{key}: expected an object, got {type(raw).__name__}")
    return raw


def _parse_sensors(raw) -> Sensors:
    raw = _block(raw, "sensors")
    _check_keys(raw, _SENSOR_KEYS, "sensors")
    # The tilt is a signed angle (the mount may point the plane up); every other number
    # is a magnitude.
    values = {k: _number(raw[k], f"sensors.{k}", non_negative=(k != "lidar_tilt_deg"))
              for k in raw if k not in ("waves", "water_rejection")}
    waves = None
    if "waves" in raw:
        block = _block(raw["waves"], "sensors.waves")
        _check_keys(block, _WAVE_KEYS, "sensors.waves", _WAVE_KEYS)
        waves = tuple(_number(block[k], f"sensors.waves.{k}", positive=(k == "period_s"), non_negative=True)
                      for k in ("pitch_amplitude_deg", "roll_amplitude_deg", "period_s"))
        if max(waves[:2]) >= 45.0:
            raise ScenarioError(f"sensors.waves: amplitudes must be < 45 degrees, got {waves[0]} and {waves[1]}")
    if abs(values.get("lidar_tilt_deg", 0.0)) >= 45.0:
        raise ScenarioError(f"sensors.lidar_tilt_deg: must be within +-45 degrees, got {values['lidar_tilt_deg']}")
    if values.get("lidar_dropout", 0.0) > 1.0:
        raise ScenarioError(f"sensors.lidar_dropout: must be in [0, 1], got {values['lidar_dropout']}")
    if "lidar_height_m" in values and values["lidar_height_m"] <= 0.0:
        raise ScenarioError(f"sensors.lidar_height_m: must be > 0, got {values['lidar_height_m']}")
    rejection = raw.get("water_rejection", True)
    if not isinstance(rejection, bool):
        raise ScenarioError(f"sensors.water_rejection: expected true or false, got {rejection!r}")
    return Sensors(water_rejection=rejection, waves=waves, **values)


def _parse_disturbances(raw) -> Disturbances:
    raw = _block(raw, "disturbances")
    _check_keys(raw, set(_DISTURBANCE_KEYS), "disturbances")
    values = {k: _number(raw[k], f"disturbances.{k}", non_negative=True) for k in raw}
    if values.get("dynamics_spread", 0.0) >= 1.0:
        raise ScenarioError(f"disturbances.dynamics_spread: must be < 1 (a multiplier 1 - s stays positive), "
                            f"got {values['dynamics_spread']}")
    return Disturbances(**values)


def parse_scenario(raw: dict[str, Any], source: str = "scenario") -> Scenario:
    """Validate a scenario dict (the JSON format of DESIGN.md) -> Scenario in ENU."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: expected a JSON object at the top level, got {type(raw).__name__}")
    _check_keys(raw, _TOP_KEYS, source, {"waypoints"})

    frame = raw.get("frame", "enu")
    if frame not in ("enu", "geodetic"):
        raise ScenarioError(f"frame: expected 'enu' or 'geodetic', got {frame!r}")
    origin = None
    if "origin" in raw:
        origin = _vector(raw["origin"], "origin")
        if not (-90 <= origin[0] <= 90 and -180 <= origin[1] <= 180):
            raise ScenarioError(f"origin: latitude must be in [-90, 90] and longitude in [-180, 180], got {list(origin)}")
    if frame == "geodetic":
        if origin is None:
            raise ScenarioError("origin: required when frame is 'geodetic'")

        def to_enu(point):
            east, north = geo.geodetic_to_enu(point[0], point[1], origin[0], origin[1])
            return (float(east), float(north))
    else:

        def to_enu(point):
            return tuple(point)

    name = raw.get("name", os.path.splitext(os.path.basename(source))[0])
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: expected a non-empty string, got {name!r}")
    domain = raw.get("domain", "agv")
    if domain not in DOMAINS:
        raise ScenarioError(f"domain: expected one of {list(DOMAINS)}, got {domain!r}")
    vehicle = raw.get("vehicle", DEFAULT_VEHICLE[domain])
    if vehicle not in VEHICLES:
        raise ScenarioError(f"vehicle: expected one of {list(VEHICLES)}, got {vehicle!r}")
    if (vehicle == "agv") != (domain == "agv"):
        raise ScenarioError(f"vehicle: {vehicle!r} does not belong to domain {domain!r}")

    waypoints = tuple(to_enu(p) for p in _points(raw["waypoints"], "waypoints", 2))
    for i in range(1, len(waypoints)):
        if math.dist(waypoints[i - 1], waypoints[i]) < 1e-6:
            raise ScenarioError(f"waypoints[{i}]: duplicate of the previous waypoint {list(waypoints[i])}")
    loop = raw.get("loop", False)
    if not isinstance(loop, bool):
        raise ScenarioError(f"loop: expected true or false, got {loop!r}")
    if loop and math.dist(waypoints[0], waypoints[-1]) < 1e-6:
        raise ScenarioError("waypoints: a looped mission must not repeat the first waypoint at the end")
    laps = raw.get("laps", 1)
    if isinstance(laps, bool) or not isinstance(laps, int) or laps < 1:
        raise ScenarioError(f"laps: expected an integer >= 1, got {laps!r}")

    start = raw.get("start", {})
    if not isinstance(start, dict):
        raise ScenarioError(f"start: expected an object, got {type(start).__name__}")
    _check_keys(start, {"position", "heading_deg"}, "start")
    start_position = to_enu(_vector(start["position"], "start.position")) if "position" in start else waypoints[0]
    if "heading_deg" in start:
        heading = _number(start["heading_deg"], "start.heading_deg")
    else:
        heading = math.degrees(math.atan2(waypoints[1][1] - waypoints[0][1], waypoints[1][0] - waypoints[0][0]))

    obstacles = raw.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise ScenarioError(f"obstacles: expected a list, got {type(obstacles).__name__}")
    parsed = tuple(_parse_obstacle(o, f"obstacles[{i}]", to_enu) for i, o in enumerate(obstacles))

    bounds = None
    if "bounds" in raw:
        bounds = _vector(raw["bounds"], "bounds", 4)
        if not (bounds[2] > bounds[0] and bounds[3] > bounds[1]):
            raise ScenarioError(f"bounds: expected [xmin, ymin, xmax, ymax] with max > min, got {list(bounds)}")
        if frame == "geodetic":
            raise ScenarioError("bounds: give bounds in ENU metres (frame 'enu'); geodetic bounds are not supported")
    time_limit = _number(raw.get("time_limit_s", DEFAULT_TIME_LIMIT_S), "time_limit_s", positive=True)
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError("description: expected a string")
    return Scenario(
        name=name, domain=domain, vehicle=vehicle, waypoints=waypoints, loop=loop, laps=laps,
        start_position=tuple(start_position), start_heading_deg=heading, obstacles=parsed, bounds=bounds,
        wind=_vector(raw.get("wind", [0.0, 0.0]), "wind"), current=_vector(raw.get("current", [0.0, 0.0]), "current"),
        time_limit_s=time_limit, origin=origin, description=description,
        sensors=_parse_sensors(raw["sensors"]) if "sensors" in raw else Sensors(),
        disturbances=_parse_disturbances(raw["disturbances"]) if "disturbances" in raw else None,
    )


def size_bucket(scenario: Scenario) -> tuple:
    """(circles, segments, waypoints) slots for ``scenario``: each of ``BASE_SIZES``
    doubled until the scenario fits."""
    def bucket(need, base):
        size = base
        while size < need:
            size *= 2
        return size

    needs = (scenario.num_circles, scenario.num_segments, scenario.num_waypoints)
    return tuple(bucket(n, b) for n, b in zip(needs, BASE_SIZES))


def load_scenario(source) -> Scenario:
    """A Scenario from a path, ``builtin:NAME`` (or a bare built-in name that is not a
    ``.json`` path) or an already-parsed dict."""
    if isinstance(source, Scenario):
        return source
    if isinstance(source, dict):
        return parse_scenario(source)
    source = str(source)
    if source in BUILTINS and not os.path.isfile(source):
        source = "builtin:" + source
    if source.startswith("builtin:"):
        name = source[len("builtin:"):]
        if name not in BUILTINS:
            raise ScenarioError(f"unknown built-in scenario {name!r}; choose one of {sorted(BUILTINS)}")
        return parse_scenario(BUILTINS[name], source)
    if not os.path.isfile(source):
        raise ScenarioError(f"{source}: no such scenario file")
    def reject_non_finite(constant):
        raise ScenarioError(f"{source}: non-finite number {constant} is not allowed")

    try:
        with open(source, encoding="utf-8") as fh:
            raw = json.load(fh, parse_constant=reject_non_finite)
    except json.JSONDecodeError as err:
        raise ScenarioError(f"{source}: not valid JSON ({err.msg} at line {err.lineno} column {err.colno})") from None
    return parse_scenario(raw, source)


# ---------------------------------------------------------------- built-in missions
# Reconstructed from the paper's sections 5.1-5.2 and Figs. 5, 7-10; distances in metres.


def _square_boxes():
    # Real-world AGV test: 40 m square, four 35 cm boxes, one on each side of the course,
    # placed on the path so that the agent must avoid (alternating sides by 0.15 m).
    return [
        {"type": "box", "center": [20.0, 0.15], "size": [0.35, 0.35]},
        {"type": "box", "center": [39.85, 20.0], "size": [0.35, 0.35]},
        {"type": "box", "center": [20.0, 40.15], "size": [0.35, 0.35]},
        {"type": "box", "center": [-0.15, 20.0], "size": [0.35, 0.35], "yaw_deg": 30.0},
    ]


def _arena_obstacles():
    # Gazebo training arena: walls around a 16 m square mission, mixed shapes on the legs.
    return [
        {"type": "circle", "center": [6.0, 2.1], "radius": 0.4},
        {"type": "box", "center": [12.5, 1.8], "size": [0.6, 0.6], "yaw_deg": 20.0},
        {"type": "circle", "center": [18.2, 8.0], "radius": 0.3},
        {"type": "polygon", "points": [[17.4, 13.0], [18.6, 13.0], [18.0, 14.1]]},
        {"type": "box", "center": [11.0, 18.2], "size": [0.8, 0.4], "yaw_deg": 0.0},
        {"type": "circle", "center": [5.0, 17.8], "radius": 0.5},
        {"type": "box", "center": [2.2, 10.0], "size": [0.5, 0.5], "yaw_deg": 45.0},
    ]


def _asv_course_obstacles():
    # VRX course of Fig. 8: 160 x 100 m rectangle, 4 m radius obstacles on the legs.
    return [
        {"type": "circle", "center": [40.0, 101.0], "radius": 4.0},
        {"type": "circle", "center": [-1.5, 50.0], "radius": 4.0},
        {"type": "circle", "center": [60.0, -1.0], "radius": 4.0},
        {"type": "circle", "center": [120.0, 1.5], "radius": 4.0},
        {"type": "circle", "center": [161.0, 50.0], "radius": 4.0},
        {"type": "circle", "center": [120.0, 99.0], "radius": 4.0},
    ]


def _paired_buoys(x, y, along):
    # Two 51 cm buoys tied together: centres 0.51 m apart along ``along`` (unit vector).
    r = 0.255
    return [
        {"type": "circle", "center": [x - along[0] * r, y - along[1] * r], "radius": r},
        {"type": "circle", "center": [x + along[0] * r, y + along[1] * r], "radius": r},
    ]


def _lake_obstacles():
    # Fairfield Lakes rectangle 100 x 60 m (Fig. 9), counter-clockwise; one paired-buoy
    # obstacle per side: long sides at the midpoint, short sides close to the goal vertex.
    return (_paired_buoys(50.0, 0.3, (1, 0)) + _paired_buoys(99.7, 52.0, (0, 1))
            + _paired_buoys(50.0, 59.7, (1, 0)) + _paired_buoys(0.3, 8.0, (0, 1)))


def _builtin(name, domain, vehicle, waypoints, obstacles, **extra):
    out = {"name": name, "domain": domain, "vehicle": vehicle, "waypoints": waypoints, "obstacles": obstacles}
    out.update(extra)
    return out


_SQUARE40 = [[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [0.0, 40.0]]
_ARENA16 = [[2.0, 2.0], [18.0, 2.0], [18.0, 18.0], [2.0, 18.0]]
_RECT160 = [[80.0, 100.0], [0.0, 100.0], [0.0, 0.0], [160.0, 0.0], [160.0, 100.0]]
_LAKE = [[0.0, 0.0], [100.0, 0.0], [100.0, 60.0], [0.0, 60.0]]
_TRIANGLE = [[0.0, 0.0], [80.0, 0.0], [40.0, 60.0]]
_LAFAYETTE = [40.3966, -86.8570]  # Fairfield Lakes Park, Lafayette, Indiana (approx.)

BUILTINS: dict[str, dict] = {
    "agv_square": _builtin("agv_square", "agv", "agv", _SQUARE40, _square_boxes(), loop=True, time_limit_s=600.0,
                           description="Real-world AGV test (Fig. 5): 40 m square, four 0.35 m boxes on the course."),
    "agv_arena": _builtin("agv_arena", "agv", "agv", _ARENA16, _arena_obstacles(), loop=True, laps=2,
                          bounds=[-1.0, -1.0, 21.0, 21.0], time_limit_s=600.0,
                          description="Gazebo training arena (Figs. 1, 7): walls and mixed shapes on a 16 m square."),
    "asv_course": _builtin("asv_course", "asv", "wamv", _RECT160, _asv_course_obstacles(), loop=True,
                           wind=[0.0, -5.0], time_limit_s=900.0,
                           description="VRX course (Fig. 8): 160 x 100 m, 4 m radius obstacles, 5 m/s wind toward -y."),
    "asv_lake": _builtin("asv_lake", "asv", "bream", _LAKE, _lake_obstacles(), loop=True, origin=_LAFAYETTE,
                         time_limit_s=900.0,
                         description="Fairfield Lakes rectangle (Fig. 9): 100 x 60 m, one paired-buoy obstacle per side."),
    "asv_triangle": _builtin("asv_triangle", "asv", "bream", _TRIANGLE,
                             [{"type": "circle", "center": [40.0, -12.0], "radius": 2.5, "velocity": [0.0, 0.25]}],
                             loop=True, origin=_LAFAYETTE, time_limit_s=900.0,
                             description="Fairfield Lakes triangle (Fig. 10): a drifting 5 m boat crosses the first leg."),
}
for _name in list(BUILTINS):
    _clear = dict(BUILTINS[_name], name=_name + "_clear", obstacles=[])
    _clear["description"] = BUILTINS[_name]["description"].split(":")[0] + " without obstacles."
    BUILTINS[_name + "_clear"] = _clear
del _name, _clear


def builtin_names(domain: str | None = None) -> list:
    return sorted(n for n, s in BUILTINS.items() if domain is None or s["domain"] == domain)
