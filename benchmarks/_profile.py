"""The slowest XLA ops of a ``jax.profiler`` trace, for the throughput benchmarks' ``--profile``."""

import collections
import glob
import gzip
import json
import os

import jax


def traced(fn, out_dir: str, top: int = 15):
    """Runs ``fn()`` under ``jax.profiler`` (a Perfetto trace in ``out_dir``) and returns
    (its result, the ``top`` ops by summed duration as ``[{"op", "ms"}]``), printing them."""
    jax.profiler.start_trace(out_dir, create_perfetto_trace=True)
    result = jax.block_until_ready(fn())
    jax.profiler.stop_trace()
    traces = sorted(glob.glob(os.path.join(out_dir, "**", "*.trace.json.gz"), recursive=True))
    events = [e for e in json.load(gzip.open(traces[-1]))["traceEvents"] if e.get("ph") == "X"]
    total = collections.Counter()
    for e in events:
        # The executor's and jit's own spans enclose the ops; counting them would count twice.
        if not e["name"].startswith(("ThunkExecutor", "$", "Pjit", "Slinky")):
            total[e["name"]] += e["dur"]
    ops = [{"op": name, "ms": us / 1e3} for name, us in total.most_common(top)]
    for row in ops:
        print(f"    {row['ms']:9.2f} ms  {row['op']}")
    return result, ops
