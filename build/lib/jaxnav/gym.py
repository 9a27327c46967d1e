"""Gymnasium adapters (``pip install -e ".[gym]"``): one environment for SB3 / CleanRL users,
and a native vector env over the jitted batch step.

    import gymnasium, jaxnav.gym                        # importing registers the ids
    env = gymnasium.make("jaxnav/Nav-v0", vehicle="wamv", render_mode="rgb_array")
    envs = gymnasium.make_vec("jaxnav/Nav-v0", num_envs=256, vehicle="agv")

Seeding follows Gymnasium: ``reset(seed=s)`` reproduces; without a seed the first reset
draws one from the operating system's entropy (copies differ), later ones continue the
env's own generator. The JAX keys come from ``self.np_random``.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .env import NUM_ACTIONS, NavEnv
from .scenarios import load_scenario, size_bucket

ENV_ID = "jaxnav/Nav-v0"


def _nav_env(vehicle: str, scenario, env_kwargs: dict):
    """(NavEnv, the scenario's padded arrays or None)."""
    if scenario is not None:
        scenario = load_scenario(scenario)
        # Padded to the scenario's size bucket unless asked otherwise.
        for name, size in zip(("max_circles", "max_segments", "max_waypoints"), size_bucket(scenario)):
            env_kwargs.setdefault(name, size)
    env = NavEnv(vehicle, **env_kwargs)
    return env, (env.scenario_arrays(scenario) if scenario is not None else None)


def _action_index(action) -> int:
    """An integer-like action of any NumPy shape holding one value -> 0..4; ValueError otherwise."""
    value = np.asarray(action)
    if value.size != 1 or not (np.issubdtype(value.dtype, np.integer)
                               or (np.issubdtype(value.dtype, np.floating) and float(value.reshape(())).is_integer())):
        raise ValueError(f"action must be an integer in 0..{NUM_ACTIONS - 1}, got {action!r}")
    index = int(value.reshape(()))
    if not 0 <= index < NUM_ACTIONS:
        raise ValueError(f"action must be an integer in 0..{NUM_ACTIONS - 1}, got {action!r}")
    return index


def _jax_key(np_random: np.random.Generator):
    return jax.random.key(int(np_random.integers(0, 2 ** 63 - 1)))


class JaxNavGymEnv(gymnasium.Env):
    """Observation Box(0, 1, (4 + beams,), float32) (Eq. 6); action Discrete(5) (Eq. 7).
    ``render_mode="rgb_array"``: a top view (obstacles, mission, vehicle) as (H, W, 3) uint8."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, vehicle: str = "agv", scenario=None, params=None, render_mode: str | None = None,
                 **env_kwargs):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.env, self._scenario_arrays = _nav_env(vehicle, scenario, env_kwargs)
        self.params = params if params is not None else self.env.default_params
        self.observation_space = spaces.Box(0.0, 1.0, (self.env.observation_size,), np.float32)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._reset = jax.jit(self.env.reset)
        self._reset_to = jax.jit(self.env.reset_to)
        self._step = jax.jit(self.env.step_env)
        self._key = None
        self._state = None

    def _next_key(self):
        self._key, sub = jax.random.split(self._key)
        return sub

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None or self._key is None:
            self._key = _jax_key(self.np_random)
        if self._scenario_arrays is None:
            obs, self._state = self._reset(self._next_key(), self.params)
        else:
            obs, self._state = self._reset_to(self._next_key(), self.params, *self._scenario_arrays)
        return np.asarray(obs, np.float32), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        index = _action_index(action)
        obs, self._state, reward, terminated, truncated, info = self._step(
            self._next_key(), self._state, np.int32(index), self.params)
        m = self._state.metrics
        info = {"agent_active": bool(info["agent_active"]), "waypoints_reached": int(m.waypoints),
                "collided": bool(m.collided)}
        return np.asarray(obs, np.float32), float(reward), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        return top_view(jax.device_get(self._state))


def top_view(state, size: int = 400) -> np.ndarray:
    """One env's state -> (size, size, 3) uint8: obstacles red, mission green, vehicle blue
    (matplotlib, an optional extra)."""
    import matplotlib  # an optional extra, only for rendering

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    world, pose = state.sim.world, np.asarray(state.sim.vehicle.pose)
    points = np.asarray(state.path.points)[: int(state.path.count)]
    fig = plt.figure(figsize=(4, 4), dpi=size / 4)
    ax = fig.add_axes((0, 0, 1, 1))
    for c, r, ok in zip(np.asarray(world.circle_center), np.asarray(world.circle_radius),
                        np.asarray(world.circle_valid)):
        if ok:
            ax.add_patch(plt.Circle(c, r, color="red", alpha=0.7))
    for a, b, ok in zip(np.asarray(world.seg_start), np.asarray(world.seg_end), np.asarray(world.seg_valid)):
        if ok:
            ax.plot([a[0], b[0]], [a[1], b[1]], color="red", lw=1.5)
    ax.plot(points[:, 0], points[:, 1], "s--", color="green", ms=4, lw=0.8)
    ax.plot(pose[0], pose[1], "o", color="tab:blue", ms=6)
    ax.arrow(pose[0], pose[1], np.cos(pose[2]), np.sin(pose[2]), color="tab:blue", width=0.05)
    span = np.concatenate([points, pose[None, :2]])
    lo, hi = span.min(0) - 3.0, span.max(0) + 3.0
    half = float(max(hi - lo)) / 2
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


class JaxNavVectorEnv(VectorEnv):
    """``num_envs`` envs stepped by one jitted, vmapped ``NavEnv.step`` (auto-reset in the
    same step: ``info["final_obs"]`` holds the true last observation where an episode
    ended, as Gymnasium's SAME_STEP autoreset mode says)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, vehicle: str = "agv", scenario=None, params=None, **env_kwargs):
        if scenario is not None:
            raise ValueError("the vector env draws its own layouts; pass builtins=[...] to choose fixed ones")
        self.num_envs = int(num_envs)
        self.env, _ = _nav_env(vehicle, None, env_kwargs)
        self.params = params if params is not None else self.env.default_params
        self.single_observation_space = spaces.Box(0.0, 1.0, (self.env.observation_size,), np.float32)
        self.single_action_space = spaces.Discrete(NUM_ACTIONS)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._reset = jax.jit(lambda key, params: jax.vmap(self.env.reset, (0, None))(
            jax.random.split(key, self.num_envs), params))

        def step(key, state, actions, params):
            obs, state, reward, terminated, truncated, info = jax.vmap(self.env.step, (0, 0, 0, None))(
                jax.random.split(key, self.num_envs), state, actions, params)
            return obs, state, reward, terminated, truncated, info["final_obs"], info["collided"]

        self._step = jax.jit(step)
        self._key = None
        self._state = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None or self._key is None:
            self._key = _jax_key(self.np_random)
        self._key, key = jax.random.split(self._key)
        obs, self._state = self._reset(key, self.params)
        return np.asarray(obs, np.float32), {}

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer) \
                or actions.min() < 0 or actions.max() >= NUM_ACTIONS:
            raise ValueError(f"actions must be ({self.num_envs},) integers in 0..{NUM_ACTIONS - 1}")
        self._key, key = jax.random.split(self._key)
        obs, self._state, reward, terminated, truncated, final_obs, collided = self._step(
            key, self._state, jnp.asarray(actions, jnp.int32), self.params)
        terminated, truncated = np.asarray(terminated), np.asarray(truncated)
        done = terminated | truncated
        info = {"final_obs": np.where(done[:, None], np.asarray(final_obs), np.nan).astype(np.float32),
                "_final_obs": done, "collided": np.asarray(collided)}
        return np.asarray(obs, np.float32), np.asarray(reward, np.float64), terminated, truncated, info


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="jaxnav.gym:JaxNavGymEnv",
                       vector_entry_point="jaxnav.gym:JaxNavVectorEnv")
