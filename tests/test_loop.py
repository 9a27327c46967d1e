"""The training run over a run folder: resume after a kill is bit-identical (also past a
corrupt checkpoint), a finished run folder has every output (curves, run info, metrics
fields), model selection, and the env batch split over 2 host devices (and over 2
processes through the CLI) learns the same as one device."""

import dataclasses
import json
import math
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

from jaxnav import export, loop, runs
from jaxnav.config import preset
from jaxnav.policy_file import load_policy

DATA = os.path.join(os.path.dirname(__file__), "data")
TURN_RIGHT = os.path.join(DATA, "agv_turn_right.json")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

TINY = preset("fast", num_envs=8, iterations_per_chunk=5, total_steps=8 * 5 * 4, checkpoint_every=40,
              learning_starts=16, batch_size=16, buffer_size=64, updates_per_iteration=2, target_update_every=3,
              scenarios=(TURN_RIGHT,), generator_prob=0.5, max_control_steps=60, eval_episodes=1,
              keep_checkpoints=5)


def _final_params(run_dir):
    _, state, step = runs.restore_for_export(run_dir)
    return step, jax.tree.map(np.asarray, (state.params, state.opt_state, state.buffer, state.env_state, state.key,
                                           state.chains))


def test_resume_after_a_kill_is_bit_identical_even_past_a_corrupt_checkpoint(tmp_path):
    whole, cut = str(tmp_path / "whole"), str(tmp_path / "cut")
    config = dataclasses.replace(TINY, n_step=2)  # its open n-step chains are part of the state resumed
    loop.run(config, whole, progress=False, finish=False)
    loop.run(config, cut, progress=False, finish=False, stop_after_chunks=2)
    # The newest checkpoint (chunk 2) is damaged as a kill -9 mid-write might leave it.
    newest = os.path.join(cut, "checkpoints", "80")
    damaged = 0
    for root, _, files in os.walk(newest):
        for name in files:
            if "state" in root:
                open(os.path.join(root, name), "wb").close()
                damaged += 1
    assert damaged
    with pytest.warns(UserWarning, match="step 80 could not be restored"):
        loop.run(config, cut, resume=True, progress=False, finish=False)
    step_a, a = _final_params(whole)
    step_b, b = _final_params(cut)
    assert step_a == step_b == config.total_steps
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(x, y)
    lines = [json.loads(line) for line in open(os.path.join(cut, "metrics.jsonl"))]
    assert [line["env_steps"] for line in lines] == [40, 80, 120, 160]


def test_an_overlapped_run_resumes_bit_identically_with_its_transitions_in_flight(tmp_path):
    whole, cut = str(tmp_path / "whole"), str(tmp_path / "cut")
    config = dataclasses.replace(TINY, overlap=5)
    loop.run(config, whole, progress=False, finish=False)
    loop.run(config, cut, progress=False, finish=False, stop_after_chunks=2)
    loop.run(config, cut, resume=True, progress=False, finish=False)
    (step_a, a), (step_b, b) = _final_params(whole), _final_params(cut)
    inflight_a, inflight_b = (runs.restore_for_export(run)[1].inflight for run in (whole, cut))
    assert step_a == step_b == config.total_steps
    for x, y in zip(jax.tree.leaves((a, inflight_a)), jax.tree.leaves((b, inflight_b))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # the last chunk's transitions, not learned yet, are in the state saved
    assert np.asarray(inflight_b.env_steps).max() == config.total_steps


def test_model_selection_prefers_success_then_lower_xte():
    best = {"score": 0.9, "mean_xte_m": 0.2, "env_steps": 10}
    assert loop.better_validation({"score": 1.0, "mean_xte_m": 0.5}, best)
    assert not loop.better_validation({"score": 0.8, "mean_xte_m": 0.1}, best)
    assert loop.better_validation({"score": 0.9, "mean_xte_m": 0.19}, best)
    assert not loop.better_validation({"score": 0.9, "mean_xte_m": 0.2}, best)  # ties keep the earlier
    assert loop.better_validation({"score": 0.0, "mean_xte_m": 9.0}, {"score": -1.0})  # the first one


def test_latest_selection_takes_the_latest_validation_within_a_layout_of_the_best():
    # The default run's seed 0 (benchmarks/results/overlap/selection_correlation.txt), 256 layouts.
    history = [(102400, 108 / 256), (409600, 245 / 256), (512000, 1.0), (614400, 1.0), (819200, 255 / 256),
               (1126400, 254 / 256), (1433600, 255 / 256), (1536000, 253 / 256)]
    picked = {"score": -1.0, "mean_xte_m": math.inf}
    for step, score in history:
        take, candidate = loop.select({"score": score, "mean_xte_m": 0.3, "env_steps": step}, picked, "latest", 256)
        picked = candidate if take else picked
    # Post hoc: the latest at or above 255 / 256 is 1,433,600.
    assert picked["env_steps"] == 1433600 and picked["best_score_seen"] == 1.0
    # A run resumed from that record goes on as it would have: 0.992 stays out.
    assert not loop.select({"score": 254 / 256, "mean_xte_m": 0.1, "env_steps": 1638400}, picked, "latest", 256)[0]
    assert loop.select({"score": 255 / 256, "mean_xte_m": 0.9, "env_steps": 1638400}, picked, "latest", 256)[0]
    # The xte rule on the same history keeps 512,000 (equal success and XTE: the earlier).
    take, _ = loop.select({"score": 1.0, "mean_xte_m": 0.3, "env_steps": 614400},
                          {"score": 1.0, "mean_xte_m": 0.3, "env_steps": 512000}, "xte", 256)
    assert not take


def _tensorboard_scalars(folder) -> dict:
    """{tag: [(step, value), ...]} from the event files of ``folder``, read record by
    record (TFRecord framing: length, its CRC, the Event proto, its CRC)."""
    import struct

    from tensorboardX.proto import event_pb2

    scalars = {}
    for name in sorted(os.listdir(folder)):
        blob = open(os.path.join(folder, name), "rb").read()
        at = 0
        while at < len(blob):
            (length,) = struct.unpack("<Q", blob[at:at + 8])
            event = event_pb2.Event.FromString(blob[at + 12:at + 12 + length])
            at += 12 + length + 4
            for value in event.summary.value:
                scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
    return scalars


def test_a_finished_run_folder_has_every_output(tmp_path):
    out = str(tmp_path / "run")
    config = dataclasses.replace(TINY, validate_every=1, validation_layouts=4)
    summary = loop.run(config, out, progress=False, tensorboard=True)
    for name in ("config.json", "metrics.jsonl", "policy.npz", "eval.json", "training_curves.png", "run_info.json"):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    scalars = _tensorboard_scalars(os.path.join(out, loop.TENSORBOARD_DIR))
    assert [step for step, _ in scalars["train/epsilon"]] == [40, 80, 120, 160]
    assert len(scalars["validation/success"]) == 4 and "train/loss" in scalars and "train/chunk" not in scalars
    with open(os.path.join(out, "training_curves.png"), "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    weights, manifest = load_policy(summary["policy"])
    assert manifest["config_sha256"] == config.digest() and manifest["architecture"]["obs_size"] == 28
    # policy.npz is the validated checkpoint the selection rule picks
    lines = [json.loads(line) for line in open(os.path.join(out, "metrics.jsonl"))]
    for key in ("mean_episode_control_steps", "mean_waypoints", "decisions_per_s", "learning_rate", "wall_s"):
        assert key in lines[-1], key
    # The linear decay, at the gradient steps taken so far (20 iterations x 2 per run).
    done = sum(line["updates"] for line in lines)
    assert abs(lines[-1]["learning_rate"] - 3e-4 * (1 - 0.9 * done / 40)) < 1e-9, (done, lines[-1])
    assert json.load(open(os.path.join(out, "run_info.json")))["starts"][0]["packages"]["jax"]
    scored = [{"score": line["validation_success"], "mean_xte_m": line["validation_mean_xte_m"],
               "env_steps": line["env_steps"]} for line in lines]
    assert len(scored) == 4
    winner = {"score": -1.0, "mean_xte_m": math.inf}
    for candidate in scored:
        take, candidate = loop.select(candidate, winner, config.selection, config.validation_layouts)
        winner = candidate if take else winner
    assert manifest["extra"]["validation"] == winner
    rows = json.load(open(os.path.join(out, "eval.json")))
    keys = {"success", "collisions", "waypoints_reached", "mission_completed", "mean_xte_m", "mean_xte_active_m",
            "max_xte_m", "sim_time_s", "distance_m", "active_fraction"}
    assert rows and all(keys <= set(r) for r in rows)
    # export CLI from the run folder gives the same weights
    assert export.main(["--run", out, "--out", str(tmp_path / "p.npz")]) == 0
    again, _ = load_policy(str(tmp_path / "p.npz"))
    for k in weights:
        np.testing.assert_array_equal(weights[k], again[k])
    # an existing run is never overwritten
    with pytest.raises(runs.RunError, match="already holds a run"):
        loop.run(config, out, progress=False)


TWO_DEVICES = """
import os, sys
os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2 {xla_flags}"
import dataclasses, jax, numpy as np
from jaxnav.config import preset
from jaxnav.dqn import make_train
from jaxnav.runs import policy_weights
assert len(jax.devices()) == 2
cfg = preset("fast", num_envs=8, iterations_per_chunk=5, total_steps=8 * 5 * 3, learning_starts=16,
             batch_size=16, buffer_size=64, updates_per_iteration=2, max_control_steps=60,
             scenarios=({scenario!r},), generator_prob=0.5, ask_always=True, overlap=0)  # in step on 2 devices
one, m1 = make_train(dataclasses.replace(cfg, devices=1))(jax.random.PRNGKey(0))
two, _ = make_train(dataclasses.replace(cfg, devices=2))(jax.random.PRNGKey(0))
assert len(two.obs.sharding.device_set) == 2, two.obs.sharding
assert sum(int(m["updates_done"][0]) for m in m1) > 0
worst = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b))))
            for a, b in zip(jax.tree.leaves(one.params), jax.tree.leaves(two.params)))
obs = float(np.max(np.abs(np.asarray(one.obs) - np.asarray(two.obs))))
print("max param diff", worst, "obs diff", obs)
assert worst < 1e-4 and obs < 1e-4
np.savez(sys.argv[1], **policy_weights(two))
"""

# The same config through the CLI, as one process on each of two "hosts".
MULTI_PROCESS_ARGS = ["--num-envs", "8", "--total-steps", "120", "--no-progress", "--set", "iterations_per_chunk=5",
                      "--set", "learning_starts=16", "--set", "batch_size=16", "--set", "buffer_size=64",
                      "--set", "updates_per_iteration=2", "--set", "max_control_steps=60",
                      "--set", "generator_prob=0.5", "--set", "ask_always=true", "--set", "eval_episodes=0",
                      "--set", "validate_every=0", "--set", "checkpoint_every=40",
                      "--set", f"scenarios={json.dumps([TURN_RIGHT])}"]


def _free_port():
    import socket

    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        return sock.getsockname()[1]


def test_two_devices_and_two_processes_learn_the_same_as_one_device(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT)
    flags = env.pop("XLA_FLAGS", "")
    reference = tmp_path / "two_devices.npz"
    script = TWO_DEVICES.format(scenario=TURN_RIGHT, xla_flags=flags)
    proc = subprocess.run([sys.executable, "-c", script, str(reference)],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]

    # jax.distributed over 2 processes of 1 CPU device each (gloo collectives), one run folder.
    out, port = tmp_path / "run", _free_port()
    env["XLA_FLAGS"] = flags  # the session's (conftest), without a device count
    procs = [subprocess.Popen([sys.executable, "-m", "jaxnav.train", *MULTI_PROCESS_ARGS, "--out", str(out),
                               "--coordinator", f"localhost:{port}", "--num-processes", "2", "--process-id", str(i)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
             for i in range(2)]
    results = [p.communicate(timeout=600) for p in procs]
    for p, (stdout, stderr) in zip(procs, results):
        assert p.returncode == 0, stdout + stderr[-3000:]
    summary = json.loads(results[0][0].strip().splitlines()[-1])
    assert summary["env_steps"] == 120
    assert "{" not in results[1][0], "only process 0 prints the summary"
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 3
    assert sorted(os.listdir(out / "checkpoints")) == ["120", "40", "80", "config_120.json", "config_40.json",
                                                       "config_80.json"]
    weights, _ = load_policy(str(out / "policy_last.npz"))
    with np.load(reference) as ref:
        worst = max(float(np.max(np.abs(weights[k] - ref[k]))) for k in ref.files)
    assert worst < 1e-4, worst
    # The checkpoint written by two processes restores in one.
    step, _ = _final_params(str(out))
    assert step == 120


def test_model_selection_validates_on_the_vehicles_asked_for(tmp_path):
    """validation_vehicles: a validator per vehicle named, the trained vehicle's on its
    training generator, the other on its own; empty: the vehicles trained on."""
    from jaxnav.config import preset

    config = preset("fast", validation_vehicles=("agv", "wamv"))
    trained_generator = object()
    selection = loop.ModelSelection(config, str(tmp_path), resume=False, primary=True,
                                    generators=[trained_generator])
    assert [v.vehicle for v in selection.validators] == ["agv", "wamv"]
    assert selection.generators == [trained_generator, None]
    plain = loop.ModelSelection(preset("fast"), str(tmp_path), resume=False, primary=True, generators=[trained_generator])
    assert [v.vehicle for v in plain.validators] == ["agv"] and plain.generators == [trained_generator]
