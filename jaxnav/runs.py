"""Run folders: the config beside the run, Orbax checkpoints of the whole training
state, and the policy files written from them (as brax keeps ``training/checkpoint.py``).

Layout of a run folder (``jaxnav.train`` documents the rest):
    config.json                   the full TrainConfig
    checkpoints/<step>/           Orbax: ``state`` (TrainState) and ``meta`` (JSON)
    checkpoints/config_<step>.json  the meta beside it, readable without Orbax (pruned with it)
    run_info.json                 package versions, devices, command line of each start

A checkpoint that cannot be read is skipped, with a warning, for the one before it.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata as metadata
import json
import os
import platform
import sys
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from . import CONTROL_DT_S
from .config import CONFIG_FILE, RunError, TrainConfig, load_run_config
from .dqn import trainer_for
from .policy_file import build_manifest, load_policy, save_policy
from .presets import get_preset
from .qnet import flatten_flax_params

CHECKPOINT_DIR = "checkpoints"
METRICS_FILE = "metrics.jsonl"
BEST_POLICY = "best.npz"
RUN_INFO = "run_info.json"


# --------------------------------------------------------------------------- the folder


def check_run_folder(config: TrainConfig, out: str, resume: bool):
    """Refuse a folder that already holds a run (unless resuming it) or a resume with
    another config; writes nothing."""
    if resume:
        saved = load_run_config(out)
        if saved != config:
            changed = [f.name for f in dataclasses.fields(config) if getattr(saved, f.name) != getattr(config, f.name)]
            raise RunError(f"--resume: the run in {out} was trained with a different config "
                           f"({', '.join(changed)}); resume with the same options")
    elif os.path.exists(os.path.join(out, CONFIG_FILE)):
        raise RunError(f"{out} already holds a run; pass --resume to continue it or choose another --out")


def write_config(config: TrainConfig, out: str):
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, CONFIG_FILE), "w") as f:
        json.dump(config.to_json(), f, indent=2)


def write_run_info(out: str, resumed_at: int | None = None):
    """Append this start of the run (versions, devices, command line) to run_info.json."""
    def version(package):
        try:
            return metadata.version(package)
        except metadata.PackageNotFoundError:
            return None

    path = os.path.join(out, RUN_INFO)
    starts = []
    if os.path.isfile(path):
        try:
            with open(path) as f:
                starts = json.load(f).get("starts", [])
        except (json.JSONDecodeError, AttributeError):
            starts = []
    starts.append({
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "resumed_at_decisions": resumed_at, "command": sys.argv,
        "python": platform.python_version(), "platform": platform.platform(),
        "packages": {p: version(p) for p in ("jaxnav", "jax", "jaxlib", "flax", "optax", "orbax-checkpoint",
                                             "numpy")},
        "devices": [str(d) for d in jax.devices()], "process_count": jax.process_count(),
    })
    with open(path, "w") as f:
        json.dump({"starts": starts}, f, indent=2)


def read_metrics(path: str) -> list:
    """The lines of a metrics.jsonl up to the first one cut by a kill (nothing after it is trusted)."""
    if not os.path.isfile(path):
        return []
    lines = []
    with open(path) as f:
        for line in f:
            try:
                lines.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return lines


# --------------------------------------------------------------------------- checkpoints


def checkpoint_manager(run_dir: str, keep: int, create: bool = True) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, enable_async_checkpointing=False)
    return ocp.CheckpointManager(os.path.abspath(os.path.join(run_dir, CHECKPOINT_DIR)), options=options)


def save_checkpoint(manager, step: int, state, config: TrainConfig, metrics_lines: int):
    meta = {"config": config.to_json(), "config_sha256": config.digest(), "env_steps": step,
            "metrics_lines": metrics_lines}
    manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state), meta=ocp.args.JsonSave(meta)))
    manager.wait_until_finished()
    if jax.process_index() != 0:
        return
    directory = str(manager.directory)
    with open(os.path.join(directory, f"config_{step}.json"), "w") as f:
        json.dump(meta, f, indent=2)
    # Each copy goes with its checkpoint when Orbax prunes that one (keep_checkpoints).
    kept = {f"config_{s}.json" for s in manager.all_steps()}
    for name in os.listdir(directory):
        if name.startswith("config_") and name.endswith(".json") and name not in kept:
            os.remove(os.path.join(directory, name))


# Orbax's message when the saved tree and the one asked for differ in structure.
_STRUCTURE_MISMATCH = "tree structures do not match"


def restore_latest(manager, abstract_state, step: int | None = None, partial: bool = False):
    """-> (state, meta) from the newest checkpoint that restores (or exactly ``step``).
    ``partial``: ``abstract_state`` names a part of the saved state (a dict of some of its
    fields) and only that part is read from disk."""
    steps = sorted(manager.all_steps(), reverse=True)
    if step is not None:
        if step not in steps:
            raise RunError(f"no checkpoint at step {step}; available: {sorted(steps)}")
        steps = [step]
    layout_changed = []
    for candidate in steps:
        try:
            if partial:
                # Orbax reads only the leaves named (the replay, most of a checkpoint, stays on disk).
                state_args = ocp.args.PyTreeRestore(item=abstract_state, partial_restore=True,
                                                    restore_args=jax.tree.map(_restore_args, abstract_state))
            else:
                state_args = ocp.args.StandardRestore(abstract_state)
            restored = manager.restore(candidate, args=ocp.args.Composite(state=state_args,
                                                                          meta=ocp.args.JsonRestore()))
            return restored["state"], restored["meta"]
        except Exception as err:  # noqa: BLE001 - any unreadable checkpoint is skipped, loudly
            text = str(err)
            if _STRUCTURE_MISMATCH in text:
                # Not damage: the training state's layout differs from this version's.
                layout_changed.append(text.split(":\n", 1)[-1].split(":", 1)[0].strip() or "?")
                continue
            warnings.warn(f"checkpoint at step {candidate} could not be restored ({type(err).__name__}: "
                          f"{text[:200]}); trying the previous one", stacklevel=2)
    if layout_changed and len(layout_changed) == len(steps):
        run_dir = os.path.dirname(os.path.normpath(str(manager.directory)))
        raise RunError(f"{manager.directory}: the checkpoints hold a training state of another layout (written by "
                       f"another jaxnav version; first difference: {layout_changed[0]}), so they cannot be resumed "
                       f"here. The run's policy files still load: fine-tune from them in a new run with "
                       f"--init-policy {os.path.join(run_dir, 'policy.npz')}")
    raise RunError(f"{manager.directory}: no checkpoint could be restored")


def _restore_args(leaf):
    return ocp.ArrayRestoreArgs(sharding=jax.sharding.SingleDeviceSharding(jax.devices()[0]), dtype=leaf.dtype)


def abstract_state(state):
    """Shapes, dtypes and shardings of ``state``: what Orbax restores into."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=getattr(x, "sharding", None)),
                        state)


def _run_checkpoints(run_dir: str):
    """-> (config, trainer, checkpoint manager) of an existing run folder; RunError otherwise."""
    config = load_run_config(run_dir)
    if not os.path.isdir(os.path.join(run_dir, CHECKPOINT_DIR)):
        raise RunError(f"{run_dir}: no checkpoints folder")
    return config, trainer_for(config), checkpoint_manager(run_dir, config.keep_checkpoints, create=False)


def restore_for_export(run_dir: str, step: int | None = None):
    """-> (config, state, step) of a run's checkpoint, the whole training state."""
    config, trainer, manager = _run_checkpoints(run_dir)
    abstract = abstract_state(trainer.init(jax.random.PRNGKey(config.seed)))
    state, meta = restore_latest(manager, abstract, step)
    return config, state, int(meta["env_steps"])


def restore_params(run_dir: str, step: int | None = None):
    """-> (config, params of every seed (the online networks, leading seed axis), step) of a
    run's checkpoint, reading nothing else (no replay, optimiser or env state): what a
    policy file needs. Shapes come from ``jax.eval_shape``, so nothing is compiled or run."""
    config, trainer, manager = _run_checkpoints(run_dir)
    shapes = jax.eval_shape(lambda key: trainer._init(trainer.seed_keys(key)), jax.ShapeDtypeStruct((2,), jnp.uint32))
    part, meta = restore_latest(manager, {"params": shapes.params}, step, partial=True)
    return config, part["params"], int(meta["env_steps"])


# --------------------------------------------------------------------------- policy files


def policy_weights(state, seed: int = 0, params=None) -> dict:
    """Seed ``seed``'s online network (of ``state``, or of ``params`` with a leading seed
    axis) as the policy file's float32 arrays."""
    params = jax.device_get(jax.tree.map(lambda x: x[seed], state.params if params is None else params))
    return {k: np.asarray(v, np.float32) for k, v in flatten_flax_params(params).items()}


def export_state(config: TrainConfig, state, out: str, seed: int = 0, step: int | None = None, validation=None,
                 weights: dict | None = None) -> str:
    """Write seed ``seed``'s greedy policy (or the given ``weights`` of it) to ``out``."""
    weights = policy_weights(state, seed) if weights is None else weights
    vehicle = get_preset(config.vehicles[0]).params
    manifest = build_manifest(weights, hidden=config.hidden, dueling=config.dueling, num_beams=config.num_beams,
                              vehicle=config.vehicle, domain=config.domain, autonomy=vehicle.autonomy,
                              lidar=vehicle.lidar, agent_period_steps=config.agent_period_steps, dt=CONTROL_DT_S,
                              config_sha256=config.digest(), scan_history=config.scan_history,
                              extra={"seed_index": seed, "env_steps": step, "validation": validation})
    return save_policy(out, weights, manifest)


def best_validation(run_dir: str) -> dict | None:
    """The validation record of a run's best policy so far (None before the first)."""
    path = os.path.join(run_dir, BEST_POLICY)
    return load_policy(path)[1]["extra"]["validation"] if os.path.isfile(path) else None
