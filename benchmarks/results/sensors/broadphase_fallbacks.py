"""How often the broad phase falls back to the full world: VEHICLE N envs, 60 decisions of
random actions; counts the batches whose cond took the full world and the envs that broke
the slots or the margin.

    python benchmarks/results/sensors/broadphase_fallbacks.py wamv 4096
"""
import math, sys
import jax, jax.numpy as jnp
from jaxnav.config import preset
from jaxnav.dqn import with_moving_obstacles
from jaxnav.vec import VecEnv
from jaxnav.broadphase import near_world
vehicle = sys.argv[1]; n = int(sys.argv[2])
env = VecEnv.make(vehicle)
params = with_moving_obstacles(env.default_params, preset("fast"))
_, state = jax.jit(jax.vmap(env.env.reset, (0, None)))(jax.random.split(jax.random.key(0), n), params)
@jax.jit
def probe(key, state):
    k_a, k_s = jax.random.split(key)
    actions = jax.random.randint(k_a, (n,), 0, 5)
    keys = jax.random.split(k_s, n)
    def one(k, s, a):
        dyn = params.vehicle.dynamics
        reach = jnp.maximum(params.vehicle.lidar.max_range, dyn.radius + dyn.half_length) + env.broadphase_margin
        near, exact, source = near_world(s.sim.world, s.sim.vehicle.pose[:2], reach, env.env.agent_period_steps * params.dt, *env.broadphase_slots)
        out, exc = env.env.decide(k, s, a, params, near_world=near, near_source=source)
        return exact, exc <= env.broadphase_margin
    slots_ok, margin_ok = jax.vmap(one)(keys, state, actions)
    _, state, *_ = env.batch_step(k_s, state, actions, params, max(1, n // 16))
    return state, slots_ok, margin_ok
fails = 0; sf = 0; mf=0; T = 60
for t in range(T):
    state, s_ok, m_ok = probe(jax.random.key(100 + t), state)
    ok = s_ok & m_ok
    fails += int(~ok.all()); sf += int((~s_ok).sum()); mf += int((~m_ok).sum())
print(vehicle, n, "reach/margin", env.broadphase_margin, "batch fallbacks", fails, "of", T, "env slot fails", sf, "margin fails", mf, "of", n*T)
