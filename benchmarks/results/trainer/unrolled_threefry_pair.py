"""The actors' segment and the overlapped pair with JAX's rolled threefry (its CPU lowering)
against the unrolled one (a diagnostic: patches the lowering table), two trainers in one
process, alternating: medians and the median paired ratio.

    python benchmarks/results/trainer/unrolled_threefry_pair.py
"""
import sys, time, os, threading
import numpy as np
import jax, jax.numpy as jnp
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
import jaxnav.dqn as D
from jaxnav.train import build_parser, config_from_args
jax.config.update("jax_enable_compilation_cache", False)

def build():
    trainer = D.Trainer(config_from_args(build_parser().parse_args([])))
    state = trainer.init(jax.random.key(0))
    for _ in range(2):
        state, _ = trainer.run_chunk(state)
    A, L = ([part] for part in D.Trainer.split_state(state))
    def actor():
        A[0], h, _ = jax.block_until_ready(trainer._actor_segment(state.params, A[0])); return h
    def learner():
        L[0], _ = jax.block_until_ready(trainer._learner_segment(state.params, L[0], state.inflight))
    def both():
        th = threading.Thread(target=learner); th.start(); actor(); th.join()
    h = actor(); learner()
    return {"actor": actor, "both": both}, state, h

t = time.perf_counter(); rolled, s_r, h_r = build(); print("rolled built", time.perf_counter() - t)
from jax._src.interpreters import mlir
from jax._src.random import threefry2x32 as T
mode = os.environ.get("MODE", "unrolled")
if mode == "unrolled":
    mlir.register_lowering(T.threefry2x32_p, T._threefry2x32_lowering_rule, platform="cpu")
    other, s_o, h_o = build()
else:
    _init = D.Trainer.seed_keys
    import jax.random as jr
    orig_key = jr.key
    D.jax.random.key = lambda seed, impl=None: orig_key(seed, impl="philox4x32")
    other, s_o, h_o = build()
print("same handed rows", all(bool(jnp.array_equal(a, b)) for a, b in zip(jax.tree.leaves(h_r.rows), jax.tree.leaves(h_o.rows))))
res = {(n, k): [] for n in ("rolled", mode) for k in ("actor", "both")}
for r in range(int(os.environ.get("ROUNDS", 12))):
    for n, fns in (("rolled", rolled), (mode, other)):
        for k, f in fns.items():
            t = time.perf_counter(); f(); res[(n, k)].append(time.perf_counter() - t)
for k in ("actor", "both"):
    a, b = np.array(res[("rolled", k)]), np.array(res[(mode, k)])
    print(f"{k}: rolled median {np.median(a)*1e3:.1f} ms, {mode} {np.median(b)*1e3:.1f} ms, paired ratio {np.median(b/a):.3f}")
