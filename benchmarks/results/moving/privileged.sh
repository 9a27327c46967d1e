#!/usr/bin/env bash
# A diagnostic, kept out of the package: is the agent short of perception or of learning?
# In a scratch worktree of HEAD, privileged_future_scan.patch replaces the scan history's
# rows by the TRUE scan of the world advanced SECONDS ahead (the obstacles' exact future,
# which no vehicle has); the variant trains with FLAGS (which must include
# --scan-history >= 1) and runs the ground robot's static and moving suite conditions at
# 1,000 episodes, observing the same way. With JAXNAV_PRIVILEGED_STATE=1 and H >= 2 the
# second row holds the vehicle's own motion and its last command instead.
#   bash benchmarks/results/moving/privileged.sh NAME SECONDS [TRAIN FLAGS...]
set -euo pipefail
name=$1; seconds=$2; shift 2
here=$(cd "$(dirname "$0")" && pwd)
results=$here/privileged
repo=$(git -C "$here" rev-parse --show-toplevel)
scratch=$(mktemp -d)
git -C "$repo" worktree add -q --detach "$scratch/tree" HEAD
trap 'git -C "$repo" worktree remove --force "$scratch/tree"; rm -rf "$scratch"' EXIT
cd "$scratch/tree"
git apply "$here/privileged_future_scan.patch"
export JAXNAV_PRIVILEGED=$seconds
python -m jaxnav.train --out "$scratch/run" --no-progress --eval-episodes 0 "$@" > "$results/$name.train.json"
python -m jaxnav.evaluate --policy "$scratch/run" --suite robustness --episodes 1000 \
  --conditions agv:static,agv:dense_clutter,agv:drifting,agv:crossing,agv:head_on,agv:overtaking \
  --json "$results/$name.json" --markdown "$results/$name.md" > /dev/null
cp "$scratch/run/metrics.jsonl" "$results/$name.metrics.jsonl"
