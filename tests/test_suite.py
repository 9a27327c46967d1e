"""The robustness suite's conditions: each domain's rows, the policy's domain first,
selection by name (unknown names refused), and the Markdown table of a result."""

import pytest

from jaxnav import suite


def test_conditions_per_domain_and_the_policy_domain_first():
    agv, asv = suite.conditions("agv"), suite.conditions("asv")
    assert len(agv) == 14 and len(asv) == 24
    assert {"static", "drifting", "crossing", "head_on", "overtaking", "dynamics"} <= {c.name for c in agv}
    assert "wind_current" in {c.name for c in asv} and "wind_current" not in {c.name for c in agv}
    rows = suite.select("asv")
    assert [c.domain for c in rows] == ["asv"] * 24 + ["agv"] * 14
    picked = suite.select("agv", ["agv:crossing", "wind_current"])
    assert [(c.domain, c.name) for c in picked] == [("agv", "crossing"), ("asv", "wind_current")]
    sea = {c.name: c.scenario for c in asv if c.name.startswith("sea_")}
    assert all(s.sensors.sea_state for s in sea.values()) and not sea["sea_bream_lake_no_rejection"].sensors.water_rejection
    assert {o.height_m for o in sea["sea_bream_lake"].obstacles} == {suite.BREAM_BUOY_HEIGHT_M}
    with pytest.raises(ValueError, match="unknown suite condition 'gale'"):
        suite.select("agv", ["gale"])


def test_the_markdown_table_has_a_row_per_result():
    row = {"domain": "agv", "condition": "static", "vehicle": "agv", "cross_domain": False,
           "description": "d", "episodes": 10, "success": 0.9, "success_ci95": [0.6, 0.98],
           "collision_rate": 0.1, "collision_ci95": [0.02, 0.4], "timeout_rate": 0.0, "mean_xte_m": 0.3,
           "wall_s": 1.0, "collisions": 1}
    table = suite.markdown([row, dict(row, condition="drifting")])
    lines = [line for line in table.splitlines() if line.startswith("|")]
    assert len(lines) == 4 and "static" in lines[2] and "drifting" in lines[3]
