#!/bin/bash
# Old (ab5ad96, /tmp/old) against new (/work/main), alternating, same machine.
PY=/work/main/.venv/bin/python
export JAXNAV_COMPILATION_CACHE=off
cd /tmp/cmp
for tag in old new; do
  root=/tmp/old; [ $tag = new ] && root=/tmp/new
  (cd $root && PYTHONPATH=$root $PY /tmp/cmp/train_params.py /tmp/cmp/params_$tag.npz) > train_$tag.txt 2>&1
  (cd $root && PYTHONPATH=$root $PY -m jaxnav.evaluate --policy /work/main/tests/data/agv_policy_s0.npz --domain agv --episodes 100 --json /tmp/cmp/eval_$tag.json) > evalout_$tag.txt 2>&1
done
for rep in 1 2; do
for tag in old new; do
  root=/tmp/old; [ $tag = new ] && root=/tmp/new
  (cd $root && PYTHONPATH=$root $PY benchmarks/env_throughput.py --vehicles agv wamv --envs 4096 --json /tmp/cmp/env_${tag}_$rep.json) > envout_${tag}_$rep.txt 2>&1
  (cd $root && PYTHONPATH=$root $PY benchmarks/train_throughput.py --json /tmp/cmp/train_${tag}_$rep.json) > trainout_${tag}_$rep.txt 2>&1
  (cd $root && PYTHONPATH=$root $PY benchmarks/onboard_latency.py --policy /work/main/tests/data/agv_policy_s0.npz --json /tmp/cmp/onboard_${tag}_$rep.json) > onboardout_${tag}_$rep.txt 2>&1
done
done
echo DONE > /tmp/cmp/done
