#!/usr/bin/env bash
# The near-miss penalty (TrainConfig.proximity_penalty / proximity_margin), README
# "A near-miss penalty". Each run trains and evaluates on the robustness suite at 1,000
# episodes (benchmarks/results/release/run.sh); results land beside this script.
#   bash benchmarks/results/proximity/run.sh pilot     seed 0, two margins, the moving-obstacle rows
#   bash benchmarks/results/proximity/run.sh seeds P M   seeds 0-2 of the robust preset with penalty P, margin M
# (the robust preset of session 23, 24 sectors: --num-beams 24)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
release=$here/../release/run.sh
moving=agv:static,agv:dense_clutter,agv:drifting,agv:crossing,agv:head_on,agv:overtaking,asv:static,asv:crossing,asv:head_on
case $1 in
  pilot)
    for margin in 1 2; do
      RESULTS=$here CONDITIONS=$moving bash "$release" train "pilot_p5_m${margin}_s0" --preset robust \
        --num-beams 24 --proximity-penalty 5 --proximity-margin "$margin" --seed 0
    done ;;
  seeds)
    for seed in 0 1 2; do
      RESULTS=$here bash "$release" train "robust_p$2_m$3_s$seed" --preset robust --num-beams 24 --proximity-penalty "$2" \
        --proximity-margin "$3" --seed "$seed"
    done ;;
  *) echo "usage: run.sh pilot | seeds PENALTY MARGIN" >&2; exit 2 ;;
esac
