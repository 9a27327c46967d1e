#!/bin/bash
# The oracle's 5 s search against what the agent's scans show instead of the true world
# (benchmarks/encounter_oracle.py --world): 200 of the suite's ground-robot episodes per
# condition (seed 0). Run from the repository root.
set -e
out=benchmarks/results/oracle/perceived
conds=${CONDS:-agv:crossing,agv:head_on}
for world in ${WORLDS-perceived perceived-still frozen}; do
  python -m benchmarks.encounter_oracle --conditions $conds --episodes ${EPISODES:-200} --horizon 10 \
    --world $world --json $out/agv_h10_${world}.json > $out/agv_h10_${world}.log 2>&1
done

# Session 19 (WORLDS= to skip the loop above): a tracker over decisions (--filtered K), the fitted circles whole (--shapes),
# layouts of circles only (--circles-only, other episodes), a 120-beam scan (--beams 120),
# and a residual gate on the circle fits (--fit-residual). Each run's arguments are in its JSON.
run() { tag=$1; shift; python -m benchmarks.encounter_oracle --conditions ${conds} --episodes ${EPISODES:-200} \
  --horizon 10 "$@" --json $out/agv_h10_$tag.json > $out/agv_h10_$tag.log 2>&1; }
if [ -n "$SESSION19" ]; then
  for k in 3 6 12; do run perceived-tracked_filtered$k --world perceived-tracked --filtered $k; done
  run perceived-tracked_filtered12_shapes --world perceived-tracked --filtered 12 --shapes
  run perceived-true-velocity_shapes --world perceived-true-velocity --shapes
  run circles_seen --circles-only --world seen
  run circles_perceived-true-velocity --circles-only --world perceived-true-velocity
  run circles_perceived-true-velocity_shapes --circles-only --world perceived-true-velocity --shapes
  run circles_perceived-tracked_filtered12_shapes --circles-only --world perceived-tracked --filtered 12 --shapes
  run circles_perceived-tracked_filtered12_shapes_beams120 --circles-only --world perceived-tracked --filtered 12 \
    --shapes --beams 120
  run perceived-tracked_filtered12_shapes_beams120 --world perceived-tracked --filtered 12 --shapes --beams 120
  run perceived-tracked_filtered12_shapes_beams120_residual0.01 --world perceived-tracked --filtered 12 --shapes \
    --beams 120 --fit-residual 0.01
  run perceived-true-velocity_shapes_beams120 --world perceived-true-velocity --shapes --beams 120
fi

# Session 19: the search as a model-predictive check of the default agent's greedy actions
# (--agent: kept unless every plan starting with one collides over the 5 s), against the
# true world and the tracked one; and the agent alone on the same 200 episodes.
if [ -n "$SESSION19_AGENT" ]; then
  P=benchmarks/results/sensors/default_agent_s0_policy.npz
  python -m jaxnav.evaluate --policy $P --suite robustness --episodes ${EPISODES:-200} --conditions $conds \
    --json $out/agv_default_agent_alone_200.json
  run agent_default_true --world true --agent $P
  run agent_default_tracked12_shapes_beams120 --world perceived-tracked --filtered 12 --shapes --beams 120 --agent $P
  run agent_default_tracked12_shapes --world perceived-tracked --filtered 12 --shapes --agent $P
fi
if [ -n "$SESSION19_MARGIN" ]; then
  P=benchmarks/results/sensors/default_agent_s0_policy.npz
  run agent_default_tracked12_shapes_beams120_margin0.2 --world perceived-tracked --filtered 12 --shapes --beams 120 \
    --agent $P --check-margin 0.2
  run agent_default_true_margin0.2 --world true --agent $P --check-margin 0.2
fi
if [ -n "$SESSION19_MARGIN" ]; then
  run agent_default_tracked12_shapes_beams120_margin0.4 --world perceived-tracked --filtered 12 --shapes --beams 120 \
    --agent $P --check-margin 0.4
  conds=agv:static run agent_default_static_tracked12_shapes_beams120_margin0.2 --world perceived-tracked --filtered 12 \
    --shapes --beams 120 --agent $P --check-margin 0.2
fi
if [ -n "$SESSION19_MARGIN" ]; then
  python -m jaxnav.evaluate --policy $P --suite robustness --episodes ${EPISODES:-200} --conditions agv:static \
    --json $out/agv_default_agent_alone_static_200.json
fi
if [ -n "$SESSION19_MARGIN" ]; then
  conds=agv:static run agent_default_static_true_margin0.2 --world true --agent $P --check-margin 0.2
  conds=agv:static,agv:crossing,agv:head_on run agent_default_3cond_tracked12_shapes_beams120_connect0.3_margin0.2 \
    --world perceived-tracked --filtered 12 --shapes --beams 120 --connect 0.3 --agent $P --check-margin 0.2
fi
if [ -n "$SESSION19" ]; then
  run perceived-true-velocity_shapes_hulls_beams120 --world perceived-true-velocity --shapes --hulls --beams 120
fi

# Session 20: every hit face cut to the stretch its returns span (--world seen-clipped), at the
# agent's 24 beams and at 120: does the returns' chain lack the faces' ends?
if [ -n "$SESSION20" ]; then
  run seen-clipped --world seen-clipped
  run seen-clipped_beams120 --world seen-clipped --beams 120
fi
# Session 20: clusters that are no circle as their faces (--faces: at most two segments
# through their first, farthest-off and last returns), at true and at tracked velocities,
# with and without the residual gate on the circle fits (a box's corner fits a circle), and
# as the check of the default agent.
if [ -n "$SESSION20_FACES" ]; then
  P=benchmarks/results/sensors/default_agent_s0_policy.npz
  run perceived-true-velocity_shapes_faces_beams120 --world perceived-true-velocity --shapes --faces --beams 120
  conds=agv:head_on run perceived-true-velocity_shapes_faces_beams120_residual0.01_headon \
    --world perceived-true-velocity --shapes --faces --beams 120 --fit-residual 0.01
  conds=agv:crossing run perceived-true-velocity_shapes_faces_beams120_residual0.01_crossing \
    --world perceived-true-velocity --shapes --faces --beams 120 --fit-residual 0.01
  run perceived-tracked_filtered12_shapes_faces_beams120 --world perceived-tracked --filtered 12 --shapes --faces \
    --beams 120
  run perceived-tracked_filtered12_shapes_faces_beams120_residual0.01 --world perceived-tracked --filtered 12 \
    --shapes --faces --beams 120 --fit-residual 0.01
  conds=agv:crossing,agv:head_on,agv:static run agent_default_3cond_tracked12_shapes_faces_beams120_residual0.01_margin0.2 \
    --world perceived-tracked --filtered 12 --shapes --faces --beams 120 --fit-residual 0.01 --agent $P --check-margin 0.2
fi
