"""Where a policy's collisions happen, on the robustness suite's procedural conditions.

Each colliding episode is classed by the decision in which it collided:
``agent``: the agent was consulted at that decision (Algorithm 1's gate open);
``follower_seen``: the path follower drove (gate closed) while the decision's scan held
the obstacle beyond the gate; ``follower_blind``: the path follower drove and the scan
showed nothing within the LiDAR's range (the obstacle outside the field of view or
range): what no observation of the agent can fix, only the gate and its release can.

    python -m benchmarks.collision_anatomy --policy P.npz --conditions agv:crossing --episodes 1000 --json OUT
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import suite as S
from jaxnav.evaluator import shared_evaluator
from jaxnav.policy_file import agent_period_steps, load_policy
from jaxnav.qnet import q_values


def anatomy(weights, cond, episodes: int, seed: int, period: int = 5) -> dict:
    """period: control steps between the agent's decisions (its policy file's)."""
    batch = shared_evaluator(cond.vehicle, episodes, agent_period_steps=period).procedural_batch(
        weights, seed, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, S.SUITE_SIZES, **cond.overrides)
    env, params, decisions, key, layout = batch.env, batch.params, batch.decisions, batch.key, batch.layout
    w = jax.tree.map(jnp.asarray, weights)
    max_range = params.vehicle.lidar.max_range
    gate = params.vehicle.autonomy.safety_threshold

    @jax.jit
    def run(key, layout):
        k_reset, k_loop = jax.random.split(key)
        obs, state = jax.vmap(env.reset_to, (0, None, 0, 0, 0, 0, 0))(jax.random.split(k_reset, episodes), params,
                                                                     *layout)
        zero = jnp.zeros(episodes, jnp.int32)

        def cond_fn(carry):
            return (~jnp.all(carry[2])) & (carry[3] < decisions)

        def body(carry):
            obs, state, done, t, key, kind, nearest = carry
            key, k = jax.random.split(key)
            action = jnp.argmax(q_values(w, obs, jnp), axis=-1).astype(jnp.int32)
            new_obs, new_state, _, terminated, truncated, info = jax.vmap(env.step_env, (0, 0, 0, None))(
                jax.random.split(k, episodes), state, action, params)
            seen = jnp.min(state.ranges, axis=-1)
            this = jnp.where(info["agent_active"], 1, jnp.where(seen < max_range, 2, 3))
            hit = ~done & info["collided"]
            kind = jnp.where(hit, this, kind)
            nearest = jnp.where(hit, seen, nearest)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            state = jax.tree.map(keep, state, new_state)
            return keep(obs, new_obs), state, done | terminated | truncated, t + 1, key, kind, nearest

        init = (obs, state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop, zero, jnp.zeros(episodes))
        out = jax.lax.while_loop(cond_fn, body, init)
        return out[5], out[6]

    kind, nearest = jax.device_get(run(key, layout))
    names = {1: "agent", 2: "follower_seen", 3: "follower_blind"}
    counts = {name: int(np.sum(kind == k)) for k, name in names.items()}
    return {"condition": f"{cond.domain}:{cond.name}", "episodes": episodes, "collisions": int(np.sum(kind > 0)),
            **counts, "gate_m": float(gate),
            "median_nearest_at_collision_decision_m": float(np.median(nearest[kind > 0])) if np.any(kind) else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", required=True)
    ap.add_argument("--conditions", default="agv:crossing,agv:head_on,agv:overtaking,agv:drifting")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    weights, manifest = load_policy(args.policy)
    rows = []
    for cond in S.select("agv", args.conditions.split(",")):
        if cond.kind != "procedural":
            continue
        row = anatomy(weights, cond, args.episodes, args.seed, agent_period_steps(manifest))
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": "python -m benchmarks.collision_anatomy", "args": vars(args), "rows": rows}, f,
                      indent=1)


if __name__ == "__main__":
    main()
