#!/usr/bin/env bash
# Imitating the encounter oracle (benchmarks/oracle_imitation.py): does the agent's
# observation carry what the oracle's decisions depend on? Data on seeds 1001-1003 (the
# suite's episodes are seed 0), evaluation on the suite's ground-robot conditions.
#   bash benchmarks/results/moving/imitation/run.sh      (about 60 min on 2 cores)
set -euo pipefail
here=$(dirname "$0")
tmp=/tmp/jaxnav_imitation; mkdir -p "$tmp"
template=benchmarks/results/moving/nstep5_h1_enc60_policy.npz   # its observation: Eq. 6 + one past scan
conds=agv:static,agv:drifting,agv:crossing,agv:head_on,agv:overtaking,agv:dense_clutter
suite() { python -m jaxnav.evaluate --policy "$1" --suite robustness --episodes 1000 --conditions $conds \
            --json "$2" > /dev/null; }
# 1. The oracle drives and labels; a 64-64 network (and a 256-256 one) learns its actions.
python -m benchmarks.oracle_imitation collect --template $template --episodes 400 --seed 1001 \
  --conditions agv:crossing,agv:head_on,agv:overtaking,agv:drifting,agv:static,agv:dense_clutter \
  --out $tmp/oracle.npz | tee "$here/collect_oracle_s1001.log"
python -m benchmarks.oracle_imitation fit --template $template --data $tmp/oracle.npz --epochs 60 --out $tmp/bc.npz
suite $tmp/bc.npz "$here/bc_oracle.json"
python -m benchmarks.oracle_imitation fit --template $template --data $tmp/oracle.npz --epochs 60 \
  --hidden "[256, 256]" --out $tmp/bc_w256.npz
suite $tmp/bc_w256.npz "$here/bc_oracle_w256.json"
# 2. DAgger: the imitation drives, the oracle labels; refit on both.
python -m benchmarks.oracle_imitation collect --template $template --driver $tmp/bc.npz --episodes 400 --seed 1002 \
  --conditions agv:crossing,agv:head_on,agv:drifting --out $tmp/dagger1.npz | tee "$here/collect_dagger1_s1002.log"
python -m benchmarks.oracle_imitation fit --template $template --data $tmp/oracle.npz $tmp/dagger1.npz --epochs 60 \
  --out $tmp/bc_dagger1.npz
suite $tmp/bc_dagger1.npz "$here/bc_oracle_dagger1.json"
# 3. The same with privileged inputs (360 deg true scan now and 1 s ahead, own velocity);
#    measured by driving the suite's episodes (seed 0) without labels.
python -m benchmarks.oracle_imitation collect --template $template --privileged --episodes 300 --seed 1003 \
  --conditions agv:crossing,agv:head_on,agv:overtaking,agv:drifting,agv:static --out $tmp/priv.npz \
  | tee "$here/collect_privileged_s1003.log"
# Columns: 0-51 the agent's observation, 52-87 the 360 deg scan now, 88-123 the same
# 1 s ahead, 124-126 the vehicle's u, v, r. Each variant drops what it does not read.
for variant in "all:" "now:88:127" "now_ahead:124:127" "vel:52:124" "none:52:127"; do
  name=${variant%%:*}; drop=${variant#*:}
  python -m benchmarks.oracle_imitation fit --template $template --data $tmp/priv.npz --epochs 60 \
    --hidden "[64, 64]" --drop "$drop" --out $tmp/bc_priv_$name.npz
  python -m benchmarks.oracle_imitation collect --template $template --privileged --no-labels \
    --driver $tmp/bc_priv_$name.npz --episodes 1000 --seed 0 \
    --conditions agv:static,agv:drifting,agv:crossing,agv:head_on,agv:overtaking --out $tmp/eval.npz \
    | tee "$here/bc_priv_${name}_eval_seed0.log"
done
# The same driving measurement for the unprivileged imitation, to show it agrees with the suite's.
python -m benchmarks.oracle_imitation collect --template $template --no-labels --driver $tmp/bc.npz \
  --episodes 1000 --seed 0 --conditions agv:crossing,agv:head_on --out $tmp/bc_eval.npz \
  | tee "$here/bc_eval_seed0.log"
# 4. Labels made consistent by rule: among plans within 1.0 of the best score, straight, then starboard.
python -m benchmarks.oracle_imitation collect --template $template --rule-tolerance 1.0 --episodes 300 --seed 1004 \
  --conditions agv:crossing,agv:head_on,agv:overtaking,agv:drifting,agv:static --out $tmp/rule.npz \
  | tee "$here/collect_rule_s1004.log"
python -m benchmarks.oracle_imitation fit --template $template --data $tmp/rule.npz --epochs 60 --out $tmp/bc_rule.npz
suite $tmp/bc_rule.npz "$here/bc_oracle_rule.json"
# 5. The action last in command as an input (the oracle keeps its manoeuvre; does the imitation, given it?).
python -m benchmarks.oracle_imitation collect --template $template --previous-action --episodes 300 --seed 1005 \
  --conditions agv:crossing,agv:head_on,agv:overtaking,agv:drifting,agv:static --out $tmp/prev.npz \
  | tee "$here/collect_previous_action_s1005.log"
python -m benchmarks.oracle_imitation fit --template $template --data $tmp/prev.npz --epochs 60 --hidden "[64, 64]" \
  --out $tmp/bc_prev.npz
python -m benchmarks.oracle_imitation collect --template $template --previous-action --no-labels --driver $tmp/bc_prev.npz \
  --episodes 1000 --seed 0 --conditions agv:static,agv:drifting,agv:crossing,agv:head_on,agv:overtaking \
  --out $tmp/eval.npz | tee "$here/bc_previous_action_eval_seed0.log"
# 6. DQfD (a large-margin loss on the oracle's data beside the TD loss): the patch, in a scratch worktree.
#    git worktree add /tmp/dqfd HEAD && git -C /tmp/dqfd apply $PWD/$here/dqfd_margin_loss.patch
#    (cd /tmp/dqfd && python -m jaxnav.train --out $tmp/dqfd --no-progress --eval-episodes 0 --scan-history 1 \
#       --encounter-prob 0.6 --drifting-prob 0.2 --set n_step=5 --set demonstrations=$tmp/oracle.npz)
