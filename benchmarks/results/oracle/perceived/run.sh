#!/bin/bash
# The oracle's 5 s search against what the agent's scans show instead of the true world
# (benchmarks/encounter_oracle.py --world): 200 of the suite's ground-robot episodes per
# condition (seed 0). Run from the repository root.
set -e
out=benchmarks/results/oracle/perceived
conds=${CONDS:-agv:crossing,agv:head_on}
for world in ${WORLDS:-perceived perceived-still frozen}; do
  python -m benchmarks.encounter_oracle --conditions $conds --episodes ${EPISODES:-200} --horizon 10 \
    --world $world --json $out/agv_h10_${world}.json > $out/agv_h10_${world}.log 2>&1
done
