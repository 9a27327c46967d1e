"""Paired A/B of the default trainer chunk in one process: A the shipped Trainer, B a
variant (argv[1]), timed alternately 8 x 2 chunks; the median paired speed ratio.

    python benchmarks/results/trainer/chunk_ab.py none|unrolled_threefry|lagged

none: the same Trainer twice (the pairing's noise floor); unrolled_threefry: JAX's
unrolled threefry lowering on CPU in place of its rolled loop (diagnostic: patches JAX's
lowering table); lagged: the learner samples the replay as it was before the
iteration's insert (ordered by an optimization barrier), so the two halves could overlap.
Output of session 21: chunk_ab_s21.txt."""
import sys, time, statistics, jax, jax.numpy as jnp
from jaxnav.dqn import Trainer
from jaxnav.config import TrainConfig
variant = sys.argv[1]
c = TrainConfig()
def build(trainer):
    s = trainer.init(jax.random.key(0))
    t0 = time.perf_counter(); s, _ = trainer.run_chunk(s); jax.block_until_ready(s)
    return [trainer, s, time.perf_counter() - t0]
A = build(Trainer(c))
if variant == 'unrolled_threefry':
    from jax._src.interpreters import mlir
    from jax._src.random import threefry2x32 as T
    mlir.register_lowering(T.threefry2x32_p, T._threefry2x32_lowering_rule, platform='cpu')
from jaxnav import replay as R
class Lagged(Trainer):
    # learn from the buffer as it was before this iteration's insert; sample first, then
    # an optimization barrier orders the insert after the gather (no copy).
    def _iteration(self, state):
        c = self.config
        key = state.key
        k_pre = jax.random.fold_in(key, 7)
        keys = jax.vmap(jax.random.split)(jax.random.split(k_pre, c.updates_per_iteration))
        self._batches = jax.vmap(lambda k: R.sample(state.buffer, k, c.batch_size))(keys[:, 0])
        self._drop = keys[:, 1]
        self._batches, buf = jax.lax.optimization_barrier((self._batches, state.buffer))
        return super()._iteration(state.replace(buffer=buf))
    def learn(self, buffer, learner, key, enabled=True):
        from jaxnav.dqn import sgd_step
        c = self.config
        def update(carry, xs):
            batch, k_drop = xs
            new, loss = sgd_step(self.network, self.optimizer, c, carry, batch, k_drop)
            return jax.tree.map(lambda a, b: jnp.where(enabled, b, a), carry, new), loss
        return jax.lax.scan(update, learner, (self._batches, self._drop))
B = build(Lagged(c) if variant == 'lagged' else Trainer(c))
ta, tb = [], []
for r in range(8):
    for X, acc in ((A, ta), (B, tb)):
        t0 = time.perf_counter()
        for _ in range(2): X[1], _ = X[0].run_chunk(X[1])
        jax.block_until_ready(X[1]); acc.append((time.perf_counter() - t0) / 2)
steps = A[0].steps_per_chunk * c.agent_period_steps
print(variant, f"compile A {A[2]:.1f}s B {B[2]:.1f}s")
print("A k/s", [round(steps / t / 1e3) for t in ta])
print("B k/s", [round(steps / t / 1e3) for t in tb])
print(variant, "median ratio B/A speed", round(statistics.median(a / b for a, b in zip(ta, tb)), 3))
print("same params", all(jax.tree.leaves(jax.tree.map(lambda x, y: bool(jnp.array_equal(x, y)), A[1].params, B[1].params))))
