"""Are the suite's moving-obstacle encounters avoidable within the agent's action set?

An oracle replaces the Q-network: at each decision where the agent is consulted (the
gate open, Algorithm 1 unchanged), it simulates every candidate plan with the true
simulator (``NavEnv.step_env``: the same LiDAR, guidance, PID and dynamics, the obstacles'
true velocities) over ``--horizon`` decisions and takes the first action of the best one.
A plan is one of the five actions held for 1, 2 or all ``horizon`` decisions, then
straight (S). Score: a plan that collides loses (earlier is worse); among the rest, the
larger clearance (capped at ``--safe-clearance`` m) wins, then progress to the objective.

It sees what no agent sees (the future, exactly), so its collision rate is a lower bound
of what this action set and gate allow on the same episodes (same layouts and keys as
``jaxnav.evaluate --suite robustness``): what is left over is the encounters' own
unavoidability, the rest is the agent's to learn.

    python -m benchmarks.encounter_oracle --conditions agv:crossing,agv:head_on --episodes 1000 --json OUT
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

from jaxnav import CONTROL_DT_S
from jaxnav import suite as S
from jaxnav.autonomy import objective_waypoint
from jaxnav.evaluator import shared_evaluator, summarize
from jaxnav.vehicles import VESSEL
from jaxnav.world import footprint_clearance


def plans(horizon: int) -> jnp.ndarray:
    """(P, horizon) int32 action sequences: each action held 1, 2 or ``horizon`` decisions, then S."""
    rows = []
    for action in range(5):
        for hold in sorted({1, 2, horizon}):
            if action == 2 and hold != horizon:
                continue
            rows.append([action if t < hold else 2 for t in range(horizon)])
    return jnp.asarray(rows, jnp.int32)


# With a rule tolerance, the first action's preference among plans that score alike:
# straight, then starboard (-40, -80 deg), then port, as COLREGs would have a vessel turn.
RULE_RANK = jnp.asarray([4, 3, 0, 1, 2], jnp.float32)  # by action index (offsets +80 ... -80 deg)


def make_oracle(env, params, horizon: int, safe_clearance: float, rule_tolerance: float | None = None):
    """-> act(key, state) -> the first action of the best plan. ``rule_tolerance``: among
    the plans within it of the best score, the first action ``RULE_RANK`` prefers (then
    the better score), so that alike states get alike decisions (labels that are a
    function of the state for ``oracle_imitation.py``)."""
    candidates = plans(horizon)
    half_length = params.vehicle.dynamics.half_length if env.kind == VESSEL else 0.0
    radius = params.vehicle.dynamics.radius

    def score(key, state, plan):
        def body(s, xs):
            a, t = xs
            s2 = env.step_env(jax.random.fold_in(key, t), s, a, params)[1]
            gap = footprint_clearance(s2.sim.world, s2.sim.vehicle.pose, half_length, jnp) - radius
            return s2, (s2.metrics.collided, gap)

        final, (collided, gap) = jax.lax.scan(body, state, (plan, jnp.arange(plan.shape[0])))
        hit = jnp.any(collided)
        first_hit = jnp.argmax(collided)
        goal = objective_waypoint(final.path, final.sim.autonomy.guidance, jnp)
        progress = -jnp.linalg.norm(goal - final.sim.vehicle.pose[:2])
        safe = jnp.minimum(jnp.min(gap), safe_clearance)
        return jnp.where(hit, -1e3 + 10.0 * first_hit, 10.0 * safe + 0.01 * progress)

    def act(key, state):
        scores = jax.vmap(score, (None, None, 0))(key, state, candidates)
        if rule_tolerance is None:
            return candidates[jnp.argmax(scores), 0]
        near = scores >= jnp.max(scores) - rule_tolerance
        ranked = jnp.where(near, -1e4 * RULE_RANK[candidates[:, 0]] + scores, -jnp.inf)
        return candidates[jnp.argmax(ranked), 0]

    return act


def run_condition(cond, episodes: int, seed: int, horizon: int, safe_clearance: float):
    # The suite's own episodes; {} arms the gate as an agent does.
    batch = shared_evaluator(cond.vehicle, episodes).procedural_batch(
        {}, seed, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, S.SUITE_SIZES, **cond.overrides)
    env, params, decisions, key, layout = batch.env, batch.params, batch.decisions, batch.key, batch.layout
    act = make_oracle(env, params, horizon, safe_clearance)

    @jax.jit
    def run(key, layout):
        k_reset, k_loop = jax.random.split(key)
        reset = jax.vmap(env.reset_to, (0, None, 0, 0, 0, 0, 0))
        _, state = reset(jax.random.split(k_reset, episodes), params, *layout)

        def cond_fn(carry):
            _, done, t, _ = carry
            return (~jnp.all(done)) & (t < decisions)

        def body(carry):
            state, done, t, key = carry
            key, k_step, k_plan = jax.random.split(key, 3)
            action = jax.vmap(act)(jax.random.split(k_plan, episodes), state)
            _, new_state, _, terminated, truncated, _ = jax.vmap(env.step_env, (0, 0, 0, None))(
                jax.random.split(k_step, episodes), state, action, params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            return jax.tree.map(keep, state, new_state), done | terminated | truncated, t + 1, key

        state, _, _, _ = jax.lax.while_loop(cond_fn, body, (state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop))
        return state.metrics

    return jax.device_get(run(key, layout))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--conditions", default="agv:crossing,agv:head_on,agv:overtaking,agv:drifting")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=6, help="decisions simulated ahead (0.5 s each)")
    ap.add_argument("--safe-clearance", type=float, default=0.5, help="m of clearance beyond which plans tie")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    rows = []
    for cond in S.select("agv", [c for c in args.conditions.split(",") if c]):
        if cond.kind != "procedural":
            continue
        start = time.perf_counter()
        metrics = run_condition(cond, args.episodes, args.seed, args.horizon, args.safe_clearance)
        row = {"condition": f"{cond.domain}:{cond.name}", "vehicle": cond.vehicle, "policy": "oracle",
               "horizon": args.horizon, "safe_clearance": args.safe_clearance,
               **summarize(metrics, CONTROL_DT_S), "wall_s": round(time.perf_counter() - start, 1)}
        rows.append(row)
        print(json.dumps({k: row[k] for k in ("condition", "episodes", "collisions", "collision_ci95",
                                              "success", "timeout_rate", "mean_xte_m", "wall_s")}), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"command": "python -m benchmarks.encounter_oracle", "args": vars(args), "rows": rows}, f,
                      indent=1)


if __name__ == "__main__":
    main()
