#!/usr/bin/env bash
# Overlap (actors and learner side by side) against the trainer in step, on seeds that no
# earlier choice was made on: the default config retrained with --overlap 0 and 20, then
# the suite's rows where the seeds differ most, 1,000 episodes each.
#   bash benchmarks/results/overlap/run.sh 3 4 5
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
export RESULTS=$here
export CONDITIONS=agv:static,agv:dense_clutter,agv:small_obstacles,agv:drifting,agv:head_on,agv:agv_arena,asv:static,asv:dense_clutter,asv:small_obstacles,asv:drifting,asv:head_on
for seed in "$@"; do
  for k in 0 20; do
    bash "$here/../release/run.sh" train "k${k}_seed$seed" --overlap "$k" --seed "$seed"
  done
done
