"""``python -m jaxnav.train``: train the DQN agent and write a run folder.

    python -m jaxnav.train [--preset fast|paper] [--domain agv|asv|both] [--vehicle NAME]
        [--num-envs N] [--total-steps N] [--seed S] [--num-seeds K] [--out DIR] [--resume]

Run folder (default ``runs/<vehicle>-<preset>-s<seed>-<time>``):
    config.json        the full TrainConfig
    metrics.jsonl      one line per chunk (env steps, wall s, episodes, mean return,
                       success rate, mean max-Q as in the paper's Fig. 6, loss, epsilon)
    checkpoints/       Orbax checkpoints (every ``checkpoint_every`` decisions and at
                       the end), each with the config JSON beside it
    policy.npz         seed 0's greedy policy with the best validation success (procedural
                       layouts, never the built-ins) -- also best.npz; policy_last.npz the
                       last one; policy_seed{K}.npz the last policy of the other seeds
    eval.json          ``eval_episodes`` randomised episodes of each built-in mission of the
                       domain (both: each), rates with Wilson 95 % intervals
    training_curves.png  average max-Q and return vs training (paper Fig. 6)

``--resume`` continues from the latest good checkpoint of ``--out``: parameters,
optimiser, replay buffer, env states, keys and counters are all in the checkpoint, so a
resumed run ends bit-identical to an uninterrupted one with the same config and seed.
A checkpoint that cannot be read is skipped, with a warning, for the one before it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import sys
import time

import jax
import numpy as np
from jax.experimental import multihost_utils

from . import compile_cache
from .config import TRAIN_PRESETS, VEHICLES_BY_DOMAIN, TrainConfig, preset
from .dqn import trainer_for
from .evaluator import evaluate_builtins, shared_evaluator
from .plots import plot_training_curves
from .policy_file import load_policy
from .presets import domain_of
from .runs import (BEST_POLICY, METRICS_FILE, RunError, abstract_state, best_validation, check_run_folder,
                   checkpoint_manager, export_state, policy_weights, read_metrics, restore_latest, save_checkpoint,
                   write_config)
from .scenarios import ScenarioError, builtin_names, load_scenario


def better_validation(candidate: dict, best: dict) -> bool:
    """Model selection: a higher validation success wins; at equal success, a lower mean
    XTE (m). Both dicts hold ``score`` (success in [0, 1]) and ``mean_xte_m``."""
    if candidate["score"] != best["score"]:
        return candidate["score"] > best["score"]
    return candidate["mean_xte_m"] < best.get("mean_xte_m", math.inf)


# --------------------------------------------------------------------------- the run


def _chunk_line(chunk: int, env_steps: int, wall: float, metrics, config) -> dict:
    m = {k: np.asarray(v, np.float64) for k, v in metrics.items()}
    episodes = np.maximum(m["episodes"], 1)
    per_seed = {
        "episodes": m["episodes"].astype(int).tolist(),
        "mean_return": (m["return_sum"] / episodes).tolist(),
        "success_rate": (m["successes"] / episodes).tolist(),
        "collision_rate": (m["collisions"] / episodes).tolist(),
        "mean_max_q": m["max_q"].tolist(),
        "loss": m["loss"].tolist(),
    }
    has = m["episodes"] > 0
    mean = lambda v: float(np.mean(np.asarray(v)[has])) if has.any() else None
    return {
        "chunk": chunk, "env_steps": env_steps, "control_steps": env_steps * config.agent_period_steps,
        "wall_s": round(wall, 3), "episodes": int(m["episodes"].sum()),
        "mean_return": mean(per_seed["mean_return"]), "success_rate": mean(per_seed["success_rate"]),
        "collision_rate": mean(per_seed["collision_rate"]),
        "mean_max_q": float(m["max_q"].mean()), "loss": float(m["loss"].mean()),
        "epsilon": float(m["epsilon"].mean()), "updates": int(m["updates_done"].sum() // config.num_seeds),
        "per_seed": per_seed,
    }


def _process_sync():
    """A barrier over the processes of a jax.distributed run (a no-op with one)."""
    if jax.process_count() == 1:
        return lambda name: None
    return lambda name: multihost_utils.sync_global_devices(f"jaxnav.train:{name}")


def open_run(config, out: str, resume: bool, trainer, primary: bool, sync):
    """Create (or, resuming, reopen) the run folder -> (state, checkpoint manager, metric lines).

    Under jax.distributed every process checks the folder before any write, so they all
    stop on the same error; process 0 alone writes the run folder's files."""
    check_run_folder(config, out, resume)
    sync("checked")
    if primary and not resume:
        write_config(config, out)
    sync("created")
    state = trainer.init(jax.random.PRNGKey(config.seed))
    manager = checkpoint_manager(out, config.keep_checkpoints)
    metrics_path = os.path.join(out, METRICS_FILE)
    lines = []
    if resume and manager.latest_step() is not None:
        state, meta = restore_latest(manager, abstract_state(state))
        lines = read_metrics(metrics_path)[: int(meta["metrics_lines"])]
        sync("read")
        if primary:
            with open(metrics_path, "w") as f:
                f.writelines(json.dumps(line) + "\n" for line in lines)
    elif primary and os.path.exists(metrics_path):
        os.remove(metrics_path)  # a run that died before its first checkpoint starts over
    return state, manager, lines


class ModelSelection:
    """Validation of seed 0's greedy policy on fixed procedural layouts (the same every
    time), one validator per vehicle trained on (the score is their mean); the best so
    far (highest success, then lowest mean XTE) is written to ``best.npz``. Success alone
    saturates early in a run and stops telling checkpoints apart, while their XTE on the
    built-in missions still differs."""

    def __init__(self, config, out: str, resume: bool, primary: bool):
        self.config, self.primary = config, primary
        self.path = os.path.join(out, BEST_POLICY)
        self.best = {"score": -1.0, "mean_xte_m": math.inf, "env_steps": 0}
        self.validators = []
        if config.validate_every and config.validation_layouts:
            self.validators = [shared_evaluator(v, config.validation_layouts,
                                                agent_period_steps=config.agent_period_steps)
                               for v in config.vehicles]
            if resume:
                self.best = best_validation(out) or self.best

    @property
    def enabled(self) -> bool:
        return bool(self.validators)

    def due(self, chunk: int, num_chunks: int) -> bool:
        return self.enabled and (chunk % self.config.validate_every == 0 or chunk == num_chunks)

    def validate(self, state, env_steps: int, line: dict):
        """Score seed 0 now; adds validation_success / validation_mean_xte_m to ``line``."""
        weights = policy_weights(state, 0)
        results = [v.validate(weights, seed=self.config.seed + 12345) for v in self.validators]
        score = sum(r["success"] for r in results) / len(results)
        xte = sum(r["mean_xte_m"] for r in results) / len(results)
        line["validation_success"] = score
        line["validation_mean_xte_m"] = xte
        candidate = {"score": score, "mean_xte_m": xte, "env_steps": env_steps}
        if better_validation(candidate, self.best):
            self.best = candidate
            if self.primary:
                export_state(self.config, state, self.path, 0, env_steps, validation=candidate, weights=weights)


def run(config, out: str, resume: bool = False, progress: bool = True, finish: bool = True,
        stop_after_chunks: int | None = None) -> dict:
    """Train ``config`` into the run folder ``out``. ``stop_after_chunks`` ends early
    (after a checkpoint), as a crash would: for tests of ``--resume``.

    Under jax.distributed every process runs this same loop (each chunk is one program
    over all their devices; Orbax writes each process's shards)."""
    t_start = time.perf_counter()
    primary = jax.process_index() == 0
    sync = _process_sync()
    trainer = trainer_for(config)
    state, manager, lines = open_run(config, out, resume, trainer, primary, sync)
    env_steps = int(jax.device_get(state.env_steps[0]))
    done_chunks = chunk = env_steps // trainer.steps_per_chunk
    wall_offset = lines[-1]["wall_s"] if lines else 0.0
    selection = ModelSelection(config, out, resume, primary)
    bar = _progress(config.total_steps, env_steps, progress and primary)
    with open(os.path.join(out, METRICS_FILE) if primary else os.devnull, "a") as log:
        while chunk < trainer.num_chunks:
            state, metrics = trainer.run_chunk(state)
            metrics = jax.device_get(metrics)
            chunk += 1
            old_steps, env_steps = env_steps, chunk * trainer.steps_per_chunk
            line = _chunk_line(chunk, env_steps, wall_offset + time.perf_counter() - t_start, metrics, config)
            if selection.due(chunk, trainer.num_chunks):
                selection.validate(state, env_steps, line)
            log.write(json.dumps(line) + "\n")
            log.flush()
            lines.append(line)
            last = chunk == trainer.num_chunks
            if last or (env_steps // config.checkpoint_every) > (old_steps // config.checkpoint_every):
                save_checkpoint(manager, env_steps, state, config, len(lines))
            _advance(bar, line, env_steps - old_steps, config)
            if stop_after_chunks is not None and chunk - done_chunks >= stop_after_chunks:
                _close(bar)
                return {"run": out, "stopped_at": env_steps}
    _close(bar)
    summary = {"run": out, "env_steps": env_steps, "control_steps": env_steps * config.agent_period_steps,
               "train_wall_s": round(time.perf_counter() - t_start, 2)}
    if finish:
        # Reading a policy out of the (replicated) global state is a step every process takes.
        weights = [policy_weights(state, seed) for seed in range(config.num_seeds)]
        if primary:
            summary.update(_finish(config, weights, out, lines, env_steps,
                                   selection.path if selection.enabled else None))
        sync("finished")
    summary["total_wall_s"] = round(time.perf_counter() - t_start, 2)
    return summary


def _finish(config, weights, out, lines, env_steps, best_path=None) -> dict:
    """The run's policy files, eval.json and training curves."""
    policies = []
    for seed in range(config.num_seeds):
        name = "policy_last.npz" if seed == 0 else f"policy_seed{seed}.npz"
        policies.append(export_state(config, None, os.path.join(out, name), seed, env_steps, weights=weights[seed]))
    # policy.npz: seed 0's best validated policy (or its last one without validation).
    shutil.copyfile(best_path if best_path and os.path.isfile(best_path) else policies[0],
                    os.path.join(out, "policy.npz"))
    policies[0] = os.path.join(out, "policy.npz")
    result = {"policy": policies[0]}
    if config.eval_episodes > 0:
        result.update(_evaluate_policies(config, policies, out))
    try:
        result["curves"] = plot_training_curves(lines, os.path.join(out, "training_curves.png"))
    except ImportError:  # matplotlib is an optional extra
        print("jaxnav.train: matplotlib is not installed; skipping training_curves.png "
              "(pip install 'jaxnav[plots]')", file=sys.stderr)
    return result


def _evaluate_policies(config, policies, out) -> dict:
    """Randomised episodes of every built-in mission for each seed's policy -> eval.json."""
    evals = []
    for vehicle in config.vehicles:
        evaluator = shared_evaluator(vehicle, config.eval_episodes, agent_period_steps=config.agent_period_steps)
        names = builtin_names(domain_of(vehicle))
        for seed, path in enumerate(policies):
            weights, _ = load_policy(path)
            for row in evaluate_builtins(weights, vehicle, names, config.eval_episodes, seed=1000 + seed,
                                         evaluator=evaluator):
                evals.append(dict(row, seed_index=seed, policy=os.path.basename(path)))
    with open(os.path.join(out, "eval.json"), "w") as f:
        json.dump(evals, f, indent=2)
    return {"eval": {r["scenario"]: {"episodes": r["episodes"], "success": r["success"],
                                     "collisions": r["collisions"],
                                     "collision_ci95": [round(x, 4) for x in r["collision_ci95"]],
                                     "mean_xte_m": round(r["mean_xte_m"], 4)} for r in evals
                     if r["seed_index"] == 0},
            "eval_success": sum(r["success"] for r in evals) / len(evals)}


def _progress(total, initial, enabled):
    if not enabled:
        return None
    try:
        from tqdm import tqdm  # optional: no bar without it
    except ImportError:
        return None
    return tqdm(total=total, initial=min(initial, total), unit="dec", unit_scale=True, dynamic_ncols=True,
                file=sys.stderr, desc="train")


def _advance(bar, line, steps, config):
    if bar is None:
        return
    bar.update(min(steps, bar.total - bar.n))
    fmt = lambda v, spec: "-" if v is None else format(v, spec)
    bar.set_postfix_str(f"eps {line['epsilon']:.2f} ep {line['episodes']} ret {fmt(line['mean_return'], '.0f')} "
                        f"succ {fmt(line['success_rate'], '.2f')} coll {fmt(line['collision_rate'], '.2f')} "
                        f"maxQ {line['mean_max_q']:.1f}")


def _close(bar):
    if bar is not None:
        bar.close()


# --------------------------------------------------------------------------- CLI


def build_parser():
    parser = argparse.ArgumentParser(prog="python -m jaxnav.train", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="Any other TrainConfig field: --set NAME=VALUE (JSON value), repeatable.")
    parser.add_argument("--preset", default="fast", choices=sorted(TRAIN_PRESETS), help="base config (default: fast)")
    parser.add_argument("--domain", choices=("agv", "asv", "both"), default=None,
                        help="both: half the envs are the ground robot, half the WAM-V, one agent")
    parser.add_argument("--vehicle", default=None, help="agv | wamv | otter | bream | agv+wamv "
                        "(default: the domain's first)")
    parser.add_argument("--num-envs", type=int, default=None)
    parser.add_argument("--total-steps", type=int, default=None, help="agent decisions summed over envs, per seed")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--num-seeds", type=int, default=None)
    parser.add_argument("--out", default=None, help="run folder (default: runs/<vehicle>-<preset>-s<seed>-<time>)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="override a config field")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    dist = parser.add_argument_group(
        "multi-host (jax.distributed)", "Start the same command once per host (process); the env batch is split "
        "over the devices of all of them and --out must be a folder they all see. Process 0 writes the run files.")
    dist.add_argument("--coordinator", metavar="HOST:PORT", default=None,
                      help="address of process 0's coordination service")
    dist.add_argument("--num-processes", type=int, default=None)
    dist.add_argument("--process-id", type=int, default=None)
    dist.add_argument("--distributed", action="store_true",
                      help="jax.distributed.initialize() with the cluster detected from the environment "
                           "(SLURM, Open MPI, Kubernetes, Cloud TPU)")
    return parser


def init_distributed(args):
    """jax.distributed.initialize from the CLI flags, before any JAX computation."""
    given = [args.coordinator is not None, args.num_processes is not None, args.process_id is not None]
    if not (any(given) or args.distributed):
        return
    if any(given) and not all(given):
        raise RunError("--coordinator, --num-processes and --process-id go together")
    if all(given) and not (args.num_processes >= 1 and 0 <= args.process_id < args.num_processes):
        raise RunError(f"--process-id {args.process_id} must be in [0, --num-processes {args.num_processes})")

    # CPU hosts exchange gradients through gloo (XLA's CPU collectives); GPUs use NCCL.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        if all(given):
            jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)
        else:
            jax.distributed.initialize()
    except (RuntimeError, ValueError) as err:
        raise RunError(f"jax.distributed.initialize failed: {str(err).splitlines()[0]}") from None


def config_from_args(args):
    overrides = {}
    fields = {f.name for f in dataclasses.fields(TrainConfig)}
    for item in args.set:
        name, sep, raw = item.partition("=")
        if not sep or name not in fields:
            raise RunError(f"--set {item!r}: expected NAME=VALUE with NAME a config field ({', '.join(sorted(fields))})")
        try:
            value = json.loads({"True": "true", "False": "false"}.get(raw, raw))
        except json.JSONDecodeError:
            value = raw
        overrides[name] = tuple(value) if isinstance(value, list) else value
    for name in ("domain", "vehicle", "num_envs", "total_steps", "seed", "num_seeds"):
        value = getattr(args, name)
        if value is not None:
            overrides[name] = value
    if "domain" in overrides and "vehicle" not in overrides:
        overrides["vehicle"] = VEHICLES_BY_DOMAIN.get(overrides["domain"], ("?",))[0]
    if "vehicle" in overrides and "domain" not in overrides:
        overrides["domain"] = domain_of(str(overrides["vehicle"]))
    try:
        config = preset(args.preset, **overrides)
    except (TypeError, ValueError) as err:
        raise RunError(str(err)) from None

    # Every scenario of the mix is read before any run folder exists.
    for spec in config.scenarios:
        try:
            load_scenario(spec)
        except ScenarioError as err:
            raise RunError(f"scenarios: {err}") from None
    return config


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    compile_cache.enable()
    try:
        config = config_from_args(args)
        init_distributed(args)
        if args.resume and not args.out:
            raise RunError("--resume needs --out, the run folder to continue")
        if jax.process_count() > 1 and not args.out:
            raise RunError(f"a run over {jax.process_count()} processes needs --out, a folder all of them see")
        out = args.out or os.path.join(
            "runs", f"{config.vehicle}-{args.preset}-s{config.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
        if args.resume and not os.path.isdir(out):
            raise RunError(f"--resume: {out} does not exist")
        summary = run(config, out, resume=args.resume, progress=not args.no_progress)
    except RunError as err:
        print(f"jaxnav.train: error: {err}", file=sys.stderr)
        return 2
    if jax.process_index() == 0:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
