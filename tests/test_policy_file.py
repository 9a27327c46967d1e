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


def test_loading_needs_numpy_only(tmp_path):
    path = write_policy(tmp_path / "p.npz", random_weights())
    code = BLOCK + f"from jaxnav.policy_file import load_policy\nw, m = load_policy({path!r})\nprint(len(w))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=ROOT))
    assert proc.returncode == 0 and proc.stdout.strip() == "4", proc.stderr[-2000:]
