"""jaxnav: a massively parallel trainer and NumPy runtime for cross-domain DRL navigation.

Importing the package imports no JAX: the modules the onboard runtime uses (geo, ilos,
pid, autonomy, the Q-network forward pass) are written over an array namespace and
import ``jax.numpy`` only when handed JAX arrays.
"""

__version__ = "0.1.0"

# Actions (DESIGN.md, Eq. 7): index 0..4 = HLT, LT, S, RT, HRT; heading offsets in
# degrees, counter-clockwise (left) positive.
ACTION_NAMES = ("HLT", "LT", "S", "RT", "HRT")
ACTION_OFFSETS_DEG = (80.0, 40.0, 0.0, -40.0, -80.0)
