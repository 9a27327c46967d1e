"""The batched environment: the paper's MDP, gymnax-style, for thousands of envs under vmap.

One RL step = one agent decision. Between two decisions the environment runs
``agent_period_steps`` control steps (10 Hz) of the full stack (LiDAR -> Algorithm 1 ->
ILOS -> PID -> dynamics), checking collisions at every control step.

Observation: float32 (4 + num_beams,) in [0, 1], Eq. 6 (see ``autonomy``).
Action: int32 () in 0..4 = HLT, LT, S, RT, HRT (heading offsets +80 .. -80 degrees).
Reward per decision (Eq. 1-3): -100 on collision; else +50 per mission waypoint reached
    plus R_theta R_d with R_theta = 5 (1 - 2 |theta| / pi) (theta: bearing of the
    objective relative to heading) and R_d = 2 ** (D_c / D_g) (ROBOTIS DQN, the default)
    or the paper's printed 2 D_c / D_g (``distance_reward_exponent = 0``); D_c is the
    distance to the objective, D_g that distance when it became the objective.
Terminated: collision or mission completed. Truncated: ``max_control_steps`` reached
    (6,000 = the paper's episode limit). Auto-reset draws a fresh layout; ``info`` keeps
    the true final observation and the finished episode's metrics.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from . import generator as G
from . import lidar
from .autonomy import AutonomyParams, build_observation, objective_waypoint, observation_size
from ._xp import norm2, wrap_angle
from .ilos import ILOS, GuidanceParams, Path, pad_path
from .lidar import LidarParams
from .pid import FrontseatParams
from .presets import VehiclePreset, domain_of, get_preset
from .scenarios import Scenario, builtin_names, load_scenario, size_bucket
from .sim import Environment, SimState, initial_sim_state, sim_step
from .broadphase import near_world as broadphase_near_world
from .world import World, advance

NUM_ACTIONS = 5


@struct.dataclass
class EnvParams:
    """Tunable numbers (pytree leaves): vmap over a batch of these for domain randomisation."""

    dynamics: object  # DiffDriveParams | VesselParams of the vehicle
    lidar: LidarParams
    guidance: GuidanceParams
    frontseat: FrontseatParams
    autonomy: AutonomyParams
    generator: G.GeneratorParams
    reward_goal: float = 50.0
    reward_collision: float = -100.0
    heading_reward_scale: float = 5.0
    distance_reward_exponent: float = 1.0  # 1: 2 ** (Dc/Dg) (ROBOTIS); 0: 2 Dc/Dg (paper's print)
    max_wind: float = 0.0  # m/s, uniform magnitude and direction per episode
    max_current: float = 0.0  # m/s
    ask_always: float = 1.0  # 1: the agent commands at every decision; 0: only when the gate is open
    generator_prob: float = 0.75  # share of resets drawing a procedural layout (else a built-in)
    max_control_steps: int = 6000
    dt: float = 0.1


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
    env: Environment  # wind (2,), current (2,)
    ranges: jax.Array  # (B,) scan at the current pose (what the agent observes)
    goal_distance: jax.Array  # () D_g, m
    time: jax.Array  # () int32 control steps
    metrics: EpisodeMetrics


def _zero_metrics():
    z, zi = jnp.float32(0.0), jnp.int32(0)
    return EpisodeMetrics(z, zi, zi, jnp.bool_(False), jnp.bool_(False), z, z, zi, z, z)


class NavEnv:
    """Static configuration (Python values fixed at trace time) + pure reset/step.

    vehicle: preset name ('agv', 'wamv', 'otter', 'bream'); num_beams: agent beams;
    agent_period_steps: control steps per decision (5 = 2 Hz at 10 Hz control);
    num_legs, slots_per_leg: procedural layout size; builtins: names of built-in
    scenarios mixed into resets (default: every built-in of the vehicle's domain);
    broadphase_slots: (circles, segments) slots of ``batch_step``'s broad phase, or
    None; broadphase_margin: metres a vehicle may move in a decision for it to hold;
    broadphase_min_envs: smallest batch that uses it.
    """

    def __init__(self, vehicle: str = "agv", num_beams: int = lidar.DEFAULT_NUM_BEAMS, agent_period_steps: int = 5,
                 num_legs: int = 4, slots_per_leg: int = 2, law: str = ILOS, builtins=None, max_circles: int = 16,
                 max_segments: int = 40, max_waypoints: int = 10, broadphase_slots=(4, 16),
                 broadphase_margin: float | None = None, broadphase_min_envs: int = 256):
        self.preset: VehiclePreset = get_preset(vehicle)
        self.kind = self.preset.kind
        self.num_beams = int(num_beams)
        self.agent_period_steps = int(agent_period_steps)
        self.num_legs, self.slots_per_leg = int(num_legs), int(slots_per_leg)
        self.law = law
        need_c, need_s = G.capacity(num_legs, slots_per_leg)
        self.max_circles = max(max_circles, need_c)
        self.max_segments = max(max_segments, need_s)
        self.max_waypoints = max(max_waypoints, num_legs + 1)
        # Broad phase of ``batch_step``: (circle, segment) slots for the primitives near
        # a vehicle, None for the full world always. The margin bounds how far a
        # vehicle may move in one decision (0.5 s: the ground robot 0.1 m, the WAM-V
        # ~1.5 m in wind and current); default a quarter of the LiDAR range.
        if broadphase_slots is not None:
            slots = (min(int(broadphase_slots[0]), self.max_circles), min(int(broadphase_slots[1]), self.max_segments))
            broadphase_slots = None if slots == (self.max_circles, self.max_segments) else slots
        self.broadphase_slots = broadphase_slots
        self.broadphase_margin = float(0.25 * self.preset.lidar.max_range if broadphase_margin is None
                                       else broadphase_margin)
        # Below this batch size the second (near-world) program is not worth its compile
        # time (~4 s): at 256 envs it already runs 1.5x faster than the full world.
        self.broadphase_min_envs = int(broadphase_min_envs)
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
        return observation_size(self.num_beams)

    def default_params(self, **overrides) -> EnvParams:
        p = self.preset
        gen = G.GeneratorParams() if self.kind == "diff_drive" else G.GeneratorParams.for_vessel()
        vessel = self.kind != "diff_drive"
        base = dict(dynamics=p.dynamics, lidar=p.lidar, guidance=p.guidance, frontseat=p.frontseat,
                    autonomy=p.autonomy, generator=gen, max_wind=6.0 if vessel else 0.0,
                    max_current=0.3 if vessel else 0.0)
        base.update(overrides)
        return jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if isinstance(x, float) else x, EnvParams(**base))

    def _stack_scenarios(self, scenarios):
        items = [self.scenario_arrays(s) for s in scenarios]
        return jax.tree.map(lambda *xs: jnp.stack(xs), *items)

    def scenario_arrays(self, scenario: Scenario):
        """(world, path, env, start position, start heading) of a scenario, padded to this env's sizes."""
        from .sim import scenario_inputs

        world, path, env, pos, heading = scenario_inputs(scenario, self.max_circles, self.max_segments,
                                                         self.max_waypoints)
        return jax.tree.map(jnp.asarray, (world, path, env, pos, heading))

    def random_layout(self, key, params: EnvParams):
        """-> (world, path, env, start position, start heading) of one fresh layout: a
        procedural one with probability ``generator_prob``, else a built-in; random wind
        and current up to ``max_wind`` and ``max_current`` on top of its own."""
        k_gen, k_pick, k_which, k_wind, k_wdir, k_cur, k_cdir = jax.random.split(key, 7)
        lay = G.generate(k_gen, params.generator, self.num_legs, self.slots_per_leg, self.max_circles,
                         self.max_segments)
        closed = jnp.concatenate([lay.waypoints, lay.waypoints[:1]])
        gen = (lay.world, pad_path(closed, self.max_waypoints, jnp),
               Environment(wind=jnp.zeros(2), current=jnp.zeros(2)), lay.start_position, lay.start_heading)
        if self._builtin_bank is not None:
            index = jax.random.randint(k_which, (), 0, len(self.builtin_scenarios))
            fixed = jax.tree.map(lambda x: x[index], self._builtin_bank)
            use_gen = jax.random.uniform(k_pick) < params.generator_prob
            gen = jax.tree.map(lambda a, b: jnp.where(use_gen, a, b), gen, fixed)
        world, path, env, pos, heading = gen
        # Random wind and current on top of the scenario's own.
        wind = env.wind + _random_vector(k_wind, k_wdir, params.max_wind)
        current = env.current + _random_vector(k_cur, k_cdir, params.max_current)
        return world, path, Environment(wind=wind, current=current), pos, heading

    # ---------------------------------------------------------------- reset / step

    def reset(self, key, params: EnvParams):
        """-> (obs (4 + B,), state) of a fresh random layout."""
        k_layout, k_scan = jax.random.split(key)
        layout = self.random_layout(k_layout, params)
        return self.reset_to(k_scan, params, *layout)

    def reset_to(self, key, params: EnvParams, world: World, path: Path, env: Environment, position, heading):
        """Reset onto a given layout (evaluation on a scenario: ``scenario_arrays``)."""
        sim = initial_sim_state(self.preset, world, position, heading, jnp)
        ranges = self._scan(key, sim, params)
        goal = objective_waypoint(path, sim.autonomy.guidance, jnp)
        state = EnvState(sim=sim, path=path, env=env, ranges=ranges,
                         goal_distance=norm2(goal - sim.vehicle.pose[:2], jnp), time=jnp.int32(0),
                         metrics=_zero_metrics())
        return self._observe(state, params), state

    def _scan(self, key, sim: SimState, params: EnvParams):
        clean = lidar.scan(sim.world, sim.vehicle.pose[:2], sim.vehicle.pose[2], params.lidar, self.num_beams)
        # Noise off (the default): no random draws (threefry for every beam was ~9 % of a
        # decision). Bit-identical either way: zero noise adds exactly 0.
        sensor_effects = (params.lidar.noise_std > 0) | (params.lidar.dropout_prob > 0)
        noisy = jax.lax.cond(sensor_effects, lambda: lidar.apply_sensor_effects(key, clean, params.lidar),
                             lambda: clean)
        # The agent sees NaN (no echo) as max range, exactly as the onboard resampler does.
        return jnp.where(jnp.isnan(noisy), params.lidar.max_range, noisy)

    def _observe(self, state: EnvState, params: EnvParams):
        pose = state.sim.vehicle.pose
        goal = objective_waypoint(state.path, state.sim.autonomy.guidance, jnp)
        return build_observation(params.autonomy, state.ranges, pose[:2], pose[2], goal, jnp).astype(jnp.float32)

    def step_env(self, key, state: EnvState, action, params: EnvParams):
        """One decision without auto-reset -> (obs, state, reward, terminated, truncated, info)."""
        return self._step_env(key, state, action, params, broadphase=False)[0]

    def batch_step_env(self, keys, state: EnvState, action, params: EnvParams, axis_names=()):
        """``step_env`` over a batch (leading axis N; keys (N,)), bit-identical to vmapping
        it, through the broad phase (``jaxnav.broadphase``): the decision runs against the
        primitives near each vehicle, and if any env of the batch had more near
        primitives than ``broadphase_slots`` or left the margin, the whole batch is
        rerun against the full world (a batch-level ``lax.cond``, so only one runs).

        axis_names: names of enclosing ``vmap`` axes (e.g. the trainer's seeds). The
        cond's predicate is agreed over them; a predicate that differs along a vmapped
        axis would turn the cond into a select that runs both branches."""
        full = lambda: jax.vmap(self.step_env, (0, 0, 0, None))(keys, state, action, params)
        if self.broadphase_slots is None or action.shape[0] < self.broadphase_min_envs:
            return full()
        fast, exact = jax.vmap(lambda k, s, a, p: self._step_env(k, s, a, p, broadphase=True), (0, 0, 0, None))(
            keys, state, action, params)
        return jax.lax.cond(_agree_all(jnp.all(exact), axis_names), lambda: fast, full)

    def _step_env(self, key, state: EnvState, action, params: EnvParams, broadphase: bool):
        autonomy = params.autonomy
        # "Ask always": the gate is held open so the agent commands at every decision.
        autonomy = autonomy._replace(safety_threshold=jnp.where(params.ask_always > 0.5, jnp.inf,
                                                                autonomy.safety_threshold))
        start_leg = state.sim.autonomy.guidance.leg
        start = state.sim.vehicle.pose[:2]
        full_world = state.sim.world
        sim0, exact = state.sim, jnp.bool_(True)
        if broadphase:
            # Everything the decision's collision checks and closing scan can touch lies
            # within max_range (or the footprint) + margin of the start while the vehicle
            # stays within the margin, which is checked below.
            reach = (jnp.maximum(params.lidar.max_range, params.dynamics.radius + params.dynamics.half_length)
                     + self.broadphase_margin)
            near, exact = broadphase_near_world(full_world, start, reach, self.agent_period_steps * params.dt,
                                                *self.broadphase_slots)
            sim0 = state.sim._replace(world=near)

        # Algorithm 1 reads the scan only at the agent tick (the first control step of a
        # decision: the gate decides whether the agent's waypoint is taken; between ticks
        # the waypoint is held whatever the scan says), so one scan per decision, cast
        # after its last control step for the next observation and tick, is exact: it
        # saves 4 of every 5 ray casts, most of the simulator's time. Collisions are
        # still checked at every control step (``sim_step``'s clearance).
        def substep(carry, i):
            sim, world, stopped, m, excursion = carry
            tick = i == 0
            new_sim, info = sim_step(self.preset, sim, state.path, state.env, action, tick, params.dt,
                                     self.num_beams, self.law, ranges=state.ranges, dynamics=params.dynamics,
                                     lidar_params=params.lidar, guidance=params.guidance,
                                     frontseat=params.frontseat, autonomy=autonomy)
            live = ~stopped
            new_sim = jax.tree.map(lambda a, b: jnp.where(live, b, a), sim, new_sim)
            if broadphase:
                # The full world's circles move exactly as the near copies do.
                world = jax.tree.map(lambda a, b: jnp.where(live, b, a), world, advance(world, params.dt))
                excursion = jnp.maximum(excursion, norm2(new_sim.vehicle.pose[:2] - start, jnp))
            xte = info["xte"]
            m = m._replace(
                length=m.length + live.astype(jnp.int32),
                xte_sum=m.xte_sum + jnp.where(live, xte, 0.0),
                xte_active_sum=m.xte_active_sum + jnp.where(live & info["active"], xte, 0.0),
                active_steps=m.active_steps + (live & info["active"]).astype(jnp.int32),
                xte_max=jnp.where(live, jnp.maximum(m.xte_max, xte), m.xte_max),
                collided=m.collided | (live & info["collided"]),
                distance=m.distance + jnp.where(live, norm2(new_sim.vehicle.pose[:2] - sim.vehicle.pose[:2], jnp),
                                                0.0),
            )
            finished = new_sim.autonomy.guidance.done | m.collided | (state.time + i + 1 >= params.max_control_steps)
            return (new_sim, world, stopped | finished, m, excursion), info["consulted"] & live

        init = (sim0, full_world if broadphase else None, jnp.bool_(False), state.metrics, jnp.float32(0.0))
        (sim, world, _, metrics, excursion), consulted = jax.lax.scan(substep, init,
                                                                   jnp.arange(self.agent_period_steps))
        ranges = self._scan(key, sim, params)
        if broadphase:
            sim = sim._replace(world=world)
            exact = exact & (excursion <= self.broadphase_margin)
        steps_taken = metrics.length - state.metrics.length
        time = state.time + steps_taken
        guidance = sim.autonomy.guidance
        reached = (guidance.leg - start_leg) + (guidance.done & ~state.sim.autonomy.guidance.done).astype(jnp.int32)
        collided = metrics.collided
        completed = guidance.done

        pose = sim.vehicle.pose
        goal = objective_waypoint(state.path, guidance, jnp)
        to_goal = goal - pose[:2]
        distance = norm2(to_goal, jnp)
        goal_distance = jnp.where(guidance.leg != start_leg, distance, state.goal_distance)
        theta = wrap_angle(jnp.arctan2(to_goal[1], to_goal[0]) - pose[2], jnp)
        heading_reward = params.heading_reward_scale * (1.0 - 2.0 * jnp.abs(theta) / math.pi)
        ratio = distance / jnp.maximum(goal_distance, 1e-3)
        distance_reward = jnp.where(params.distance_reward_exponent > 0.5, 2.0 ** ratio, 2.0 * ratio)
        reward = jnp.where(collided, params.reward_collision,
                           params.reward_goal * reached + heading_reward * distance_reward).astype(jnp.float32)

        terminated = collided | completed
        truncated = (time >= params.max_control_steps) & ~terminated
        metrics = metrics._replace(ret=metrics.ret + reward, waypoints=metrics.waypoints + reached,
                                   completed=completed)
        new_state = EnvState(sim=sim, path=state.path, env=state.env, ranges=ranges, goal_distance=goal_distance,
                             time=time, metrics=metrics)
        obs = self._observe(new_state, params)
        # agent_active: the action took effect (the agent was consulted at this decision's
        # tick), not merely that its waypoint was still held after the gate closed.
        info = {"agent_active": jnp.any(consulted), "waypoints_reached": reached, "collided": collided}
        return (obs, new_state, reward, terminated, truncated, info), exact

    def step(self, key, state: EnvState, action, params: EnvParams):
        """One decision with auto-reset. ``info['final_obs']`` is the true last observation
        and ``info['episode']`` the finished episode's metrics (valid where done)."""
        k_step, k_reset = jax.random.split(key)
        obs, new_state, reward, terminated, truncated, info = self.step_env(k_step, state, action, params)
        done = terminated | truncated
        reset_obs, reset_state = self.reset(k_reset, params)
        info = dict(info, final_obs=obs, episode=new_state.metrics, done=done)
        state_out = jax.tree.map(lambda a, b: jnp.where(done, a, b), reset_state, new_state)
        obs_out = jnp.where(done, reset_obs, obs)
        return obs_out, state_out, reward, terminated, truncated, info

    def batch_reset(self, key, num_envs: int, params: EnvParams):
        """``num_envs`` fresh envs -> (obs (N, 4 + B), batched state)."""
        return jax.vmap(self.reset, (0, None))(jax.random.split(key, num_envs), params)

    def batch_step(self, key, state: EnvState, action, params: EnvParams, num_resets: int | None = None,
                   axis_names=()):
        """``step`` over a batch (leading axis N) with optimistic resets (as Craftax's
        OptimisticResetVecEnvWrapper): only ``num_resets`` fresh layouts are drawn per
        decision (default N, i.e. exact) and handed to the envs that finished, in order;
        if more than ``num_resets`` finish at once the extra ones share the first fresh
        layout. The reset costs as much as a decision, so drawing N/16 saves most of it.

        key: one key; state, action (N,): batched; params: shared; axis_names: see
        ``batch_step_env``. Returns batched (obs, state, reward, terminated, truncated,
        info) as ``step``."""
        num_envs = action.shape[0]
        num_resets = num_envs if num_resets is None else max(1, min(int(num_resets), num_envs))
        k_step, k_reset = jax.random.split(key)
        obs, new_state, reward, terminated, truncated, info = self.batch_step_env(
            jax.random.split(k_step, num_envs), state, action, params, axis_names)
        done = terminated | truncated
        fresh = lambda: jax.vmap(self.reset, (0, None))(jax.random.split(k_reset, num_resets), params)
        # Drawn only if some env finished, and behind a cond boundary, which keeps the
        # fresh layouts in memory: otherwise XLA fuses their whole scan into the
        # gather below and recasts it for every gathered element (measured 16 ms of a
        # 29 ms decision at 4096 envs).
        unused = lambda: jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(fresh))
        reset_obs, reset_state = jax.lax.cond(~_agree_all(~jnp.any(done), axis_names), fresh, unused)
        if num_resets < num_envs:
            finished = jnp.nonzero(done, size=num_resets, fill_value=num_envs)[0]
            which = jnp.zeros(num_envs, jnp.int32).at[finished].set(jnp.arange(num_resets), mode="drop")
            reset_obs, reset_state = jax.tree.map(lambda x: x[which], (reset_obs, reset_state))
        info = dict(info, final_obs=obs, episode=new_state.metrics, done=done)
        pick = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
        state_out = jax.tree.map(pick, reset_state, new_state)
        return pick(reset_obs, obs), state_out, reward, terminated, truncated, info


class MixedEnv:
    """Several vehicles in one batch (domain randomisation over the vehicle itself): the
    batch of N envs is split evenly, env i of vehicle ``vehicles[i // (N / V)]``. The
    observation (Eq. 6, normalised by each vehicle's own LiDAR range) and the actions are
    the same for all, so one agent learns from all of them. State and params are tuples
    (one entry per vehicle); observations, rewards and ``info`` are concatenated in
    vehicle order. Keyword arguments go to each ``NavEnv``."""

    def __init__(self, vehicles, **env_kwargs):
        if len(vehicles) < 2:
            raise ValueError("MixedEnv needs at least two vehicles")
        self.envs = [NavEnv(v, **env_kwargs) for v in vehicles]
        self.vehicles = tuple(vehicles)
        self.agent_period_steps = self.envs[0].agent_period_steps

    @property
    def observation_size(self) -> int:
        return self.envs[0].observation_size

    def default_params(self, **overrides):
        return tuple(env.default_params(**overrides) for env in self.envs)

    def _split(self, num_envs: int) -> int:
        if num_envs % len(self.envs):
            raise ValueError(f"num_envs={num_envs} must be divisible by the {len(self.envs)} vehicles")
        return num_envs // len(self.envs)

    def batch_reset(self, key, num_envs: int, params):
        share = self._split(num_envs)
        parts = [env.batch_reset(k, share, p) for env, k, p in zip(self.envs, jax.random.split(key, len(self.envs)),
                                                                    params)]
        return jnp.concatenate([o for o, _ in parts]), tuple(s for _, s in parts)

    def batch_step(self, key, state, action, params, num_resets: int | None = None, axis_names=()):
        share = self._split(action.shape[0])
        resets = None if num_resets is None else max(1, -(-num_resets // len(self.envs)))
        outs = [env.batch_step(k, s, action[i * share:(i + 1) * share], p, resets, axis_names)
                for i, (env, k, s, p) in enumerate(zip(self.envs, jax.random.split(key, len(self.envs)), state,
                                                       params))]
        cat = lambda *xs: jnp.concatenate(xs)
        obs, reward, terminated, truncated, info = (jax.tree.map(cat, *[o[i] for o in outs]) for i in (0, 2, 3, 4, 5))
        return obs, tuple(o[1] for o in outs), reward, terminated, truncated, info


def _agree_all(flag, axis_names):
    """``flag`` () bool, True only if True at every index of the named vmap axes: an
    unbatched predicate, which keeps a ``lax.cond`` a real branch under those vmaps."""
    for name in axis_names:
        flag = jax.lax.pmin(flag.astype(jnp.int32), name) > 0
    return flag


def _random_vector(k_mag, k_dir, max_norm):
    magnitude = jax.random.uniform(k_mag, (), minval=0.0, maxval=1.0) * max_norm
    direction = jax.random.uniform(k_dir, (), minval=-math.pi, maxval=math.pi)
    return magnitude * jnp.stack([jnp.cos(direction), jnp.sin(direction)])

