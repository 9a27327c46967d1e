"""How well ``lookahead.predict`` foresees the true simulator, plan by plan (session 40).

At every decision of the agent alone where the gate is open, each of the check's 13 plans
is run twice from the same state: by ``lookahead.predict`` (the check's model, given the
truth: the true world, pose, velocity through the water and current) and by the true
simulator (``NavEnv.control_steps`` / ``step_env`` over the same decisions, as
``benchmarks/encounter_oracle.py`` scores them). What differs is only the model.

    PYTHONPATH=. python benchmarks/results/lookahead/s40/model_fidelity.py POLICY asv:head_on 300 OUT.json \
        [driver=agent|model|truth] [substeps=2] [wind=truth]

driver: who steers the episodes: the agent alone (default), the oracle's always-best rule on
the model's scores (``model``: the check with the true world, consulted with the gate open
only), or on the truth's (``truth``: the oracle). ``substeps=2`` (monkeypatched here): the
vessel's two RK4 stages a step, the simulator's. ``wind=truth`` (session 44): the model is
given the episode's true wind too (without it, none). Printed and saved (OUT.json, and OUT.npz
with every consulted decision's 13 plans): the confusion of "collides within the horizon"
between model and truth, the plans the model calls clear by the margin that truly collide,
and what the always-best rule gets from the model's scores against the truth's. The runs
before ``lookahead.gate_range`` are from a copy of commit 08be757 (``git archive 08be757``).
"""
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import CONTROL_DT_S
from jaxnav import lookahead as LA
from jaxnav import suite as S
from jaxnav.autonomy import gate_open, objective_waypoint
from jaxnav.evaluator import shared_evaluator
from jaxnav.ilos import active_leg
from jaxnav.policy_file import agent_period_steps, load_policy
from jaxnav.qnet import q_values


def main():
    policy, name, episodes, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    opts = dict(a.split("=", 1) for a in sys.argv[5:])
    weights, manifest = load_policy(policy)
    period = agent_period_steps(manifest)
    domain, cond_name = name.split(":") if ":" in name else ("agv", name)
    cond = S.select(domain, [cond_name])[0]
    batch = shared_evaluator(cond.vehicle, episodes, agent_period_steps=period).procedural_batch(
        weights, 0, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, S.SUITE_SIZES, **dict(cond.overrides))
    env, params, decisions, key, layout = batch.env, batch.params, batch.decisions, batch.key, batch.layout
    kind = env.kind
    horizon = LA.default_horizon(kind, env.agent_period_steps, CONTROL_DT_S)
    candidates = jnp.asarray(LA.plans(horizon))
    scale = LA.check_scale(kind)
    check = LA.LookaheadParams(margin_m=scale.margin_m)
    vp = params.vehicle

    if opts.get("substeps") == "2":
        plain = LA.vessel_step
        LA.vessel_step = lambda d, v, c, w, cur, dt, substeps=1: plain(d, v, c, w, cur, dt, substeps=2)
    def model(state):
        sim = state.sim
        auto = sim.autonomy
        leg_start, leg_end = active_leg(state.path, auto.guidance.leg, jnp)
        limits = vp.autonomy
        start = LA.Start(pose=sim.vehicle.pose, velocity=sim.vehicle.velocity, frontseat=auto.frontseat,
                         current=state.env.current, leg_start=leg_start, leg_end=leg_end,
                         y_int=auto.guidance.y_int,
                         release_ticks=jnp.where(auto.closing, limits.closing_release_ticks, limits.release_ticks),
                         wind=state.env.wind if opts.get("wind") == "truth" else None)
        w = sim.world
        obstacles = LA.Obstacles(w.circle_center, w.circle_radius, w.circle_velocity, w.circle_valid,
                                 w.seg_start, w.seg_end, w.seg_velocity, w.seg_valid)
        gap, hit, end = LA.predict(kind, vp, start, obstacles, candidates, env.agent_period_steps, CONTROL_DT_S, jnp)
        objective = objective_waypoint(state.path, auto.guidance, jnp)
        return gap, hit, end, objective

    def truth(key, state):
        def one(plan):
            def body(s, xs):
                a, t = xs
                closest = env.control_steps(s, a, params)[5]
                s2 = env.step_env(jax.random.fold_in(key, t), s, a, params)[1]
                done = s.metrics.collided | s.sim.autonomy.guidance.done
                return s2, (s2.metrics.collided & ~s.metrics.collided, jnp.where(done, jnp.inf, closest))

            final, (hit, closest) = jax.lax.scan(body, state, (plan, jnp.arange(plan.shape[0])))
            first = jnp.where(jnp.any(hit), (jnp.argmax(hit) + 1) * env.agent_period_steps * CONTROL_DT_S, LA.NO_HIT)
            return jnp.min(closest), first, final.sim.vehicle.pose[:2]

        return jax.vmap(one)(candidates)

    network = jax.tree.map(jnp.asarray, weights)
    driver = opts.get("driver", "agent")
    capacity = max(1, episodes // 4)

    def truth_where(key, state, consulted):
        """``truth`` on the consulted episodes only, ``capacity`` at a time (zeros elsewhere)."""
        order = jnp.argsort(~consulted, stable=True)
        passes = (jnp.sum(consulted) + capacity - 1) // capacity
        P = candidates.shape[0]
        init = (jnp.zeros((episodes, P)), jnp.full((episodes, P), LA.NO_HIT), jnp.zeros((episodes, P, 2)))

        def one_pass(i, carry):
            first = jnp.minimum(i * capacity, episodes - capacity)
            idx = jax.lax.dynamic_slice(order, (first,), (capacity,))
            sub = jax.tree.map(lambda a: a[idx], state)
            gap, hit, end = jax.vmap(truth)(jax.random.split(jax.random.fold_in(key, i), capacity), sub)
            return tuple(c.at[idx].set(v) for c, v in zip(carry, (gap, hit, end)))

        return jax.lax.fori_loop(0, passes, one_pass, init)

    def model_score(gap, hit, end, objective):
        progress = -jnp.linalg.norm(end - objective[:, None, :], axis=-1)
        return jnp.where(hit < LA.NO_HIT, -1e3 + 10.0 * hit, 10.0 * jnp.minimum(gap, check.safe_clearance_m)
                         + 0.01 * progress)

    @jax.jit
    def run(key, layout):
        k_reset, k_loop = jax.random.split(key)
        reset = jax.vmap(env.reset_to, (0, None, 0, 0, 0, 0, 0))
        obs, state = reset(jax.random.split(k_reset, episodes), params, *layout)
        P = candidates.shape[0]
        f = lambda *shape: jnp.zeros((decisions, episodes) + shape)  # noqa: E731
        rows0 = (jnp.zeros((decisions, episodes), bool), jnp.zeros((decisions, episodes), jnp.int32), f(P), f(P),
                 f(P, 2), f(P), f(P), f(P, 2), f(2))

        def cond_fn(carry):
            _, done, t, _, _, _ = carry
            return (~jnp.all(done)) & (t < decisions)

        def body(carry):
            state, done, t, key, obs, rows = carry
            key, k_step, k_plan = jax.random.split(key, 3)
            consulted = jax.vmap(lambda r: gate_open(vp.autonomy, r))(state.ranges) & ~done
            m_gap, m_hit, m_end, objective = jax.vmap(model)(state)
            m_end = m_end.transpose(0, 2, 1)
            t_gap, t_hit, t_end = truth_where(k_plan, state, consulted)
            action = jnp.argmax(q_values(network, obs, jnp), axis=-1).astype(jnp.int32)
            if driver == "model":  # the check's always-best rule on the truth (the oracle's rule, the model's plans)
                action = candidates[jnp.argmax(model_score(m_gap, m_hit, m_end, objective), 1), 0]
            elif driver == "truth":  # the oracle
                action = candidates[jnp.argmax(model_score(t_gap, t_hit, t_end, objective), 1), 0]
            obs, new_state, _, terminated, truncated, _ = jax.vmap(env.step_env, (0, 0, 0, None))(
                jax.random.split(k_step, episodes), state, action, params)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)  # noqa: E731
            row = (consulted, action, m_gap, m_hit, m_end, t_gap, t_hit, t_end, objective)
            rows = tuple(r.at[t].set(v) for r, v in zip(rows, row))
            return (jax.tree.map(keep, state, new_state), done | terminated | truncated, t + 1, key, obs, rows)

        final = jax.lax.while_loop(cond_fn, body, (state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop, obs,
                                                   rows0))
        return final[5], final[0].metrics.collided

    t0 = time.perf_counter()
    rows, collided = jax.device_get(run(key, layout))
    wall = time.perf_counter() - t0
    consulted, action, m_gap, m_hit, m_end, t_gap, t_hit, t_end, objective = (np.asarray(r) for r in rows)
    dec, ep = np.nonzero(consulted)
    sel = lambda a: a[dec, ep]  # noqa: E731
    m_gap, m_hit, m_end, t_gap, t_hit, t_end, objective, action = map(
        sel, (m_gap, m_hit, m_end, t_gap, t_hit, t_end, objective, action))
    m_coll, t_coll = m_hit < LA.NO_HIT, t_hit < LA.NO_HIT
    margin = float(scale.margin_m)
    clear_model = ~m_coll & (m_gap >= margin)

    def score(gap, hit, end):  # host copy of model_score
        progress = -np.linalg.norm(end - objective[:, None, :], axis=-1)
        return np.where(hit < LA.NO_HIT, -1e3 + 10.0 * hit, 10.0 * np.minimum(gap, check.safe_clearance_m)
                        + 0.01 * progress)

    m_best = np.argmax(score(m_gap, m_hit, m_end), 1)
    t_best = np.argmax(score(t_gap, t_hit, t_end), 1)
    pick = lambda a, i: a[np.arange(len(i)), i]  # noqa: E731
    any_true_clear = np.any(~t_coll, 1)
    both = ~m_coll & ~t_coll
    err = (m_gap - t_gap)[both]
    end_err = np.linalg.norm(m_end - t_end, axis=-1)
    summary = {
        "command": "python " + " ".join(sys.argv), "condition": name, "episodes": episodes,
        "variant": opts, "horizon_ticks": horizon, "margin_m": margin, "wall_s": round(wall, 1),
        "driver": driver, "collided_episodes": [int(i) for i in np.flatnonzero(collided)],
        "consulted_decisions": int(len(dec)), "plans": int(m_gap.size),
        "truly_collide": int(t_coll.sum()), "model_collide": int(m_coll.sum()),
        "both_collide": int((m_coll & t_coll).sum()),
        "model_clear_truly_collide": int((~m_coll & t_coll).sum()),
        "model_clear_by_margin_truly_collide": int((clear_model & t_coll).sum()),
        "model_collide_truly_clear_by_margin": int((m_coll & ~t_coll & (t_gap >= margin)).sum()),
        "gap_error_m_when_both_clear": {"mean": float(err.mean()), "median": float(np.median(err)),
                                        "p05": float(np.quantile(err, 0.05)), "p95": float(np.quantile(err, 0.95)),
                                        "mean_abs": float(np.abs(err).mean())},
        "end_position_error_m": {"median": float(np.median(end_err)), "p95": float(np.quantile(end_err, 0.95)),
                                 "by_plan_median": [round(float(x), 3) for x in np.median(end_err, 0)]},
        "best_plan": {
            "decisions_with_a_truly_clear_plan": int(any_true_clear.sum()),
            "model_best_truly_collides_where_one_is_clear": int((pick(t_coll, m_best) & any_true_clear).sum()),
            "truth_best_truly_collides": int(pick(t_coll, t_best).sum()),
            "model_best_equals_truth_best": int((m_best == t_best).sum()),
            "proposal_stands_by_model_truly_collides": int(
                (np.any((np.asarray(LA.plans(horizon))[:, 0][None] == action[:, None]) & clear_model, 1)
                 & ~np.any((np.asarray(LA.plans(horizon))[:, 0][None] == action[:, None]) & ~t_coll, 1)).sum()),
        },
    }
    print(json.dumps(summary, indent=1))
    with open(out, "w") as f:
        json.dump(summary, f, indent=1)
    np.savez_compressed(out.replace(".json", ".npz"), collided=np.asarray(collided), episode=ep, decision=dec, action=action, m_gap=m_gap,
                        m_hit=m_hit, m_end=m_end, t_gap=t_gap, t_hit=t_hit, t_end=t_end, objective=objective)


if __name__ == "__main__":
    main()
