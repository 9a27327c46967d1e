#!/bin/bash
# Redesign before (ab5ad96, /tmp/old) and after (04e56f9, /tmp/new), ABBA-alternating, same machine.
PY=/work/main/.venv/bin/python
export JAXNAV_COMPILATION_CACHE=off
cd /tmp/cmp2
rep=0
for tag in old new new old old new; do
  rep=$((rep+1))
  root=/tmp/$tag
  (cd $root && PYTHONPATH=$root $PY benchmarks/env_throughput.py --vehicles agv wamv --envs 4096 --json /tmp/cmp2/env_${tag}_$rep.json) > envout_${tag}_$rep.txt 2>&1
  (cd $root && PYTHONPATH=$root $PY benchmarks/train_throughput.py --json /tmp/cmp2/train_${tag}_$rep.json) > trainout_${tag}_$rep.txt 2>&1
  echo "$rep $tag $(date +%T)" >> /tmp/cmp2/progress
done
echo DONE >> /tmp/cmp2/progress
