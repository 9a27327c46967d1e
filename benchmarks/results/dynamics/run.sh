#!/usr/bin/env bash
# Domain randomisation of the vehicle's dynamics (the moving-obstacle issue, item 3):
# the default agent, and the default config trained with --dynamics-spread S, on the
# robustness suite's static, dynamics-mismatch, clutter, encounter and wind conditions,
# 1,000 episodes each.
#   bash benchmarks/results/dynamics/run.sh default POLICY.npz
#   bash benchmarks/results/dynamics/run.sh NAME train [TRAIN FLAGS...]
set -euo pipefail
name=$1; what=$2; shift 2
here=$(dirname "$0")
conditions=static,dynamics,dense_clutter,crossing,head_on,wind_current,sea_wamv_course
policy=$what
if [ "$what" = train ]; then
  out=/tmp/jaxnav_dynamics/$name
  rm -rf "$out"
  start=$(date +%s)
  python -m jaxnav.train --out "$out" --no-progress --eval-episodes 0 "$@" > "$here/$name.train.json"
  echo "train wall: $(( $(date +%s) - start )) s" >&2
  cp "$out/metrics.jsonl" "$here/$name.metrics.jsonl"
  cp "$out/policy.npz" "$here/${name}_policy.npz"
  policy=$out
fi
start=$(date +%s)
python -m jaxnav.evaluate --policy "$policy" --suite robustness --episodes 1000 --conditions "$conditions" \
  --json "$here/$name.json" --markdown "$here/$name.md" > /dev/null
echo "suite wall: $(( $(date +%s) - start )) s" >&2
