"""The default config's trainer at overlap K = 0 (in step), 2, 5, 20 and 100, each timed
in turn for 4 rounds of 3 chunks in one process (control steps/s).

    python benchmarks/results/trainer/overlap_k.py
"""
import dataclasses, os, sys, time
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
import jax
from jaxnav.dqn import Trainer
from jaxnav.train import build_parser, config_from_args
base = config_from_args(build_parser().parse_args([]))
tr = {o: Trainer(dataclasses.replace(base, overlap=o)) for o in (0, 2, 5, 20, 100)}
st = {}
for o, t in tr.items():
    t0 = time.perf_counter()
    st[o] = t.init(jax.random.key(0)); st[o], m = t.run_chunk(st[o]); jax.block_until_ready(st[o])
    print(o, "compile+first", time.perf_counter() - t0, flush=True)
for rep in range(4):
    for o, t in tr.items():
        t0 = time.perf_counter()
        for _ in range(3):
            st[o], m = t.run_chunk(st[o])
        jax.block_until_ready(st[o])
        dt = (time.perf_counter() - t0) / 3
        print(f"overlap={o} chunk {dt:.3f} s  {t.steps_per_chunk*base.agent_period_steps/dt/1e6:.2f} M control steps/s  loss {float(m['loss'][0]):.3f}", flush=True)
