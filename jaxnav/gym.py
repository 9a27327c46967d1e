"""Gymnasium adapter: one environment for SB3 / CleanRL users (imports gymnasium lazily:
``import jaxnav.gym`` needs the ``gym`` extra). The JAX environment is jitted once; the
adapter holds the PRNG key and splits it every call, so ``reset(seed=s)`` reproduces."""

from __future__ import annotations

import gymnasium
import jax
import numpy as np
from gymnasium import spaces

from .env import NUM_ACTIONS, NavEnv
from .scenarios import load_scenario, size_bucket


class JaxNavGymEnv(gymnasium.Env):
    """Observation Box(0, 1, (4 + beams,), float32) (Eq. 6); action Discrete(5) (Eq. 7)."""

    metadata = {"render_modes": []}

    def __init__(self, vehicle: str = "agv", scenario=None, params=None, **env_kwargs):
        if scenario is not None:
            scenario = load_scenario(scenario)
            # Padded to the scenario's size bucket unless asked otherwise.
            for name, size in zip(("max_circles", "max_segments", "max_waypoints"), size_bucket(scenario)):
                env_kwargs.setdefault(name, size)
        self.env = NavEnv(vehicle, **env_kwargs)
        self.params = params if params is not None else self.env.default_params()
        self.observation_space = spaces.Box(0.0, 1.0, (self.env.observation_size,), np.float32)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._scenario_arrays = None
        if scenario is not None:
            self._scenario_arrays = self.env.scenario_arrays(scenario)
        self._reset = jax.jit(self.env.reset)
        self._reset_to = jax.jit(self.env.reset_to)
        self._step = jax.jit(self.env.step_env)
        self._key = jax.random.key(0)
        self._state = None

    def _next_key(self):
        self._key, sub = jax.random.split(self._key)
        return sub

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.key(seed)
        if self._scenario_arrays is None:
            obs, self._state = self._reset(self._next_key(), self.params)
        else:
            obs, self._state = self._reset_to(self._next_key(), self.params, *self._scenario_arrays)
        return np.asarray(obs, np.float32), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(int(action)):
            raise ValueError(f"action must be an integer in 0..{NUM_ACTIONS - 1}, got {action!r}")
        obs, self._state, reward, terminated, truncated, info = self._step(
            self._next_key(), self._state, np.int32(action), self.params)
        m = self._state.metrics
        info = {"agent_active": bool(info["agent_active"]), "waypoints_reached": int(m.waypoints),
                "collided": bool(m.collided)}
        return np.asarray(obs, np.float32), float(reward), bool(terminated), bool(truncated), info
