"""The default chunk's two halves (as train_throughput.py splits them) alone, one after the
other, and side by side from two threads, beside the whole in-step chunk (seconds).

    python benchmarks/results/trainer/overlap_probe.py
"""
import os
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
import jax  # noqa: E402

from benchmarks.train_throughput import chunk_halves  # noqa: E402
from jaxnav.dqn import Trainer  # noqa: E402
from jaxnav.train import build_parser, config_from_args  # noqa: E402

trainer = Trainer(config_from_args(build_parser().parse_args(["--overlap", "0"])))  # the in-step chunk
state = trainer.init(jax.random.key(0))
for _ in range(2):
    state, _ = trainer.run_chunk(state)
env_half, learn_half = chunk_halves(trainer, state)
env = lambda: jax.block_until_ready(env_half())  # noqa: E731
learn = lambda: jax.block_until_ready(learn_half())  # noqa: E731
env(); learn()


def chunk_full():
    global state
    state, _ = trainer.run_chunk(state)
    jax.block_until_ready(state)


for rep in range(4):
    t = time.perf_counter(); env(); te = time.perf_counter() - t
    t = time.perf_counter(); learn(); tl = time.perf_counter() - t
    t = time.perf_counter(); th = threading.Thread(target=learn); th.start(); env(); th.join(); tb = time.perf_counter() - t
    t = time.perf_counter(); chunk_full(); tc = time.perf_counter() - t
    print(f"env {te:.3f} learn {tl:.3f} sum {te + tl:.3f} threads-both {tb:.3f} full-chunk {tc:.3f}", flush=True)
