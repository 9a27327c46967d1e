"""``python -m jaxnav.export``: write a run's policy file from one of its checkpoints.

    python -m jaxnav.export --run runs/NAME [--step STEP] [--seed S] [--out policy.npz]

A thin layer: ``jaxnav.runs`` restores the checkpoint, ``jaxnav.policy_file`` writes the
file (its format is documented there).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from .policy_file import PolicyError
from .runs import RunError, export_state, policy_weights, restore_params


def export_run(run_dir: str, out: str | None = None, step: int | None = None, seed: int = 0) -> str:
    """Restore the networks of a run's checkpoint (latest unless ``step``; nothing else is
    read) and write seed ``seed``'s policy file."""
    config, params, step = restore_params(run_dir, step)
    if not 0 <= seed < config.num_seeds:
        raise RunError(f"seed index {seed} is out of range: the run trained {config.num_seeds} seed(s)")
    out = out or os.path.join(run_dir, f"policy_step{step}_seed{seed}.npz")
    return export_state(config, None, out, seed, step, weights=policy_weights(None, seed, params))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m jaxnav.export", description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", required=True, help="run folder written by python -m jaxnav.train")
    parser.add_argument("--step", type=int, default=None, help="checkpoint step (default: the latest good one)")
    parser.add_argument("--seed", type=int, default=0, help="which seed of a multi-seed run")
    parser.add_argument("--out", default=None, help="output .npz (default: RUN/policy_step{STEP}_seed{S}.npz)")
    args = parser.parse_args(argv)
    try:
        path = export_run(args.run, args.out, args.step, args.seed)
    except (RunError, PolicyError) as err:
        print(f"jaxnav.export: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({"policy": path}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
