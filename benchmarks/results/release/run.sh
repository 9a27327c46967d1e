#!/usr/bin/env bash
# The closing release (AutonomyParams.closing_speed / closing_release_ticks, ground robot
# on): the full robustness suite at 1,000 episodes for
#   bash benchmarks/results/release/run.sh agent NAME POLICY.npz   a given policy
#   bash benchmarks/results/release/run.sh train NAME [TRAIN FLAGS...]   the default config retrained
# RESULTS=DIR writes there instead of beside this script; CONDITIONS=a,b runs only those.
# Run it from a checkout of the code to measure (a worktree of the commit before the
# closing release gives the "before" column).
set -euo pipefail
what=$1; name=$2; shift 2
here=$(cd "$(dirname "$0")" && pwd)
out=${RESULTS:-$here}
policy=${1:-}
if [ "$what" = train ]; then
  run=/tmp/jaxnav_release/$name
  rm -rf "$run"
  start=$(date +%s)
  python -m jaxnav.train --out "$run" --no-progress --eval-episodes 0 "$@" > "$out/$name.train.json"
  echo "train wall: $(( $(date +%s) - start )) s" >&2
  cp "$run/metrics.jsonl" "$out/$name.metrics.jsonl"
  cp "$run/policy.npz" "$out/${name}_policy.npz"
  cp "$run/training_curves.png" "$out/${name}_training_curves.png" 2>/dev/null || true
  policy=$run
fi
start=$(date +%s)
python -m jaxnav.evaluate --policy "$policy" --suite robustness --episodes 1000 \
  ${CONDITIONS:+--conditions "$CONDITIONS"} --json "$out/$name.json" --markdown "$out/$name.md" > /dev/null
echo "suite wall: $(( $(date +%s) - start )) s" >&2
