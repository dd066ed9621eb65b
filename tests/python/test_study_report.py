"""Table rendering and the study's bookkeeping, without FMUs."""

from cfabc_study import report
from cfabc_study.study import Scenario, equal_gains, strategies, summary


def test_markdown_cells_escape_pipes_and_keep_columns():
    md = report.render_markdown(["a", "max |x|"], [["1", "|2|"]])
    lines = md.splitlines()
    assert len(lines) == 3
    for line in lines:
        assert line.replace("\\|", "").count("|") == 3


def test_text_table_aligns_columns():
    text = report.render_text(["strategy", "value"], [["passive", "1.0"], ["CFABC", "12.25"]])
    widths = {len(line) for line in text.splitlines()}
    assert len(widths) == 1


def test_strategies_and_modes():
    s = strategies(equal_gains(None))
    assert [k for k in s] == ["passive", "cbc", "cbc-high", "cfabc", "cfabc-leso"]
    assert [v.mode for v in s.values()] == [0, 1, 1, 2, 3]
    params = s["cbc-high"].controller_params()
    assert params["mode"] == 1
    assert all(params[f"{c}.cbcK1"] == 6 and params[f"{c}.cbcKb1"] == 12 for c in ("heave", "pitch", "roll"))
    assert s["cbc"].controller_params()["heave.cbcKb1"] == 6


def test_scenario_is_the_papers():
    sc = Scenario()
    p = sc.plant_params(seed=3)
    assert p["load.ratio"] == 0.4 and p["road.Gq"] == 2560e-6 and p["road.seed"] == 3
    assert abs(p["road.speed"] - 20 / 3.6) < 1e-12
    assert sc.duration == 20.0 and sc.step == 1e-3 and sc.window == 5.0
    assert Scenario(duration=4.0).window == 2.0
    assert sc.controller_params()["reference.mode"] == 1


def test_summary_mean_and_spread():
    assert summary([1.0]) == (1.0, 0.0)
    mean, std = summary([1.0, 2.0, 3.0])
    assert mean == 2.0 and abs(std - 1.0) < 1e-12
