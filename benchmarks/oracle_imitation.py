"""Can the agent's network, with its observation, do what the encounter oracle does?

A diagnostic for the moving-obstacle issue (the DQN collides in 17-32 % of crossing
missions where the oracle of ``encounter_oracle.py`` collides in 0.4 %). Two steps:

``collect``: drive procedural episodes (the suite's conditions, on seeds the suite does
not use) and, at every decision where the agent is consulted, record the observation
the agent would see (its scan history included) and the oracle's action. The driver is
the oracle itself, or a policy file (``--driver P.npz``, DAgger's data: the learner's
states, the oracle's labels).

``fit``: train a network of the policy's architecture to pick the oracle's action
(cross-entropy on its outputs read as logits) and write it as a policy file, which
``jaxnav.evaluate --suite robustness`` then measures like any agent. If it comes near
the oracle, the observation and network suffice and the gap is the DQN's learning;
demonstrations (DQfD) would then be the lever.

    python -m benchmarks.oracle_imitation collect --template P.npz --conditions agv:crossing --episodes 500 --out D.npz
    python -m benchmarks.oracle_imitation fit --template P.npz --data D.npz [D2.npz ...] --out BC.npz
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from benchmarks.encounter_oracle import make_oracle
from jaxnav import suite as S
from jaxnav.evaluator import shared_evaluator
from jaxnav.policy_file import agent_period_steps, load_policy, save_policy, weights_digest
from jaxnav.lidar import scan
from jaxnav.qnet import q_values
from jaxnav.world import advance

PRIVILEGED_BEAMS = 36
PRIVILEGED_LOOKAHEAD_S = 1.0


def privileged_features(state, params):
    """What no vehicle's observation has, for the diagnostic only: the true world's scan
    over 360 deg (36 beams), the same from the same pose with the obstacles advanced
    ``PRIVILEGED_LOOKAHEAD_S`` (their motion, including behind the vehicle), and the
    vehicle's own body velocity (u, v, r). -> (2 x 36 + 3,) float32, ranges / max range."""
    lidar = params.vehicle.lidar._replace(fov=2.0 * np.pi * (1.0 - 1.0 / PRIVILEGED_BEAMS))
    pose = state.sim.vehicle.pose
    world = state.sim.world
    now = scan(world, pose[:2], pose[2], lidar, PRIVILEGED_BEAMS)
    later = scan(advance(world, PRIVILEGED_LOOKAHEAD_S), pose[:2], pose[2], lidar, PRIVILEGED_BEAMS)
    velocity = state.sim.vehicle.velocity
    return jnp.concatenate([now / lidar.max_range, later / lidar.max_range, velocity]).astype(jnp.float32)


def collect(template_weights, cond, episodes: int, seed: int, horizon: int, safe_clearance: float,
            driver_weights=None, privileged: bool = False, labels: bool = True,
            rule_tolerance: float | None = None, previous_action: bool = False, period: int = 5) -> dict:
    """-> {'obs': (M, D) float32, 'action': (M,) int32 oracle labels, 'condition'} over the
    decisions at which the agent was consulted, and the episodes' collision count.
    privileged: the observation gains ``privileged_features`` (for the driver too);
    labels False: no oracle (a driver's own collision count on these episodes);
    previous_action: the observation ends with the one-hot (5,) of the action last in
    command in the episode (zeros before the first), the driver's own where it drives;
    period: control steps between decisions (the template's policy file's)."""
    batch = shared_evaluator(cond.vehicle, episodes, agent_period_steps=period).procedural_batch(
        template_weights, seed, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, S.SUITE_SIZES, **cond.overrides)
    env, params, decisions, key, layout = batch.env, batch.params, batch.decisions, batch.key, batch.layout
    oracle = make_oracle(env, params, horizon, safe_clearance, rule_tolerance)
    driver = None if driver_weights is None else jax.tree.map(jnp.asarray, driver_weights)
    obs_size = env.observation_size + (2 * PRIVILEGED_BEAMS + 3 if privileged else 0) + (5 if previous_action else 0)

    def observed(obs, state, previous):
        parts = [obs]
        if privileged:
            parts.append(jax.vmap(privileged_features, (0, None))(state, params))
        if previous_action:
            parts.append(jax.nn.one_hot(previous, 5, dtype=jnp.float32))  # -1: all zeros
        return jnp.concatenate(parts, axis=-1)

    @jax.jit
    def run(key, layout):
        k_reset, k_loop = jax.random.split(key)
        obs, state = jax.vmap(env.reset_to, (0, None, 0, 0, 0, 0, 0))(jax.random.split(k_reset, episodes), params,
                                                                     *layout)
        # Without labels nothing is recorded (one dummy row): only the collisions count.
        rows = decisions if labels else 1
        record_obs = jnp.zeros((rows, episodes, obs_size), jnp.float32)
        record_action = jnp.zeros((rows, episodes), jnp.int32)
        record_valid = jnp.zeros((rows, episodes), bool)

        def cond_fn(carry):
            return (~jnp.all(carry[2])) & (carry[3] < decisions)

        def body(carry):
            obs, state, done, t, key, r_obs, r_action, r_valid, previous = carry
            key, k_step, k_plan = jax.random.split(key, 3)
            seen = observed(obs, state, previous)
            driven = None if driver is None else jnp.argmax(q_values(driver, seen, jnp), axis=-1).astype(jnp.int32)
            label = jax.vmap(oracle)(jax.random.split(k_plan, episodes), state) if labels else driven
            action = label if driver is None else driven
            new_obs, new_state, _, terminated, truncated, info = jax.vmap(env.step_env, (0, 0, 0, None))(
                jax.random.split(k_step, episodes), state, action, params)
            if labels:
                r_obs = r_obs.at[t].set(seen)
                r_action = r_action.at[t].set(label)
                r_valid = r_valid.at[t].set(info["agent_active"] & ~done)
            keep = lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b)
            state = jax.tree.map(keep, state, new_state)
            previous = jnp.where(info["agent_active"] & ~done, action, previous)
            return (keep(obs, new_obs), state, done | terminated | truncated, t + 1, key, r_obs, r_action,
                    r_valid, previous)

        init = (obs, state, jnp.zeros(episodes, bool), jnp.int32(0), k_loop, record_obs, record_action,
                record_valid, jnp.full(episodes, -1, jnp.int32))
        _, state, _, _, _, r_obs, r_action, r_valid, _ = jax.lax.while_loop(cond_fn, body, init)
        return state.metrics.collided, r_obs, r_action, r_valid

    collided, r_obs, r_action, r_valid = jax.device_get(run(key, layout))
    valid = np.asarray(r_valid)
    return {"obs": np.asarray(r_obs)[valid], "action": np.asarray(r_action)[valid],
            "collisions": int(np.sum(collided)), "episodes": episodes}


def fit(shapes: dict, obs, action, epochs: int, batch_size: int, lr: float, seed: int, dropped=()):
    """Cross-entropy on the network's outputs as logits, from scratch -> (weights, final
    epoch's mean loss, training accuracy). shapes: {layer name: shape} of the policy file;
    dropped: input columns the network must not read (zeroed in training, their
    first-layer weights zeroed after it, so a driver that feeds them ignores them)."""
    keep = np.ones(obs.shape[1], np.float32)
    keep[list(dropped)] = 0.0
    obs = obs * keep
    key = jax.random.key(seed)
    params = {}
    for name, shape in shapes.items():
        key, k = jax.random.split(key)
        # He initialisation for kernels, zero biases.
        params[name] = (jax.random.normal(k, shape) * np.sqrt(2.0 / shape[0])
                        if name.endswith("kernel") else jnp.zeros(shape))
    optimizer = optax.adam(lr)
    opt_state = optimizer.init(params)
    obs, action = jnp.asarray(obs), jnp.asarray(action)

    @jax.jit
    def epoch(params, opt_state, key):
        order = jax.random.permutation(key, obs.shape[0])
        steps = obs.shape[0] // batch_size

        def step(carry, i):
            params, opt_state = carry
            idx = jax.lax.dynamic_slice(order, (i * batch_size,), (batch_size,))

            def loss(p):
                logits = q_values(p, obs[idx], jnp)
                return optax.softmax_cross_entropy_with_integer_labels(logits, action[idx]).mean()

            value, grads = jax.value_and_grad(loss)(params)
            updates, opt_state = optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), value

        (params, opt_state), losses = jax.lax.scan(step, (params, opt_state), jnp.arange(steps))
        return params, opt_state, losses.mean()

    for e in range(epochs):
        key, k = jax.random.split(key)
        params, opt_state, loss = epoch(params, opt_state, k)
    accuracy = float(jnp.mean(jnp.argmax(q_values(params, obs, jnp), axis=-1) == action))
    weights = {k: np.asarray(v, np.float32) for k, v in params.items()}
    weights["hidden_0/kernel"] = weights["hidden_0/kernel"] * keep[:, None]
    return weights, float(loss), accuracy


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("collect")
    c.add_argument("--template", required=True, help="a policy file whose observation (scan history) to record")
    c.add_argument("--driver", default=None, help="a policy file that drives instead of the oracle (DAgger)")
    c.add_argument("--conditions", default="agv:crossing,agv:head_on,agv:overtaking,agv:drifting")
    c.add_argument("--episodes", type=int, default=500)
    c.add_argument("--seed", type=int, default=1001, help="not the suite's (0)")
    c.add_argument("--horizon", type=int, default=10)
    c.add_argument("--safe-clearance", type=float, default=0.5)
    c.add_argument("--privileged", action="store_true", help="record privileged_features too (diagnostic)")
    c.add_argument("--rule-tolerance", type=float, default=None,
                   help="score within which the oracle prefers straight, then starboard (consistent labels)")
    c.add_argument("--previous-action", action="store_true", help="the last action in command as an input too")
    c.add_argument("--no-labels", action="store_true", help="no oracle: measure the driver alone")
    c.add_argument("--out", required=True)
    f = sub.add_parser("fit")
    f.add_argument("--template", required=True)
    f.add_argument("--data", nargs="+", required=True)
    f.add_argument("--epochs", type=int, default=200)
    f.add_argument("--batch-size", type=int, default=256)
    f.add_argument("--lr", type=float, default=1e-3)
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--drop", default="", help="input columns not to read, e.g. 28:52,124:127 (half-open ranges)")
    f.add_argument("--hidden", default=None, help="JSON widths, e.g. [256, 256] (default: the template's)")
    f.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    template, manifest = load_policy(args.template)
    if args.command == "collect":
        driver = None
        if args.driver is not None:
            driver, driver_manifest = load_policy(args.driver)
            if agent_period_steps(driver_manifest) != agent_period_steps(manifest):
                raise SystemExit(f"oracle_imitation: error: --driver decides every "
                                 f"{agent_period_steps(driver_manifest)} control steps, the template every "
                                 f"{agent_period_steps(manifest)}")
        parts, summary = {}, []
        for cond in S.select("agv", [x for x in args.conditions.split(",") if x]):
            if cond.kind != "procedural":
                continue
            start = time.perf_counter()
            data = collect(template, cond, args.episodes, args.seed, args.horizon, args.safe_clearance, driver,
                           args.privileged, not args.no_labels, args.rule_tolerance, args.previous_action,
                           agent_period_steps(manifest))
            name = f"{cond.domain}:{cond.name}"
            parts[name] = data
            summary.append({"condition": name, "samples": int(data["action"].shape[0]),
                            "collisions": data["collisions"], "episodes": data["episodes"],
                            "action_counts": np.bincount(data["action"], minlength=5).tolist(),
                            "wall_s": round(time.perf_counter() - start, 1)})
            print(json.dumps(summary[-1]), flush=True)
        np.savez_compressed(args.out, obs=np.concatenate([d["obs"] for d in parts.values()]),
                            action=np.concatenate([d["action"] for d in parts.values()]),
                            summary=json.dumps({"args": vars(args), "rows": summary}))
        return
    datasets = [np.load(p) for p in args.data]
    obs = np.concatenate([d["obs"] for d in datasets])
    action = np.concatenate([d["action"] for d in datasets])
    start = time.perf_counter()
    shapes = {name: value.shape for name, value in template.items()}
    if args.hidden is not None:
        hidden = [int(w) for w in json.loads(args.hidden)]
        widths = [obs.shape[1]] + hidden
        shapes = {f"hidden_{i}/{leaf}": ((widths[i], widths[i + 1]) if leaf == "kernel" else (widths[i + 1],))
                  for i in range(len(hidden)) for leaf in ("kernel", "bias")}
        shapes.update({"head/kernel": (hidden[-1], 5), "head/bias": (5,)})
        manifest = dict(manifest, architecture=dict(manifest["architecture"], hidden=hidden, dueling=False,
                                                    obs_size=int(obs.shape[1])))
    dropped = [i for part in args.drop.split(",") if part
               for i in range(int(part.split(":")[0]), int(part.split(":")[1]))]
    weights, loss, accuracy = fit(shapes, obs, action, args.epochs, args.batch_size, args.lr, args.seed, dropped)
    manifest = dict(manifest, weights_sha256=weights_digest(weights),
                    extra={"imitation": {"data": args.data, "samples": int(obs.shape[0]), "epochs": args.epochs,
                                         "dropped": args.drop,
                                         "loss": loss, "train_accuracy": accuracy}})
    save_policy(args.out, weights, manifest)
    print(json.dumps({"samples": int(obs.shape[0]), "loss": round(loss, 4), "train_accuracy": round(accuracy, 4),
                      "wall_s": round(time.perf_counter() - start, 1), "out": args.out}))


if __name__ == "__main__":
    main()
