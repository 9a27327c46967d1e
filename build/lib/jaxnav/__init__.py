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

# Eq. 6's L_i: LiDAR sectors the agent observes (the policy file records it).
AGENT_BEAMS = 24
# The control period of the whole stack (10 Hz), seconds.
CONTROL_DT_S = 0.1
# Scenario domains and vehicle presets (jaxnav.presets holds each vehicle's numbers).
DOMAINS = ("agv", "asv")
VEHICLES = ("agv", "wamv", "otter", "bream")
VEHICLE_DOMAIN = {"agv": "agv", "wamv": "asv", "otter": "asv", "bream": "asv"}
DEFAULT_VEHICLE = {"agv": "agv", "asv": "wamv"}
