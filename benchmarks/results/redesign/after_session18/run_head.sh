#!/bin/bash
PY=/work/main/.venv/bin/python
export JAXNAV_COMPILATION_CACHE=off
cd /tmp/cmp2
rep=0
for tag in head old old head head old; do
  rep=$((rep+1))
  root=/tmp/$tag
  (cd $root && PYTHONPATH=$root $PY benchmarks/env_throughput.py --vehicles agv wamv --envs 4096 --json /tmp/cmp2/envh_${tag}_$rep.json) > envhout_${tag}_$rep.txt 2>&1
  echo "h $rep $tag $(date +%T)" >> /tmp/cmp2/progress
done
echo DONEH >> /tmp/cmp2/progress
