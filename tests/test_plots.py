"""Figures: the training curves (four panels, a band over seeds) and the comparison of runs
are written as PNGs from metrics.jsonl lines, and ``python -m jaxnav.plots`` refuses a
folder that is not a run."""

import json

import pytest

pytest.importorskip("matplotlib")

from jaxnav import plots  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def _lines(n=5, seeds=2):
    out = []
    for i in range(n):
        per_seed = {"success_rate": [0.1 * i, 0.12 * i], "collision_rate": [0.5 - 0.1 * i, 0.4 - 0.05 * i],
                    "mean_return": [i, i + 1], "mean_max_q": [i, 2 * i]}
        per_seed = {k: v[:seeds] for k, v in per_seed.items()}
        line = {"env_steps": 100 * (i + 1), "mean_max_q": 1.5 * i, "mean_return": i + 0.5,
                "success_rate": 0.11 * i, "collision_rate": 0.45 - 0.07 * i, "per_seed": per_seed}
        if i % 2:
            line.update(validation_success=0.2 * i, validation_mean_xte_m=1.0 / i)
        out.append(line)
    return out


def test_curves_and_comparisons_are_written(tmp_path):
    path = plots.plot_training_curves(_lines(), str(tmp_path / "curves.png"))
    assert open(path, "rb").read(8) == PNG
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "metrics.jsonl").write_text("\n".join(json.dumps(x) for x in _lines(seeds=1)) + "\n")
    assert plots.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "cmp.png")]) == 0
    assert open(tmp_path / "cmp.png", "rb").read(8) == PNG
    assert plots.main([str(tmp_path / "a")]) == 0
    assert open(tmp_path / "a" / "training_curves.png", "rb").read(8) == PNG


def test_plots_cli_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert plots.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no metrics.jsonl" in err and len(err.splitlines()) == 1


def test_the_wave_scan_figure_and_its_cli(tmp_path):
    from jaxnav.plots import main

    out = tmp_path / "scan.png"
    assert main(["--wave-scan", str(out)]) == 0 and out.stat().st_size > 10_000
    assert main(["--wave-scan", str(out), "--vehicle", "agv"]) == 2
