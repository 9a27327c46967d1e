"""Which ground-robot suite figures of a selected policy go with its WAM-V small-buoy
collisions? Spearman rank correlations over the 15 default-config policies of session 22
(seeds 0-5 in step and with overlap 20, seeds 0-2 with overlap 100), from their suite JSON;
then, within the default run (seed 0), every validated checkpoint (``checkpoints.sh``):
its validation success and mean XTE beside its suite collisions.

    python benchmarks/results/overlap/selection_correlation.py
"""

import json
import os

import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
from jaxnav.policy_file import load_policy  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.dirname(HERE)
RUNS = ([os.path.join(RESULTS, "release", f"val256_seed{s}") for s in (0, 1, 2)]
        + [os.path.join(HERE, f"k0_seed{s}") for s in (3, 4, 5)]
        + [os.path.join(HERE, f"ov20_seed{s}") for s in (0, 1, 2)]
        + [os.path.join(HERE, f"k20_seed{s}") for s in (3, 4, 5)]
        + [os.path.join(HERE, f"ov100_seed{s}") for s in (0, 1, 2)])
TARGET = ("asv:small_obstacles", "collisions")
FIGURES = [("agv:static", "collisions"), ("agv:dense_clutter", "collisions"), ("agv:small_obstacles", "collisions"),
           ("agv:head_on", "collisions"), ("agv:agv_arena", "collisions"), ("asv:static", "collisions"),
           ("asv:head_on", "collisions"), ("agv:static", "mean_xte_m"), ("agv:small_obstacles", "mean_xte_m"),
           ("agv:agv_arena", "mean_xte_m")]


def ranks(values) -> np.ndarray:
    """Ranks from 1, ties given their mean rank."""
    values = np.asarray(values, float)
    order = values.argsort(kind="stable")
    out = np.empty(len(values))
    out[order] = np.arange(1, len(values) + 1)
    for v in np.unique(values):
        tied = values == v
        out[tied] = out[tied].mean()
    return out


def spearman(a, b) -> float:
    return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def main():
    rows = []
    for run in RUNS:
        with open(run + ".json") as fh:
            rows.append({f"{r['domain']}:{r['condition']}": r for r in json.load(fh)["rows"]})
    target = [r[TARGET[0]][TARGET[1]] for r in rows]
    print(f"{len(rows)} policies; {TARGET[0]} {TARGET[1]}: {sorted(target)}")
    for condition, key in FIGURES:
        print(f"  {condition:22s} {key:11s} rho = {spearman([r[condition][key] for r in rows], target):+.2f}")
    # What model selection itself saw: the validation's mean XTE, its tie-break at success 1.
    validation = [load_policy(run + "_policy.npz")[1]["extra"]["validation"] for run in RUNS]
    print(f"  validation success {sorted(v['score'] for v in validation)}")
    print(f"  {'validation':22s} {'mean_xte_m':11s} rho = {spearman([v['mean_xte_m'] for v in validation], target):+.2f}")

    within()


KEYS = ("agv:static", "agv:small_obstacles", "asv:static", "asv:small_obstacles")
# Candidate selection rules over (decisions, validation success, validation mean XTE) rows.
RULES = {
    "success, then the lowest XTE (the rule today)": lambda rows: min(rows, key=lambda r: (-r[1], r[2])),
    "success, then the highest XTE": lambda rows: min(rows, key=lambda r: (-r[1], -r[2])),
    "the latest within 1 layout of the best success": lambda rows: max(
        (r for r in rows if r[1] >= max(x[1] for x in rows) - 1.0 / 256 - 1e-9), key=lambda r: r[0]),
    "the last checkpoint": lambda rows: max(rows, key=lambda r: r[0]),
}


def within():
    picks = {rule: [] for rule in RULES}
    for tag in ("", "_seed1", "_seed2"):
        path = os.path.join(HERE, f"checkpoints{tag}.metrics.jsonl")
        if not os.path.exists(path):
            continue
        with open(path) as fh:
            validated = {line["env_steps"]: line for line in map(json.loads, fh) if "validation_success" in line}
        rows = []
        for step, line in sorted(validated.items()):
            result = os.path.join(HERE, f"checkpoint{tag}_{step}.json")
            if os.path.exists(result):
                with open(result) as fh:
                    suite = {f"{r['domain']}:{r['condition']}": r for r in json.load(fh)["rows"]}
                suite = {**{k: r["collisions"] for k, r in suite.items()}, "xte": suite["agv:static"]["mean_xte_m"]}
                rows.append((step, line["validation_success"], line["validation_mean_xte_m"], suite))
        if len(rows) < len(validated):
            continue  # its sweep has not finished
        print(f"\nseed {tag[5:] or 0}, {len(rows)} validated checkpoints: decisions, validation success / mean XTE m, "
              "collisions of 1,000 (agv static, agv small, asv static, asv small), agv static mean XTE m")
        for step, success, xte, suite in rows:
            print(f"  {step:8d}  {success:.3f} / {xte:.3f}  " + " ".join(f"{suite[k]:4d}" for k in KEYS)
                  + f"  {suite['xte']:.2f}")
        for rule, pick in RULES.items():
            picks[rule].append(pick(rows))
    if any(picks.values()):
        print("\nwhat each rule would have picked, per seed: decisions (agv static, agv small, asv static, "
              "asv small collisions; agv static mean XTE m)")
        for rule, chosen in picks.items():
            print(f"  {rule:48s} " + "; ".join(
                f"{r[0] // 1000} k ({', '.join(str(r[3][k]) for k in KEYS)}; {r[3]['xte']:.2f})" for r in chosen))


if __name__ == "__main__":
    main()
