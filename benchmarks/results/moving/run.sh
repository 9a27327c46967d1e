#!/usr/bin/env bash
# Which observation and which moving obstacles in training (the moving-obstacle issue):
# each variant trains the default config with the flags given, then runs the robustness
# suite's static and moving conditions (both domains) at 1,000 episodes each.
#   bash benchmarks/results/moving/run.sh NAME [TRAIN FLAGS...]
set -euo pipefail
name=$1; shift
here=$(dirname "$0")
out=/tmp/jaxnav_moving/$name
rm -rf "$out"
start=$(date +%s)
python -m jaxnav.train --out "$out" --no-progress --eval-episodes 0 "$@" > "$here/$name.train.json"
echo "train wall: $(( $(date +%s) - start )) s" >&2
python -m jaxnav.evaluate --policy "$out" --suite robustness --episodes 1000 \
  --conditions static,drifting,crossing,head_on,overtaking,dense_clutter \
  --json "$here/$name.json" --markdown "$here/$name.md" > /dev/null
cp "$out/metrics.jsonl" "$here/$name.metrics.jsonl"
