"""Policy files for tests: random weights in the real format (``jaxnav.policy_file``)."""

import numpy as np

from jaxnav import policy_file
from jaxnav.presets import AGV


def write_policy(path, weights: dict, num_beams: int = 24, hidden=(8,), scan_history: int = 0,
                 agent_period_steps: int = 5) -> str:
    vehicle = AGV.params
    manifest = policy_file.build_manifest(weights, hidden=hidden, dueling=False, num_beams=num_beams, vehicle="agv",
                                          domain="agv", autonomy=vehicle.autonomy, lidar=vehicle.lidar,
                                          agent_period_steps=agent_period_steps, dt=0.1, scan_history=scan_history)
    return policy_file.save_policy(str(path), weights, manifest)


def random_weights(num_beams: int = 24, width: int = 8, seed: int = 0, scan_history: int = 0) -> dict:
    """One hidden layer of ``width`` and a linear head, normal weights, zero biases."""
    rng = np.random.default_rng(seed)
    return {"hidden_0/kernel": rng.normal(size=(4 + num_beams * (1 + scan_history), width)).astype(np.float32),
            "hidden_0/bias": np.zeros(width, np.float32),
            "head/kernel": rng.normal(size=(width, 5)).astype(np.float32), "head/bias": np.zeros(5, np.float32)}


def random_policy(directory, num_beams: int = 24) -> str:
    """A random one-layer policy file ``directory/p{num_beams}.npz``."""
    return write_policy(f"{directory}/p{num_beams}.npz", random_weights(num_beams), num_beams)
