"""One 10 Hz control step of the whole stack: LiDAR -> Algorithm 1 -> guidance -> PID ->
dynamics -> moving obstacles -> collision. Shared by the environment, the evaluator and
the benchmarks; written over an array namespace (the sensor-noise hook needs JAX)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import AGENT_BEAMS, CONTROL_DT_S, lidar, vehicles
from ._xp import materialize, namespace, wrap_angle
from .autonomy import (AutonomyState, autonomy_init, build_observation, control_step, empty_memory,
                       initial_history, objective_waypoint, push_history, recall, remember)
from .ilos import ILOS, Path, active_leg, leg_geometry, pad_path
from .presets import VehicleParams
from .world import World, advance, footprint_clearance


class SimState(NamedTuple):
    vehicle: vehicles.VehicleState
    autonomy: AutonomyState
    world: World


class Environment(NamedTuple):
    """What the world does to the vehicle: wind and current (2,) m/s ENU, and the waves
    that pitch and roll its hull (``lidar.Waves``; read only by the wave-pitched scan)."""

    wind: object
    current: object
    waves: lidar.Waves = lidar.calm()
    # (3,) multipliers of the true vehicle's mass, damping and thrust over the model the
    # autonomy stack is tuned on (``vehicles.with_dynamics_scale``); None: the model itself
    # (a program without the multiplications, bit for bit the one before they existed).
    dynamics_scale: object = None


def speed_over_ground(kind, state: vehicles.VehicleState, current, xp):
    if kind == vehicles.DIFF_DRIVE:
        return state.velocity[0]
    g = vehicles.ground_velocity(state, current, xp)
    c, s = xp.cos(state.pose[2]), xp.sin(state.pose[2])
    return c * g[0] + s * g[1]  # speed along the heading, what the speed loop holds


def sim_step(kind: str, params: VehicleParams, state: SimState, path: Path, env: Environment, action, tick, dt,
             num_beams: int = AGENT_BEAMS, law: str = ILOS, ranges=None, nav_error=None):
    """Advance one control step of vehicle ``kind`` (static: ``vehicles.DIFF_DRIVE`` has a
    disc footprint, ``vehicles.VESSEL`` a hull capsule) with the numbers ``params`` (one
    pytree, which may be vmapped and randomised).

    ``ranges`` (B,) may be given (a noisy scan); otherwise a noise-free scan is cast.
    ``nav_error`` (3,): the GPS (x, y m) and compass (rad) errors of the pose the autonomy
    stack sees; the LiDAR, dynamics, collisions and the reported XTE use the true pose.
    Returns (new state, info dict: ranges, desired_heading, xte, active, consulted, collided, clearance:
    metres from the footprint's spine, a point for a disc; collided when <= its radius).
    """
    xp = namespace(state, path, env, action, tick)
    pose = state.vehicle.pose
    if ranges is None:
        ranges = lidar.scan(state.world, pose[:2], pose[2], params.lidar, num_beams)
    speed = speed_over_ground(kind, state.vehicle, env.current, xp)
    position, heading = pose[:2], pose[2]
    if nav_error is not None:
        position, heading = position + nav_error[:2], wrap_angle(heading + nav_error[2], xp)
    command, auto, (desired, xte, active) = control_step(
        kind, params, state.autonomy, ranges, position, heading, speed, path, action, tick, dt, law)
    if nav_error is not None:
        # The mission leg the (misled) guidance is on, measured from where the vehicle is.
        start, end = active_leg(path, auto.guidance.leg, xp)
        xte = xp.abs(leg_geometry(start, end, pose[:2], xp)[1])
    command, auto, desired = materialize((command, auto, desired), xp)
    dynamics = params.dynamics if env.dynamics_scale is None else vehicles.with_dynamics_scale(
        kind, params.dynamics, env.dynamics_scale)
    vehicle = materialize(vehicles.step(kind, dynamics, state.vehicle, command, env.wind, env.current, dt), xp)
    world = advance(state.world, dt)
    half_length = params.dynamics.half_length if kind == vehicles.VESSEL else 0.0
    gap = footprint_clearance(world, vehicle.pose, half_length, xp)
    # consulted: the agent's action of this tick took effect (not a waypoint held after
    # the gate closed), what the trainer's transitions run between.
    info = {"ranges": ranges, "desired_heading": desired, "xte": xte, "active": active,
            "consulted": active & (auto.closed_ticks == 0), "collided": gap <= params.dynamics.radius,
            "clearance": gap, "command": command}
    return SimState(vehicle=vehicle, autonomy=auto, world=world), info


def initial_sim_state(world: World, position, heading, xp=None) -> SimState:
    xp = xp or namespace(world, position, heading)
    position = xp.asarray(position, dtype=world.circle_radius.dtype)
    heading = xp.asarray(heading, dtype=position.dtype)
    return SimState(vehicle=vehicles.initial_state(position, heading, xp),
                    autonomy=autonomy_init(position, heading, xp), world=world)


def scenario_inputs(scenario, max_circles: int = 16, max_segments: int = 64, max_waypoints: int | None = None):
    """Host-side: (world, path, env, start position, start heading rad) as float32 NumPy."""
    points = scenario.mission_waypoints().astype(np.float32)
    try:
        path = pad_path(points, max_waypoints or len(points), np)
    except ValueError as err:
        raise ValueError(f"scenario {scenario.name!r}: {err}") from None
    env = Environment(wind=np.asarray(scenario.wind, np.float32), current=np.asarray(scenario.current, np.float32),
                      waves=scenario_waves(scenario))
    world = scenario.world(max_circles, max_segments)
    return world, path, env, np.asarray(scenario.start_position, np.float32), np.float32(
        math.radians(scenario.start_heading_deg))


def scenario_waves(scenario) -> lidar.Waves:
    """The scenario's sea state (``sensors.waves``) as float32 leaves, phases 0 (an
    evaluation episode draws its own: ``disturb``); calm without one."""
    if not scenario.sensors.waves:
        return lidar.calm()
    pitch, roll, period = scenario.sensors.waves
    f = np.float32
    return lidar.Waves(f(math.radians(pitch)), f(math.radians(roll)), f(period), f(0.0), f(0.0))


def rollout(kind: str, params: VehicleParams, state: SimState, path: Path, env: Environment, steps: int,
            dt: float = CONTROL_DT_S, agent_period_steps: int = 5, policy=None, law: str = ILOS,
            num_beams: int = AGENT_BEAMS, scan_history: int = 0, scan_memory: int = 0):
    """Closed loop for ``steps`` control steps under ``jax.lax.scan`` (trace with jit).

    policy: None (mission following only: the agent never answers, so the gate never
    arms) or a function obs (4 + B (1 + scan_history),) -> action () int, called at each
    agent tick (the history: the scans of the previous ticks, as ``env.NavEnv`` keeps it).
    scan_memory: at each agent tick the agent and the gate read the scan with the returns
    of the ``scan_memory`` previous ticks folded in (``autonomy.recall``), kept in the
    true pose as ``env.NavEnv(scan_memory=K)`` keeps them (the vehicle: dead reckoning).
    Returns (final state, per-step trace dict of pose, xte, active, collided, done,
    temp_waypoint). Steps after the mission is done or after a collision are frozen.
    """
    import jax  # the simulator's closed loop; the rest of this module also runs under NumPy
    import jax.numpy as jnp

    def body(carry, t):
        s, finished, history, memory = carry
        ranges = lidar.scan(s.world, s.vehicle.pose[:2], s.vehicle.pose[2], params.lidar, num_beams)
        tick = (t % agent_period_steps) == 0
        if scan_memory:
            pose, fov, max_range = s.vehicle.pose, params.lidar.fov, params.lidar.max_range
            seen = ranges
            ranges = jnp.where(tick, recall(memory, seen, pose[:2], pose[2], fov, max_range, jnp), seen)
            memory = jax.tree.map(lambda new, old: jnp.where(tick, new, old),
                                  remember(memory, seen, pose[:2], pose[2], fov, max_range, jnp), memory)
        history = jnp.where(t == 0, initial_history(ranges, scan_history, jnp), history)
        if policy is None:
            action = jnp.int32(2)
            tick = jnp.asarray(False)
        else:
            obs = build_observation(params.autonomy, ranges, s.vehicle.pose[:2], s.vehicle.pose[2],
                                    objective_waypoint(path, s.autonomy.guidance), history=history)
            action = policy(obs)
        history = jnp.where(tick, push_history(history, ranges, jnp), history)
        new, info = sim_step(kind, params, s, path, env, action, tick, dt, num_beams, law, ranges=ranges)
        new = jax.tree.map(lambda a, b: jnp.where(finished, a, b), s, new)
        done_now = new.autonomy.guidance.done | info["collided"]
        trace = {"pose": new.vehicle.pose, "xte": info["xte"], "active": info["active"] & ~finished,
                 "collided": info["collided"] & ~finished, "valid": ~finished, "leg": new.autonomy.guidance.leg,
                 "temp_waypoint": new.autonomy.temp_waypoint, "circles": new.world.circle_center}
        return (new, finished | done_now, history, memory), trace

    dtype = state.world.circle_radius.dtype
    empty = jnp.zeros((scan_history, num_beams), dtype)
    memory = empty_memory(scan_memory, num_beams, jnp, dtype) if scan_memory else None
    (final, *_), trace = jax.lax.scan(body, (state, jnp.asarray(False), empty, memory), jnp.arange(steps))
    return final, trace
