"""``python -m jaxnav.train``: train the DQN agent and write a run folder.

    python -m jaxnav.train [--preset fast|paper] [--domain agv|asv|both] [--vehicle NAME]
        [--num-envs N] [--total-steps N] [--seed S] [--num-seeds K] [--out DIR] [--resume]
        [--<any TrainConfig field> VALUE ...]

Run folder (default ``runs/<vehicle>-<preset>-s<seed>-<time>``):
    config.json        the full TrainConfig
    metrics.jsonl      one line per chunk (env steps, wall s, episodes, mean return,
                       success and collision rates, mean episode length and waypoints,
                       mean max-Q as in the paper's Fig. 6, loss, epsilon, learning
                       rate, decisions/s, validation)
    checkpoints/       Orbax checkpoints (every ``checkpoint_every`` decisions and at
                       the end), each with its config JSON beside it (pruned with it)
    policy.npz         seed 0's greedy policy with the best validation success (procedural
                       layouts, never the built-ins) -- also best.npz; policy_last.npz the
                       last one; policy_seed{K}.npz the last policy of the other seeds
    eval.json          ``eval_episodes`` randomised episodes of each built-in mission of the
                       domain (both: each), rates with Wilson 95 % intervals
    training_curves.png  average max-Q and return vs training (paper Fig. 6)

Every TrainConfig field is a flag (``--help`` lists them with their defaults; values are
JSON, so ``--hidden "[128, 128]"``); ``--set NAME=VALUE`` does the same. Every bad value
exits with code 2 and one line naming it, before anything is written.

``--out RUN --resume`` continues from the latest good checkpoint of ``RUN`` with the
config saved there (flags given beside it must agree with it): parameters,
optimiser, replay buffer, env states, keys and counters are all in the checkpoint, so a
resumed run ends bit-identical to an uninterrupted one with the same config and seed.
A checkpoint that cannot be read is skipped, with a warning, for the one before it.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import sys
import time

from . import compile_cache
from .config import (TRAIN_DOMAINS, TRAIN_PRESETS, VEHICLES_BY_DOMAIN, RunError, TrainConfig, field_help,
                     load_run_config, preset)
from .presets import domain_of
from .scenarios import ScenarioError, load_scenario

# Flags that are not TrainConfig fields.
_CLI_ONLY = ("preset", "out", "resume", "set", "no_progress", "tensorboard", "coordinator", "num_processes", "process_id",
             "distributed")


def build_parser():
    """The CLI, generated from TrainConfig's fields (no JAX imported)."""
    parser = argparse.ArgumentParser(prog="python -m jaxnav.train", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="Values are JSON where that matters: --hidden '[128, 128]', "
                                            "--scenarios '[\"builtin:agv_arena\"]', --double false.")
    parser.add_argument("--preset", default=None, choices=sorted(TRAIN_PRESETS),
                        help="base config the other flags change (default: fast)")
    parser.add_argument("--out", default=None, help="run folder (default: runs/<vehicle>-<preset>-s<seed>-<time>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its latest checkpoint, with its saved config")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="set a config field (JSON value), repeatable; the same as --NAME VALUE")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar or per-chunk lines on stderr")
    parser.add_argument("--tensorboard", action="store_true",
                        help="also write each chunk's metrics as TensorBoard scalars to OUT/tensorboard "
                             "(pip install 'jaxnav[tensorboard]')")
    fields = parser.add_argument_group("training config (TrainConfig; defaults of the fast preset)")
    for name, (default, text) in field_help().items():
        choices = {"domain": TRAIN_DOMAINS}.get(name)
        fields.add_argument("--" + name.replace("_", "-"), dest=name, default=None, choices=choices,
                            metavar=None if choices else name.upper(),
                            help=f"{text} (default: {json.dumps(default)})".replace("%", "%%"))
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
    import jax  # jax.distributed set-up: only for multi-host runs, before any computation

    # CPU hosts exchange gradients through gloo (XLA's CPU collectives); GPUs use NCCL.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        if all(given):
            jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)
        else:
            jax.distributed.initialize()
    except (RuntimeError, ValueError) as err:
        raise RunError(f"jax.distributed.initialize failed: {str(err).splitlines()[0]}") from None


def _value(name: str, raw: str):
    """A flag's text -> the field's value: JSON where it parses (numbers, true/false, lists),
    else the text itself; a list becomes a tuple, and one name a one-entry tuple for the
    tuple fields (``--scenarios builtin:agv_arena``)."""
    try:
        value = json.loads({"True": "true", "False": "false"}.get(raw, raw))
    except json.JSONDecodeError:
        value = raw
    if isinstance(value, list):
        return tuple(value)
    if isinstance(TrainConfig.__dataclass_fields__[name].default, tuple) and isinstance(value, str):
        return (value,)
    return value


def overrides_from_args(args) -> dict:
    """The config fields the command line sets (flags and --set), nothing else."""
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    overrides = {}
    for item in args.set:
        name, sep, raw = item.partition("=")
        if not sep or name not in names:
            raise RunError(f"--set {item!r}: expected NAME=VALUE with NAME a config field ({', '.join(sorted(names))})")
        overrides[name] = _value(name, raw)
    for name in names:
        raw = getattr(args, name)
        if raw is not None:
            overrides[name] = _value(name, raw)
    return overrides


def config_from_args(args) -> TrainConfig:
    """The run's config: the preset (or, with --resume, the saved config) and the flags on
    top; every scenario of the mix is read before any run folder exists."""
    overrides = overrides_from_args(args)
    if "domain" in overrides and "vehicle" not in overrides:
        overrides["vehicle"] = VEHICLES_BY_DOMAIN.get(overrides["domain"], ("?",))[0]
    if "vehicle" in overrides and "domain" not in overrides:
        overrides["domain"] = domain_of(str(overrides["vehicle"]))
    try:
        if args.resume and args.out and args.preset is None:
            # The run's own config; flags given beside --resume must agree with it.
            config = dataclasses.replace(load_run_config(args.out), **overrides).validate()
        else:
            config = preset(args.preset or "fast", **overrides)
    except RunError:
        raise
    except (TypeError, ValueError) as err:
        raise RunError(str(err)) from None
    for spec in config.scenarios:
        try:
            load_scenario(spec)
        except ScenarioError as err:
            raise RunError(f"scenarios: {err}") from None
    return config


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.resume and not args.out:
            raise RunError("--resume needs --out, the run folder to continue")
        if args.resume and not os.path.isdir(args.out):
            raise RunError(f"--resume: {args.out} does not exist")
        config = config_from_args(args)
        if args.tensorboard and importlib.util.find_spec("tensorboardX") is None:
            raise RunError("--tensorboard needs tensorboardX: pip install 'jaxnav[tensorboard]'")
        compile_cache.enable()
        init_distributed(args)
        # The training stack (JAX, Orbax, ~2 s to import): loaded once the flags are checked,
        # so --help and bad flags answer at once.
        import jax

        from .loop import run

        if jax.process_count() > 1 and not args.out:
            raise RunError(f"a run over {jax.process_count()} processes needs --out, a folder all of them see")
        out = args.out or os.path.join(
            "runs", f"{config.vehicle}-{args.preset or 'fast'}-s{config.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
        summary = run(config, out, resume=args.resume, progress=not args.no_progress, tensorboard=args.tensorboard)
    except RunError as err:
        print(f"jaxnav.train: error: {err}", file=sys.stderr)
        return 2
    if jax.process_index() == 0:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
