#!/usr/bin/env bash
# Every validated checkpoint of one default run (seed 0, checkpoints every 2 chunks, all
# kept) exported and run on the suite rows that model selection should care about, to see
# whether the validation's tie-break (the lowest mean XTE) goes with water robustness
# within one run as it does across seeds (selection_correlation.txt).
#   bash benchmarks/results/overlap/checkpoints.sh [SEED]      (default 0: files without a seed suffix)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
seed=${1:-0}
tag=$([ "$seed" = 0 ] && echo "" || echo "_seed$seed")
run=/tmp/jaxnav_checkpoints$tag
rm -rf "$run"
python -m jaxnav.train --out "$run" --no-progress --eval-episodes 0 --checkpoint-every 102400 --keep-checkpoints 20 \
  --seed "$seed" > "$here/checkpoints$tag.train.json"
cp "$run/metrics.jsonl" "$here/checkpoints$tag.metrics.jsonl"
for dir in "$run"/checkpoints/*/; do
  step=$(basename "$dir")
  python -m jaxnav.export --run "$run" --step "$step" --out "$run/policy_$step.npz" > /dev/null
  python -m jaxnav.evaluate --policy "$run/policy_$step.npz" --suite robustness --episodes 1000 \
    --conditions agv:static,agv:small_obstacles,asv:static,asv:small_obstacles --json "$here/checkpoint${tag}_$step.json" > /dev/null
done
