"""What each part of the WAM-V's full-sensor env step costs: paired A/B in one process.

    python benchmarks/results/sensors/throughput_ablation.py VARIANT

A is ``benchmarks/env_throughput.py --vehicles wamv --envs 4096 --sensor-model`` as
shipped (20 decisions a call, 256 resets a decision); B the same with one part changed:
``nomem`` (no scan memory), ``nosensor`` (no sensor model), ``substeps1`` (RK4 over the
whole 0.1 s control step instead of two halves), ``unrolled_threefry`` (JAX's unrolled
threefry lowering on CPU in place of its 5-round loop). Both are compiled first, then
timed alternately 8 times each; the ratio is the median of the 8 paired ratios, which
the machine's swings of up to 1.5x between minutes affect far less than separate runs.
Diagnostic only: ``substeps1`` changes the physics and ``unrolled_threefry`` patches
JAX's lowering table.
"""
import sys, math, time, statistics, functools
sys.path.insert(0, __import__('os').path.join(__import__('os').path.dirname(__file__), '..', '..', '..'))
import jax, jax.numpy as jnp
from benchmarks.env_throughput import FULL_SENSORS
from jaxnav.config import preset
from jaxnav.dqn import with_moving_obstacles
from jaxnav.vec import VecEnv
import jaxnav.vehicles as V
variant = sys.argv[1]
N, D = 4096, 20
def build(variant):
    kw = dict(sensor_model=variant != 'nosensor')
    if variant == 'nomem': kw['scan_memory'] = 0
    env = VecEnv.make('wamv', **kw)
    params = with_moving_obstacles(env.default_params, preset("fast", encounter_prob=0.0, drifting_prob=None))
    if kw['sensor_model']:
        noisy = params.vehicle.lidar._replace(noise_std=0.03, dropout_prob=0.02, dropout_nan=1.0)
        params = params.replace(vehicle=params.vehicle._replace(lidar=noisy), **{k: jnp.float32(v) for k, v in FULL_SENSORS.items()})
    def run(keys, state):
        def body(state, k):
            k_a, k_s = jax.random.split(k)
            actions = jax.random.randint(k_a, (N,), 0, 5)
            _, state, reward, *_ = env.batch_step(k_s, state, actions, params, 256)
            return state, reward.mean()
        return jax.lax.scan(body, state, keys)
    _, state = jax.jit(jax.vmap(env.env.reset, (0, None)))(jax.random.split(jax.random.key(0), N), params)
    keys = jax.random.split(jax.random.key(1), D)
    t0 = time.perf_counter(); fn = jax.jit(run).lower(keys, state).compile()
    return fn, state, time.perf_counter() - t0, env.agent_period_steps
A = build('ship')
orig = V.vessel_step
if variant == 'substeps1':
    V.vessel_step = functools.partial(orig, substeps=1)
if variant == 'unrolled_threefry':
    from jax._src.interpreters import mlir
    from jax._src.random import threefry2x32 as T
    mlir.register_lowering(T.threefry2x32_p, T._threefry2x32_lowering_rule, platform='cpu')
B = build(variant)
V.vessel_step = orig
ta, tb = [], []; sa, sb = A[1], B[1]
for r in range(8):
    keys = jax.random.split(jax.random.key(2 + r), D)
    t0 = time.perf_counter(); sa, _ = jax.block_until_ready(A[0](keys, sa)); ta.append(time.perf_counter() - t0)
    t0 = time.perf_counter(); sb, _ = jax.block_until_ready(B[0](keys, sb)); tb.append(time.perf_counter() - t0)
steps = N * D * A[3]
print(variant, f"compile A {A[2]:.1f}s B {B[2]:.1f}s")
print("A k/s", [round(steps / t / 1e3) for t in ta])
print("B k/s", [round(steps / t / 1e3) for t in tb])
print(variant, "median ratio B/A speed", round(statistics.median(a / b for a, b in zip(ta, tb)), 3))
