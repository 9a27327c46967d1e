"""A ``brax.envs.Env`` over ``NavEnv``, for brax's training wrappers and agents
(``pip install -e ".[brax]"``; imported only by whoever imports this module).

    from brax.envs.wrappers import training
    env = training.wrap(BraxNavEnv("agv"), episode_length=1200)   # vmap + episode + auto-reset
    state = jax.jit(env.reset)(jax.random.split(jax.random.PRNGKey(0), 256))  # raw keys, as brax's wrappers want
    state = jax.jit(env.step)(state, actions)                       # actions (256, 1) or (256,) int

One brax step = one agent decision (``NavEnv.step_env``: 5 control steps at 2 Hz), with
no auto-reset inside: brax's ``AutoResetWrapper`` does it. ``done`` = terminated or
truncated (float, as brax wants); ``info['truncation']`` marks the time limit so that
agents bootstrap through it.

Actions: brax's agents emit continuous vectors, so ``action_size`` = 1 and a value a in
[-1, 1] is the heading offset a x 80 degrees rounded to the nearest of the five actions
(+1 = hard left, 0 = straight, -1 = hard right, the same sign as ENU yaw). An integer
action is taken as the index 0..4 itself. Note that brax's ``AutoResetWrapper`` restarts
an env from its own first state (the same layout every episode); for fresh layouts per
episode use ``NavEnv.step`` / ``VecEnv.batch_step`` directly.
"""

from __future__ import annotations

import contextlib
import io

import jax
import jax.numpy as jnp

# brax's import prints "Failed to import warp" (an optional MuJoCo backend) to stdout,
# which would corrupt the JSON lines a user's script prints; it is not an error here.
with contextlib.redirect_stdout(io.StringIO()):
    from brax.envs.base import Env, State

from .env import NUM_ACTIONS, EnvParams, NavEnv


def continuous_to_index(action):
    """a in [-1, 1] (any shape (..., 1) or ()) -> action index 0..4 (int32): +1 -> 0 (+80 deg)."""
    a = jnp.clip(jnp.reshape(action, jnp.shape(action)[:-1]) if jnp.ndim(action) else action, -1.0, 1.0)
    return jnp.clip(jnp.round((1.0 - a) * (NUM_ACTIONS - 1) / 2.0), 0, NUM_ACTIONS - 1).astype(jnp.int32)


class BraxNavEnv(Env):
    """vehicle: preset name; params: ``EnvParams`` (default: the vehicle's); other keyword
    arguments go to ``NavEnv``."""

    def __init__(self, vehicle: str = "agv", params: EnvParams | None = None, **env_kwargs):
        self.nav = NavEnv(vehicle, **env_kwargs)
        self.params = self.nav.default_params() if params is None else params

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
        metrics = {"waypoints_reached": info["waypoints_reached"].astype(jnp.float32),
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
