#!/usr/bin/env bash
# A gate that opens earlier for a closing obstacle (prototype, not adopted): with
# closing_gate.patch applied in a scratch worktree, the default agent consulted at
# CLOSING_GATE metres where the nearest return closes 0.2 m/s faster than the robot's own
# motion explains (-inf: Algorithm 1's 1.25 m alone).
#   git worktree add /tmp/gate HEAD && cd /tmp/gate && git apply .../closing_gate.patch
#   bash .../run.sh       (from that worktree)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
for g in -inf 2.0 2.5; do
  CLOSING_GATE=$g python -m jaxnav.evaluate --policy "$here/../val256_seed0_policy.npz" --suite robustness \
    --episodes 1000 --json "$here/gate_$g.json" > /dev/null \
    --conditions agv:static,agv:dense_clutter,agv:small_obstacles,agv:drifting,agv:crossing,agv:head_on,agv:overtaking,agv:agv_arena,agv:agv_square
done
