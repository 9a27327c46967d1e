"""``python -m jaxnav.train``, the CLI: every config field a documented flag (help without
JAX), every bad value refused with exit code 2 and one line before anything is written,
and ``--out RUN --resume`` alone continuing with the saved config."""

import json
import os
import subprocess
import sys

from tests.blocker import BLOCK

import pytest

from jaxnav import train
from jaxnav.config import field_help

DATA = os.path.join(os.path.dirname(__file__), "data")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TURN_RIGHT = os.path.join(DATA, "agv_turn_right.json")
# A run of two chunks of 8 envs x 5 decisions on one tiny mission (~1 compile).
TINY_ARGS = ["--num-envs", "8", "--iterations-per-chunk", "5", "--total-steps", "80", "--learning-starts", "16",
             "--batch-size", "16", "--buffer-size", "64", "--max-control-steps", "60", "--eval-episodes", "0",
             "--validate-every", "0", "--checkpoint-every", "40", "--scenarios", TURN_RIGHT, "--generator-prob", "0.5",
             "--no-progress"]


@pytest.mark.parametrize("argv, message", [
    (["--num-envs", "0"], "num_envs must be a positive integer"),
    (["--set", "bogus=1"], "bogus"),
    (["--set", "double=yes"], "double must be true or false, got 'yes'"),
    (["--vehicle", "wamv", "--domain", "agv"], "not a agv vehicle"),
    (["--resume"], "--resume needs --out"),
    (["--preset", "fast", "--out", "/nonexistent/run", "--resume"], "does not exist"),
    (["--set", 'scenarios=["builtin:no_such_mission"]'], "unknown built-in scenario 'no_such_mission'"),
    (["--set", f"scenarios={json.dumps([os.path.join(DATA, 'malformed_sensors.json')])}"],
     "sensors.waves.period_s: must be > 0"),
    (["--total-steps", "10"], "total_steps 10 is not a whole number of chunks"),
    (["--gamma", "2"], "gamma must be in [0.0, 1.0], got 2"),
    (["--dynamics-spread", "0.7"], "dynamics_spread must be in [0.0, 0.5], got 0.7"),
    (["--hidden", "[0]"], "hidden must be a non-empty tuple of positive layer widths"),
])
def test_train_cli_refuses_bad_input(argv, message, capsys):
    assert train.main(argv + ["--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_tensorboard_without_its_extra_is_refused_before_anything_is_written(tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboardX" else real(name, *a))
    out = tmp_path / "run"
    assert train.main(["--tensorboard", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--tensorboard needs tensorboardX: pip install 'jaxnav[tensorboard]'" in err and not out.exists()


def test_help_lists_every_field_with_its_default_without_importing_jax():
    code = BLOCK + ("import sys\nfrom jaxnav import train\n"
                    "try:\n    train.main(['--help'])\nexcept SystemExit as e:\n    sys.exit(e.code)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=ROOT, COLUMNS="200"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name, (default, _) in field_help().items():
        assert "--" + name.replace("_", "-") in proc.stdout, name
    assert "(default: 512)" in proc.stdout and "(default: 0.99)" in proc.stdout


def test_a_bad_device_count_is_refused_before_any_file_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    assert train.main(TINY_ARGS + ["--devices", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "devices=3 but only 1 devices are present" in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_resume_alone_continues_with_the_saved_config(tmp_path, capsys):
    from jaxnav import loop

    out = str(tmp_path / "run")
    config = train.config_from_args(train.build_parser().parse_args(TINY_ARGS + ["--out", out]))
    assert loop.run(config, out, progress=False, finish=False, stop_after_chunks=1)["stopped_at"] == 40  # a kill
    assert train.main(["--out", out, "--resume", "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["env_steps"] == 80
    # A flag that disagrees with the saved config is refused, naming the field.
    assert train.main(["--out", out, "--resume", "--num-envs", "16", "--no-progress"]) == 2
    assert "different config (num_envs)" in capsys.readouterr().err
