#!/bin/bash
PY=/work/main/.venv/bin/python
export JAXNAV_COMPILATION_CACHE=off
cd /tmp/cmp2
rep=30
for tag in head old old head; do
  rep=$((rep+1))
  root=/tmp/$tag
  (cd $root && PYTHONPATH=$root $PY benchmarks/train_throughput.py --json /tmp/cmp2/train_${tag}_$rep.json) > trainout_${tag}_$rep.txt 2>&1
  echo "t $rep $tag $(date +%T)" >> /tmp/cmp2/progress
done
