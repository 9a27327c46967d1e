"""Batches of environments: the machinery that makes thousands of ``NavEnv``s fast.

``VecEnv`` steps a batch (leading axis N) of one vehicle:
- a broad phase (``jaxnav.broadphase``): each decision runs against the primitives near
  its vehicle; if any env of the batch had more near primitives than the slots, or
  moved beyond the margin, the whole batch is rerun against the full world (a
  batch-level ``lax.cond``), so results are bit-identical to vmapping ``step_env``;
- optimistic resets (as Craftax's OptimisticResetVecEnvWrapper): a few fresh layouts
  per decision handed to the envs that finished;
- the named-axis agreement that keeps those conds real branches under an enclosing
  ``vmap`` (the trainer's seeds).

``MixedEnv`` splits one batch between several vehicles (one agent learns them all).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .broadphase import near_world as broadphase_near_world
from .env import EnvParams, EnvState, NavEnv, auto_reset


def agree_all(flag, axis_names):
    """``flag`` () bool, True only if True at every index of the named vmap axes: an
    unbatched predicate, which keeps a ``lax.cond`` a real branch under those vmaps."""
    for name in axis_names:
        flag = jax.lax.pmin(flag.astype(jnp.int32), name) > 0
    return flag


class VecEnv:
    """A batch of ``env`` (one vehicle).

    broadphase_slots: (circles, segments) slots for the primitives near a vehicle, or
    None for the full world always; broadphase_margin: metres a vehicle may move in a
    decision for them to hold (default a quarter of the LiDAR range: 0.5 s is 0.1 m for
    the ground robot, ~1.5 m for the WAM-V in wind and current); broadphase_min_envs:
    the smallest batch that uses it (below it the second program is not worth its ~4 s
    compile: at 256 envs it already runs 1.5x faster than the full world).
    """

    def __init__(self, env: NavEnv, broadphase_slots=(4, 16), broadphase_margin: float | None = None,
                 broadphase_min_envs: int = 256):
        self.env = env
        if broadphase_slots is not None:
            slots = (min(int(broadphase_slots[0]), env.max_circles), min(int(broadphase_slots[1]), env.max_segments))
            broadphase_slots = None if slots == (env.max_circles, env.max_segments) else slots
        self.broadphase_slots = broadphase_slots
        self.broadphase_margin = float(0.25 * env.preset.params.lidar.max_range if broadphase_margin is None
                                       else broadphase_margin)
        self.broadphase_min_envs = int(broadphase_min_envs)

    @classmethod
    def make(cls, vehicle: str = "agv", broadphase_slots=(4, 16), broadphase_margin: float | None = None,
             broadphase_min_envs: int = 256, **env_kwargs) -> "VecEnv":
        """``VecEnv(NavEnv(vehicle, **env_kwargs), ...)``."""
        return cls(NavEnv(vehicle, **env_kwargs), broadphase_slots, broadphase_margin, broadphase_min_envs)

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def agent_period_steps(self) -> int:
        return self.env.agent_period_steps

    @property
    def default_params(self) -> EnvParams:
        return self.env.default_params

    def make_params(self, **overrides) -> EnvParams:
        return self.env.make_params(**overrides)

    def batch_reset(self, key, num_envs: int, params: EnvParams):
        """``num_envs`` fresh envs -> (obs (N, 4 + B), batched state)."""
        return jax.vmap(self.env.reset, (0, None))(jax.random.split(key, num_envs), params)

    def batch_step_env(self, keys, state: EnvState, action, params: EnvParams, axis_names=()):
        """``step_env`` over a batch (keys, state, action with leading axis N; params
        shared), bit-identical to vmapping it, through the broad phase.

        axis_names: names of enclosing ``vmap`` axes (e.g. the trainer's seeds). The
        cond's predicate is agreed over them; a predicate that differs along a vmapped
        axis would turn the cond into a select that runs both branches."""
        env = self.env
        full = lambda: jax.vmap(env.step_env, (0, 0, 0, None))(keys, state, action, params)
        if self.broadphase_slots is None or action.shape[0] < self.broadphase_min_envs:
            return full()
        fast, exact = jax.vmap(self._near_step, (0, 0, 0, None))(keys, state, action, params)
        return jax.lax.cond(agree_all(jnp.all(exact), axis_names), lambda: fast, full)

    def _near_step(self, key, state: EnvState, action, params: EnvParams):
        """One env's decision against the primitives near it -> (outputs, exact)."""
        dynamics = params.vehicle.dynamics
        # Everything the decision's collision checks and closing scan can touch lies
        # within max_range (or the footprint) + margin of the start while the vehicle
        # stays within the margin, which is checked on the way out.
        reach = (jnp.maximum(params.vehicle.lidar.max_range, dynamics.radius + dynamics.half_length)
                 + self.broadphase_margin)
        near, exact, source = broadphase_near_world(state.sim.world, state.sim.vehicle.pose[:2], reach,
                                                    self.env.agent_period_steps * params.dt, *self.broadphase_slots)
        out, excursion = self.env.decide(key, state, action, params, near_world=near, near_source=source)
        return out, exact & (excursion <= self.broadphase_margin)

    def batch_step(self, key, state: EnvState, action, params: EnvParams, num_resets: int | None = None,
                   axis_names=()):
        """``NavEnv.step`` over a batch with optimistic resets: only ``num_resets`` fresh
        layouts are drawn per decision (default N, i.e. exact) and handed to the envs
        that finished, in order; if more than ``num_resets`` finish at once the extra
        ones share the first fresh layout. A reset costs as much as a decision, so
        drawing N/16 saves most of it.

        key: one key; state, action (N,): batched; params: shared; axis_names: see
        ``batch_step_env``. Returns batched (obs, state, reward, terminated, truncated,
        info) as ``NavEnv.step``."""
        num_envs = action.shape[0]
        num_resets = num_envs if num_resets is None else max(1, min(int(num_resets), num_envs))
        k_step, k_reset = jax.random.split(key)
        obs, new_state, reward, terminated, truncated, info = self.batch_step_env(
            jax.random.split(k_step, num_envs), state, action, params, axis_names)
        done = terminated | truncated
        fresh = lambda: jax.vmap(self.env.reset, (0, None))(jax.random.split(k_reset, num_resets), params)
        # Drawn only if some env finished, and behind a cond boundary, which keeps the
        # fresh layouts in memory: otherwise XLA fuses their whole scan into the
        # gather below and recasts it for every gathered element (measured 16 ms of a
        # 29 ms decision at 4096 envs).
        unused = lambda: jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(fresh))
        reset_obs, reset_state = jax.lax.cond(~agree_all(~jnp.any(done), axis_names), fresh, unused)
        if num_resets < num_envs:
            finished = jnp.nonzero(done, size=num_resets, fill_value=num_envs)[0]
            which = jnp.zeros(num_envs, jnp.int32).at[finished].set(jnp.arange(num_resets), mode="drop")
            reset_obs, reset_state = jax.tree.map(lambda x: x[which], (reset_obs, reset_state))
        info = dict(info, final_obs=obs, final_observation=obs, episode=new_state.metrics, done=done,
                    terminated=terminated, truncated=truncated)
        obs_out, state_out = auto_reset(done, reset_obs, reset_state, obs, new_state)
        return obs_out, state_out, reward, terminated, truncated, info


class MixedEnv:
    """Several vehicles in one batch (domain randomisation over the vehicle itself): the
    batch of N envs is split evenly, env i of vehicle ``vehicles[i // (N / V)]``. The
    observation (Eq. 6, normalised by each vehicle's own LiDAR range) and the actions are
    the same for all, so one agent learns from all of them. State and params are tuples
    (one entry per vehicle); observations, rewards and ``info`` are concatenated in
    vehicle order. Keyword arguments go to each ``VecEnv.make``."""

    def __init__(self, vehicles, **env_kwargs):
        if len(vehicles) < 2:
            raise ValueError("MixedEnv needs at least two vehicles")
        self.envs = [VecEnv.make(v, **env_kwargs) for v in vehicles]
        self.vehicles = tuple(vehicles)
        self.agent_period_steps = self.envs[0].agent_period_steps

    @property
    def observation_size(self) -> int:
        return self.envs[0].observation_size

    @property
    def default_params(self):
        return tuple(env.default_params for env in self.envs)

    def make_params(self, **overrides):
        return tuple(env.make_params(**overrides) for env in self.envs)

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
