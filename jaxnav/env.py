"""The paper's MDP for one environment, gymnax-style; batches of them: ``jaxnav.vec``.

One RL step = one agent decision. Between two decisions the environment runs
``agent_period_steps`` control steps (10 Hz) of the full stack (LiDAR -> Algorithm 1 ->
ILOS -> PID -> dynamics), checking collisions at every control step.

Observation: float32 (4 + num_beams,) in [0, 1], Eq. 6 (see ``autonomy``), followed by
    the scans of the ``scan_history`` previous decisions ((4 + B (1 + H),): motion).
Action: int32 () in 0..4 = HLT, LT, S, RT, HRT (heading offsets +80 .. -80 degrees).
Reward per decision (Eq. 1-3): -100 on collision; else +50 per mission waypoint reached
    plus R_theta R_d with R_theta = 5 (1 - 2 |theta| / pi) (theta: bearing of the
    objective relative to heading) and R_d = 2 ** (D_c / D_g) (ROBOTIS DQN, the default)
    or the paper's printed 2 D_c / D_g (``distance_reward_exponent = 0``); D_c is the
    distance to the objective, D_g that distance when it became the objective.
Terminated: collision or mission completed. Truncated: ``max_control_steps`` reached
    (6,000 = the paper's episode limit). Auto-reset draws a fresh layout; ``info`` keeps
    the true final observation and the finished episode's metrics.

Where each part lives: Eq. 6 ``NavEnv.observe`` (``autonomy.build_observation``);
Eq. 1-3 ``decision_reward``; Algorithm 1 and Eq. 7 ``autonomy.control_step``, run once
per control step by ``sim.sim_step`` inside ``NavEnv.control_steps``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from . import AGENT_BEAMS, CONTROL_DT_S
from . import generator as G
from . import lidar
from ._xp import norm2, wrap_angle
from .autonomy import (ScanMemory, blend_fix, build_observation, empty_memory, initial_history, objective_waypoint,
                       observation_size, push_history, recall, remember, water_returns)
from .ilos import ILOS, Path, pad_path
from .presets import VehicleParams, VehiclePreset, domain_of, get_preset
from .scenarios import Scenario, builtin_names, load_scenario, size_bucket
from .sim import Environment, SimState, initial_sim_state, scenario_inputs, sim_step
from .vehicles import VESSEL, random_dynamics_scale
from .world import World, advance

NUM_ACTIONS = 5


@struct.dataclass
class EnvParams:
    """Tunable numbers (pytree leaves): vmap over a batch of these for domain randomisation."""

    vehicle: VehicleParams  # dynamics, lidar, guidance, frontseat, autonomy
    generator: G.GeneratorParams
    reward_goal: float = 50.0
    reward_collision: float = -100.0
    heading_reward_scale: float = 5.0
    distance_reward_exponent: float = 1.0  # 1: 2 ** (Dc/Dg) (ROBOTIS); 0: 2 Dc/Dg (paper's print)
    goal_replaces_shaping: float = 0.0  # 1: a decision that reaches a waypoint earns the goal reward alone (Eq. 1)
    # Near misses (not the paper's reward): a decision whose closest approach left a gap g
    # between footprint and obstacle also earns -penalty * max(0, 1 - g / (margin * radius)),
    # radius the footprint's; 0 (the default) is Eq. 1-3 alone, bit for bit.
    proximity_penalty: float = 0.0
    proximity_margin: float = 1.0  # footprint radii of gap below which the penalty starts
    max_wind: float = 0.0  # m/s, uniform magnitude and direction per episode
    max_current: float = 0.0  # m/s
    # The vehicle's mass, damping and thrust each scaled by U(1 - s, 1 + s) per fresh
    # layout (``vehicles.with_dynamics_scale``); the autonomy stack keeps the model's numbers.
    # None: the model itself, and a program without the scaling (bit for bit the one before).
    dynamics_spread: float | None = None
    ask_always: float = 1.0  # 1: the agent commands at every decision; 0: only when the gate is open
    generator_prob: float = 0.75  # share of resets drawing a procedural layout (else a built-in)
    # The sensor model (``NavEnv(sensor_model=True)``): white noise on each GPS fix (m per
    # axis), compass reading (rad) and the IMU's pitch and roll (rad), one draw per decision.
    gps_noise_std: float = 0.0
    compass_noise_std: float = 0.0
    imu_noise_std: float = 0.0
    # The sensor model's random sea state per fresh layout: pitch and roll amplitudes
    # uniform up to these (rad) at ``wave_period`` s, phases uniform; a share
    # ``low_obstacle_prob`` of the circles are buoys ``low_obstacle_height`` m high.
    max_pitch_amplitude: float = 0.0
    max_roll_amplitude: float = 0.0
    wave_period: float = 2.5
    low_obstacle_prob: float = 0.0
    low_obstacle_height: float = 0.35
    # What a boat's scan looks like after water rejection, for training on any vehicle:
    # each obstacle hidden from a decision's scan with ``obstacle_flicker``; with
    # ``short_sight_prob`` a decision sees only out to U(0.2, 1) of the range; each beam a
    # spurious echo at U(0.3, 1) of the range with ``spurious_echo_prob``.
    obstacle_flicker: float = 0.0
    short_sight_prob: float = 0.0
    spurious_echo_prob: float = 0.0
    max_control_steps: int = 6000
    dt: float = CONTROL_DT_S


class EpisodeMetrics(NamedTuple):
    ret: jax.Array  # () float32, sum of rewards
    length: jax.Array  # () int32, control steps
    waypoints: jax.Array  # () int32, mission waypoints reached
    collided: jax.Array  # () bool
    completed: jax.Array  # () bool
    xte_sum: jax.Array  # () float32, sum over control steps of |y_e| (m)
    xte_active_sum: jax.Array  # () float32, the same over agent-in-command steps
    active_steps: jax.Array  # () int32
    xte_max: jax.Array  # () float32
    distance: jax.Array  # () float32, path length driven (m)


@struct.dataclass
class EnvState:
    sim: SimState  # vehicle, autonomy stack, world
    path: Path  # points (W, 2), count ()
    env: Environment  # wind (2,), current (2,), waves (the sea: amplitudes, period, phases)
    ranges: jax.Array  # (B,) scan at the current pose (what the agent observes)
    history: jax.Array | None  # (H, B) the scans of the H previous decisions, newest first; None for H = 0
    # (3,) the stack's pose estimate's x, y (m) and heading (rad) errors at this decision (the
    # GPS fix and compass reading, after the vessels' filter); None without the sensor model
    nav_error: jax.Array | None
    memory: ScanMemory | None  # the returns of the last ``scan_memory`` decisions; None without
    goal_distance: jax.Array  # () D_g, m
    time: jax.Array  # () int32 control steps
    metrics: EpisodeMetrics


def _zero_metrics():
    z, zi = jnp.float32(0.0), jnp.int32(0)
    return EpisodeMetrics(z, zi, zi, jnp.bool_(False), jnp.bool_(False), z, z, zi, z, z)


def decision_reward(params: EnvParams, position, heading, goal, goal_distance, reached, collided, closest_gap=None):
    """Eq. 1-3 for one decision: -100 on collision; else 50 per mission waypoint reached
    plus R_theta R_d, R_theta = 5 (1 - 2 |theta| / pi), R_d = 2 ** (D_c / D_g) (or the
    paper's printed 2 D_c / D_g); with ``goal_replaces_shaping`` (Eq. 1 as printed) a
    decision that reaches a waypoint earns the goal reward without the shaping term; with
    ``proximity_penalty`` a decision without a collision also loses the near-miss penalty
    of its ``closest_gap`` (m between footprint and the nearest obstacle over its control
    steps).
    position (2,) m, heading rad, goal (2,) m; goal_distance D_g m; reached () int;
    collided () bool. -> () float32."""
    to_goal = goal - position
    distance = norm2(to_goal, jnp)
    theta = wrap_angle(jnp.arctan2(to_goal[1], to_goal[0]) - heading, jnp)
    heading_reward = params.heading_reward_scale * (1.0 - 2.0 * jnp.abs(theta) / math.pi)
    ratio = distance / jnp.maximum(goal_distance, 1e-3)
    distance_reward = jnp.where(params.distance_reward_exponent > 0.5, 2.0 ** ratio, 2.0 * ratio)
    shaping = jnp.where((params.goal_replaces_shaping > 0.5) & (reached > 0), 0.0, heading_reward * distance_reward)
    reward = params.reward_goal * reached + shaping
    if closest_gap is not None:
        margin = params.proximity_margin * params.vehicle.dynamics.radius
        nearness = jnp.clip(1.0 - closest_gap / margin, 0.0, 1.0)
        # where, not a product: a penalty of 0 leaves the reward exactly as it was.
        reward = jnp.where(params.proximity_penalty > 0, reward - params.proximity_penalty * nearness, reward)
    return jnp.where(collided, params.reward_collision, reward).astype(jnp.float32)


def accumulate_metrics(m: EpisodeMetrics, live, info, before: SimState, after: SimState) -> EpisodeMetrics:
    """One control step's share of the episode metrics (``live``: the episode still runs)."""
    xte = info["xte"]
    return m._replace(
        length=m.length + live.astype(jnp.int32),
        xte_sum=m.xte_sum + jnp.where(live, xte, 0.0),
        xte_active_sum=m.xte_active_sum + jnp.where(live & info["active"], xte, 0.0),
        active_steps=m.active_steps + (live & info["active"]).astype(jnp.int32),
        xte_max=jnp.where(live, jnp.maximum(m.xte_max, xte), m.xte_max),
        collided=m.collided | (live & info["collided"]),
        distance=m.distance + jnp.where(live, norm2(after.vehicle.pose[:2] - before.vehicle.pose[:2], jnp), 0.0),
    )


def auto_reset(done, reset_obs, reset_state, obs, state):
    """Where ``done`` (() or (N,)), the reset's observation and state, else the stepped ones."""
    pick = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - done.ndim)), a, b)
    return pick(reset_obs, obs), jax.tree.map(pick, reset_state, state)


class NavEnv:
    """Static configuration (Python values fixed at trace time) + pure reset/step.

    vehicle: preset name ('agv', 'wamv', 'otter', 'bream'); num_beams: agent beams;
    agent_period_steps: control steps per decision (5 = 2 Hz at 10 Hz control);
    num_legs, slots_per_leg: procedural layout size; builtins: names of built-in
    scenarios mixed into resets (default: every built-in of the vehicle's domain);
    max_circles, max_segments, max_waypoints: padded sizes (raised to fit the layouts);
    scan_history: previous decisions' scans in the observation (0: Eq. 6 as printed);
    sensor_model: the boat's sensors (DESIGN.md): the wave-pitched LiDAR at the preset's
    mount height over obstacles of finite height, water rejection from a noisy IMU, and
    GPS and compass noise in the pose the autonomy stack sees (``EnvParams``' sigmas,
    ``Environment.waves``); False: a level, ideal plane and the true pose (the paper's sim);
    scan_memory: decisions whose returns the scan keeps (``autonomy.recall``), motion-
    compensated by odometry (the true displacement, the compass heading); 0: none; None:
    the vehicle preset's (2 for the vessels, 0 for the ground robot).
    """

    def __init__(self, vehicle: str = "agv", num_beams: int = AGENT_BEAMS, agent_period_steps: int = 5,
                 num_legs: int = 4, slots_per_leg: int = 2, law: str = ILOS, builtins=None, max_circles: int = 16,
                 max_segments: int = 40, max_waypoints: int = 10, scan_history: int = 0, sensor_model: bool = False,
                 scan_memory: int | None = None):
        if int(scan_history) < 0:
            raise ValueError(f"scan_history must be >= 0, got {scan_history}")
        self.scan_history = int(scan_history)
        self.sensor_model = bool(sensor_model)
        self.preset: VehiclePreset = get_preset(vehicle)
        scan_memory = self.preset.scan_memory if scan_memory is None else scan_memory
        if int(scan_memory) < 0:
            raise ValueError(f"scan_memory must be >= 0, got {scan_memory}")
        self.scan_memory = int(scan_memory)
        self.kind = self.preset.kind
        self.num_beams = int(num_beams)
        self.agent_period_steps = int(agent_period_steps)
        self.num_legs, self.slots_per_leg = int(num_legs), int(slots_per_leg)
        self.law = law
        need_c, need_s = G.capacity(num_legs, slots_per_leg)
        self.max_circles = max(max_circles, need_c)
        self.max_segments = max(max_segments, need_s)
        self.max_waypoints = max(max_waypoints, num_legs + 1)
        names = builtin_names(domain_of(vehicle)) if builtins is None else list(builtins)
        # Entries are built-in names, ``builtin:NAME`` or scenario JSON paths.
        self.builtin_scenarios = [load_scenario(n) for n in names]
        # Padded to fit every scenario of the mix (their size buckets), never refused.
        for scenario in self.builtin_scenarios:
            circles, segments, waypoints = size_bucket(scenario)
            self.max_circles = max(self.max_circles, circles)
            self.max_segments = max(self.max_segments, segments)
            self.max_waypoints = max(self.max_waypoints, waypoints)
        self._builtin_bank = self._stack_scenarios(self.builtin_scenarios) if names else None

    # ---------------------------------------------------------------- params and layouts

    @property
    def observation_size(self) -> int:
        return observation_size(self.num_beams, self.scan_history)

    # gymnax's interface: spaces, the number of actions, default params as a property.

    @property
    def num_actions(self) -> int:
        return NUM_ACTIONS

    def action_space(self, params: EnvParams | None = None):
        """Eq. 7's five heading offsets, 0..4 = HLT, LT, S, RT, HRT (gymnax's Discrete where
        gymnax is installed: its wrappers check the class)."""
        spaces = _gymnax_spaces()
        return spaces.Discrete(NUM_ACTIONS) if spaces else Discrete(NUM_ACTIONS)

    def observation_space(self, params: EnvParams | None = None):
        """Eq. 6 and the scan history: (4 + B (1 + H),) float32 in [0, 1] (gymnax's Box
        where gymnax is installed)."""
        spaces = _gymnax_spaces()
        box = spaces.Box if spaces else Box
        return box(0.0, 1.0, (self.observation_size,), jnp.float32)

    @property
    def name(self) -> str:
        return f"jaxnav-{self.preset.name}"

    @property
    def default_params(self) -> EnvParams:
        """The vehicle's own numbers (``make_params`` changes some of them)."""
        return self.make_params()

    def make_params(self, **overrides) -> EnvParams:
        vessel = self.kind == VESSEL
        gen = G.GeneratorParams.for_vessel() if vessel else G.GeneratorParams()
        base = dict(vehicle=self.preset.params, generator=gen, max_wind=6.0 if vessel else 0.0,
                    max_current=0.3 if vessel else 0.0)
        base.update(overrides)
        return jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if isinstance(x, float) else x, EnvParams(**base))

    def _stack_scenarios(self, scenarios):
        items = [self.scenario_arrays(s) for s in scenarios]
        return jax.tree.map(lambda *xs: jnp.stack(xs), *items)

    def scenario_arrays(self, scenario: Scenario):
        """(world, path, env, start position, start heading) of a scenario, padded to this env's sizes."""
        world, path, env, pos, heading = scenario_inputs(scenario, self.max_circles, self.max_segments,
                                                         self.max_waypoints)
        return jax.tree.map(jnp.asarray, (world, path, env, pos, heading))

    def random_layout(self, key, params: EnvParams):
        """-> (world, path, env, start position, start heading) of one fresh layout: a
        procedural one with probability ``generator_prob``, else a built-in; random wind
        and current up to ``max_wind`` and ``max_current`` on top of its own, and the
        vehicle's dynamics scaled within ``dynamics_spread``."""
        k_gen, k_pick, k_which, k_wind, k_wdir, k_cur, k_cdir = jax.random.split(key, 7)
        lay = G.generate(k_gen, params.generator, self.num_legs, self.slots_per_leg, self.max_circles,
                         self.max_segments)
        closed = jnp.concatenate([lay.waypoints, lay.waypoints[:1]])
        gen = (lay.world, pad_path(closed, self.max_waypoints, jnp),
               Environment(wind=jnp.zeros(2), current=jnp.zeros(2), waves=lidar.calm(jnp)), lay.start_position,
               lay.start_heading)
        if self._builtin_bank is not None:
            index = jax.random.randint(k_which, (), 0, len(self.builtin_scenarios))
            fixed = jax.tree.map(lambda x: x[index], self._builtin_bank)
            use_gen = jax.random.uniform(k_pick) < params.generator_prob
            gen = jax.tree.map(lambda a, b: jnp.where(use_gen, a, b), gen, fixed)
        world, path, env, pos, heading = gen
        # Random wind and current on top of the scenario's own.
        wind = env.wind + _random_vector(k_wind, k_wdir, params.max_wind)
        current = env.current + _random_vector(k_cur, k_cdir, params.max_current)
        env = env._replace(wind=wind, current=current)
        if params.dynamics_spread is not None:
            env = env._replace(dynamics_scale=random_dynamics_scale(jax.random.fold_in(key, 2), params.dynamics_spread))
        if self.sensor_model:
            world, env = self._random_sea(jax.random.fold_in(key, 1), params, world, env)
        return world, path, env, pos, heading

    def _random_sea(self, key, params: EnvParams, world: World, env: Environment):
        """A fresh layout's sea state (on top of a built-in's own) and low buoys."""
        k_amp, k_phase, k_low = jax.random.split(key, 3)
        amplitude = jax.random.uniform(k_amp, (2,)) * jnp.stack([params.max_pitch_amplitude, params.max_roll_amplitude])
        phase = jax.random.uniform(k_phase, (2,), minval=-math.pi, maxval=math.pi)
        calm_sea = env.waves.pitch_amplitude + env.waves.roll_amplitude == 0
        waves = jax.tree.map(lambda drawn, own: jnp.where(calm_sea, drawn, own).astype(own.dtype), lidar.Waves(
            amplitude[0], amplitude[1], params.wave_period, phase[0], phase[1]), env.waves)
        low = jax.random.uniform(k_low, world.circle_height.shape) < params.low_obstacle_prob
        heights = jnp.where(low, params.low_obstacle_height, world.circle_height).astype(world.circle_height.dtype)
        return world._replace(circle_height=heights), env._replace(waves=waves)

    # ---------------------------------------------------------------- reset

    def reset(self, key, params: EnvParams | None = None):
        """-> (obs (4 + B,), state) of a fresh random layout."""
        params = self.default_params if params is None else params
        k_layout, k_scan = jax.random.split(key)
        layout = self.random_layout(k_layout, params)
        return self.reset_to(k_scan, params, *layout)

    def reset_to(self, key, params: EnvParams, world: World, path: Path, env: Environment, position, heading):
        """Reset onto a given layout (evaluation on a scenario: ``scenario_arrays``)."""
        sim = initial_sim_state(world, position, heading, jnp)
        k_scan, k_nav = jax.random.split(key)
        ranges = self.scan(k_scan if self.sensor_model else key, sim, params, env, jnp.int32(0))
        goal = objective_waypoint(path, sim.autonomy.guidance, jnp)
        nav_error = self.draw_nav_error(k_nav, params)
        memory = None
        if self.scan_memory:
            memory = empty_memory(self.scan_memory, self.num_beams, jnp, ranges.dtype)
            memory = self._remember(memory, ranges, sim, nav_error, params)
        state = EnvState(sim=sim, path=path, env=env, ranges=ranges,
                         history=initial_history(ranges, self.scan_history, jnp) if self.scan_history else None,
                         nav_error=nav_error, memory=memory,
                         goal_distance=norm2(goal - sim.vehicle.pose[:2], jnp), time=jnp.int32(0),
                         metrics=_zero_metrics())
        return self.observe(state, params), state

    # ---------------------------------------------------------------- sensing

    def scan(self, key, sim: SimState, params: EnvParams, env: Environment, time, source=None):
        """The agent-resolution scan (B,) m at the vehicle's pose, with the LiDAR's noise;
        with the sensor model, wave-pitched at ``time`` (control steps) and cleared of the
        returns the water rejection reads as the water's.

        source: where ``sim.world`` is the broad phase's near world, the full world's slot of
        each of its slots (``broadphase.near_world``), so the flicker hides the same
        obstacles as in the full world."""
        lidar_params = params.vehicle.lidar
        attitude, world = None, sim.world
        if self.sensor_model:
            key, k_imu, k_hide, k_blind = jax.random.split(key, 4)
            attitude = lidar.attitude(env.waves, lidar_params.tilt, time * params.dt, jnp)
            world = _flicker(k_hide, world, params.obstacle_flicker, (self.max_circles, self.max_segments),
                             source)
        clean = lidar.scan(world, sim.vehicle.pose[:2], sim.vehicle.pose[2], lidar_params, self.num_beams,
                           attitude)
        if self.sensor_model:
            clean = _blind_and_spurious(k_blind, clean, params, lidar_params.max_range)
        # Noise off (the default): no random draws (threefry for every beam was ~9 % of a
        # decision). Bit-identical either way: zero noise adds exactly 0.
        sensor_effects = (lidar_params.noise_std > 0) | (lidar_params.dropout_prob > 0)
        noisy = jax.lax.cond(sensor_effects, lambda: lidar.apply_sensor_effects(key, clean, lidar_params),
                             lambda: clean)
        if self.sensor_model:
            # The IMU reads the hull's attitude (the mount's tilt is the autonomy's to add).
            imu = params.imu_noise_std * jax.random.normal(k_imu, (2,), noisy.dtype)
            offsets = lidar.beam_angles(self.num_beams, lidar_params.fov, jnp)
            water = water_returns(noisy, offsets, attitude[0] - lidar_params.tilt + imu[0], attitude[1] + imu[1],
                                  lidar_params, params.vehicle.autonomy, jnp)
            noisy = jnp.where(water, jnp.nan, noisy)
        # The agent sees NaN (no echo) as max range, exactly as the onboard resampler does.
        return jnp.where(jnp.isnan(noisy), lidar_params.max_range, noisy)

    def _odometry(self, sim: SimState, nav_error):
        """The pose the scan memory is kept in: the true position (odometry's displacement)
        and the compass heading."""
        heading = sim.vehicle.pose[2] if nav_error is None else sim.vehicle.pose[2] + nav_error[2]
        return sim.vehicle.pose[:2], heading

    def _remember(self, memory, ranges, sim, nav_error, params: EnvParams):
        position, heading = self._odometry(sim, nav_error)
        lidar_params = params.vehicle.lidar
        return remember(memory, ranges, position, heading, lidar_params.fov, lidar_params.max_range, jnp)

    def draw_nav_error(self, key, params: EnvParams):
        """One decision's GPS (x, y m) and compass (rad) errors (3,); None without the sensor model."""
        if not self.sensor_model:
            return None
        sigma = jnp.stack([params.gps_noise_std, params.gps_noise_std, params.compass_noise_std])
        return sigma * jax.random.normal(key, (3,), jnp.float32)

    def filter_nav_error(self, previous, fresh, params: EnvParams):
        """A decision's navigation error (3,) after the stack's GPS and compass filter
        (``autonomy.blend_fix``): the fresh fix and compass errors blended into the
        previous decision's estimate errors. The stack dead-reckons exactly between fixes
        here (the estimate moves with the true vehicle, as within a decision; on the
        vehicle, the GPS's velocity and the IMU's yaw rate), so the estimate's error is
        the blend of the two errors."""
        return blend_fix(previous, fresh, self.agent_period_steps * params.dt,
                         params.vehicle.autonomy.fix_time_constant, jnp)

    def estimated_pose(self, state: EnvState):
        """The pose (x, y m, yaw rad) the autonomy stack sees: the true one, or with the
        sensor model its estimate from this decision's GPS fix and compass reading
        (after the vessels' filter, ``filter_nav_error``)."""
        pose = state.sim.vehicle.pose
        if state.nav_error is None:
            return pose
        return jnp.concatenate([pose[:2] + state.nav_error[:2], wrap_angle(pose[2:] + state.nav_error[2:], jnp)])

    def observe(self, state: EnvState, params: EnvParams):
        """Eq. 6 and the scan history: (4 + B (1 + H),) float32 in [0, 1]."""
        pose = self.estimated_pose(state)
        goal = objective_waypoint(state.path, state.sim.autonomy.guidance, jnp)
        return build_observation(params.vehicle.autonomy, state.ranges, pose[:2], pose[2], goal,
                                 jnp, history=state.history).astype(jnp.float32)

    # ---------------------------------------------------------------- step

    def control_steps(self, state: EnvState, action, params: EnvParams, near_world: World | None = None):
        """The ``agent_period_steps`` control steps of one decision; an episode that ends
        freezes for the rest of them.

        Algorithm 1 reads the scan only at the agent tick (the first control step: the gate
        decides whether the agent's waypoint is taken; between ticks it is held whatever
        the scan says), so the decision's one scan (``state.ranges``, cast after the
        previous decision) is exact and saves 4 of every 5 ray casts. Collisions are still
        checked at every control step (``sim_step``'s clearance).

        near_world: the primitives near the vehicle (``vec``'s broad phase) for the control
        steps to run against while the state's full world advances alongside.
        -> (sim, metrics, consulted (T,) bool, excursion: farthest distance from the start m,
        the near world advanced to the decision's end (None without one), the smallest gap
        between footprint and obstacle over the decision's live control steps m).
        """
        autonomy = params.vehicle.autonomy
        # "Ask always": the gate is held open so the agent commands at every decision.
        autonomy = autonomy._replace(safety_threshold=jnp.where(params.ask_always > 0.5, jnp.inf,
                                                                autonomy.safety_threshold))
        vehicle = params.vehicle._replace(autonomy=autonomy)
        start = state.sim.vehicle.pose[:2]
        near = near_world is not None
        sim0 = state.sim._replace(world=near_world) if near else state.sim

        def substep(carry, i):
            sim, world, stopped, m, excursion, closest = carry
            new_sim, info = sim_step(self.kind, vehicle, sim, state.path, state.env, action, i == 0, params.dt,
                                     self.num_beams, self.law, ranges=state.ranges, nav_error=state.nav_error)
            live = ~stopped
            new_sim = jax.tree.map(lambda a, b: jnp.where(live, b, a), sim, new_sim)
            if near:
                # The full world's obstacles move exactly as the near copies do.
                world = jax.tree.map(lambda a, b: jnp.where(live, b, a), world, advance(world, params.dt))
                excursion = jnp.maximum(excursion, norm2(new_sim.vehicle.pose[:2] - start, jnp))
            m = accumulate_metrics(m, live, info, sim, new_sim)
            gap = info["clearance"] - vehicle.dynamics.radius
            closest = jnp.where(live, jnp.minimum(closest, gap), closest)
            finished = new_sim.autonomy.guidance.done | m.collided | (state.time + i + 1 >= params.max_control_steps)
            return (new_sim, world, stopped | finished, m, excursion, closest), info["consulted"] & live

        init = (sim0, state.sim.world if near else None, jnp.bool_(False), state.metrics, jnp.float32(0.0),
                jnp.float32(jnp.inf))
        (sim, world, _, metrics, excursion, closest), consulted = jax.lax.scan(substep, init,
                                                                            jnp.arange(self.agent_period_steps))
        near_end = None
        if near:
            near_end, sim = sim.world, sim._replace(world=world)
        return sim, metrics, consulted, excursion, near_end, closest

    def decide(self, key, state: EnvState, action, params: EnvParams, near_world: World | None = None,
               near_source=None):
        """``step_env`` with an optional ``near_world`` (see ``control_steps``) and its
        ``near_source`` (see ``scan``) -> ((obs, state, reward, terminated, truncated, info), excursion m)."""
        sim, metrics, consulted, excursion, near_end, closest = self.control_steps(state, action, params, near_world)
        time = state.time + (metrics.length - state.metrics.length)
        nav_error = None
        if self.sensor_model:
            key, k_nav = jax.random.split(key)
            nav_error = self.filter_nav_error(state.nav_error, self.draw_nav_error(k_nav, params), params)
        # The closing scan against the near primitives too: all it can hit lies within the
        # LiDAR range of the end pose, which the broad phase's reach covers while the
        # vehicle stays within its margin (the same ranges; the full world's 56 primitives
        # cost most of a decision).
        scanned = sim if near_end is None else sim._replace(world=near_end)
        ranges = self.scan(key, scanned, params, state.env, time, None if near_end is None else near_source)
        memory = state.memory
        if memory is not None:
            position, heading = self._odometry(sim, nav_error)
            seen = ranges
            ranges = recall(memory, seen, position, heading, params.vehicle.lidar.fov,
                            params.vehicle.lidar.max_range, jnp)
            memory = self._remember(memory, seen, sim, nav_error, params)
        start_guidance, guidance = state.sim.autonomy.guidance, sim.autonomy.guidance
        reached = (guidance.leg - start_guidance.leg) + (guidance.done & ~start_guidance.done).astype(jnp.int32)
        collided, completed = metrics.collided, guidance.done
        pose = sim.vehicle.pose
        goal = objective_waypoint(state.path, guidance, jnp)
        # D_g: the distance to the objective when it became the objective.
        goal_distance = jnp.where(guidance.leg != start_guidance.leg, norm2(goal - pose[:2], jnp),
                                  state.goal_distance)
        reward = decision_reward(params, pose[:2], pose[2], goal, goal_distance, reached, collided, closest)
        terminated = collided | completed
        truncated = (time >= params.max_control_steps) & ~terminated
        metrics = metrics._replace(ret=metrics.ret + reward, waypoints=metrics.waypoints + reached,
                                   completed=completed)
        history = None if state.history is None else push_history(state.history, state.ranges, jnp)
        new_state = EnvState(sim=sim, path=state.path, env=state.env, ranges=ranges, history=history,
                             nav_error=nav_error, memory=memory, goal_distance=goal_distance, time=time, metrics=metrics)
        # agent_active: the action took effect (the agent was consulted at this decision's
        # tick), not merely that its waypoint was still held after the gate closed.
        info = {"agent_active": jnp.any(consulted), "waypoints_reached": reached, "collided": collided}
        return (self.observe(new_state, params), new_state, reward, terminated, truncated, info), excursion

    def step_env(self, key, state: EnvState, action, params: EnvParams | None = None):
        """One decision without auto-reset -> (obs, state, reward, terminated, truncated, info)."""
        params = self.default_params if params is None else params
        return self.decide(key, state, action, params)[0]

    def step(self, key, state: EnvState, action, params: EnvParams | None = None):
        """One decision with auto-reset (gymnax's ``step``). ``info['final_observation']``
        (also ``final_obs``) is the true last observation, ``info['episode']`` the finished
        episode's metrics (valid where done), ``info['terminated']`` / ``['truncated']``."""
        params = self.default_params if params is None else params
        k_step, k_reset = jax.random.split(key)
        obs, new_state, reward, terminated, truncated, info = self.step_env(k_step, state, action, params)
        done = terminated | truncated
        reset_obs, reset_state = self.reset(k_reset, params)
        info = dict(info, final_obs=obs, final_observation=obs, episode=new_state.metrics, done=done,
                    terminated=terminated, truncated=truncated)
        obs_out, state_out = auto_reset(done, reset_obs, reset_state, obs, new_state)
        return obs_out, state_out, reward, terminated, truncated, info


def _gymnax_spaces():
    """gymnax's spaces module, or None without gymnax (an optional extra)."""
    try:
        from gymnax.environments import spaces
    except ImportError:
        return None
    return spaces


class Discrete(NamedTuple):
    """gymnax's ``spaces.Discrete`` without gymnax: actions 0..n-1."""

    n: int
    shape: tuple = ()
    dtype: object = jnp.int32

    def sample(self, key):
        return jax.random.randint(key, self.shape, 0, self.n).astype(self.dtype)

    def contains(self, x):
        return jnp.logical_and(x >= 0, x < self.n)


class Box(NamedTuple):
    """gymnax's ``spaces.Box`` without gymnax: values in [low, high] of ``shape``."""

    low: float
    high: float
    shape: tuple
    dtype: object = jnp.float32

    def sample(self, key):
        return jax.random.uniform(key, self.shape, self.dtype, self.low, self.high)

    def contains(self, x):
        return jnp.all(jnp.logical_and(x >= self.low, x <= self.high))


def _flicker(key, world: World, probability, full_slots, source=None):
    """``world`` with each obstacle hidden from this scan with ``probability``: one draw per
    slot of the full world, whose (circle, segment) slot counts are ``full_slots`` where
    ``world`` holds only the ``source`` slots of it (the broad phase's near world)."""
    k_c, k_s = jax.random.split(key)
    if source is None:
        full_slots = (world.max_circles, world.max_segments)
    keep_c = jax.random.uniform(k_c, (full_slots[0],)) >= probability
    keep_s = jax.random.uniform(k_s, (full_slots[1],)) >= probability
    if source is not None:
        keep_c, keep_s = keep_c[source[0]], keep_s[source[1]]
    return world._replace(circle_valid=world.circle_valid & keep_c, seg_valid=world.seg_valid & keep_s)


def _blind_and_spurious(key, ranges, params: EnvParams, max_range):
    """A scan cut short (``short_sight_prob``) and with spurious echoes (``spurious_echo_prob``)."""
    k_short, k_sight, k_spur, k_where = jax.random.split(key, 4)
    sight = jax.random.uniform(k_sight, (), minval=0.2, maxval=1.0) * max_range
    short = jax.random.uniform(k_short, ()) < params.short_sight_prob
    ranges = jnp.where(short & (ranges > sight), max_range, ranges)
    spurious = jax.random.uniform(k_spur, ranges.shape) < params.spurious_echo_prob
    echo = jax.random.uniform(k_where, ranges.shape, minval=0.3, maxval=1.0) * max_range
    return jnp.where(spurious, jnp.minimum(ranges, echo), ranges).astype(ranges.dtype)


def _random_vector(k_mag, k_dir, max_norm):
    magnitude = jax.random.uniform(k_mag, (), minval=0.0, maxval=1.0) * max_norm
    direction = jax.random.uniform(k_dir, (), minval=-math.pi, maxval=math.pi)
    return magnitude * jnp.stack([jnp.cos(direction), jnp.sin(direction)])
