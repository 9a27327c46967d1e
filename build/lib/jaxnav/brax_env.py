"""A ``brax.envs.Env`` over ``NavEnv``, for brax's training wrappers and agents
(``pip install -e ".[brax]"``; imported only by whoever imports this module).

    env = wrap_for_training(BraxNavEnv("agv"))     # vmap + episode limit + fresh-layout auto-reset
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 256))  # raw keys, as brax's wrappers want
    state = jax.jit(env.step)(state, actions)       # actions (256, 1) or (256,) int
    # brax's agents: ppo.train(environment=BraxNavEnv("agv"), wrap_env_fn=wrap_for_training, ...)

One brax step = one agent decision (``NavEnv.step_env``: 5 control steps at 2 Hz), with
no auto-reset inside. Standalone, ``done`` = terminated or truncated (float, as brax
wants) and ``info['truncation']`` marks the env's own time limit. Under
``wrap_for_training`` the time limit is brax's ``EpisodeWrapper``'s (by default the env's
own, in decisions) and the env reports terminations only, so the limit reaches brax's
agents as a truncation (they bootstrap through it); brax's own ``training.wrap`` would
turn the env's limit into a termination, since its EpisodeWrapper rewrites ``truncation``.

Actions: brax's agents emit continuous vectors, so ``action_size`` = 1 and a value a in
[-1, 1] is the heading offset a x 80 degrees rounded to the nearest of the five actions
(+1 = hard left, 0 = straight, -1 = hard right, the same sign as ENU yaw). An integer
action is taken as the index 0..4 itself. brax's ``AutoResetWrapper`` restarts an env
from its own first state (the same layout every episode); ``FreshResetWrapper`` (in
``wrap_for_training``) draws a fresh layout for every new episode.
"""

from __future__ import annotations

import contextlib
import copy
import io

import jax
import jax.numpy as jnp

# brax's import prints "Failed to import warp" (an optional MuJoCo backend) to stdout,
# which would corrupt the JSON lines a user's script prints; it is not an error here.
with contextlib.redirect_stdout(io.StringIO()):
    from brax.envs.base import Env, State, Wrapper
    from brax.envs.wrappers import training

from .env import NUM_ACTIONS, EnvParams, NavEnv


def continuous_to_index(action):
    """a in [-1, 1] (any shape (..., 1) or ()) -> action index 0..4 (int32): +1 -> 0 (+80 deg)."""
    a = jnp.clip(jnp.reshape(action, jnp.shape(action)[:-1]) if jnp.ndim(action) else action, -1.0, 1.0)
    return jnp.clip(jnp.round((1.0 - a) * (NUM_ACTIONS - 1) / 2.0), 0, NUM_ACTIONS - 1).astype(jnp.int32)


class BraxNavEnv(Env):
    """vehicle: preset name; params: ``EnvParams`` (default: the vehicle's); other keyword
    arguments go to ``NavEnv``."""

    def __init__(self, vehicle: str = "agv", params: EnvParams | None = None, own_time_limit: bool = True,
                 **env_kwargs):
        """own_time_limit False: never end an episode on the env's time limit (a wrapper's
        episode limit does it); ``decision_limit`` keeps the value it had."""
        self.nav = NavEnv(vehicle, **env_kwargs)
        self.params = self.nav.default_params if params is None else params
        self.own_time_limit = bool(own_time_limit)
        self.decision_limit = -(-int(self.params.max_control_steps) // self.nav.agent_period_steps)
        if not own_time_limit:
            self.params = _without_time_limit(self.params)

    def reset(self, rng: jax.Array) -> State:
        k_reset, k_next = jax.random.split(rng)
        obs, env_state = self.nav.reset(k_reset, self.params)
        zero = jnp.float32(0.0)
        metrics = {"waypoints_reached": zero, "collided": zero, "agent_active": zero}
        return State(pipeline_state=env_state, obs=obs, reward=zero, done=zero, metrics=metrics,
                     info={"rng": k_next, "truncation": zero})

    def step(self, state: State, action: jax.Array) -> State:
        if jnp.issubdtype(jnp.asarray(action).dtype, jnp.integer):
            index = jnp.reshape(action, ()).astype(jnp.int32)
        else:
            index = continuous_to_index(action)
        k_step, k_next = jax.random.split(state.info["rng"])
        obs, env_state, reward, terminated, truncated, info = self.nav.step_env(k_step, state.pipeline_state, index,
                                                                                self.params)
        # Wrappers add metrics of their own (brax's EvalWrapper: "reward"); keep them.
        metrics = {**state.metrics, "waypoints_reached": info["waypoints_reached"].astype(jnp.float32),
                   "collided": info["collided"].astype(jnp.float32),
                   "agent_active": info["agent_active"].astype(jnp.float32)}
        done = (terminated | truncated).astype(jnp.float32)
        return state.replace(pipeline_state=env_state, obs=obs, reward=reward, done=done, metrics=metrics,
                             info={**state.info, "rng": k_next, "truncation": truncated.astype(jnp.float32)})

    @property
    def observation_size(self) -> int:
        return self.nav.observation_size

    @property
    def action_size(self) -> int:
        return 1

    @property
    def backend(self) -> str:
        return "jaxnav"


def _without_time_limit(params: EnvParams) -> EnvParams:
    """``params`` whose time limit is never reached (a wrapper's episode limit ends episodes)."""
    return params.replace(max_control_steps=jnp.int32(2 ** 30))


class FreshResetWrapper(Wrapper):
    """brax's ``AutoResetWrapper`` with a fresh layout per episode: an env that is done
    restarts from ``reset`` with a new key (from its own key chain), not from its first
    state. Wraps a vmapped env (``VmapWrapper``). ``info["time_out"]`` repeats the
    episode limit's ``truncation``, as brax's PPO reads it with ``bootstrap_on_timeout``."""

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        return state.replace(info={**state.info, "time_out": jnp.zeros_like(state.done)})

    def step(self, state: State, action: jax.Array) -> State:
        if "steps" in state.info:
            state.info.update(steps=jnp.where(state.done, jnp.zeros_like(state.info["steps"]), state.info["steps"]))
        state = self.env.step(state.replace(done=jnp.zeros_like(state.done)), action)
        keys = jax.vmap(lambda k: jax.random.split(k))(state.info["rng"])
        fresh = self.env.reset(keys[:, 0])

        def where_done(new, old):
            done = jnp.reshape(state.done, (-1,) + (1,) * (old.ndim - 1)) > 0
            return jnp.where(done, new, old)

        pipeline_state = jax.tree.map(where_done, fresh.pipeline_state, state.pipeline_state)
        obs = where_done(fresh.obs, state.obs)
        info = dict(state.info, rng=where_done(fresh.info["rng"], keys[:, 1]), time_out=state.info["truncation"])
        return state.replace(pipeline_state=pipeline_state, obs=obs, info=info)


def wrap_for_training(env: BraxNavEnv, episode_length: int | None = None, action_repeat: int = 1,
                      randomization_fn=None) -> Wrapper:
    """brax's ``wrap_env_fn``: vmap, an episode limit (default: the env's own, in
    decisions) that brax's agents see as a truncation, and fresh layouts at every reset.
    ``randomization_fn`` is not supported (jaxnav randomises through ``EnvParams``)."""
    if randomization_fn is not None:
        raise ValueError("randomization_fn is not supported: vmap over EnvParams instead")
    limit = env.decision_limit if episode_length is None else int(episode_length)
    inner = copy.copy(env)  # the same env without its own time limit (the wrapper's is the one)
    inner.own_time_limit = False
    inner.params = _without_time_limit(env.params)
    return FreshResetWrapper(training.VmapWrapper(training.EpisodeWrapper(inner, limit, action_repeat)))
