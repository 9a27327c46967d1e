"""Median of 10 default-config chunks (after compiling one), for XLA_FLAGS comparisons in
alternating processes:

    python benchmarks/results/trainer/chunk_time.py
    XLA_FLAGS=--xla_cpu_copy_insertion_use_region_analysis=true python benchmarks/results/trainer/chunk_time.py
"""
import time, statistics, jax, os
from jaxnav.dqn import Trainer
from jaxnav.config import TrainConfig
c = TrainConfig(); t = Trainer(c)
s = t.init(jax.random.key(0)); s, _ = t.run_chunk(s); jax.block_until_ready(s)
times = []
for _ in range(10):
    t0 = time.perf_counter(); s, _ = t.run_chunk(s); jax.block_until_ready(s); times.append(time.perf_counter() - t0)
m = statistics.median(times)
print(os.environ.get("XLA_FLAGS", "") or "default", f"median chunk {m:.3f} s -> {t.steps_per_chunk * c.agent_period_steps / m:,.0f} control steps/s", [round(x, 3) for x in times])
