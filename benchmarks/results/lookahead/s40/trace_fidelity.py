"""One decision of a ``model_fidelity.py driver=model`` run, one plan, model against truth,
tick by tick: the position, heading, Algorithm 1's gate and its reading (the model's
``gate_range`` against the simulator's 24-beam scan), and the clearance.

    PYTHONPATH=. python benchmarks/results/lookahead/s40/trace_fidelity.py POLICY asv:head_on EPISODE DECISION PLAN
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import CONTROL_DT_S
from jaxnav import lookahead as LA
from jaxnav import suite as S
from jaxnav.autonomy import objective_waypoint
from jaxnav.evaluator import shared_evaluator
from jaxnav.ilos import active_leg
from jaxnav.policy_file import agent_period_steps, load_policy


def main():
    policy, name, episode, decision, plan = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
    weights, manifest = load_policy(policy)
    period = agent_period_steps(manifest)
    domain, cond_name = name.split(":")
    cond = S.select(domain, [cond_name])[0]
    episodes = episode + 1  # the first N episodes of any larger run
    batch = shared_evaluator(cond.vehicle, episodes, agent_period_steps=period).procedural_batch(
        weights, 0, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, S.SUITE_SIZES, **dict(cond.overrides))
    env, params, key, layout = batch.env, batch.params, batch.key, batch.layout
    kind, vp = env.kind, batch.params.vehicle
    horizon = LA.default_horizon(kind, env.agent_period_steps, CONTROL_DT_S)
    candidates = jnp.asarray(LA.plans(horizon))
    check = LA.LookaheadParams(margin_m=LA.check_scale(kind).margin_m)

    def start_of(state):
        sim, auto = state.sim, state.sim.autonomy
        leg_start, leg_end = active_leg(state.path, auto.guidance.leg, jnp)
        limits = vp.autonomy
        start = LA.Start(pose=sim.vehicle.pose, velocity=sim.vehicle.velocity, frontseat=auto.frontseat,
                         current=state.env.current, leg_start=leg_start, leg_end=leg_end, y_int=auto.guidance.y_int,
                         release_ticks=jnp.where(auto.closing, limits.closing_release_ticks, limits.release_ticks))
        w = sim.world
        return start, LA.Obstacles(w.circle_center, w.circle_radius, w.circle_velocity, w.circle_valid,
                                   w.seg_start, w.seg_end, w.seg_velocity, w.seg_valid)

    def choose(state):
        start, obstacles = start_of(state)
        gap, hit, end = LA.predict(kind, vp, start, obstacles, candidates, env.agent_period_steps, CONTROL_DT_S, jnp)
        objective = objective_waypoint(state.path, state.sim.autonomy.guidance, jnp)
        progress = -jnp.sqrt((end[0] - objective[0]) ** 2 + (end[1] - objective[1]) ** 2)
        score = jnp.where(hit < LA.NO_HIT, -1e3 + 10.0 * hit, 10.0 * jnp.minimum(gap, check.safe_clearance_m)
                          + 0.01 * progress)
        return candidates[jnp.argmax(score), 0]

    @jax.jit
    def advance(key, layout):
        k_reset, k_loop = jax.random.split(key)
        obs, state = jax.vmap(env.reset_to, (0, None, 0, 0, 0, 0, 0))(jax.random.split(k_reset, episodes), params,
                                                                      *layout)

        def body(carry, _):
            state, key = carry
            key, k_step, _ = jax.random.split(key, 3)
            action = jax.vmap(choose)(state)
            state = jax.vmap(env.step_env, (0, 0, 0, None))(jax.random.split(k_step, episodes), state, action,
                                                           params)[1]
            return (state, key), None

        (state, key), _ = jax.lax.scan(body, (state, k_loop), None, length=decision)
        return jax.tree.map(lambda a: a[episode], state)

    state = advance(key, layout)
    # The truth, decision by decision.
    actions = candidates[plan]
    truth = []
    s = state
    for t in range(horizon):
        gap = float(env.control_steps(s, actions[t], params)[5])
        truth.append((np.asarray(s.sim.vehicle.pose), float(jnp.min(s.ranges)), gap, bool(s.metrics.collided)))
        s = env.step_env(jax.random.key(t), s, actions[t], params)[1]
    # The model in NumPy (the vehicle's path), its gate and poses recorded at the ticks.
    start, obstacles = jax.tree.map(np.asarray, start_of(state))
    vp_np = jax.tree.map(np.asarray, vp)
    seen = []
    proxy = LA.gate_range

    def recording(obs, pose, time_s, autonomy, xp):
        value = proxy(obs, pose, time_s, autonomy, xp)
        seen.append((time_s, pose[:, 0].copy(), float(value[0])))
        return value

    LA.gate_range = recording
    gap, hit, _ = LA.predict(kind, vp_np, start, obstacles, np.asarray(actions)[None], env.agent_period_steps,
                             CONTROL_DT_S, np)
    LA.gate_range = proxy
    print(f"episode {episode} decision {decision} plan {plan} {np.asarray(actions).tolist()}")
    print(f"model gap {gap[0]:.2f} hit {hit[0]:.2f} | threshold {float(vp.autonomy.safety_threshold)}")
    print(" tick |  truth x      y    yaw  scan_min  gap  |  model x      y    yaw   proxy")
    for t in range(horizon):
        tp, smin, tgap, coll = truth[t]
        mt, mp, mv = seen[t]  # gate_range runs once a tick
        print(f" {t:3d}  | {tp[0]:7.2f} {tp[1]:7.2f} {np.degrees(tp[2]):6.1f} {smin:6.2f} {tgap:6.2f}{'*' if coll else ' '}|"
              f" {mp[0]:7.2f} {mp[1]:7.2f} {np.degrees(mp[2]):6.1f} {min(mv, 99):6.2f}")


if __name__ == "__main__":
    main()
