"""The vehicle's fused decision (``jaxnav.onboard.fused``) is the shared math, call for call:
``Autonomy`` stepped both ways on the same inputs gives equal outputs and states (NumPy only)."""

import math

import numpy as np
import pytest

from jaxnav import _scalar, geo, policy_file
from jaxnav.ilos import LAWS
from jaxnav.onboard import Agent, Autonomy
from jaxnav.onboard.fused import FusedGeodesy
from jaxnav.presets import AGV, get_preset

ORIGIN = (40.43, -86.86)


def _policy(path, dueling: bool, scan_history: int = 1, hidden=(16, 16)) -> str:
    rng = np.random.default_rng(3)
    sizes = (4 + 24 * (1 + scan_history),) + hidden
    weights = {}
    for i, (fan_in, fan_out) in enumerate(zip(sizes, sizes[1:])):
        weights[f"hidden_{i}/kernel"] = rng.normal(0, 1 / math.sqrt(fan_in), (fan_in, fan_out)).astype(np.float32)
        weights[f"hidden_{i}/bias"] = rng.normal(0, 0.1, fan_out).astype(np.float32)
    heads = (("value", 1), ("advantage", 5)) if dueling else (("head", 5),)
    for name, width in heads:
        weights[f"{name}/kernel"] = rng.normal(0, 0.5, (hidden[-1], width)).astype(np.float32)
        weights[f"{name}/bias"] = rng.normal(0, 0.1, width).astype(np.float32)
    manifest = policy_file.build_manifest(weights, hidden=hidden, dueling=dueling, num_beams=24, vehicle="agv",
                                          domain="agv", autonomy=AGV.params.autonomy, lidar=AGV.params.lidar,
                                          agent_period_steps=5, dt=0.1, scan_history=scan_history)
    return policy_file.save_policy(str(path), weights, manifest)


def _inputs(vehicle: str, steps: int, seed: int):
    """Per control step: (t, lat, lon, compass deg, speed, ranges (360,), pitch, roll).

    The fix walks the mission's square at about the cruise speed (so legs switch and the
    mission ends), with GPS jitter, a wandering heading and speed; the scan alternates
    clear spells (every return beyond the safety threshold, some with no echo) and
    obstacle spells (a cluster of beams inside it), with bad values now and then."""
    params = get_preset(vehicle).params
    rng = np.random.default_rng(seed)
    threshold, max_range = params.autonomy.safety_threshold, params.lidar.max_range
    side = 12.0 * params.autonomy.waypoint_distance
    square = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]], float)
    lengths = np.linalg.norm(np.diff(square, axis=0), axis=1)
    along = np.linspace(0.0, lengths.sum() + side, steps)  # overshoots the last waypoint: ``done``
    obstacle_left = 0
    for k in range(steps):
        leg = min(int(np.searchsorted(np.cumsum(lengths), along[k], side="right")), len(lengths) - 1)
        into = along[k] - np.concatenate([[0.0], np.cumsum(lengths)])[leg]
        direction = (square[leg + 1] - square[leg]) / lengths[leg]
        east, north = square[leg] + direction * into + rng.normal(0.0, 0.3, 2)
        lat, lon = geo.enu_to_geodetic(east, north, *ORIGIN)
        compass = (geo.yaw_to_compass(math.atan2(direction[1], direction[0])) + rng.normal(0.0, 15.0)) % 360.0
        ranges = rng.uniform(1.3 * threshold, 1.5 * max_range, 360)
        ranges[rng.uniform(size=360) < 0.2] = np.inf
        if obstacle_left == 0 and rng.uniform() < 0.02:
            obstacle_left, centre = int(rng.integers(5, 25)), int(rng.integers(0, 360))
        if obstacle_left:
            obstacle_left -= 1
            width = int(rng.integers(3, 30))
            ranges[np.arange(centre - width, centre + width) % 360] = rng.uniform(0.2, 1.0) * threshold
            centre = (centre + int(rng.integers(-3, 4))) % 360
        if rng.uniform() < 0.05:
            ranges[rng.integers(0, 360, 5)] = rng.choice([np.nan, -1.0, 0.0, np.inf], 5)
        attitude = (float(rng.normal(0, 2)), float(rng.normal(0, 1.5))) if rng.uniform() < 0.7 else (None, None)
        yield (0.1 * k, lat, lon, compass, float(rng.uniform(0.0, 1.2 * params.frontseat.cruise_speed)), ranges,
               *attitude)


@pytest.mark.parametrize("vehicle,memory,dueling", [("agv", 1, False), ("wamv", None, False), ("bream", 0, True)])
@pytest.mark.parametrize("law", LAWS)
def test_the_fused_stack_is_the_shared_stack_call_for_call(tmp_path, vehicle, memory, dueling, law):
    agent = Agent(_policy(tmp_path / "p.npz", dueling))
    side = 12.0 * get_preset(vehicle).params.autonomy.waypoint_distance  # as ``_inputs`` walks it
    mission = [geo.enu_to_geodetic(e, n, *ORIGIN) for e, n in np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]]) * side]
    # The GPS filter off: ``_inputs``' fixes walk the square at a speed its ``speed`` does
    # not report, which a filter would dead-reckon off the corners (the filter is the
    # same code either way, ``Autonomy._position``).
    stacks = [Autonomy(agent, vehicle, mission, origin=ORIGIN, law=law, scan_memory=memory, fused=fused,
                       fix_time_constant_s=0.0) for fused in (True, False)]
    seen = {"avoid": 0, "mission": 0, "legs": set(), "done": False, "held": 0}
    for inputs in _inputs(vehicle, 900, seed=len(law)):
        fast, shared = (stack.step(*inputs[:6], -math.pi, math.pi / 180, None, *inputs[6:]) for stack in stacks)
        assert fast == shared, (inputs[0], fast, shared)  # every float exactly
        assert stacks[0].state == stacks[1].state
        assert np.array_equal(stacks[0].history, stacks[1].history)
        seen[fast["mode"]] += 1
        seen["legs"].add(stacks[0].state.guidance.leg)
        threshold = stacks[0].params.autonomy.safety_threshold
        seen["held"] += bool(fast["mode"] == "avoid" and min(stacks[0].last_scan) > threshold)
        if fast["mission_done"]:
            seen["done"] = True
            break
    # The run went through every branch worth comparing.
    assert seen["avoid"] >= 20 and seen["mission"] >= 100, seen
    assert seen["legs"] == {1, 2, 3, 4} and seen["done"], seen
    if vehicle == "agv":
        assert seen["held"] >= 1, seen  # release_ticks 1: a waypoint kept after the gate closed


def test_the_fused_geodesy_is_geo_exactly():
    """Bit for bit against ``geo`` over ``math`` (the shared path onboard); within 1e-9 m /
    1e-13 deg of ``geo`` over NumPy, whose own sin / cos may differ in the last bit."""
    rng = np.random.default_rng(0)
    bridge = FusedGeodesy(*ORIGIN)
    for east, north in rng.uniform(-3000.0, 3000.0, (200, 2)):
        east, north = float(east), float(north)
        lat, lon = geo.enu_to_geodetic(east, north, *ORIGIN, xp=_scalar)
        assert bridge.to_geodetic(east, north) == (lat, lon)
        np.testing.assert_allclose((lat, lon), geo.enu_to_geodetic(east, north, *ORIGIN), rtol=0, atol=1e-13)
        assert bridge.to_enu(lat, lon) == geo.geodetic_to_enu(lat, lon, *ORIGIN, xp=_scalar)
        np.testing.assert_allclose(bridge.to_enu(lat, lon), (east, north), rtol=0, atol=1e-6)
        np.testing.assert_allclose(bridge.to_enu(lat, lon), geo.geodetic_to_enu(lat, lon, *ORIGIN), rtol=0, atol=1e-9)
    for angle in np.concatenate([rng.uniform(-720.0, 720.0, 200), [0.0, 90.0, 180.0, 270.0, 359.999999, -180.0]]):
        angle = float(angle)
        assert FusedGeodesy.compass_to_yaw(angle % 360.0) == geo.compass_to_yaw(angle % 360.0, xp=_scalar)
        assert FusedGeodesy.yaw_to_compass(math.radians(angle)) == geo.yaw_to_compass(math.radians(angle), xp=_scalar)


@pytest.mark.parametrize("obstacle_speed", [0.4, 0.0])
def test_the_fused_closing_release_is_the_shared_one(tmp_path, obstacle_speed):
    """The ground robot drives east at 0.5 m/s along its leg towards an obstacle (returns on
    a 20-beam arc ahead) that comes at it at 0.4 m/s or stands still, then leaves the view.
    The closing release latches for the first only, both stacks the same."""
    agent = Agent(_policy(tmp_path / "p.npz", False, scan_history=0))
    mission = [geo.enu_to_geodetic(e, n, *ORIGIN) for e, n in [(0.0, 0.0), (30.0, 0.0)]]
    stacks = [Autonomy(agent, "agv", mission, origin=ORIGIN, fused=fused) for fused in (True, False)]
    angles = -math.pi + np.arange(360) * math.pi / 180
    latched = 0
    for k in range(80):
        t, east = 0.1 * k, 0.05 * k
        gap = 2.6 - (0.05 + 0.1 * obstacle_speed) * k  # the robot's 0.5 m/s plus the obstacle's, 0.1 s a step
        ranges = np.full(360, np.inf)
        if 0.6 < gap < 2.6:  # then it has passed out of view
            ranges[np.abs(angles) < math.radians(10)] = gap
        lat, lon = geo.enu_to_geodetic(east, 0.0, *ORIGIN)
        fast, shared = (stack.step(t, lat, lon, 90.0, 0.5, ranges, -math.pi, math.pi / 180) for stack in stacks)
        assert fast == shared, (t, fast, shared)
        assert stacks[0].state == stacks[1].state
        latched += bool(stacks[0].state.closing)
    assert latched >= 5 if obstacle_speed else latched == 0
    assert stacks[0].state.closed_ticks > 0  # the gate did open and close again


@pytest.mark.parametrize("vehicle", ["agv", "wamv"])
def test_a_forced_action_steps_the_fused_stack_as_the_shared_one(vehicle):
    """``autonomy.FORCE_OPEN`` + an action at ticks with the gate closed (the check's hold):
    ``FusedControl`` and ``SharedControl`` give the same commands and states."""
    from jaxnav.autonomy import FORCE_OPEN
    from jaxnav.ilos import Path
    from jaxnav.onboard.fused import FusedControl, SharedControl

    preset = get_preset(vehicle)
    path = Path(points=np.array([[0.0, 0.0], [60.0, 0.0]]), count=2)
    stacks = [cls(preset.kind, preset.params, path) for cls in (FusedControl, SharedControl)]
    for stack in stacks:
        stack.reset(_scalar.Vec2(0.0, 0.0), 0.0)
    far = np.full(24, 50.0)
    for k in range(40):
        tick = k % 5 == 0
        action = FORCE_OPEN + (k // 5) % 5 if k < 20 else (k // 5) % 5
        position, heading = (0.1 * k, 0.02 * k), 0.01 * k
        fast, shared = (s.step(far, 50.0, position, heading, 1.0, action, tick) for s in stacks)
        assert fast == shared, (k, fast, shared)
        assert stacks[0].state() == stacks[1].state()
    assert stacks[0].state().closed_ticks == 4.0  # forced for four ticks, then closed for four
