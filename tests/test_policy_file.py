"""The policy file format: a round trip keeps every weight, damage and other versions
are refused with a ``PolicyError`` naming the problem, and it loads with JAX blocked."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from jaxnav import policy_file
from jaxnav.policy_file import PolicyError, check_observation, load_policy, weights_digest
from tests.blocker import BLOCK
from tests.policies import random_weights, write_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_round_trip_keeps_every_weight_and_the_layout(tmp_path):
    weights = random_weights()
    path = write_policy(tmp_path / "p.npz", weights)
    loaded, manifest = load_policy(path)
    assert sorted(loaded) == sorted(weights)
    for name in weights:
        np.testing.assert_array_equal(loaded[name], weights[name])
    assert manifest["weights_sha256"] == weights_digest(weights)
    assert manifest["architecture"]["obs_size"] == 28 and manifest["observation"]["num_beams"] == 24
    assert len(manifest["observation"]["layout"]) == 28


def test_policy_file_refuses_damage(tmp_path):
    weights = random_weights()
    path = write_policy(tmp_path / "p.npz", weights)
    loaded, manifest = load_policy(path)
    blob = open(path, "rb").read()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(PolicyError, match="corrupt or truncated"):
        load_policy(str(truncated))
    tampered = dict(loaded, **{"head/bias": loaded["head/bias"] + 1})
    np.savez(tmp_path / "tampered.npz", **tampered,
             __manifest__=np.frombuffer(json.dumps(manifest).encode(), np.uint8))
    with pytest.raises(PolicyError, match="SHA-256"):
        load_policy(str(tmp_path / "tampered.npz"))
    np.savez(tmp_path / "v9.npz", **loaded,
             __manifest__=np.frombuffer(json.dumps(dict(manifest, format_version=9)).encode(), np.uint8))
    with pytest.raises(PolicyError, match="format version 9"):
        load_policy(str(tmp_path / "v9.npz"))
    with pytest.raises(PolicyError, match="no such policy file"):
        load_policy(str(tmp_path / "missing.npz"))


def test_a_manifest_that_disagrees_with_the_weights_is_refused_on_save_and_load(tmp_path):
    weights = random_weights()
    path = write_policy(tmp_path / "p.npz", weights)
    _, manifest = load_policy(path)
    with pytest.raises(PolicyError, match="does not match the weights"):
        policy_file.save_policy(str(tmp_path / "q.npz"), random_weights(seed=1), manifest)
    wide = random_weights(width=16)
    wrong = dict(manifest, weights_sha256=weights_digest(wide))
    policy_file.save_policy(str(tmp_path / "wide.npz"), wide, wrong)
    with pytest.raises(PolicyError, match="layer hidden_0 has shape"):
        load_policy(str(tmp_path / "wide.npz"))


def test_a_beam_count_mismatch_is_refused(tmp_path):
    _, manifest = load_policy(write_policy(tmp_path / "p.npz", random_weights(num_beams=12), num_beams=12))
    with pytest.raises(PolicyError, match="policy expects 12 LiDAR beams"):
        check_observation(manifest, 24)
    check_observation(manifest, 12)


def test_a_scan_history_is_in_the_manifest_and_a_version_1_file_still_loads(tmp_path):
    weights = random_weights(scan_history=2)
    _, manifest = load_policy(write_policy(tmp_path / "h2.npz", weights, scan_history=2))
    assert manifest["format_version"] == 2 and manifest["architecture"]["obs_size"] == 4 + 24 * 3
    observation = manifest["observation"]
    assert observation["scan_history"] == 2 and observation["history_period_s"] == pytest.approx(0.5)
    assert observation["layout"][28] == "range_0_t-1" and observation["layout"][-1] == "range_23_t-2"
    assert len(observation["layout"]) == 76
    check_observation(manifest, 24)
    inconsistent = dict(manifest, observation=dict(observation, scan_history=1))
    with pytest.raises(PolicyError, match="scan_history 1 with 24 beams does not give the network's input size 76"):
        check_observation(inconsistent, 24)
    # A file written before the history existed (format 1, kept in tests/data).
    _, old = load_policy(os.path.join(ROOT, "tests", "data", "agv_policy_s0.npz"))
    assert old["format_version"] == 1 and old["observation"]["scan_history"] == 0
    assert old["observation"]["history_period_s"] == pytest.approx(0.5)
    check_observation(old, 24)


def test_loading_needs_numpy_only(tmp_path):
    path = write_policy(tmp_path / "p.npz", random_weights())
    code = BLOCK + f"from jaxnav.policy_file import load_policy\nw, m = load_policy({path!r})\nprint(len(w))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=ROOT))
    assert proc.returncode == 0 and proc.stdout.strip() == "4", proc.stderr[-2000:]
