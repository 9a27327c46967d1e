"""Policy files: the trained Q-network as one ``.npz`` of float32 arrays plus a JSON manifest.

Written by ``jaxnav.train`` and ``python -m jaxnav.export``; read by the evaluator and
the vehicle (``jaxnav.onboard``). Layout of the file (``numpy.savez``, never pickled):
    weights named as ``jaxnav.qnet`` reads them (``hidden_0/kernel`` ...), float32;
    ``__manifest__``: uint8 bytes of a UTF-8 JSON object:
        format ("jaxnav-policy"), format_version, architecture (hidden, dueling,
        num_actions, obs_size), observation (layout, num_beams, scan_history,
        history_period_s, fov_deg, distance_scale, normalisation), action_offsets_deg,
        trained_with (vehicle,
        domain, autonomy and LiDAR numbers, agent rate), config_sha256,
        weights_sha256 (over names, dtypes, shapes and bytes in name order).

Versions: 2 adds ``observation.scan_history`` (H previous agent ticks' scans after Eq. 6,
newest first; 0 is the paper's observation) and ``history_period_s``; a version-1 file
(always H = 0) still loads, and ``load_policy`` fills those two in.

Loading (``load_policy``) imports NumPy only, so the onboard runtime can use it; it
refuses a corrupt, truncated, tampered (hash mismatch) or other-version file with a
``PolicyError`` naming the problem.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile

import numpy as np

from . import ACTION_OFFSETS_DEG, AGENT_BEAMS
from .autonomy import DISTANCE_SCALE, OBS_HEADER, observation_size

FORMAT = "jaxnav-policy"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
MANIFEST_KEY = "__manifest__"


class PolicyError(ValueError):
    """A policy file that cannot be used; the message names the file and the problem."""


def weights_digest(weights: dict) -> str:
    h = hashlib.sha256()
    for name in sorted(weights):
        array = np.ascontiguousarray(weights[name])
        h.update(name.encode())
        h.update(str(array.dtype).encode())
        h.update(str(array.shape).encode())
        h.update(array.tobytes())
    return h.hexdigest()


def build_manifest(weights: dict, *, hidden, dueling: bool, num_beams: int, vehicle: str, domain: str,
                   autonomy, lidar, agent_period_steps: int, dt: float, config_sha256: str = "",
                   extra: dict | None = None, scan_history: int = 0) -> dict:
    """autonomy: AutonomyParams and lidar: LidarParams the agent was trained with;
    scan_history: previous agent ticks' scans in its observation."""
    obs_size = observation_size(num_beams, scan_history)
    past = [f"range_{i}_t-{k}" for k in range(1, scan_history + 1) for i in range(num_beams)]
    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "architecture": {"type": "mlp", "hidden": [int(w) for w in hidden], "activation": "relu",
                         "dueling": bool(dueling), "num_actions": len(ACTION_OFFSETS_DEG), "obs_size": obs_size},
        "observation": {
            "layout": list(OBS_HEADER) + [f"range_{i}" for i in range(num_beams)] + past,
            "num_beams": int(num_beams),
            "scan_history": int(scan_history),
            "history_period_s": float(agent_period_steps * dt),
            "fov_deg": math.degrees(float(autonomy.fov)),
            "distance_scale": DISTANCE_SCALE,
            "normalisation": "theta_goal: (theta + pi) / 2pi; dist_goal: d / (distance_scale * max_range); "
                             "theta_obstacle: angle / fov + 1/2; ranges: r / max_range (range_i_t-k: the scan "
                             "k agent ticks earlier, the first tick's scan before there was one); all clipped "
                             "to [0, 1]",
        },
        "action_offsets_deg": list(ACTION_OFFSETS_DEG),
        "trained_with": {
            "vehicle": vehicle, "domain": domain,
            "safety_threshold_m": float(autonomy.safety_threshold),
            "waypoint_distance_m": float(autonomy.waypoint_distance),
            "lidar_max_range_m": float(lidar.max_range), "lidar_fov_deg": math.degrees(float(lidar.fov)),
            "lidar_beams": int(num_beams), "agent_rate_hz": 1.0 / (agent_period_steps * dt),
            "agent_period_steps": int(agent_period_steps), "control_dt_s": float(dt),
        },
        "config_sha256": config_sha256,
        "weights_sha256": weights_digest(weights),
    }
    if extra:
        manifest["extra"] = extra
    return manifest


def save_policy(path: str, weights: dict, manifest: dict) -> str:
    """Write atomically (temporary file + rename), so an existing file is never half-overwritten."""
    arrays = {name: np.asarray(value, np.float32) for name, value in weights.items()}
    if manifest["weights_sha256"] != weights_digest(arrays):
        raise PolicyError("manifest weights_sha256 does not match the weights being saved")
    arrays[MANIFEST_KEY] = np.frombuffer(json.dumps(manifest, sort_keys=True).encode(), np.uint8)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)
    return path


def load_policy(path: str):
    """-> (weights dict of float32 arrays, manifest dict). Raises PolicyError."""
    if not os.path.isfile(path):
        raise PolicyError(f"{path}: no such policy file")
    try:
        with open(path, "rb") as f:
            blob = f.read()
        with np.load(io.BytesIO(blob), allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as err:
        raise PolicyError(f"{path}: not a readable policy file (corrupt or truncated: {err})") from None
    if MANIFEST_KEY not in arrays:
        raise PolicyError(f"{path}: no manifest; not a jaxnav policy file")
    try:
        manifest = json.loads(arrays.pop(MANIFEST_KEY).tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise PolicyError(f"{path}: manifest is not valid JSON ({err})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise PolicyError(f"{path}: not a {FORMAT} file")
    if manifest.get("format_version") not in READABLE_VERSIONS:
        raise PolicyError(f"{path}: format version {manifest.get('format_version')!r} is not supported "
                          f"(this jaxnav reads versions {', '.join(map(str, READABLE_VERSIONS))})")
    observation = manifest.get("observation")
    if isinstance(observation, dict) and manifest["format_version"] == 1:
        # Version 1 had no history: the paper's observation, one scan.
        trained = manifest.get("trained_with", {})
        observation.setdefault("scan_history", 0)
        observation.setdefault("history_period_s", agent_period_steps(manifest, path) * trained.get(
            "control_dt_s", 0.1))
    for name, array in arrays.items():
        if array.dtype != np.float32:
            raise PolicyError(f"{path}: weight {name!r} is {array.dtype}, expected float32")
    if weights_digest(arrays) != manifest.get("weights_sha256"):
        raise PolicyError(f"{path}: weights do not match the manifest's SHA-256 (file modified or damaged)")
    _check_architecture(path, arrays, manifest)
    return arrays, manifest


def _check_architecture(path, weights, manifest):
    arch = manifest.get("architecture", {})
    try:
        width = int(arch["obs_size"])
        for i, size in enumerate(arch["hidden"]):
            kernel = weights[f"hidden_{i}/kernel"]
            if kernel.shape != (width, size) or weights[f"hidden_{i}/bias"].shape != (size,):
                raise PolicyError(f"{path}: layer hidden_{i} has shape {kernel.shape}, manifest says "
                                  f"({width}, {size})")
            width = size
        heads = ["value", "advantage"] if arch["dueling"] else ["head"]
        for head in heads:
            out = 1 if head == "value" else int(arch["num_actions"])
            if weights[f"{head}/kernel"].shape != (width, out):
                raise PolicyError(f"{path}: layer {head} has shape {weights[f'{head}/kernel'].shape}, "
                                  f"manifest says ({width}, {out})")
    except KeyError as err:
        raise PolicyError(f"{path}: missing {err} in the weights or manifest") from None


def observed_beams(manifest: dict) -> int:
    """The LiDAR sectors a policy observes (Eq. 6's 24 for no policy: an empty manifest)."""
    return int(manifest.get("observation", {}).get("num_beams", AGENT_BEAMS))


def agent_period_steps(manifest: dict, source: str = "policy manifest") -> int:
    """Control steps between the policy's decisions, as it was trained (5 where the
    manifest has no record: every policy file before it was recorded had 5). A policy
    asked at another rate sees its scan history at the wrong spacing."""
    period = manifest.get("trained_with", {}).get("agent_period_steps", 5)
    if not isinstance(period, int) or isinstance(period, bool) or period < 1:
        raise PolicyError(f"{source}: agent_period_steps {period!r} is not a positive integer")
    return period


def check_observation(manifest: dict, num_beams: int, source: str = "policy"):
    """Refuse a policy whose observation layout does not match ``num_beams`` agent beams,
    whose scan history does not add up to its network's input size, or whose agent
    period is not a positive number of control steps."""
    agent_period_steps(manifest, source)
    observation = manifest["observation"]
    expected, history = observation["num_beams"], observation.get("scan_history", 0)
    if expected != num_beams:
        raise PolicyError(f"{source}: policy expects {expected} LiDAR beams "
                          f"(observation size {manifest['architecture']['obs_size']}), this setup gives {num_beams}")
    if not isinstance(history, int) or history < 0 or \
            observation_size(num_beams, history) != manifest["architecture"]["obs_size"]:
        raise PolicyError(f"{source}: observation scan_history {history!r} with {num_beams} beams does not give "
                          f"the network's input size {manifest['architecture']['obs_size']}")
