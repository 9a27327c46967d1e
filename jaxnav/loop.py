"""The training run over a run folder: open or resume it, the chunk loop (log, checkpoint,
validate and select), and the finished run's policies, eval.json and curves.

``run(config, out)`` is what ``python -m jaxnav.train`` calls once its flags are checked;
``jaxnav.runs`` holds the folder's files and checkpoints, ``jaxnav.dqn`` the jitted chunk.
Under jax.distributed every process runs this same loop (each chunk is one program over
all their devices; Orbax writes each process's shards); process 0 alone writes the files.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time

import jax
import numpy as np
from jax.experimental import multihost_utils
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from .dqn import learning_rate, trainer_for
from .evaluator import evaluate_builtins, shared_evaluator
from .plots import plot_training_curves
from .policy_file import load_policy
from .presets import domain_of
from .runs import (BEST_POLICY, METRICS_FILE, RunError, abstract_state, best_validation, check_run_folder,
                   checkpoint_manager, export_state, policy_weights, read_metrics, restore_latest, save_checkpoint,
                   write_config, write_run_info)
from .scenarios import builtin_names


def better_validation(candidate: dict, best: dict) -> bool:
    """Model selection: a higher validation success wins; at equal success, a lower mean
    XTE (m). Both dicts hold ``score`` (success in [0, 1]) and ``mean_xte_m``."""
    if candidate["score"] != best["score"]:
        return candidate["score"] > best["score"]
    return candidate["mean_xte_m"] < best.get("mean_xte_m", math.inf)


def select(candidate: dict, best: dict, rule: str, layouts: int) -> tuple[bool, dict]:
    """Does ``candidate`` (``score``, ``mean_xte_m``, ``env_steps``) replace the policy
    selected so far (``best``)? -> (take it, the candidate as recorded).

    rule "xte": ``better_validation``. Rule "latest": the latest validation whose success
    is within one of the ``layouts`` of the best seen so far (recorded in the selected one
    as ``best_score_seen``, so a resumed run goes on as it would have). Checked online
    this is the latest such validation of the whole run: a new best is itself taken."""
    if rule == "xte":
        return better_validation(candidate, best), candidate
    seen = max(candidate["score"], best.get("best_score_seen", best["score"]))
    candidate = {**candidate, "best_score_seen": seen}
    return candidate["score"] >= seen - 1.0 / layouts - 1e-9, candidate


# --------------------------------------------------------------------------- the run


def _chunk_line(chunk: int, env_steps: int, wall: float, metrics, config, rate: float, lr: float) -> dict:
    """One metrics.jsonl line; rate: decisions/s of this chunk (all seeds), lr: the
    learning rate at its end."""
    m = {k: np.asarray(v, np.float64) for k, v in metrics.items()}
    episodes = np.maximum(m["episodes"], 1)
    per_seed = {
        "episodes": m["episodes"].astype(int).tolist(),
        "mean_return": (m["return_sum"] / episodes).tolist(),
        "success_rate": (m["successes"] / episodes).tolist(),
        "collision_rate": (m["collisions"] / episodes).tolist(),
        "mean_max_q": m["max_q"].tolist(),
        "loss": m["loss"].tolist(),
        "mean_episode_control_steps": (m["length_sum"] / episodes).tolist(),
        "mean_waypoints": (m["waypoints"] / episodes).tolist(),
    }
    has = m["episodes"] > 0
    mean = lambda v: float(np.mean(np.asarray(v)[has])) if has.any() else None
    return {
        "chunk": chunk, "env_steps": env_steps, "control_steps": env_steps * config.agent_period_steps,
        "wall_s": round(wall, 3), "episodes": int(m["episodes"].sum()),
        "mean_return": mean(per_seed["mean_return"]), "success_rate": mean(per_seed["success_rate"]),
        "collision_rate": mean(per_seed["collision_rate"]),
        "mean_episode_control_steps": mean(per_seed["mean_episode_control_steps"]),
        "mean_waypoints": mean(per_seed["mean_waypoints"]),
        "decisions_per_s": round(rate, 1), "learning_rate": lr,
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
    if primary:
        write_run_info(out, int(jax.device_get(state.env_steps[0])) if resume else None)
    return state, manager, lines


TENSORBOARD_DIR = "tensorboard"


class ScalarLog:
    """A chunk's metrics line as TensorBoard scalars (tensorboardX, an optional extra):
    every number of the line but the counters, at global step ``env_steps``; the
    validation figures under ``validation/``, the rest under ``train/``. On resume the
    events after the resumed step are purged (TensorBoard's ``purge_step``)."""

    SKIP = ("chunk", "env_steps")

    def __init__(self, folder: str, purge_step: int | None = None):
        from tensorboardX import SummaryWriter  # the tensorboard extra

        self.writer = SummaryWriter(folder, purge_step=purge_step)

    def write(self, line: dict):
        for key, value in line.items():
            if key in self.SKIP or isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            tag = "validation/" + key[len("validation_"):] if key.startswith("validation_") else "train/" + key
            self.writer.add_scalar(tag, value, line["env_steps"])
        self.writer.flush()

    def close(self):
        self.writer.close()


class ModelSelection:
    """Validation of seed 0's greedy policy on fixed procedural layouts (the same every
    time), one validator per vehicle trained on or named in ``validation_vehicles`` (the
    score is their mean); the best so far (highest success, then lowest mean XTE) is
    written to ``best.npz``. Success alone
    saturates early in a run and stops telling checkpoints apart, while their XTE on the
    built-in missions still differs."""

    def __init__(self, config, out: str, resume: bool, primary: bool, generators=None):
        """generators: training's GeneratorParams per vehicle (its moving obstacles), the
        validation layouts' (default: each vehicle's own)."""
        self.config, self.primary = config, primary
        trained = dict(zip(config.vehicles, generators if generators is not None else [None] * len(config.vehicles)))
        vehicles = config.validation_vehicles or config.vehicles
        # A vehicle not trained on is validated on its own generator's layouts.
        self.generators = [trained.get(v) for v in vehicles]
        self.path = os.path.join(out, BEST_POLICY)
        self.best = {"score": -1.0, "mean_xte_m": math.inf, "env_steps": 0}
        self.validators = []
        if config.validate_every and config.validation_layouts:
            self.validators = [shared_evaluator(v, config.validation_layouts, num_beams=config.num_beams,
                                                agent_period_steps=config.agent_period_steps)
                               for v in vehicles]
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
        results = [v.validate(weights, seed=self.config.seed + 12345, generator=g)
                   for v, g in zip(self.validators, self.generators)]
        score = sum(r["success"] for r in results) / len(results)
        xte = sum(r["mean_xte_m"] for r in results) / len(results)
        line["validation_success"] = score
        line["validation_mean_xte_m"] = xte
        take, candidate = select({"score": score, "mean_xte_m": xte, "env_steps": env_steps}, self.best,
                                 self.config.selection, self.config.validation_layouts)
        if take:
            self.best = candidate
            if self.primary:
                export_state(self.config, state, self.path, 0, env_steps, validation=candidate, weights=weights)


def run(config, out: str, resume: bool = False, progress: bool = True, finish: bool = True,
        stop_after_chunks: int | None = None, tensorboard: bool = False) -> dict:
    """Train ``config`` into the run folder ``out``. ``stop_after_chunks`` ends early
    (after a checkpoint), as a crash would: for tests of ``--resume``. ``tensorboard``:
    each chunk's metrics also as TensorBoard scalars in ``out/tensorboard``.

    Under jax.distributed every process runs this same loop (each chunk is one program
    over all their devices; Orbax writes each process's shards)."""
    t_start = time.perf_counter()
    primary = jax.process_index() == 0
    sync = _process_sync()
    try:
        trainer = trainer_for(config)  # before any file is written: devices, divisibility
    except ValueError as err:
        raise RunError(str(err)) from None
    state, manager, lines = open_run(config, out, resume, trainer, primary, sync)
    env_steps = int(jax.device_get(state.env_steps[0]))
    done_chunks = chunk = env_steps // trainer.steps_per_chunk
    wall_offset = lines[-1]["wall_s"] if lines else 0.0
    params = trainer.env_params if isinstance(trainer.env_params, tuple) else (trainer.env_params,)
    selection = ModelSelection(config, out, resume, primary, [p.generator for p in params])
    bar = ProgressReport(config.total_steps, env_steps, progress and primary)
    scalars = ScalarLog(os.path.join(out, TENSORBOARD_DIR), env_steps if resume else None) \
        if tensorboard and primary else None
    schedule = learning_rate(config)
    chunk_start = time.perf_counter()
    with open(os.path.join(out, METRICS_FILE) if primary else os.devnull, "a") as log:
        while chunk < trainer.num_chunks:
            state, metrics = trainer.run_chunk(state)
            metrics = jax.device_get(metrics)
            chunk += 1
            old_steps, env_steps = env_steps, chunk * trainer.steps_per_chunk
            now = time.perf_counter()
            rate = (env_steps - old_steps) * config.num_seeds / max(now - chunk_start, 1e-9)
            updates = int(jax.device_get(state.updates[0]))  # gradient steps so far: the schedule's count
            line = _chunk_line(chunk, env_steps, wall_offset + now - t_start, metrics, config, rate,
                               float(schedule(updates)) if callable(schedule) else float(schedule))
            if selection.due(chunk, trainer.num_chunks):
                selection.validate(state, env_steps, line)
            log.write(json.dumps(line) + "\n")
            log.flush()
            lines.append(line)
            if scalars is not None:
                scalars.write(line)
            last = chunk == trainer.num_chunks
            if last or (env_steps // config.checkpoint_every) > (old_steps // config.checkpoint_every):
                save_checkpoint(manager, env_steps, state, config, len(lines))
            bar.update(line, env_steps - old_steps, rate)
            chunk_start = time.perf_counter()
            if stop_after_chunks is not None and chunk - done_chunks >= stop_after_chunks:
                bar.close()
                if scalars is not None:
                    scalars.close()
                return {"run": out, "stopped_at": env_steps}
    bar.close()
    if scalars is not None:
        scalars.close()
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
        evaluator = shared_evaluator(vehicle, config.eval_episodes, num_beams=config.num_beams,
                                     agent_period_steps=config.agent_period_steps)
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


class ProgressReport:
    """Live progress on stderr: a rich progress bar with the chunk's metrics on a terminal,
    one JSON-free metric line per chunk otherwise (a log file, CI)."""

    def __init__(self, total: int, initial: int, enabled: bool, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.bar = None
        if enabled and self.stream.isatty():
            self.bar = Progress(TextColumn("train"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                                TextColumn("{task.fields[metrics]}"), console=Console(file=self.stream),
                                transient=False)
            self.task = self.bar.add_task("train", total=total, completed=min(initial, total), metrics="")
            self.bar.start()

    def update(self, line: dict, steps: int, rate: float):
        if not self.enabled:
            return
        fmt = lambda v, spec: "-" if v is None else format(v, spec)
        text = (f"{rate / 1e3:.0f}k dec/s eps {line['epsilon']:.2f} ep {line['episodes']} "
                f"ret {fmt(line['mean_return'], '.0f')} succ {fmt(line['success_rate'], '.2f')} "
                f"coll {fmt(line['collision_rate'], '.2f')} loss {line['loss']:.3f}")
        if "validation_success" in line:
            text += f" val {line['validation_success']:.2f} xte {line['validation_mean_xte_m']:.2f}"
        if self.bar is not None:
            self.bar.update(self.task, advance=steps, metrics=text)
        else:
            print(f"jaxnav.train: {line['env_steps']} decisions, chunk {line['chunk']}: {text}", file=self.stream,
                  flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
