"""``python -m jaxnav.evaluate``: results with intervals, per-episode files, the suite, and
every malformed input refused with one clear line and exit code 2."""

import json
import os

import pytest

from jaxnav import evaluate, suite
from jaxnav.policy_file import load_policy, save_policy
from tests.policies import random_policy, random_weights, write_policy

DATA = os.path.join(os.path.dirname(__file__), "data")
POLICY = os.path.join(DATA, "agv_policy_s0.npz")
KEYS = {"success", "collisions", "waypoints_reached", "mission_completed", "mean_xte_m", "mean_xte_active_m",
        "max_xte_m", "sim_time_s", "distance_m", "active_fraction", "episodes", "success_ci95",
        "collision_ci95", "collision_rate", "timeout_rate"}


def _policy(tmp_path, num_beams):
    return random_policy(tmp_path, num_beams)


def _refused(argv, capsys):
    assert evaluate.main(argv) == 2, argv
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def test_evaluate_cli_reports_with_intervals_and_per_episode_lines(tmp_path, capsys):
    out, per_episode = tmp_path / "e.json", tmp_path / "episodes.jsonl"
    assert evaluate.main(["--policy", POLICY, "--scenario", "builtin:agv_square_clear", "--episodes", "4",
                          "--seed", "5", "--json", str(out), "--per-episode", str(per_episode)]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[0])
    assert KEYS <= set(row) and row["scenario"] == "agv_square_clear" and row["episodes"] == 4
    assert row["success_ci95"][0] <= row["success"] <= row["success_ci95"][1] and not row["nominal"]
    assert json.loads(out.read_text()) == [row]
    lines = [json.loads(line) for line in per_episode.read_text().splitlines()]
    assert [r["episode"] for r in lines] == [0, 1, 2, 3] and all(r["seed"] == 5 for r in lines)
    assert {"outcome", "mean_xte_m", "time_s"} <= set(lines[0])


def test_a_policy_is_evaluated_with_its_own_beam_count(tmp_path, capsys):
    """A 16-sector policy (``--num-beams 16`` in training) runs on the simulator's 16
    beams, as its policy file says, and a file whose layout does not add up is refused."""
    from jaxnav import policy_file

    assert evaluate.main(["--policy", _policy(tmp_path, 16), "--scenario", "builtin:agv_square_clear",
                          "--episodes", "2"]) == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[0])
    assert row["episodes"] == 2 and row["success"] == 1.0  # the clear square: the path follower alone
    weights, manifest = policy_file.load_policy(_policy(tmp_path, 12))
    manifest = dict(manifest, observation=dict(manifest["observation"], num_beams=16))  # 12 beams' weights
    policy_file.save_policy(str(tmp_path / "odd.npz"), weights, manifest)
    assert "does not give" in _refused(["--policy", str(tmp_path / "odd.npz")], capsys)


MALFORMED = [
    ({"sensors": {"waves": {"pitch_amplitude_deg": 4, "roll_amplitude_deg": 2, "period_s": -3}}},
     "sensors.waves.period_s: must be > 0"),
    ({"sensors": {"lidar_dropout": 2}}, "sensors.lidar_dropout: must be in [0, 1]"),
    ({"sensors": {"gps_noise_std_m": -1.0}}, "sensors.gps_noise_std_m: must be >= 0"),
    ({"sensors": {"lidar_noise_std_m": -1}}, "sensors.lidar_noise_std_m: must be >= 0"),
    ({"disturbances": {"start_jitter_m": "far"}}, "disturbances.start_jitter_m: expected a number"),
    ({"disturbances": {"gust": 1}}, "disturbances: unknown key 'gust'"),
    ({"obstacles": [{"type": "box", "center": [1, 1], "size": [1, 1], "height_m": 0}]},
     "obstacles[0].height_m: must be > 0"),
]


@pytest.mark.parametrize("block, message", MALFORMED)
def test_malformed_blocks_are_refused_with_one_line_and_exit_2(tmp_path, capsys, block, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"name": "bad", "waypoints": [[0, 0], [5, 0]], **block}))
    assert message in _refused(["--policy", "none", "--scenario", str(path)], capsys)


def test_the_policy_runs_at_the_agent_period_it_was_trained_with(tmp_path, capsys, monkeypatch):
    slow = write_policy(tmp_path / "slow.npz", random_weights(), agent_period_steps=10)
    asked = []

    def capture(vehicle, episodes, **kwargs):
        asked.append(kwargs.get("agent_period_steps", 5))
        raise evaluate.EvalError("captured")

    monkeypatch.setattr(evaluate, "shared_evaluator", capture)
    monkeypatch.setattr(suite, "shared_evaluator", capture)
    _refused(["--policy", slow, "--scenario", "builtin:agv_square_clear"], capsys)
    _refused(["--policy", slow, "--suite", "robustness", "--conditions", "agv:static"], capsys)
    _refused(["--policy", POLICY, "--scenario", "builtin:agv_square_clear"], capsys)
    assert asked == [10, 10, 5]
    weights, manifest = load_policy(slow)
    manifest["trained_with"]["agent_period_steps"] = 0
    bad = save_policy(str(tmp_path / "bad.npz"), weights, manifest)
    err = _refused(["--policy", bad, "--scenario", "builtin:agv_square_clear"], capsys)
    assert "agent_period_steps 0" in err and "bad.npz" in err


def test_bad_command_lines_are_refused(tmp_path, capsys):
    bad_scenario = tmp_path / "bad.json"
    bad_scenario.write_text('{"name": "x", "domain": "agv", "waypoints": [[0, 0]]}')
    for argv, message in [(["--policy", str(tmp_path / "nope.npz")], "no such policy file"),
                          (["--policy", "none", "--scenario", str(bad_scenario)], "waypoints"),
                          (["--policy", "none", "--vehicle", "tank"], "unknown vehicle"),
                          (["--policy", "none", "--episodes", "0"], "--episodes must be at least 1"),
                          (["--policy", "none", "--fix-time-constant", "-1"],
                           "--fix-time-constant must be a finite number >= 0"),
                          (["--policy", POLICY, "--suite", "robustness", "--nominal"], "drop --nominal"),
                          (["--policy", "none", "--suite", "robustness"], "needs a policy file"),
                          (["--policy", POLICY, "--suite", "robustness", "--conditions", "calm_seas"],
                           "unknown suite condition 'calm_seas'"),
                          (["--policy", POLICY, "--markdown", "t.md"], "goes with --suite only"),
                          (["--policy", "none", "--check"], "--check checks an agent's choices"),
                          (["--policy", POLICY, "--check-margin", "0.3"], "--check-margin goes with --check"),
                          (["--policy", POLICY, "--check", "--check-margin", "-1"],
                           "--check-margin must be a finite number >= 0"),
                          (["--policy", POLICY, "--check-memory", "4"], "--check-memory goes with --check"),
                          (["--policy", POLICY, "--check", "--check-memory", "-2"], "--check-memory must be >= 0"),
                          (["--policy", POLICY, "--check-world", "truth"], "--check-world goes with --check"),
                          (["--policy", POLICY, "--check-wind", "truth"], "--check-wind goes with --check"),
                          (["--policy", POLICY, "--check", "--check-wind", "truth", "--check-wind-noise", "0.5"],
                           "--check-wind-noise goes with --check-wind station"),
                          (["--policy", POLICY, "--check", "--check-wind", "station",
                            "--check-wind-direction-error", "nan"],
                           "--check-wind-direction-error must be a finite number >= 0"),
                          (["--policy", POLICY, "--check-open-only"], "--check-open-only goes with --check")]:
        assert message in _refused(argv, capsys), argv


def test_check_flags_reach_the_check_config():
    """``--check-wind truth`` (and the other ``--check-*`` flags) land in the
    ``CheckConfig`` the evaluation runs; those not given keep its defaults."""
    from jaxnav.evaluator import CheckConfig

    args = evaluate._parser().parse_args(["--policy", POLICY, "--check", "--check-wind", "truth",
                                          "--check-velocity", "sway"])
    assert evaluate._check_config(args) == CheckConfig(wind="truth", velocity="sway")
    assert evaluate._check_config(evaluate._parser().parse_args(["--policy", POLICY, "--check"])) == CheckConfig()
    args = evaluate._parser().parse_args(["--policy", POLICY, "--check", "--check-wind", "station",
                                          "--check-wind-speed-error", "0.2", "--check-wind-noise", "0"])
    assert evaluate._check_config(args) == CheckConfig(wind="station", wind_speed_error=0.2, wind_reading_noise=0.0)


def test_suite_conditions_cover_both_domains():
    for domain in ("agv", "asv"):
        names = [c.name for c in suite.conditions(domain)]
        for name in ("static", "lidar_noise_dropout", "dense_clutter", "small_obstacles", "drifting", "crossing",
                     "head_on", "overtaking"):
            assert name in names, (domain, name)
        assert any(name.endswith("_x3") for name in names)
        assert set(n for n in names if not n.endswith("_x3")) >= set(evaluate.builtin_names(domain))
    assert "wind_current" in [c.name for c in suite.conditions("asv")]
    order = suite.select("asv")
    assert order[0].domain == "asv" and order[-1].domain == "agv"


def test_suite_cli_writes_table_json_and_figure(tmp_path, capsys):
    out = {k: str(tmp_path / f"suite.{k}") for k in ("json", "md", "png")}
    assert evaluate.main(["--policy", POLICY, "--suite", "robustness", "--episodes", "4",
                          "--conditions", "agv:crossing,agv_square_x3", "--json", out["json"],
                          "--markdown", out["md"], "--plot", out["png"]]) == 0
    table = capsys.readouterr().out
    assert "| agv | crossing | agv | 4 |" in table and "agv_square_x3" in table
    data = json.load(open(out["json"]))
    assert [r["condition"] for r in data["rows"]] == ["crossing", "agv_square_x3"] and data["episodes"] == 4
    assert all(KEYS <= set(r) for r in data["rows"])
    assert open(out["md"]).read().strip() == table.strip()
    assert os.path.getsize(out["png"]) > 10_000
