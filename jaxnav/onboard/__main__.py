"""``python -m jaxnav.onboard``: check a policy on recorded or synthetic data (NumPy only).

    python -m jaxnav.onboard --policy P.npz --replay LOG.jsonl
    python -m jaxnav.onboard --policy P.npz|none --selftest [--scenario builtin:NAME] [--vehicle NAME]
    add --track-obstacles K to either: the runtime's obstacle tracks (``out["tracks"]``);
    add --check to either: the agent's choices checked against them (``Autonomy(check=True)``)

Replay log format (JSON lines). Line 1, the header:
    {"vehicle": "wamv", "mission": [[lat, lon], ...], "loop": false, "laps": 1,
     "lidar_height_m": m (optional, default the preset's),
     "fix_time_constant_s": s (optional: the GPS filter's, default the preset's; 0 off)}
then one line per control step (10 Hz):
    {"t": s, "lat": deg, "lon": deg, "heading_deg": compass deg, "speed": m/s,
     "ranges": [m, ...], "angle_min": rad, "angle_increment": rad, "scan_time": s (optional),
     "pitch_deg": deg, "roll_deg": deg (optional: the IMU, bow down / starboard down +),
     "ground_velocity": [east, north] m/s (optional: the GPS's velocity over ground, for
     the dead reckoning of the scan memory, the tracks and the GPS filter; without it,
     speed along the heading),
     "yaw_rate_dps": deg/s (optional: the IMU's, REP-103 counter-clockwise +, for the
     compass filter; without it, each compass reading as it comes),
     "wind": [east, north] m/s (optional: the true wind a weather station gives, toward
     which the air moves; a vessel's check then predicts its push),
     "apparent_wind": [m/s, deg] (optional, in place of "wind": the anemometer's own
     reading, the angle it blows from clockwise from the bow, NMEA MWV relative)}
Prints one JSON line of commands per input line.

``--selftest`` flies the mission of a scenario (default builtin:asv_course_clear for
vessels, builtin:agv_square_clear for the ground robot) in a NumPy simulation of the
vehicle and LiDAR (wave-pitched, with the IMU's attitude, when the scenario has a sea
state: ``sensors.waves`` and ``lidar_height_m``), feeding the runtime geodetic fixes and
compass headings (and, for a vessel, its velocity over ground and the apparent wind an
anemometer on its hull reads), and prints a summary
(completed, collided, steps); then, under ``drifting``, the same mission with one
obstacle crossing its first leg at 40 % of the vehicle's cruise speed, timed to meet it
(a moving obstacle, what the scan history is for). The simulated LiDAR casts the agent's
24 beams at its sectors' centres, or with ``--lidar-beams N`` N beams over its field of
view, which the runtime resamples, as a real LiDAR's. With ``--track-obstacles K``,
``drifting`` also says how well the runtime's tracks followed the crossing obstacle:
the agent ticks at which a track with a velocity lay within 1 m of its centre, and the
mean and largest error of that track's velocity (m/s).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

import numpy as np

from . import Agent, Autonomy
from .. import geo, lidar, lookahead as LA, vehicles
from ..policy_file import PolicyError
from ..presets import get_preset
from ..scenarios import Obstacle, ScenarioError, load_scenario, size_bucket
from ..world import advance, footprint_clearance


def simulate(auto: Autonomy, scenario, steps: int | None = None, geodetic: bool = True, waves=None,
             raw_beams: int | None = None) -> dict:
    """Closed loop in NumPy (float64): simulated vehicle + noise-free LiDAR -> ``auto`` ->
    commands -> vehicle dynamics, on ``scenario`` for ``steps`` control steps (default its
    time limit). Feeds ``auto`` geodetic fixes (origin: ``auto.origin``) or ENU metres, and
    a vessel's true velocity over ground (its GPS's).
    waves: a ``lidar.Waves`` sea: the scan is wave-pitched (the preset's mount height and
    the obstacles' heights) and ``auto`` gets the true pitch and roll as its IMU's.
    raw_beams: the LiDAR's beams over the agent's field of view (default the agent's, at
    the sectors' centres, as the simulator casts them; a real LiDAR has about 1 degree, which
    the runtime resamples into the agent's sectors); with the check, its whole scan
    (``lookahead.CheckScale.scan_fov_deg``) at that spacing.

    Returns completed, collided, steps and ``poses`` (T, 3): the vehicle pose (x, y m, yaw
    rad ENU) after each control step that was taken, ``active`` (T,) bool, and
    ``track_errors``: for each output whose tracks (``Autonomy(track_obstacles=K)``) hold a
    velocity within 1 m of a moving circle's centre, the error of the nearest one's (m/s);
    ``checked``: the outputs at which the check (``Autonomy(check=True)``) replaced the
    agent's action.
    """
    kind, params = auto.preset.kind, auto.params
    circles, segments, _ = size_bucket(scenario)
    world = scenario.world(circles, segments)
    state = vehicles.initial_state(np.asarray(scenario.start_position, np.float64),
                                   np.float64(math.radians(scenario.start_heading_deg)), np)
    # By default the simulated scan has the agent's own beams at the sector centres; with the
    # check, over the whole scan its tracker reads (``lookahead.CheckScale.scan_fov_deg``) at
    # the same spacing, so that the agent's sectors still read the same beams.
    beams = auto.num_beams if raw_beams is None else int(raw_beams)
    fov = params.lidar.fov
    if auto.check and auto.check_scale.scan_fov_deg > math.degrees(fov) + 1e-6:
        beams = int(round(beams * math.radians(auto.check_scale.scan_fov_deg) / fov))
        fov = math.radians(auto.check_scale.scan_fov_deg)
    step_angle = fov / beams
    angle_min = -fov / 2 + step_angle / 2
    sensor = params.lidar._replace(fov=fov)
    wind, current = np.asarray(scenario.wind, float), np.asarray(scenario.current, float)
    steps = int(round(scenario.time_limit_s / auto.dt)) if steps is None else int(steps)
    collided, out, poses, active, track_errors, checked = False, {}, [], [], [], 0
    for k in range(steps):
        t = k * auto.dt
        pose = state.pose
        attitude = None if waves is None else lidar.attitude(waves, params.lidar.tilt, t, np)
        ranges = lidar.scan(world, pose[:2], pose[2], sensor, beams, attitude)
        imu = (None, None) if attitude is None else (math.degrees(attitude[0] - params.lidar.tilt),
                                                      math.degrees(attitude[1]))
        fix = geo.enu_to_geodetic(pose[0], pose[1], *auto.origin) if geodetic else (pose[0], pose[1])
        ground = vehicles.ground_velocity(state, current, np) if kind != vehicles.DIFF_DRIVE else None
        speed = state.velocity[0] if ground is None else math.cos(pose[2]) * ground[0] + math.sin(pose[2]) * ground[1]
        compass = geo.yaw_to_compass(pose[2])
        out = auto.step(t, fix[0], fix[1], compass, speed, ranges, angle_min, step_angle, None,
                        *imu, ground_velocity=None if ground is None else tuple(map(float, ground)),
                        yaw_rate_dps=math.degrees(float(state.velocity[2])),
                        apparent_wind=None if ground is None else _anemometer(wind, ground, compass))
        track_errors += _track_errors(out.get("tracks"), world, auto, geodetic)
        checked += bool(out.get("checked"))
        if out["mission_done"]:
            break
        state = vehicles.step(kind, params.dynamics, state, np.asarray(out["command"]), wind, current, auto.dt)
        world = advance(world, auto.dt)
        poses.append(np.array(state.pose, np.float64))
        active.append(out["mode"] == "avoid")
        if footprint_clearance(world, np.asarray(state.pose), params.dynamics.half_length, np) <= params.dynamics.radius:
            collided = True
            break
    return {"completed": bool(out.get("mission_done")), "collided": collided, "steps": len(poses),
            "poses": np.array(poses).reshape(-1, 3), "active": np.array(active, bool), "track_errors": track_errors,
            "checked": checked}


def _anemometer(wind, ground, compass_deg):
    """What an anemometer on the hull reads (NMEA MWV, relative): (speed m/s, the angle the
    air comes from, deg clockwise from the bow) of the true ``wind`` less the hull's
    velocity over ``ground`` (both (east, north) m/s)."""
    east, north = float(ground[0] - wind[0]), float(ground[1] - wind[1])  # toward where it comes from
    return math.hypot(east, north), (math.degrees(math.atan2(east, north)) - compass_deg) % 360.0


def _track_errors(tracks, world, auto: Autonomy, geodetic: bool):
    """Velocity errors (m/s) of the tracks nearest each moving circle, within 1 m of it."""
    measured = [(np.asarray(tr["position_m"]), np.asarray(tr["velocity_mps"])) for tr in tracks or ()
                if tr["velocity_mps"] is not None]
    errors = []
    for centre, velocity, valid in zip(world.circle_center, world.circle_velocity, world.circle_valid):
        if not valid or not np.any(velocity) or not measured:
            continue
        if geodetic:  # the reported positions are in the runtime's ENU frame about its origin
            centre = np.asarray(auto.geodesy.to_enu(*geo.enu_to_geodetic(centre[0], centre[1], *auto.origin)))
        gap, nearest = min((float(np.linalg.norm(p - centre)), v) for p, v in measured)
        if gap <= 1.0:
            errors.append(float(np.linalg.norm(nearest - velocity)))
    return errors


def check_options(check_memory: int | None = None, check_velocity: str | None = None,
                  check_closed: bool | None = None, check_match_chains: bool | None = None,
                  check_trust_face_centres: bool | None = None, check_measure_births: bool | None = None,
                  check_course_grace_ticks: float | None = None, check_closed_hold_ticks: float | None = None) -> dict:
    """``Autonomy``'s check keywords the command line gave (None: the defaults)."""
    given = {"check_memory": check_memory, "check_velocity": check_velocity, "check_closed": check_closed,
             "check_match_chains": check_match_chains, "check_trust_face_centres": check_trust_face_centres,
             "check_measure_births": check_measure_births, "check_course_grace_ticks": check_course_grace_ticks,
             "check_closed_hold_ticks": check_closed_hold_ticks}
    return {k: v for k, v in given.items() if v is not None}


def selftest(agent, scenario_spec: str | None, vehicle: str | None, track_obstacles: int = 0,
             lidar_beams: int | None = None, check: bool = False, check_memory: int | None = None,
             check_velocity: str | None = None, check_closed: bool | None = None, **check_kw) -> dict:
    """Closed loop in NumPy: simulated vehicle + LiDAR -> Autonomy (geodetic) -> commands.
    check_kw: ``check_options``'s other keywords (check_match_chains...)."""
    default = "builtin:agv_square_clear" if vehicle in (None, "agv") else "builtin:asv_course_clear"
    scenario = load_scenario(scenario_spec or default)
    vehicle = vehicle or scenario.vehicle
    origin = scenario.origin or (40.43, -86.86)
    points = scenario.mission_waypoints()
    lat, lon = geo.enu_to_geodetic(points[:, 0], points[:, 1], *origin)
    sensors = scenario.sensors
    # A scenario's sea state: a wave-pitched scan, the true attitude as the IMU's.
    waves = None if not sensors.waves else lidar.Waves(math.radians(sensors.waves[0]), math.radians(sensors.waves[1]),
                                                       sensors.waves[2], 0.0, 0.0)

    def fly(mission, tracking=False):
        auto = Autonomy(agent, vehicle, np.stack([lat, lon], 1), origin=origin, lidar_height_m=sensors.lidar_height_m,
                        track_obstacles=track_obstacles if tracking else 0, check=check,
                        **check_options(check_memory, check_velocity, check_closed, **check_kw))
        result = simulate(auto, mission, waves=waves, raw_beams=lidar_beams)
        summary = {"completed": result["completed"], "collided": result["collided"], "steps": result["steps"],
                   "sim_time_s": round(result["steps"] * auto.dt, 1)}
        if check:
            summary["checked_outputs"] = result["checked"]
        if tracking:
            errors = result["track_errors"]
            summary["tracking"] = {"tracked_outputs": len(errors),
                                   "mean_velocity_error_mps": round(float(np.mean(errors)), 4) if errors else None,
                                   "max_velocity_error_mps": round(float(np.max(errors)), 4) if errors else None}
        return summary

    return {"scenario": scenario.name, "vehicle": vehicle, **fly(scenario),
            "drifting": fly(crossing_encounter(scenario, vehicle), tracking=track_obstacles > 0)}


def crossing_encounter(scenario, vehicle: str):
    """``scenario`` plus one circle that crosses its first leg from the left at 40 % of
    ``vehicle``'s cruise speed, timed to be where the vehicle is (at its cruise speed
    from the start) when it crosses."""
    params = get_preset(vehicle).params
    cruise = float(params.frontseat.cruise_speed)
    start = np.asarray(scenario.start_position, float)
    points = scenario.mission_waypoints()
    end = points[1] if np.allclose(points[0], start) else points[0]
    leg = end - start
    length = float(np.linalg.norm(leg))
    along = leg / length
    normal = np.array([-along[1], along[0]])
    # The meeting is at most four LiDAR ranges along the leg, so the obstacle starts at
    # most 1.6 ranges out (in view before the meeting), at the vehicle's arrival time.
    along_track = min(length / 2, 4 * float(params.lidar.max_range))
    speed = 0.4 * cruise
    travel = speed * along_track / cruise
    centre = start + along * along_track + normal * travel
    radius = 0.25 * float(params.autonomy.waypoint_distance)
    obstacle = Obstacle(kind="circle", center=tuple(map(float, centre)), radius=radius,
                        velocity=tuple(map(float, -normal * speed)))
    return dataclasses.replace(scenario, name=scenario.name + "+crossing", obstacles=(*scenario.obstacles, obstacle))


def replay(agent, path: str, track_obstacles: int = 0, check: bool = False, check_memory: int | None = None,
           check_velocity: str | None = None, check_closed: bool | None = None, **check_kw):
    with open(path) as f:
        lines = [line for line in f if line.strip()]
    if not lines:
        raise ValueError(f"{path}: empty log")
    try:
        header = json.loads(lines[0])
        auto = Autonomy(agent, header.get("vehicle", "wamv"), header["mission"], loop=header.get("loop", False),
                        laps=header.get("laps", 1), lidar_height_m=header.get("lidar_height_m"),
                        track_obstacles=track_obstacles, fix_time_constant_s=header.get("fix_time_constant_s"),
                        check=check, **check_options(check_memory, check_velocity, check_closed, **check_kw))
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise ValueError(f"{path}:1: bad header ({err}); expected {{\"vehicle\", \"mission\": [[lat, lon], ...]}}")
    for number, line in enumerate(lines[1:], start=2):
        try:
            r = json.loads(line)
            out = auto.step(r["t"], r["lat"], r["lon"], r["heading_deg"], r.get("speed", 0.0), r.get("ranges"),
                            r.get("angle_min", 0.0), r.get("angle_increment", 0.0), r.get("scan_time"),
                            r.get("pitch_deg"), r.get("roll_deg"), r.get("ground_velocity"), r.get("yaw_rate_dps"),
                            r.get("wind"), r.get("apparent_wind"))
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            out = {"mode": "bad_record", "error": f"line {number}: {type(err).__name__}: {err}"}
        print(json.dumps(dict(out, t=r.get("t") if isinstance(r, dict) else None)), flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m jaxnav.onboard", description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="exported policy .npz, or 'none'")
    parser.add_argument("--replay", default=None, help="JSON-lines sensor log (format in --help)")
    parser.add_argument("--selftest", action="store_true")
    parser.add_argument("--scenario", default=None)
    parser.add_argument("--vehicle", default=None)
    parser.add_argument("--track-obstacles", type=int, default=0, metavar="K",
                        help="track the scan's obstacles in K slots and report them (default 0: off)")
    parser.add_argument("--check", action="store_true",
                        help="check each of the agent's choices against the tracked obstacles (jaxnav.lookahead) "
                             "before it is taken; needs a policy")
    parser.add_argument("--check-memory", type=int, default=None, metavar="K",
                        help="--check: agent ticks of returns the check remembers beside and behind the hull "
                             "(Autonomy(check_memory=K); 0: none)")
    parser.add_argument("--check-velocity", default=None, choices=LA.VELOCITY_READINGS,
                        help="--check: how a vessel's check reads its velocity over ground (Autonomy(check_velocity))")
    parser.add_argument("--check-open-only", action="store_true",
                        help="--check: only at ticks with the gate open (Autonomy(check_closed=False); default: "
                             "at ticks with it closed too, the gate opened where the path follower's course "
                             "comes within the margin)")
    parser.add_argument("--check-match-chains", action=argparse.BooleanOptionalAction, default=None,
                        help="--check: the check's tracker measures velocities on the returns "
                             "(Autonomy(check_match_chains); default: the vehicle kind's)")
    parser.add_argument("--check-trust-face-centres", action=argparse.BooleanOptionalAction, default=None,
                        help="--check --check-match-chains: a face's centre gives its velocity along the face "
                             "(Autonomy(check_trust_face_centres); default: the vehicle kind's)")
    parser.add_argument("--check-measure-births", action=argparse.BooleanOptionalAction, default=None,
                        help="--check --check-match-chains: a new track's velocity measured on its first returns "
                             "(Autonomy(check_measure_births); default: the vehicle kind's)")
    parser.add_argument("--check-course-grace-ticks", type=float, default=None, metavar="T",
                        help="--check: with the gate closed, agent ticks of the path follower's course that still "
                             "count once its predicted gate opens (Autonomy(check_course_grace_ticks); default: the "
                             "vehicle kind's)")
    parser.add_argument("--check-closed-hold-ticks", type=float, default=None, metavar="T",
                        help="--check: with the gate closed, agent ticks each plan is carried through it "
                             "(Autonomy(check_closed_hold_ticks); default: the vehicle kind's)")
    parser.add_argument("--lidar-beams", type=int, default=None, metavar="N",
                        help="--selftest: the simulated LiDAR's beams over the agent's 120 deg (default: the agent's "
                             "24 at its sectors' centres; tracking wants a real LiDAR's ~1 degree); with --check "
                             "the scan covers the check's field of view at that spacing")
    args = parser.parse_args(argv)
    closed = False if args.check_open_only else None
    try:
        if args.check_open_only and not args.check:
            raise ValueError("--check-open-only goes with --check")
        check_kw = {"check_" + k: getattr(args, "check_" + k)
                   for k in ("match_chains", "trust_face_centres", "measure_births", "course_grace_ticks",
                             "closed_hold_ticks")}
        for key, value in check_kw.items():
            if value is not None and not args.check:
                raise ValueError(f"--{key.replace('_', '-')} goes with --check")
        agent = None if args.policy == "none" else Agent(args.policy)
        if args.selftest:
            if args.lidar_beams is not None and args.lidar_beams < 1:
                raise ValueError(f"--lidar-beams must be >= 1, got {args.lidar_beams}")
            print(json.dumps(selftest(agent, args.scenario, args.vehicle, args.track_obstacles, args.lidar_beams,
                                      args.check, args.check_memory, args.check_velocity, closed, **check_kw)))
        elif args.replay:
            replay(agent, args.replay, args.track_obstacles, args.check, args.check_memory, args.check_velocity,
                   closed, **check_kw)
        else:
            raise ValueError("give --replay LOG.jsonl or --selftest")
    except (PolicyError, ScenarioError, ValueError, OSError) as err:
        print(f"jaxnav.onboard: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
