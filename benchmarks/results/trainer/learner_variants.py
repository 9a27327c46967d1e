"""The overlapped trainer's learner segment (its 1 M-row replay full of random rows), the
trainer's against variants, alternating in one process: per gradient step, and the median
of the paired ratios. barrier: weight-gradient matmuls through YNNPACK (a custom_vjp);
flat: optax.flatten around the optimiser chain; innerflat: around Adam only (the clip
per leaf). Prints whether innerflat's weights equal the trainer's after the same segments.

    python benchmarks/results/trainer/learner_variants.py
"""
import sys, time, os, functools
import numpy as np
import jax, jax.numpy as jnp, optax
import flax.linen as nn
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
import jaxnav.dqn as D
from jaxnav.train import build_parser, config_from_args
from jax import lax


# Dense layers whose backward pass materialises the transposes (an optimization barrier),
# so that the weight-gradient matmuls run in YNNPACK like the forward ones.
@jax.custom_vjp
def mm_barrier(x, w):
    return x @ w


def _mm_fwd(x, w):
    return x @ w, (x, w)


def _mm_bwd(res, g):
    x, w = res
    return g @ w.T, lax.optimization_barrier(jnp.transpose(x)) @ g


mm_barrier.defvjp(_mm_fwd, _mm_bwd)


def dg_barrier(lhs, rhs, dimension_numbers, precision=None, preferred_element_type=None):
    assert dimension_numbers == (((lhs.ndim - 1,), (0,)), ((), ()))
    return mm_barrier(lhs, rhs)


patched_nn = type("M", (), {"Dense": functools.partial(nn.Dense, dot_general=dg_barrier), "relu": nn.relu,
                            "Dropout": nn.Dropout, "Module": nn.Module, "compact": nn.compact})
_o = D.make_optimizer

def inner_flat(config):
    lr = D.learning_rate(config)
    opt = optax.adam(lr) if config.optimizer == "adam" else optax.rmsprop(lr, decay=config.rmsprop_decay)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.flatten(opt))
finals = {}
def build(barrier, flat):
    D.make_optimizer = {0: _o, 1: (lambda c: optax.flatten(_o(c))), 2: inner_flat}[flat]
    D.nn = patched_nn if barrier else nn
    trainer = D.Trainer(config_from_args(build_parser().parse_args([])))
    state = trainer.init(jax.random.key(0))
    buf = state.buffer
    cap = buf.data["obs"].shape[1]
    buf = buf._replace(data=jax.tree.map(lambda x: jax.random.uniform(jax.random.key(1), x.shape).astype(x.dtype) if x.dtype == jnp.float32 else x, buf.data),
                       size=jnp.full_like(buf.size, cap))
    inflight = state.inflight._replace(env_steps=jnp.full_like(state.inflight.env_steps, 10**6))
    part = D.Trainer.split_state(state)[1].replace(buffer=buf)
    box = [part]
    def run():
        box[0], m = jax.block_until_ready(trainer._learner_segment(state.params, box[0], inflight))
        return m
    m = run()
    finals[(barrier, flat)] = box
    assert float(m["updates_done"].sum()) > 0
    D.nn = nn
    return run, trainer.overlap * trainer.config.updates_per_iteration

variants = {"base": (False, 0), "barrier": (True, 0), "flat": (False, 1), "innerflat": (False, 2)}
runs = {k: build(*v) for k, v in variants.items()}
res = {k: [] for k in runs}
for r in range(int(os.environ.get("ROUNDS", 15))):
    for k, (f, steps) in runs.items():
        t = time.perf_counter(); f(); res[k].append((time.perf_counter() - t) / steps * 1e6)
for k, v in res.items():
    print(f"{k:8s} median {np.median(v):.0f} us/step  min {np.min(v):.0f}  paired ratio to base {np.median(np.array(v) / np.array(res['base'])):.3f}")

a, b = finals[(False, 0)][0], finals[(False, 2)][0]
print("innerflat params bit-equal to base after the same segments:", all(bool(jnp.array_equal(x, y)) for x, y in zip(jax.tree.leaves(a.target_params), jax.tree.leaves(b.target_params))))
