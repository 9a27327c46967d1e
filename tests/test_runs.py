"""Run folders: the folder checks write nothing, a metrics file cut by a kill is read up to
the cut, the per-step config copies are pruned with their checkpoints, and run_info
records each start."""

import json
import os

import jax.numpy as jnp
import pytest

from jaxnav import runs
from jaxnav.config import RunError, load_run_config, preset


def test_folder_checks_refuse_without_writing(tmp_path):
    config = preset("fast")
    out = str(tmp_path / "run")
    runs.check_run_folder(config, out, resume=False)
    assert not os.path.exists(out)
    runs.write_config(config, out)
    with pytest.raises(RunError, match="already holds a run"):
        runs.check_run_folder(config, out, resume=False)
    with pytest.raises(RunError, match=r"different config \(seed\)"):
        runs.check_run_folder(preset("fast", seed=3), out, resume=True)
    assert load_run_config(out) == config
    with pytest.raises(RunError, match="not a run folder"):
        load_run_config(str(tmp_path / "nothing"))


def test_metrics_are_read_up_to_a_line_cut_by_a_kill(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_text('{"chunk": 1}\n{"chunk": 2}\n{"chunk": 3, "wal')
    assert [line["chunk"] for line in runs.read_metrics(str(path))] == [1, 2]
    assert runs.read_metrics(str(tmp_path / "none.jsonl")) == []


def test_config_copies_go_with_their_checkpoints_and_run_info_records_each_start(tmp_path):
    config = preset("fast")
    manager = runs.checkpoint_manager(str(tmp_path), keep=2)
    state = {"w": jnp.zeros(3)}
    for step in (10, 20, 30):
        runs.save_checkpoint(manager, step, state, config, metrics_lines=step // 10)
    names = sorted(os.listdir(tmp_path / runs.CHECKPOINT_DIR))
    assert names == ["20", "30", "config_20.json", "config_30.json"], names
    meta = json.load(open(tmp_path / runs.CHECKPOINT_DIR / "config_30.json"))
    assert meta["env_steps"] == 30 and meta["config_sha256"] == config.digest()
    restored, meta = runs.restore_latest(manager, runs.abstract_state(state))
    assert meta["metrics_lines"] == 3
    runs.write_run_info(str(tmp_path))
    runs.write_run_info(str(tmp_path), resumed_at=30)
    starts = json.load(open(tmp_path / runs.RUN_INFO))["starts"]
    assert [s["resumed_at_decisions"] for s in starts] == [None, 30] and starts[0]["devices"]


def test_a_partial_restore_reads_the_named_part_only(tmp_path):
    config = preset("fast")
    manager = runs.checkpoint_manager(str(tmp_path), keep=2)
    params = {"hidden_0": {"kernel": jnp.arange(12.0).reshape(1, 3, 4)}}
    state = {"params": params, "buffer": jnp.ones((1, 50_000, 28)), "env_steps": jnp.int32(7)}
    runs.save_checkpoint(manager, 10, state, config, 3)
    shapes = {"params": runs.abstract_state(params)}
    part, meta = runs.restore_latest(runs.checkpoint_manager(str(tmp_path), keep=2, create=False), shapes,
                                     partial=True)
    assert set(part) == {"params"} and meta["env_steps"] == 10 and meta["metrics_lines"] == 3
    assert jnp.array_equal(part["params"]["hidden_0"]["kernel"], params["hidden_0"]["kernel"])


def test_checkpoints_of_another_state_layout_are_refused_as_such_not_as_damage(tmp_path):
    """A run folder written by a version whose training state had other fields (as
    before the sea state joined it) is refused with one error naming the difference and
    the way on (its policy files), without a 'could not be restored' warning per step."""
    import warnings

    config = preset("fast")
    manager = runs.checkpoint_manager(str(tmp_path), keep=3)
    old = {"params": {"w": jnp.zeros(3)}, "env_state": {"env": {"wind": jnp.zeros(2)}}}
    for step in (10, 20):
        runs.save_checkpoint(manager, step, old, config, 1)
    new = {"params": {"w": jnp.zeros(3)}, "env_state": {"env": {"wind": jnp.zeros(2), "waves": jnp.zeros(5)}}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(RunError, match=r"another layout .*env_state.env.*--init-policy .*policy\.npz"):
            runs.restore_latest(manager, runs.abstract_state(new))
    # The named part still restores alone (what export reads).
    part, _ = runs.restore_latest(runs.checkpoint_manager(str(tmp_path), keep=3, create=False),
                                  {"params": runs.abstract_state(old["params"])}, partial=True)
    assert jnp.array_equal(part["params"]["w"], old["params"]["w"])
