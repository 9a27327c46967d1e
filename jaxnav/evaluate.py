"""``python -m jaxnav.evaluate``: run a policy (or none) on scenarios, batched under jit.

    python -m jaxnav.evaluate --policy P.npz|none --scenario FILE|DIR|builtin:NAME [...]
        [--domain agv|asv] [--vehicle NAME] [--episodes N] [--seed S] [--json OUT] [--plot OUT.png]

Prints one JSON object per scenario (DESIGN.md keys and more). Over N episodes (which
differ in sensor noise): ``success`` and ``mission_completed`` are the share of episodes
that completed the mission (success: without a collision); ``collisions`` the number of
episodes that collided; ``waypoints_reached``, ``sim_time_s``, ``distance_m`` are means
per episode; ``mean_xte_m`` = sum of |y_e| over all control steps / number of steps,
``mean_xte_active_m`` the same over agent-in-command steps (0 when never active),
``max_xte_m`` the largest |y_e|; ``active_fraction`` = agent-in-command steps / steps.

The agent is consulted as on the vehicle: only while the gate is open (Algorithm 1),
greedy (no exploration), dropout off. ``--policy none`` follows the mission with no agent.
"""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np

from .export import PolicyError, check_observation, load_policy
from .scenarios import ScenarioError, builtin_names, load_scenario

VEHICLES = ("agv", "wamv", "otter", "bream")


class EvalError(ValueError):
    pass


def make_evaluator(env, episodes: int):
    """-> jitted ``run(weights|None, key, params, layout) -> EpisodeMetrics`` batched over episodes.

    weights: flat Q-network dict (jnp) or None (no agent); layout: env.scenario_arrays(...).
    The loop stops when every episode is done (while_loop), so short missions are cheap.
    """
    import jax
    import jax.numpy as jnp

    from .qnet import q_values

    def run(weights, key, params, layout, max_decisions):
        """layout None: each episode draws its own procedural layout (validation)."""
        k_reset, k_loop = jax.random.split(key)
        reset_keys = jax.random.split(k_reset, episodes)
        if layout is None:
            obs, state = jax.vmap(env.reset, (0, None))(reset_keys, params)
        else:
            reset = jax.vmap(env.reset_to, (0, None, None, None, None, None, None))
            obs, state = reset(reset_keys, params, *layout)
        step = env.batch_step_env  # vmapped step_env; broad phase from 256 episodes (bit-identical)

        def act(o):
            if weights is None:
                return jnp.full(o.shape[:1], 2, jnp.int32)
            return jnp.argmax(q_values(weights, o, jnp), axis=-1).astype(jnp.int32)

        def cond(carry):
            _, _, done, t, _ = carry
            return (~jnp.all(done)) & (t < max_decisions)

        def body(carry):
            obs, state, done, t, key = carry
            key, k = jax.random.split(key)
            new_obs, new_state, _, terminated, truncated, _ = step(jax.random.split(k, episodes), state, act(obs),
                                                                  params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            state = jax.tree.map(keep, state, new_state)
            obs = keep(obs, new_obs)
            return obs, state, done | terminated | truncated, t + 1, key

        init = (obs, state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop)
        _, state, _, _, _ = jax.lax.while_loop(cond, body, init)
        return state.metrics

    return jax.jit(run)


def summarize(metrics, dt: float) -> dict:
    m = {k: np.asarray(v) for k, v in metrics._asdict().items()}
    steps = max(int(m["length"].sum()), 1)
    active = int(m["active_steps"].sum())
    success = m["completed"] & ~m["collided"]
    return {
        "episodes": int(m["length"].shape[0]),
        "success": float(success.mean()),
        "collisions": int(m["collided"].sum()),
        "waypoints_reached": float(m["waypoints"].mean()),
        "mission_completed": float(m["completed"].mean()),
        "mean_xte_m": float(m["xte_sum"].sum() / steps),
        "mean_xte_active_m": float(m["xte_active_sum"].sum() / active) if active else 0.0,
        "max_xte_m": float(m["xte_max"].max()),
        "sim_time_s": float(m["length"].mean() * dt),
        "distance_m": float(m["distance"].mean()),
        "active_fraction": float(active / steps),
        "mean_return": float(m["ret"].mean()),
    }


class Evaluator:
    """One compiled evaluator per (vehicle, episodes); reuse it across scenarios and policies."""

    def __init__(self, vehicle: str, episodes: int = 4, num_beams: int = 24, agent_period_steps: int = 5,
                 agent_always: bool = False):
        """agent_always: the agent commands at every decision (as in training with
        ``ask_always``) instead of only while the gate is open."""
        from .env import NavEnv

        self.agent_always = bool(agent_always)

        self.env = NavEnv(vehicle, num_beams=num_beams, agent_period_steps=agent_period_steps, builtins=[])
        self.episodes = int(episodes)
        self._run = make_evaluator(self.env, self.episodes)

    def evaluate(self, weights, scenario, seed: int = 0) -> dict:
        import jax
        import jax.numpy as jnp

        env = self.env
        dt = 0.1
        max_steps = int(math.ceil(scenario.time_limit_s / dt))
        autonomy = env.preset.autonomy
        if weights is None:
            # No agent: the gate can never open.
            autonomy = autonomy._replace(safety_threshold=-1.0)
        params = env.default_params(ask_always=float(self.agent_always and weights is not None),
                                    max_control_steps=max_steps, autonomy=autonomy)
        try:
            layout = env.scenario_arrays(scenario)
        except ValueError as err:
            raise EvalError(f"scenario {scenario.name!r} does not fit the evaluator: {err}") from None
        w = None if weights is None else {k: jnp.asarray(v) for k, v in weights.items()}
        decisions = -(-max_steps // env.agent_period_steps)
        metrics = self._run(w, jax.random.key(seed), params, layout, jnp.int32(decisions))
        result = summarize(jax.device_get(metrics), dt)
        return {"scenario": scenario.name, "vehicle": env.preset.name, **result}


    def validate(self, weights, seed: int = 0, max_control_steps: int = 3000) -> dict:
        """Success rate and mean |XTE| (m, every control step) over ``episodes`` procedural
        layouts (never the built-ins): the trainer's model selection, kept apart from the
        built-in missions it reports on."""
        import jax
        import jax.numpy as jnp

        env = self.env
        params = env.default_params(ask_always=0.0, max_control_steps=max_control_steps, generator_prob=1.0,
                                    max_wind=0.0, max_current=0.0)
        w = {k: jnp.asarray(v) for k, v in weights.items()}
        decisions = -(-max_control_steps // env.agent_period_steps)
        metrics = jax.device_get(self._run(w, jax.random.key(seed), params, None, jnp.int32(decisions)))
        result = summarize(metrics, 0.1)
        return {"success": result["success"], "mean_xte_m": result["mean_xte_m"]}


def evaluate_builtins(weights, vehicle: str, names, episodes: int = 4, seed: int = 0, evaluator=None) -> list:
    evaluator = evaluator or Evaluator(vehicle, episodes)
    return [evaluator.evaluate(weights, load_scenario("builtin:" + n), seed) for n in names]


# --------------------------------------------------------------------------- CLI


def _scenarios(specs):
    out = []
    for spec in specs:
        if not spec.startswith("builtin:") and os.path.isdir(spec):
            files = sorted(os.path.join(spec, f) for f in os.listdir(spec) if f.endswith(".json"))
            if not files:
                raise EvalError(f"{spec}: folder holds no .json scenario files")
            out.extend(load_scenario(f) for f in files)
        else:
            out.append(load_scenario(spec))
    return out


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m jaxnav.evaluate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="exported policy .npz, or 'none' for no agent")
    parser.add_argument("--scenario", action="append", default=None,
                        help="scenario JSON file, folder of JSON files, or builtin:NAME (repeatable; "
                             "default: every built-in of the domain)")
    parser.add_argument("--domain", choices=("agv", "asv"), default=None)
    parser.add_argument("--vehicle", default=None, help=f"vehicle preset: {', '.join(VEHICLES)}")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", default=None, help="also write the results as a JSON list to this file")
    parser.add_argument("--plot", default=None, help="trajectory plot PNG of the first episode of each scenario")
    args = parser.parse_args(argv)
    try:
        if args.vehicle is not None and args.vehicle not in VEHICLES:
            raise EvalError(f"unknown vehicle {args.vehicle!r}; choose one of {', '.join(VEHICLES)}")
        if args.episodes < 1:
            raise EvalError(f"--episodes must be at least 1, got {args.episodes}")
        if args.vehicle and args.domain and (args.vehicle == "agv") != (args.domain == "agv"):
            raise EvalError(f"vehicle {args.vehicle!r} is not a {args.domain} vehicle")
        domain = args.domain or ("agv" if args.vehicle in (None, "agv") else "asv")
        specs = args.scenario or ["builtin:" + n for n in builtin_names(domain)]
        scenarios = _scenarios(specs)
        weights = None
        if args.policy != "none":
            weights, manifest = load_policy(args.policy)
            check_observation(manifest, 24, args.policy)
        results, evaluators = [], {}
        for scenario in scenarios:
            vehicle = args.vehicle or (scenario.vehicle if args.domain in (None, scenario.domain)
                                       else ("agv" if domain == "agv" else "wamv"))
            if vehicle not in evaluators:
                evaluators[vehicle] = Evaluator(vehicle, args.episodes)
            result = evaluators[vehicle].evaluate(weights, scenario, args.seed)
            print(json.dumps(result), flush=True)
            results.append(result)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(results, f, indent=2)
        if args.plot:
            from .plots import plot_scenarios

            plot_scenarios(weights, scenarios, args.plot, vehicle=args.vehicle)
    except (EvalError, ScenarioError, PolicyError) as err:
        print(f"jaxnav.evaluate: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
