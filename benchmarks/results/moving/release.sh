#!/usr/bin/env bash
# How long Algorithm 1's gate keeps the agent's last temporary waypoint after it closes
# (AutonomyParams.release_ticks: ground robot 1, vessels 0). In a scratch worktree of HEAD
# the ground robot's (VEHICLE agv) or the WAM-V's (wamv) preset gets TICKS; then either
# POLICY (a .npz, evaluated as it is) or a fresh training with FLAGS ("train" as POLICY)
# runs the suite's static, moving and built-in conditions of that domain at EPISODES.
#   bash benchmarks/results/moving/release.sh NAME VEHICLE TICKS EPISODES POLICY|train [TRAIN FLAGS...]
set -euo pipefail
name=$1; vehicle=$2; ticks=$3; episodes=$4; policy=$5; shift 5
here=$(cd "$(dirname "$0")" && pwd)
results=$here/release
mkdir -p "$results"
repo=$(git -C "$here" rev-parse --show-toplevel)
case "$policy" in /*|train) ;; *) policy=$(cd "$(dirname "$policy")" && pwd)/$(basename "$policy") ;; esac
scratch=$(mktemp -d)
git -C "$repo" worktree add -q --detach "$scratch/tree" HEAD
trap 'git -C "$repo" worktree remove --force "$scratch/tree"; rm -rf "$scratch"' EXIT
cd "$scratch/tree"
if [ "$vehicle" = agv ]; then
  sed -i "s/release_ticks=1.0),/release_ticks=$ticks),/" jaxnav/presets.py
  conditions=agv:static,agv:dense_clutter,agv:small_obstacles,agv:lidar_noise_dropout,agv:drifting,agv:crossing,agv:head_on,agv:overtaking,agv:agv_arena,agv:agv_square
else
  sed -i "s/max_range=15.0, temp_lookahead=4.0)/max_range=15.0, temp_lookahead=4.0, release_ticks=$ticks)/" jaxnav/presets.py
  conditions=asv:static,asv:dense_clutter,asv:drifting,asv:crossing,asv:head_on,asv:overtaking,asv:asv_course
fi
if git diff --quiet && [ "$vehicle/$ticks" != agv/1.0 ]; then
  echo "release.sh: the $vehicle preset was not changed (has presets.py moved on?)" >&2; exit 2
fi
if [ "$policy" = train ]; then
  python -m jaxnav.train --out "$scratch/run" --no-progress --eval-episodes 0 "$@" > "$results/$name.train.json"
  cp "$scratch/run/metrics.jsonl" "$results/$name.metrics.jsonl"
  policy=$scratch/run
fi
python -m jaxnav.evaluate --policy "$policy" --suite robustness --episodes "$episodes" --conditions "$conditions" \
  --json "$results/$name.json" --markdown "$results/$name.md" > /dev/null
