"""Learning curve in wall-clock time: success on the built-in missions vs seconds of training.

    python benchmarks/time_to_competence.py [--preset fast] [--set NAME=VALUE ...]
        [--eval-every-chunks 5] [--episodes 2] [--json OUT]

Trains exactly as ``python -m jaxnav.train`` does (same Trainer, same chunks) and, every
few chunks, evaluates the greedy policy of seed 0 on every built-in scenario of the
domain (Algorithm 1 gating, sensor noise, ``--episodes`` each). Wall seconds include
compilation and exclude the evaluations. "Competent" = every built-in mission completed
in every episode without a collision; the first time that happens is reported.
"""

import json
import os
import platform
import sys
import time

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from jaxnav.dqn import Trainer  # noqa: E402
from jaxnav.evaluator import Evaluator  # noqa: E402
from jaxnav.scenarios import builtin_names, load_scenario  # noqa: E402
from jaxnav.runs import policy_weights  # noqa: E402
from jaxnav.train import build_parser, config_from_args  # noqa: E402


def main():
    parser = build_parser()
    parser.add_argument("--eval-every-chunks", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    config = config_from_args(args)
    trainer = Trainer(config)
    evaluator = Evaluator(config.vehicle, args.episodes, agent_period_steps=config.agent_period_steps)
    names = builtin_names(config.domain)
    t0 = time.perf_counter()
    state = trainer.init(jax.random.PRNGKey(config.seed))
    train_wall, curve, competent_at = 0.0, [], None
    for chunk in range(1, trainer.num_chunks + 1):
        t = time.perf_counter()
        state, metrics = trainer.run_chunk(state)
        metrics = jax.device_get(metrics)
        train_wall += time.perf_counter() - t
        if chunk == 1:
            train_wall += t - t0  # init and its compile count as training time
        if chunk % args.eval_every_chunks and chunk != trainer.num_chunks:
            continue
        weights = policy_weights(state, 0)
        rows = [evaluator.evaluate(weights, load_scenario("builtin:" + n), seed=7) for n in names]
        success = {r["scenario"]: r["success"] for r in rows}
        point = {"chunk": chunk, "env_steps": chunk * trainer.steps_per_chunk, "train_wall_s": round(train_wall, 2),
                 "mean_success": sum(success.values()) / len(success), "success": success,
                 "collisions": sum(r["collisions"] for r in rows),
                 "train_success_rate": float(metrics["successes"][0] / max(metrics["episodes"][0], 1)),
                 "train_collision_rate": float(metrics["collisions"][0] / max(metrics["episodes"][0], 1))}
        curve.append(point)
        print(json.dumps(point), flush=True)
        if competent_at is None and all(v == 1.0 for v in success.values()):
            competent_at = point["train_wall_s"]
    result = {"benchmark": "time_to_competence", "machine": f"{platform.machine()} {os.cpu_count()} CPU",
              "device": str(jax.devices()[0]), "jax": jax.__version__, "config": config.to_json(),
              "competent_at_train_wall_s": competent_at, "final_mean_success": curve[-1]["mean_success"],
              "curve": curve}
    print(json.dumps({k: v for k, v in result.items() if k not in ("curve", "config")}))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
