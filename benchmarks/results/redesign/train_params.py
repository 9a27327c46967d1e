import sys, numpy as np, jax
try:
    from jaxnav.config import preset
except ImportError:
    from jaxnav.dqn import preset
from jaxnav.dqn import make_train
cfg = preset("fast", total_steps=512 * 100 * 3, eval_episodes=0, validate_every=0)
state, hist = make_train(cfg)(jax.random.PRNGKey(0))
leaves = jax.tree.leaves(jax.device_get((state.params, state.target_params, state.obs, state.env_state, state.buffer)))
np.savez(sys.argv[1], *[np.asarray(x) for x in leaves])
print(len(leaves), float(hist[-1]["loss"][0]))
