"""Drawing a segment's fresh layouts ahead (``draw_ahead.patch``), against the actor
segment as shipped, in one process: bit-identity of the outputs, then paired timings.

    cd SCRATCH_WORKTREE && git apply benchmarks/results/trainer/draw_ahead.patch
    python benchmarks/results/trainer/draw_ahead_probe.py     # README, "Trainer speed"
"""
import time

import jax
import numpy as np

from jaxnav import dqn
from jaxnav.config import TrainConfig

tr = dqn.trainer_for(TrainConfig())
state = tr.init(jax.random.PRNGKey(0))
for _ in range(3):
    state, _ = tr.run_chunk(state)


def shipped(params, part):
    def body(s, _):
        s, handed, m = jax.vmap(tr._act_iteration, axis_name=dqn.SEED_AXIS)(s)
        return s, (handed, m)

    part, (handed, per) = jax.lax.scan(body, part.replace(params=params), None, tr.overlap)
    return part.replace(params=None), jax.tree.map(lambda x: jax.numpy.swapaxes(x, 0, 1), handed), per


old, new = jax.jit(shipped), jax.jit(tr._actor_segment_impl)
actors, _ = tr.split_state(state)
raw = lambda x: np.asarray(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x)  # noqa: E731
outs = [jax.block_until_ready(f(state.params, actors)) for f in (old, new)]
paths = jax.tree_util.tree_flatten_with_path(outs[0])[0]
for (path, a), b in zip(paths, jax.tree.leaves(outs[1])):
    a, b = raw(a), raw(b)
    if not np.array_equal(a, b):
        print(f"differs: {jax.tree_util.keystr(path)} {int((a != b).sum())} of {a.size} elements, "
              f"max {float(np.max(np.abs(a.astype(np.float64) - b.astype(np.float64)))):.3g}")
times = {"shipped": [], "ahead": []}
for _ in range(12):
    for name, f in (("shipped", old), ("ahead", new)):
        t, c = time.perf_counter(), time.process_time()
        jax.block_until_ready(f(state.params, actors))
        times[name].append((time.perf_counter() - t, time.process_time() - c))
for i, what in ((0, "wall"), (1, "CPU")):
    ratios = sorted(a[i] / b[i] for a, b in zip(times["ahead"], times["shipped"]))
    print(f"actor segment {what}: shipped median {1e3 * sorted(x[i] for x in times['shipped'])[6]:.1f} ms, "
          f"ahead {1e3 * sorted(x[i] for x in times['ahead'])[6]:.1f} ms, paired ratio median {ratios[6]:.3f}")
