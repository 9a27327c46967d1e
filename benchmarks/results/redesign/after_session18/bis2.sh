#!/bin/bash
PY=/work/main/.venv/bin/python
export JAXNAV_COMPILATION_CACHE=off
cd /tmp/cmp2
rep=10
for tag in dfee old; do
  rep=$((rep+1))
  root=/tmp/$tag
  (cd $root && PYTHONPATH=$root $PY benchmarks/env_throughput.py --vehicles wamv --envs 4096 --json /tmp/cmp2/envb_${tag}_$rep.json) > envbout_${tag}_$rep.txt 2>&1
  echo "b $rep $tag $(date +%T)" >> /tmp/cmp2/progress
done
echo DONEB2 >> /tmp/cmp2/progress
