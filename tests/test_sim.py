"""One control step of the whole stack (``sim.sim_step``): what the trainer's transitions
rest on, and the closed loop under NumPy and JAX alike."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxnav import presets, sim
from jaxnav.ilos import Path
from jaxnav.world import pack_world


def test_a_held_tick_is_not_an_agent_decision():
    # The trainer's transitions run between the ticks whose action took effect
    # (sim_step's "consulted"); a waypoint held after the gate closed is not one.
    preset = presets.AGV
    path = Path(points=np.array([[0.0, 0.0], [20.0, 0.0]]), count=np.int32(2))
    world = pack_world([(1.2, 0.0, 0.2, 0.0, 0.0)], [], 4, 4, np.float64)
    state = sim.initial_sim_state(world, np.zeros(2), 0.0, np)
    env = sim.Environment(wind=np.zeros(2), current=np.zeros(2))
    near = np.full(24, 3.0)
    near[12] = 0.8
    far = np.full(24, 3.0)
    flags = []
    for ranges in (near, far, far):
        state, info = sim.sim_step(preset.kind, preset.params, state, path, env, 2, True, 0.1, 24, ranges=ranges)
        flags.append((bool(info["active"]), bool(info["consulted"])))
    assert preset.params.autonomy.release_ticks == 1.0
    assert flags == [(True, True), (True, False), (False, False)]


def test_sim_step_runs_the_same_under_numpy_and_jax():
    preset = presets.WAMV
    path = Path(points=np.array([[0.0, 0.0], [60.0, 0.0]]), count=np.int32(2))
    world = pack_world([(20.0, 1.0, 1.5, 0.3, 0.0)], [], 4, 4, np.float64)
    env = sim.Environment(wind=np.array([0.0, -5.0]), current=np.array([0.1, 0.0]))
    state_np = sim.initial_sim_state(world, np.zeros(2), 0.0, np)
    to_jax = lambda tree: jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if np.asarray(x).dtype.kind == "f"
                                       else jnp.asarray(x), tree)
    state_j = to_jax(state_np)
    step_j = jax.jit(lambda s, t: sim.sim_step(preset.kind, to_jax(preset.params), s, to_jax(path), to_jax(env), 1,
                                               t, 0.1))
    for k in range(60):
        state_np, info_np = sim.sim_step(preset.kind, preset.params, state_np, path, env, 1, k % 5 == 0, 0.1)
        state_j, info_j = step_j(state_j, jnp.bool_(k % 5 == 0))
        assert bool(info_np["active"]) == bool(info_j["active"])
    # float32 against float64 over 6 s of a 180 kg hull: centimetres at most.
    np.testing.assert_allclose(np.asarray(state_j.vehicle.pose), state_np.vehicle.pose, atol=2e-2)
