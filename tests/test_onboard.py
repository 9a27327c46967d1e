"""The NumPy onboard runtime: runs with JAX blocked, matches the JAX policy's actions, and
has defined behaviour on bad sensor data."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from jaxnav.presets import WAMV
from tests.blocker import BLOCK
from tests.policies import write_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    import jax
    import jax.numpy as jnp

    from jaxnav.dqn import QNetwork
    from jaxnav.qnet import flatten_flax_params

    net = QNetwork(hidden=(64, 64))
    params = net.init(jax.random.key(0), jnp.zeros((1, 28)))
    weights = {k: np.asarray(v, np.float32) for k, v in flatten_flax_params(params).items()}
    path = write_policy(tmp_path_factory.mktemp("policy") / "p.npz", weights, hidden=(64, 64))
    return path, net, params


def test_onboard_runs_with_jax_blocked(policy_file):
    path, _, _ = policy_file
    code = BLOCK + ("import json\nfrom jaxnav.onboard.__main__ import selftest\nfrom jaxnav.onboard import Agent\n"
                    f"print(json.dumps(selftest(Agent({path!r}), 'tests/data/sea_lake.json', 'bream')))\n"
                    f"print(json.dumps(selftest(Agent({path!r}), 'builtin:agv_square_clear', 'agv')))\n"
                    "import sys\nassert not any(m.split('.')[0] in ('jax', 'flax') for m in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    sea, result = (json.loads(line) for line in out.stdout.strip().splitlines()[-2:])
    # The wave-pitched scan and the water rejection ran on the vehicle's side, NumPy only.
    assert sea["completed"] and not sea["collided"] and sea["vehicle"] == "bream"
    assert result["completed"] and not result["collided"]
    # The drifting-obstacle check ran too (this random policy may or may not avoid it).
    assert result["drifting"]["steps"] > 0 and isinstance(result["drifting"]["collided"], bool)


def test_onboard_actions_equal_the_jax_policy(policy_file):
    import jax

    from jaxnav.onboard import Agent

    path, net, params = policy_file
    agent = Agent(path)
    obs = np.asarray(jax.random.uniform(jax.random.key(5), (10_000, 28)), np.float32)
    q_jax = np.asarray(net.apply(params, obs))
    q_np = agent.q(obs)
    np.testing.assert_allclose(q_np, q_jax, atol=1e-5)
    assert np.array_equal(q_np.argmax(1), q_jax.argmax(1))


def test_onboard_defined_behaviour_on_bad_sensor_data(policy_file):
    from jaxnav.onboard import Agent, Autonomy

    auto = Autonomy(Agent(policy_file[0]), "agv", [(0.0, 0.0), (20.0, 0.0)], frame="enu")
    inc = math.radians(5.0)
    good = np.full(24, 3.0)
    out = auto.step(0.0, 0.0, 0.0, 90.0, 0.0, good, -math.radians(57.5), inc)
    assert out["mode"] == "mission" and len(out["command"]) == 2
    bad = good.copy()
    bad[:3] = [np.nan, np.inf, 0.0]
    bad[10] = 1.0  # a real close return: the gate opens
    out = auto.step(0.1, 0.05, 0.0, 450.0, 0.5, bad, -math.radians(57.5), inc)
    d = out["diagnostics"]
    assert d["invalid_returns"] == 1 and d["no_returns"] == 2 and d["heading_wrapped"]
    out = auto.step(0.2, 0.1, 0.0, float("nan"), 0.5, good[:10], -math.radians(57.5), inc)
    assert out["diagnostics"]["rejected_scans"] == 1 and out["diagnostics"]["heading_invalid"]
    assert out["mode"] in ("mission", "avoid")  # the last good scan is still fresh
    out = auto.step(0.3, 500.0, 0.0, 90.0, 0.5, good, -math.radians(57.5), inc)  # GPS jump of 500 m
    assert out["diagnostics"]["dead_reckoned"] and auto.position[0] < 1.0
    out = auto.step(2.0, 0.2, 0.0, 90.0, 0.5, good, -math.radians(57.5), inc, scan_time=0.5)  # stale scan
    assert out["mode"] == "stale_scan" and out["command"] == [0.0, 0.0]
    out = auto.step(2.1, 0.2, 0.0, 90.0, 0.5, good, -math.radians(57.5), inc)
    assert out["mode"] == "mission" and all(np.isfinite(out["command"]))


def test_onboard_rejects_the_water_echo_with_the_imu_attitude():
    """BREAM, LiDAR 0.3 m up, bow down 2 degrees and rolled 1 degree: a raw 181-beam scan
    of open water (cast by the wave-pitched LiDAR) reads as clear once the IMU's attitude
    is given; a buoy nearer than the water stays; without an attitude the water is an
    obstacle and the diagnostics say the rejection could not run."""
    from jaxnav import lidar
    from jaxnav.onboard import Autonomy
    from jaxnav.world import pack_world

    params = lidar.LidarParams(max_range=15.0, fov=math.pi, mount_height=0.3)
    pitch, roll = math.radians(2.0), math.radians(1.0)
    angle_min, inc = -math.pi / 2, math.pi / 180

    def raw_scan(world):
        # 181 beams over 180 degrees (beam_angles' sector centres of 181 sectors).
        return lidar.scan(world, np.zeros(2), 0.0, params, 181, (pitch, roll))

    open_water = raw_scan(pack_world([], [], 1, 1, np.float64))
    buoy = raw_scan(pack_world([(4.0, 0.0, 0.25, 0, 0)], [], 1, 1, np.float64, [0.35]))
    assert np.sum(open_water < 15.0) > 100 and buoy.min() < 4.0
    angles = lidar.beam_angles(181, math.pi)
    for scan, nearest in ((open_water, 15.0), (buoy, buoy.min())):
        auto = Autonomy(None, "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu")
        out = auto.step(0.0, 0.0, 0.0, 90.0, 1.0, scan, angles[0], angles[1] - angles[0],
                        pitch_deg=2.0, roll_deg=1.0)
        d = out["diagnostics"]
        assert d["water_rejected"] == int(np.sum((scan == open_water) & (open_water < 15.0)))
        assert not d["no_attitude"]
        np.testing.assert_allclose(auto.last_scan.min(), nearest, atol=1e-9)
    auto = Autonomy(None, "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", lidar_height_m=0.3)
    out = auto.step(0.0, 0.0, 0.0, 90.0, 1.0, open_water, angles[0], angles[1] - angles[0])
    assert out["diagnostics"]["no_attitude"] and out["diagnostics"]["water_rejected"] == 0
    assert auto.last_scan.min() < 10.0
    # The ground robot's plane is level and ideal: nothing to reject, nothing missing.
    agv = Autonomy(None, "agv", [(0.0, 0.0), (5.0, 0.0)], frame="enu")
    out = agv.step(0.0, 0.0, 0.0, 90.0, 0.0, np.full(24, 3.0), -math.radians(57.5), math.radians(5.0))
    assert not out["diagnostics"]["no_attitude"] and out["diagnostics"]["water_rejected"] == 0
    with pytest.raises(ValueError, match="lidar_height_m must be a finite number > 0"):
        Autonomy(None, "bream", [(0.0, 0.0), (5.0, 0.0)], frame="enu", lidar_height_m=-1.0)


@pytest.mark.parametrize("leeway", [0.0, 0.3])
def test_onboard_tracks_a_drifting_buoy_free_of_gps_noise(leeway):
    """A BREAM heading east at 1 m/s through the water on noisy GPS fixes (sigma 0.5 m),
    set north by ``leeway`` m/s (a vessel's sway), sees a buoy drift south at 0.5 m/s in
    a raw 181-beam scan: from the second agent tick on, one track with the buoy's velocity
    (to 1e-6 m/s: the tracker runs in the frame dead-reckoned from the GPS's velocity over
    ground) at its position (within the GPS error). Dead-reckoned on the heading alone, the
    leeway is the error. Without ``track_obstacles`` no tracks."""
    from jaxnav import lidar
    from jaxnav.onboard import Autonomy
    from jaxnav.world import advance, pack_world

    params = lidar.LidarParams(max_range=15.0, fov=math.pi)
    angles = lidar.beam_angles(181, math.pi)
    rng = np.random.default_rng(0)
    world = pack_world([(8.0, 3.0, 0.4, 0.0, -0.5)], [], 1, 1, np.float64)
    auto = Autonomy(None, "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", track_obstacles=8)
    on_heading = Autonomy(None, "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", track_obstacles=8)
    plain = Autonomy(None, "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu")
    ticks = 0
    for k in range(31):
        t = 0.1 * k
        position = np.array([t, leeway * t])
        scan = lidar.scan(world, position, 0.0, params, 181)
        fix = position + rng.normal(0.0, 0.5, 2)
        out = auto.step(t, fix[0], fix[1], 90.0, 1.0, scan, angles[0], angles[1] - angles[0],
                        ground_velocity=(1.0, leeway))
        drifted = on_heading.step(t, fix[0], fix[1], 90.0, 1.0, scan, angles[0], angles[1] - angles[0])
        assert plain.step(t, fix[0], fix[1], 90.0, 1.0, scan, angles[0], angles[1] - angles[0])["tracks"] is None
        if k % 5 == 0:
            ticks += 1
            tracks = out["tracks"]
            assert len(tracks) == 1 and tracks[0]["measurements"] == ticks
            centre = np.asarray(world.circle_center[0])
            assert np.linalg.norm(np.asarray(tracks[0]["position_m"]) - centre) < 2.0
            if ticks == 1:
                assert tracks[0]["velocity_mps"] is None
            else:
                np.testing.assert_allclose(tracks[0]["velocity_mps"], [0.0, -0.5], atol=1e-6)
                np.testing.assert_allclose(drifted["tracks"][0]["velocity_mps"], [0.0, -0.5 - leeway], atol=1e-6)
        world = advance(world, 0.1)
    assert ticks == 7
    for bad in ((math.nan, 0.0), (1.0,), "east", 3.0):
        out = auto.step(3.1, 3.1, 0.0, 90.0, 1.0, lidar.scan(world, np.array([3.1, 0.0]), 0.0, params, 181),
                        angles[0], angles[1] - angles[0], ground_velocity=bad)
        assert out["diagnostics"]["velocity_invalid"], bad
    for bad in (dict(track_obstacles=-1), dict(track_obstacles=4, track_max_speed_mps=0.0)):
        with pytest.raises(ValueError, match="track_"):
            Autonomy(None, "bream", [(0.0, 0.0), (5.0, 0.0)], frame="enu", **bad)


def test_onboard_check_reads_a_static_box_passed_by_as_still(policy_file):
    """A BREAM passes a 3 m box at 1 m/s with the check on: its track's velocity, measured
    on the returns (``CheckScale.match_chains``), stays under 0.01 m/s. On the cluster's
    centre (the vessels' default), which slides as the part in view changes, the same
    scale reads it moving faster than 0.1 m/s."""
    from jaxnav import lidar
    from jaxnav.onboard import Agent, Autonomy
    from jaxnav.world import pack_world

    params = lidar.LidarParams(max_range=15.0, fov=math.pi)
    angles = lidar.beam_angles(181, math.pi)
    x0, x1, y0, y1 = 6.0, 9.0, 3.0, 6.0
    world = pack_world([], [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)], 1, 4,
                       np.float64)
    speeds = {}
    for match_chains in (True, False):
        auto = Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", track_obstacles=8,
                        check=True, check_match_chains=match_chains)
        assert auto.check_scale.match_chains == match_chains
        fastest = 0.0
        for k in range(41):
            t = 0.1 * k
            scan = lidar.scan(world, np.array([t, 0.0]), 0.0, params, 181)
            out = auto.step(t, t, 0.0, 90.0, 1.0, scan, angles[0], angles[1] - angles[0], ground_velocity=(1.0, 0.0))
            fastest = max([fastest] + [float(np.linalg.norm(tr["velocity_mps"])) for tr in out["tracks"]
                                       if tr["velocity_mps"] is not None])
        speeds[match_chains] = fastest
    assert speeds[True] < 0.01 < 0.1 < speeds[False], speeds
    with pytest.raises(ValueError, match="go with check=True"):
        Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", check_match_chains=True)


def test_onboard_check_closed_gate_options_reach_its_parameters(policy_file):
    """``Autonomy(check_course_grace_ticks=, check_closed_hold_ticks=)`` set the check's
    ``LookaheadParams`` (unset: the kind's ``CheckScale``'s); out of range or without the
    check they are refused by name."""
    from jaxnav import lookahead as LA
    from jaxnav.onboard import Agent, Autonomy

    with pytest.raises(ValueError, match="check_course_grace_ticks.*go with check=True"):
        Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", check_course_grace_ticks=2)
    with pytest.raises(ValueError, match="check_course_grace_ticks must be a finite number >= 0"):
        Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", check=True,
                 check_course_grace_ticks=float("nan"))
    # The closed gate's numbers reach the check's parameters; unset, they are the kind's.
    kind = Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", check=True)
    scale = LA.check_scale(kind.preset.kind)
    assert (kind.check_params.course_grace_ticks, kind.check_params.closed_hold_ticks) == \
        (scale.course_grace_ticks, scale.closed_hold_ticks)
    given = Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", check=True,
                     check_course_grace_ticks=3, check_closed_hold_ticks=2)
    assert (given.check_params.course_grace_ticks, given.check_params.closed_hold_ticks) == (3.0, 2.0)


def test_onboard_scan_memory_keeps_a_buoy_the_scan_lost(policy_file):
    """A buoy 5 m ahead (inside BREAM's 7 m gate) in one scan and gone from the next (the
    bow pitched up): with a memory of 2 ticks the agent is still consulted; without, the
    vehicle is back on its mission."""
    from jaxnav.onboard import Agent, Autonomy

    inc = math.radians(5.0)
    seen, lost = np.full(24, 15.0), np.full(24, 15.0)
    seen[11:13] = 5.0
    modes = {}
    for memory in (0, 2):
        auto = Autonomy(Agent(policy_file[0]), "bream", [(0.0, 0.0), (50.0, 0.0)], frame="enu", scan_memory=memory)
        first = auto.step(0.0, 0.0, 0.0, 90.0, 1.0, seen, -math.radians(57.5), inc)
        second = auto.step(0.5, 0.5, 0.0, 90.0, 1.0, lost, -math.radians(57.5), inc)
        modes[memory] = (first["mode"], second["mode"])
    assert modes == {0: ("avoid", "mission"), 2: ("avoid", "avoid")}


def test_onboard_cli(policy_file, tmp_path):
    log = tmp_path / "log.jsonl"
    records = [{"vehicle": "wamv", "mission": [[40.43, -86.86], [40.4305, -86.86]], "lidar_height_m": 0.8}]
    for k in range(5):
        records.append({"t": k * 0.1, "lat": 40.43, "lon": -86.86, "heading_deg": 0.0, "speed": 1.0,
                        "ranges": [15.0] * 90, "angle_min": -math.pi / 2, "angle_increment": math.pi / 90,
                        **({"pitch_deg": 1.0, "roll_deg": -0.5} if k % 2 else {})})
    log.write_text("\n".join(json.dumps(r) for r in records))
    run = lambda *a: subprocess.run([sys.executable, "-m", "jaxnav.onboard", *a], capture_output=True, text=True,
                                    cwd=ROOT)
    out = run("--policy", policy_file[0], "--replay", str(log))
    assert out.returncode == 0, out.stderr
    lines = [json.loads(x) for x in out.stdout.splitlines()]
    assert len(lines) == 5 and all(x["mode"] == "mission" for x in lines)
    assert [x["diagnostics"]["no_attitude"] for x in lines] == [True, False, True, False, True]
    records[0]["fix_time_constant_s"] = -2.0
    log.write_text("\n".join(json.dumps(r) for r in records))
    out = run("--policy", policy_file[0], "--replay", str(log))
    assert out.returncode == 2 and "fix_time_constant_s must be a finite number >= 0" in out.stderr
    assert "Traceback" not in out.stderr
    out = run("--policy", policy_file[0], "--selftest", "--check-match-chains")
    assert out.returncode == 2 and "--check-match-chains goes with --check" in out.stderr
    out = run("--policy", policy_file[0], "--selftest", "--check", "--check-closed-hold-ticks", "0.5")
    assert out.returncode == 2 and "check_closed_hold_ticks must be a finite number >= 1" in out.stderr
    assert "Traceback" not in out.stderr
    out = run("--policy", str(tmp_path / "missing.npz"), "--selftest")
    assert out.returncode == 2 and "no such policy file" in out.stderr and "Traceback" not in out.stderr
    malformed = os.path.join(ROOT, "tests", "data", "malformed_sensors.json")
    out = run("--policy", policy_file[0], "--selftest", "--scenario", malformed)
    assert out.returncode == 2 and "sensors.waves.period_s: must be > 0" in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert WAMV.kind == "vessel"


PARITY_JAX = """
import sys
import numpy as np
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
from jaxnav import autonomy, policy_file, qnet
from jaxnav.onboard.__main__ import crossing_encounter
from jaxnav.presets import get_preset
from jaxnav.scenarios import load_scenario
from jaxnav.sim import initial_sim_state, rollout, scenario_inputs

policy_path, name, steps, out, memory = sys.argv[1:6]
weights, manifest = policy_file.load_policy(policy_path)
beams = manifest["observation"]["num_beams"]
crossing = name.startswith("crossing:")
scenario = load_scenario(name.removeprefix("crossing:"))
scenario = crossing_encounter(scenario, scenario.vehicle) if crossing else scenario
preset = get_preset(scenario.vehicle)
history = autonomy.history_for_width(qnet.input_width(weights), beams)
world, path, env, position, heading = scenario_inputs(scenario, 16, 64)
as64 = lambda tree: jax.tree.map(lambda x: jnp.asarray(x, jnp.float64) if np.asarray(x).dtype.kind == "f"
                                 else jnp.asarray(x), tree)
world, path, env = as64(world), as64(path), as64(env)
state = initial_sim_state(world, jnp.asarray(position, jnp.float64), jnp.float64(heading), jnp)
w = {k: jnp.asarray(v) for k, v in weights.items()}
policy = lambda obs: jnp.argmax(qnet.q_values(w, obs.astype(jnp.float32), jnp)).astype(jnp.int32)
_, trace = jax.jit(lambda s: rollout(preset.kind, preset.params, s, path, env, int(steps), policy=policy,
                                     num_beams=beams, scan_history=history, scan_memory=int(memory)))(state)
np.savez(out, pose=np.asarray(trace["pose"]), valid=np.asarray(trace["valid"]), active=np.asarray(trace["active"]))
"""


@pytest.fixture(scope="module")
def history_policy_file(tmp_path_factory):
    """A random policy reading a scan history of 2 (76 inputs)."""
    from tests.policies import random_weights

    weights = random_weights(width=32, seed=4, scan_history=2)
    return write_policy(tmp_path_factory.mktemp("history") / "h2.npz", weights, hidden=(32,), scan_history=2)


@pytest.fixture(scope="module")
def memory_policy_file(tmp_path_factory):
    """A random policy (28 inputs) whose drive past the crossing obstacle the scan memory changes."""
    from tests.policies import random_weights

    weights = random_weights(width=32, seed=4, scan_history=0)
    return write_policy(tmp_path_factory.mktemp("memory") / "m.npz", weights, hidden=(32,))


@pytest.fixture(scope="module")
def beams_policy_file(tmp_path_factory):
    """A random policy observing 72 sectors and one past scan (148 inputs)."""
    from tests.policies import random_weights

    weights = random_weights(num_beams=72, width=32, seed=4, scan_history=1)
    return write_policy(tmp_path_factory.mktemp("beams") / "b72.npz", weights, num_beams=72, hidden=(32,),
                        scan_history=1)


@pytest.mark.parametrize("geodetic,history,memory,beams", [(False, False, 0, 24), (True, False, 0, 24),
                                                           (False, True, 0, 24), (False, False, 2, 24),
                                                           (False, True, 0, 72)],
                         ids=["enu", "geodetic", "history-crossing", "scan-memory", "72-beams-crossing"])
def test_closed_loop_onboard_matches_the_jax_simulator_step_for_step(policy_file, history_policy_file,
                                                                     memory_policy_file, beams_policy_file, tmp_path,
                                                                     geodetic, history, memory, beams):
    """The same mission driven through the NumPy ``Autonomy`` (fed fixes, compass and a
    raw scan, as on the vehicle) and through the JAX simulator (x64) stays within 1e-4 m;
    with a scan history, the runtime keeps it itself, past an obstacle crossing the leg;
    with a scan memory, the runtime's dead reckoning and the simulator's true pose place
    the remembered returns alike."""
    from jaxnav import geo
    from jaxnav.onboard import Agent, Autonomy
    from jaxnav.onboard.__main__ import crossing_encounter, simulate
    from jaxnav.scenarios import load_scenario

    path = (beams_policy_file if beams != 24 else history_policy_file if history else memory_policy_file if memory
            else policy_file[0])
    crossing = history or memory  # a moving obstacle: what the history reads, what the memory misplaces
    name, steps = ("crossing:builtin:agv_square_clear", 400) if crossing else ("builtin:agv_square", 900)
    out = tmp_path / "jax.npz"
    subprocess.run([sys.executable, "-c", PARITY_JAX, path, name, str(steps), str(out), str(memory)], check=True,
                   cwd=ROOT, capture_output=True)
    reference = np.load(out)
    scenario = load_scenario(name.removeprefix("crossing:"))
    scenario = crossing_encounter(scenario, "agv") if crossing else scenario
    points = scenario.mission_waypoints()
    origin = (40.43, -86.86)
    if geodetic:
        lat, lon = geo.enu_to_geodetic(points[:, 0], points[:, 1], *origin)
        auto = Autonomy(Agent(path), "agv", np.stack([lat, lon], 1), origin=origin)
    else:
        auto = Autonomy(Agent(path), "agv", points, frame="enu", origin=origin, scan_memory=memory)
    onboard = simulate(auto, scenario, steps, geodetic=geodetic)
    # The JAX rollout still steps the vehicle on the step that ends the mission; compare
    # the steps both took.
    n = min(onboard["steps"], int(reference["valid"].sum()))
    assert n >= (200 if crossing else 300), n
    assert onboard["active"][:n].sum() >= 10  # the agent really was in command for a while
    np.testing.assert_array_equal(onboard["active"][:n], reference["active"][:n])
    gap = np.max(np.linalg.norm(onboard["poses"][:n, :2] - reference["pose"][:n, :2], axis=1))
    print(f"parity: {n} steps, {int(onboard['active'][:n].sum())} agent steps, max gap {gap:.2e} m")
    assert gap <= 1e-4, gap
    if memory:  # the memory changed the drive, so the parity covers it
        plain = simulate(Autonomy(Agent(path), "agv", points, frame="enu", origin=origin, scan_memory=0), scenario,
                         steps, geodetic=False)
        m = min(n, plain["steps"])
        assert m < n or not np.array_equal(plain["active"][:m], onboard["active"][:m]) or np.max(
            np.abs(plain["poses"][:m] - onboard["poses"][:m])) > 1e-3


def test_a_history_policy_refuses_another_agent_period(history_policy_file):
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(history_policy_file)
    assert agent.scan_history == 2
    mission = [(0.0, 0.0), (20.0, 0.0)]
    with pytest.raises(ValueError, match="scan history of 2 reads scans 0.5 s apart; agent_period_s 0.3"):
        Autonomy(agent, "agv", mission, frame="enu", agent_period_s=0.3)
    auto = Autonomy(agent, "agv", mission, frame="enu")
    out = auto.step(0.0, 0.0, 0.0, 90.0, 0.0, np.full(24, 3.0), -math.radians(57.5), math.radians(5.0))
    assert out["mode"] == "mission" and auto.history.shape == (2, 24)


# The filter tests' mission (a BREAM heading east, nothing in view) and the weight of one
# 10 Hz reading at the vessels' time constant.
_FILTER_MISSION = [(0.0, 0.0), (500.0, 0.0)]
_OPEN_SCAN = (np.full(24, 15.0), -math.radians(57.5), math.radians(5.0))


def _filter_weight():
    from jaxnav import presets

    return 1.0 - math.exp(-0.1 / presets.VESSEL_FIX_TIME_CONSTANT_S)

def test_onboard_gps_filter_blends_each_fix_into_the_dead_reckoning():
    """A BREAM steaming east at 1 m/s on 10 Hz GPS fixes with 0.3 m of white noise and its
    Doppler velocity: the runtime's position error is the recursion e_k = e_{k-1} +
    w (n_k - e_{k-1}) of the fix errors n_k (w = 1 - exp(-0.1 s / 2 s), the vessels'
    time constant), to 1e-9 m; with ``fix_time_constant_s=0`` the position is each fix
    itself; a negative time constant is refused."""
    from jaxnav.onboard import Autonomy

    rng = np.random.default_rng(1)
    mission, weight, (scan, first, step) = _FILTER_MISSION, _filter_weight(), _OPEN_SCAN
    filtered = Autonomy(None, "bream", mission, frame="enu")
    plain = Autonomy(None, "bream", mission, frame="enu", fix_time_constant_s=0.0)
    error, errors, expected = None, [], []
    for k in range(300):
        t = 0.1 * k
        noise = rng.normal(0.0, 0.3, 2)
        fix = np.array([t, 0.0]) + noise
        error = noise if error is None else error + weight * (noise - error)
        for auto in (filtered, plain):
            auto.step(t, fix[0], fix[1], 90.0, 1.0, scan, first, step, ground_velocity=(1.0, 0.0))
        assert tuple(plain.position) == tuple(fix)
        errors.append(np.array(filtered.position) - [t, 0.0])
        expected.append(error)
    np.testing.assert_allclose(errors, expected, atol=1e-9)
    assert np.std(np.array(errors)[100:]) < 0.5 * 0.3
    with pytest.raises(ValueError, match="fix_time_constant_s must be a finite number >= 0"):
        Autonomy(None, "bream", mission, frame="enu", fix_time_constant_s=-1.0)


def test_onboard_compass_filter_dead_reckons_the_heading_with_the_yaw_rate():
    """A BREAM turning at 3 deg/s on a compass with 2 degrees of white noise at 10 Hz and
    the IMU's yaw rate: the runtime's heading error is the same first-order recursion of
    the reading errors as the GPS filter's, to 1e-9 rad. Without a yaw rate it steers by
    each reading and says ``no_yaw_rate``; with the filter off, each reading, silently."""
    from jaxnav import geo
    from jaxnav.onboard import Autonomy

    rng = np.random.default_rng(2)
    mission, weight, (scan, first, step) = _FILTER_MISSION, _filter_weight(), _OPEN_SCAN
    filtered = Autonomy(None, "bream", mission, frame="enu")
    blind = Autonomy(None, "bream", mission, frame="enu")
    plain = Autonomy(None, "bream", mission, frame="enu", fix_time_constant_s=0.0)
    error, errors, expected = None, [], []
    for k in range(300):
        t = 0.1 * k
        truth = 0.3 + math.radians(3.0) * t
        noise = rng.normal(0.0, math.radians(2.0))
        compass = geo.yaw_to_compass(truth + noise)
        error = noise if error is None else error + weight * (noise - error)
        out = filtered.step(t, t, 0.0, compass, 1.0, scan, first, step, yaw_rate_dps=3.0)
        assert not out["diagnostics"]["no_yaw_rate"]
        assert blind.step(t, t, 0.0, compass, 1.0, scan, first, step)["diagnostics"]["no_yaw_rate"]
        assert not plain.step(t, t, 0.0, compass, 1.0, scan, first, step, yaw_rate_dps=3.0)["diagnostics"][
            "no_yaw_rate"]
        read = math.remainder(geo.compass_to_yaw(compass), math.tau)
        for auto in (blind, plain):
            assert math.remainder(auto.heading - read, math.tau) == pytest.approx(0.0, abs=1e-12)
        errors.append(math.remainder(filtered.heading - truth, math.tau))
        expected.append(error)
    np.testing.assert_allclose(errors, expected, atol=1e-9)
    assert np.std(errors[100:]) < 0.5 * math.radians(2.0)


def test_onboard_check_avoids_the_crossing_obstacle_the_agent_alone_hits():
    """The self-test's crossing obstacle, NumPy only (JAX blocked), a 120-beam LiDAR: the
    trained agent alone collides with it on the ground robot and the WAM-V; with its
    choices checked against the tracks (``Autonomy(check=True)``) it completes the mission,
    the check having replaced a few of them."""
    policy = os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz")
    code = BLOCK + ("import json\nfrom jaxnav.onboard.__main__ import selftest\nfrom jaxnav.onboard import Agent\n"
                    f"agent = Agent({policy!r})\n"
                    "for vehicle in ('agv', 'wamv'):\n"
                    "    for check in (False, True):\n"
                    "        print(json.dumps(selftest(agent, None, vehicle, 0, 120, check)['drifting']))\n"
                    "import sys\nassert not any(m.split('.')[0] in ('jax', 'flax') for m in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    runs = [json.loads(line) for line in out.stdout.strip().splitlines()[-4:]]
    for alone, checked in (runs[:2], runs[2:]):
        assert alone["collided"] and not alone["completed"]
        assert checked["completed"] and not checked["collided"] and checked["checked_outputs"] >= 1


def test_onboard_check_needs_an_agent_and_a_sane_margin():
    from jaxnav.onboard import Autonomy

    mission = [(0.0, 0.0), (10.0, 0.0)]
    with pytest.raises(ValueError, match="needs an agent"):
        Autonomy(None, "agv", mission, frame="enu", check=True)
    out = subprocess.run([sys.executable, "-m", "jaxnav.onboard", "--policy", "none", "--selftest", "--check"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "needs an agent" in out.stderr and "Traceback" not in out.stderr


def test_onboard_check_remembers_the_last_ticks_returns_and_estimates_the_drift():
    """``Autonomy(check=True)``: at each tick the check's memory holds the raw returns of
    the ``check_memory`` ticks before it, newest first, in the dead-reckoned frame; a steady
    velocity over ground across the heading feeds ``lookahead.drift_estimate`` once a tick."""
    from jaxnav import lookahead as LA
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "wamv", [(0.0, 0.0), (200.0, 0.0)], frame="enu", check=True, check_memory=2)
    assert auto.check_memory.maxlen == 2 and auto.check_velocity == "drift"
    fov = auto.params.lidar.fov
    beams = 9
    ground = (1.5, 0.2)
    expected_drift = np.zeros(2)
    seen = []
    for tick in range(4):
        t = tick * auto.agent_period_s
        ranges = [6.0 + tick] * beams  # a wall ahead, moving off a metre a tick
        auto.step(t, 0.0, 0.0, 90.0, 1.5, ranges, -fov / 2, fov / (beams - 1), None, ground_velocity=ground)
        expected_drift = LA.drift_estimate(expected_drift, np.array(ground), 0.0,
                                           auto.agent_period_s if tick == 0 else t - previous, np)
        previous = t
        seen.append(auto.check_memory[0][0][:, 0].copy())
        if tick >= 1:
            np.testing.assert_allclose(auto.remembered[0][0, :, 0],
                                       np.concatenate(seen[-2:-4:-1] if tick >= 2 else seen[-2:-1]))
    assert np.all(np.diff([s[0] for s in seen]) > 0.0)  # four distinct scans, the wall moving off
    np.testing.assert_allclose(auto.drift, expected_drift, atol=1e-12)
    assert auto.drift[1] > 0.0 and abs(auto.drift[0]) < 1e-12
    with pytest.raises(ValueError, match="check_velocity must be one of"):
        Autonomy(agent, "wamv", [(0.0, 0.0), (200.0, 0.0)], frame="enu", check=True, check_velocity="log")


@pytest.mark.parametrize("velocity", ["drift", "current"])
def test_onboard_check_given_the_wind_feels_it_and_leaves_its_leeway_out_of_the_drift(monkeypatch, velocity):
    """``step(..., wind=...)`` on a WAM-V with the check: the drift estimate (or, with
    ``check_velocity="current"``, the current filter) is fed the velocity across the heading
    less ``lookahead.steady_leeway`` of that wind, and the check's plans start with it
    (``Start.wind``), as the simulator's check with ``CheckConfig(wind="truth")``; a wind
    that is not two finite numbers is flagged (``wind_invalid``) and the check assumes none."""
    from jaxnav import lookahead as LA
    from jaxnav.onboard import Agent, Autonomy

    starts = []
    plain = LA.check_action
    monkeypatch.setattr(LA, "check_action", lambda kind, params, check, start, *a: (
        starts.append(start), plain(kind, params, check, start, *a))[1])
    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "wamv", [(0.0, 0.0), (200.0, 0.0)], frame="enu", check=True, check_velocity=velocity)
    fov = auto.params.lidar.fov
    beams = 121
    ground, wind = np.array([1.5, 0.6]), np.array([2.0, 9.0])
    expected, covariance = LA.current_prior(np, np.float64)
    for tick in range(3):
        t = tick * auto.agent_period_s
        out = auto.step(t, 0.0, 0.0, 90.0, 1.5, _wall_ranges((1.5 * t, 0.6 * t), 0.0, fov, beams, x=10.0), -fov / 2,
                        fov / (beams - 1), None, ground_velocity=tuple(ground), wind=tuple(wind))
        assert not out["diagnostics"]["wind_invalid"]
        leeway = LA.steady_leeway(auto.params.dynamics, wind, ground, 0.0, np)
        if velocity == "drift":
            expected = LA.drift_estimate(expected, ground, 0.0, auto.agent_period_s, np, leeway)
        else:
            expected, covariance = LA.current_filter(expected, covariance, ground, 0.0, auto.agent_period_s, np,
                                                     leeway)
    assert leeway[1] > 0.5  # the wind's share of the 0.6 m/s across the heading
    assert np.any(expected != 0.0)
    np.testing.assert_allclose(auto.drift, expected, atol=1e-12)
    np.testing.assert_allclose(auto.drift_cov, covariance, atol=1e-12)
    assert starts and all(np.array_equal(s.wind, wind) for s in starts)
    for bad in ((math.nan, 0.0), (1.0,), "east"):
        out = auto.step(3 * auto.agent_period_s, 0.0, 0.0, 90.0, 1.5, [np.inf] * beams, -fov / 2,
                        fov / (beams - 1), None, ground_velocity=tuple(ground), wind=bad)
        assert out["diagnostics"]["wind_invalid"] and auto.wind is None, bad


def test_true_wind_from_an_anemometer_takes_the_hull_s_own_motion_out():
    """``onboard.true_wind``, the anemometer's apparent wind made the true one, against
    triangles drawn by hand and against the simulator's own relative wind
    (``vehicles.wind_forces``' body-frame air velocity, the air an anemometer on the hull
    feels), to 1e-9 m/s; and ``step(apparent_wind=...)`` hands the check that true wind."""
    from jaxnav import vehicles
    from jaxnav.onboard import Agent, Autonomy, true_wind

    # Heading north at 3 m/s in still air: a 3 m/s wind from dead ahead.
    np.testing.assert_allclose(true_wind(3.0, 0.0, 0.0, (0.0, 3.0)), (0.0, 0.0), atol=1e-12)
    # Heading east at 2 m/s under a 4 m/s northerly (blowing south): the air meets the hull
    # at (-2, -4), from 26.57 deg true, 63.43 deg on the port bow.
    np.testing.assert_allclose(true_wind(math.hypot(2, 4), 360 - 63.434948822922, 90.0, (2.0, 0.0)),
                               (0.0, -4.0), atol=1e-9)
    rng = np.random.default_rng(0)
    for _ in range(50):
        wind, ground = rng.normal(0, 5, 2), rng.normal(0, 2, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        c, s = math.cos(yaw), math.sin(yaw)
        ground_body = np.array([c * ground[0] + s * ground[1], -s * ground[0] + c * ground[1]])
        # The simulator's relative air in the body frame, read back from its force law with unit coefficients.
        unit = vehicles.WAMV._replace(wind_coefficients=(1.0, 1.0, 0.0))
        force = vehicles.wind_forces(unit, yaw, ground_body, wind, np)
        rel = np.sign(force[:2]) * np.sqrt(np.abs(force[:2]))  # (toward bow, toward port) m/s
        # The anemometer's reading: from-angle clockwise from the bow.
        angle = math.degrees(math.atan2(rel[1], -rel[0]))
        compass = (90.0 - math.degrees(yaw)) % 360.0
        np.testing.assert_allclose(true_wind(math.hypot(*rel), angle, compass, tuple(ground)), wind, atol=1e-9)

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "wamv", [(0.0, 0.0), (200.0, 0.0)], frame="enu", check=True)
    fov, beams = auto.params.lidar.fov, 121
    out = auto.step(0.0, 0.0, 0.0, 90.0, 2.0, [np.inf] * beams, -fov / 2, fov / (beams - 1), None,
                    ground_velocity=(2.0, 0.0), apparent_wind=(math.hypot(2, 4), 360 - 63.434948822922))
    assert not out["diagnostics"]["wind_invalid"]
    np.testing.assert_allclose(auto.wind, (0.0, -4.0), atol=1e-9)
    out = auto.step(0.1, 0.0, 0.0, 90.0, 2.0, [np.inf] * beams, -fov / 2, fov / (beams - 1), None,
                    apparent_wind=(math.nan, 10.0))
    assert out["diagnostics"]["wind_invalid"] and auto.wind is None
    with pytest.raises(ValueError, match="not both"):
        auto.step(0.2, 0.0, 0.0, 90.0, 2.0, [np.inf] * beams, -fov / 2, fov / (beams - 1), None,
                  wind=(1.0, 0.0), apparent_wind=(1.0, 0.0))


def _wall_ranges(position, yaw, fov, beams, x=4.0, y=(-2.0, 1.0)):
    """A 121-beam scan (m, inf: no echo) of the wall x = ``x`` between ``y`` from ``position``."""
    out = np.full(beams, np.inf)
    for i, offset in enumerate(-fov / 2 + np.arange(beams) * fov / (beams - 1)):
        c, s = math.cos(yaw + offset), math.sin(yaw + offset)
        r = (x - position[0]) / c if abs(c) > 1e-9 else -1.0
        if r > 0.0 and y[0] <= position[1] + r * s <= y[1]:
            out[i] = r
    return out


@pytest.mark.parametrize("closed", [True, False])
def test_onboard_check_opens_the_closed_gate_before_a_wall_left_out_of_view(closed):
    """A WAM-V sees a wall 2.2 m to the west while heading north-west (the gate open), then
    heads north with the wall beside and behind it, out of its 120-degree view (the gate
    closed), its mission leg running east: the path follower's hard turn to starboard
    swings the stern into the wall, so the check opens the gate for one of the agent's
    offsets (``check_closed``); with ``check_closed=False`` the path follower steers on."""
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "wamv", [(0.0, 0.0), (100.0, 0.0)], frame="enu", check=True, check_closed=closed)
    fov, beams, period = auto.params.lidar.fov, 121, auto.agent_period_s
    for tick, compass in enumerate((315.0, 315.0, 0.0)):
        yaw = math.radians(90.0 - compass)
        ranges = _wall_ranges((0.0, 0.0), yaw, fov, beams, x=-2.2, y=(-4.0, 1.0))
        assert np.isfinite(ranges).any() == (tick < 2)
        out = auto.step(tick * period, 0.0, 0.0, compass, 1.5, ranges, -fov / 2, fov / (beams - 1), None,
                        ground_velocity=(0.0, 0.0))
    assert auto.remembered_moving[0].shape == (2, beams, 2)
    np.testing.assert_allclose(auto.remembered_moving[3][:, 0], [period, 2 * period])
    assert out["checked"] == closed and out["mode"] == ("avoid" if closed else "mission")
    if closed:  # its waypoint, not the leg's turn (here straight on, north: the stern clears)
        assert out["action"] in range(5) and out["temp_waypoint"] is not None


@pytest.mark.parametrize("scan_deg", [120, 270])
def test_onboard_check_reads_the_lidar_s_whole_scan(scan_deg):
    """With no memory of returns (``check_memory=0``) the ground robot's check knows of a
    wall 0.5 m beside it and behind, ending level with it, out of the agent's 120 deg (any
    part of it, since the predicted gate reads the agent's beams: a wall reaching ahead
    of the robot enters that view early in the turn, and the gate opens in time), only
    where its LiDAR's scan covers it:
    a 270 deg scan (the paper's Hokuyo UTM-30LX-EW) shows it live and, the mission leg
    running east into it, the check opens the closed gate; a 120 deg scan leaves the path
    follower to steer. The memory's view is the scan's (``scan_view``)."""
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "agv", [(0.0, 0.0), (10.0, 0.0)], frame="enu", check=True, check_memory=0)
    fov, beams, period = math.radians(scan_deg), scan_deg + 1, auto.agent_period_s
    for tick in range(3):
        ranges = _wall_ranges((0.0, 0.0), math.radians(90.0), fov, beams, x=0.5, y=(-2.0, 0.0))
        assert np.isfinite(ranges).any() == (scan_deg == 270)
        out = auto.step(tick * period, 0.0, 0.0, 0.0, 0.0, ranges, -fov / 2, fov / (beams - 1), None)
    assert auto.scan_view == pytest.approx(fov if scan_deg == 270 else auto.params.lidar.fov)
    assert out["checked"] == (scan_deg == 270) and out["mode"] == ("avoid" if scan_deg == 270 else "mission")


@pytest.mark.parametrize("vehicle", ["agv", "wamv"])
def test_onboard_check_tracks_a_360_deg_scan_within_its_scale_s_fov(vehicle):
    """A 360 deg scan (angles from -pi) is read by the check's tracker only within
    ``CheckScale.scan_fov_deg`` about the bow, as the simulator's tracker reads it: returns
    at bearings 100-130 deg are tracked, returns at 140-180 deg are not, and the memory's
    view (``scan_view``) is the tracked span, not the whole circle."""
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    angles = -math.pi + np.arange(360) * math.tau / 360
    bearing = np.degrees(np.abs(angles))
    for band, tracked in (((100.0, 130.0), True), ((140.0, 180.0), False)):
        auto = Autonomy(agent, vehicle, [(0.0, 0.0), (10.0, 0.0)], frame="enu", check=True, check_memory=0)
        half = math.radians(auto.check_scale.scan_fov_deg) / 2
        ranges = np.where((bearing >= band[0]) & (bearing <= band[1]), 1.0, np.inf)
        for tick in range(2):
            auto.step(tick * auto.agent_period_s, 0.0, 0.0, 90.0, 0.0, ranges, -math.pi, math.tau / 360, None)
        points, valid, _ = auto.last_clusters
        assert bool(np.any(valid)) == tracked
        assert len(valid.reshape(-1)) == int(np.count_nonzero(np.abs(angles) <= half + 1e-9))
        assert auto.scan_view == pytest.approx(2 * half, abs=math.tau / 360)


def test_onboard_check_tracks_every_beam_of_a_float32_270_deg_scan():
    """The UTM-30LX's ROS scan (angle_min -2.35619449615 rad, 0.25 deg apart, 1,081 beams)
    arrives in float32 fields: its first beam lies a few nanoradians outside 135 deg, and
    the check's tracker still reads all 1,081 beams."""
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "agv", [(0.0, 0.0), (10.0, 0.0)], frame="enu", check=True, check_memory=0)
    angle_min, increment = float(np.float32(-2.35619449615)), float(np.float32(0.00436332309619))
    assert abs(angle_min) > math.radians(135.0)
    auto.step(0.0, 0.0, 0.0, 90.0, 0.0, np.full(1081, 3.0), angle_min, increment, None)
    assert int(np.count_nonzero(auto.tracked_beams)) == 1081


@pytest.mark.parametrize("closed", [None, False])
def test_onboard_ground_check_opens_the_closed_gate_before_a_wall_beside_it(closed):
    """The ground robot sees a wall 0.5 m to the east while heading north-east (the gate
    open), then heads north with the wall beside it, out of its 120-degree view, for two
    ticks (the first keeps the last waypoint, the release): its mission leg runs east, so
    the path follower would turn it into the wall, and the check opens the gate for one of
    the agent's offsets, by default (``CheckScale.closed``); with
    ``check_closed=False`` the path follower steers on."""
    from jaxnav.onboard import Agent, Autonomy

    agent = Agent(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    auto = Autonomy(agent, "agv", [(0.0, 0.0), (10.0, 0.0)], frame="enu", check=True, check_closed=closed)
    fov, beams, period = auto.params.lidar.fov, 121, auto.agent_period_s
    for tick, compass in enumerate((45.0, 45.0, 0.0, 0.0)):
        yaw = math.radians(90.0 - compass)
        ranges = _wall_ranges((0.0, 0.0), yaw, fov, beams, x=0.5, y=(-2.0, 0.2))
        assert np.isfinite(ranges).any() == (tick < 2)
        out = auto.step(tick * period, 0.0, 0.0, compass, 0.0, ranges, -fov / 2, fov / (beams - 1), None)
    assert auto.check_closed == (closed is None)
    assert out["checked"] == (closed is None) and out["mode"] == ("avoid" if closed is None else "mission")
