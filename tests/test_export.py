"""``python -m jaxnav.export``: a bad run folder, step or seed exits 2 with one line
naming the problem (the round trip from a real run: ``test_train``)."""

import pytest

from jaxnav import export, runs
from jaxnav.config import preset


@pytest.mark.parametrize("make, argv, message", [
    (None, ["--run", "{tmp}/missing"], "not a run folder (no config.json)"),
    ("config", ["--run", "{tmp}/run"], "no checkpoints folder"),
    ("garbage", ["--run", "{tmp}/run"], "unreadable config"),
])
def test_export_refuses_what_it_cannot_use(tmp_path, capsys, make, argv, message):
    run = tmp_path / "run"
    if make == "config":
        runs.write_config(preset("fast"), str(run))
    elif make == "garbage":
        run.mkdir()
        (run / "config.json").write_text("{not json")
    assert export.main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "Traceback" not in err and len(err.splitlines()) == 1, err
