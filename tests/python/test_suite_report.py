"""The suite report tells a ratio to passive that is not defined (passive's value is zero, as
its roll on a bump that meets both tracks) from a run that failed (issue 19, item 7)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pandas as pd
import pytest
from cfabc_study import suite_metrics as sm
from cfabc_study import suite_report as R

CONTROLLERS = ("passive", "cbc", "other")


def row(scenario: str, controller: str, status: str = "ok", **metrics: float) -> dict:
    values = {k: 1.0 for k in sm.METRICS}
    values.update(metrics)
    return {"scenario": scenario, "controller": controller, "label": controller.upper(), "status": status,
            **values}


@pytest.fixture(scope="module")
def per_scenario() -> pd.DataFrame:
    rows = [row("paper", c, we_roll=0.5 if c == "passive" else 0.25) for c in CONTROLLERS]
    # the symmetric bump: passive does not roll; the controllers' roll is as small, or not
    rows += [row("bump-both", "passive", we_roll=0.0, mean_roll=0.0),
             row("bump-both", "cbc", we_roll=0.0, mean_roll=0.0),
             row("bump-both", "other", we_roll=0.01, mean_roll=5e-5)]
    # a controller that fails, and a scenario whose passive run fails
    rows += [row("pothole", "passive"), row("pothole", "cbc"), row("pothole", "other", status="error")]
    rows += [row("load-step", "passive", status="error"), row("load-step", "cbc"), row("load-step", "other")]
    rows += [row("ssp-only", c, status=R.NOT_APPLICABLE) for c in CONTROLLERS]
    results = pd.DataFrame(rows)
    failed = results["status"] != "ok"
    results.loc[failed, list(sm.METRICS)] = math.nan
    return R.scenario_metrics(results)


def test_each_missing_ratio_says_why(per_scenario):
    missing = R.missing_ratios(per_scenario, ["ssp-only"])
    assert missing.loc[("paper", "cbc")].eq("").all()
    for c in CONTROLLERS:  # passive's roll is zero there: no controller's roll ratio is defined
        assert missing.loc[("bump-both", c), "we_roll"] == R.NOT_DEFINED
        assert missing.loc[("bump-both", c), "mean_roll"] == R.NOT_DEFINED  # below the 0.1 mrad floor
        assert missing.loc[("bump-both", c), "wk_az"] == ""
        assert missing.loc[("ssp-only", c)].eq(R.NOT_APPLICABLE).all()
        assert missing.loc[("load-step", c)].eq(R.FAILED).all()  # passive failed: nothing to divide by
    assert missing.loc[("pothole", "other")].eq(R.FAILED).all()
    assert missing.loc[("pothole", "cbc")].eq("").all()
    # and never for a metric that is not normalised (the forces)
    assert "peak_force" not in missing.columns
    # consistent with the scores: a reason exactly where there is no ratio
    scores = R.scores(per_scenario).set_index(["scenario", "controller"])
    for key in missing.columns:
        for index, why in missing[key].items():
            assert (why == "") == math.isfinite(scores.loc[index, key]), (index, key)


def test_the_tables_say_not_defined_or_passive_failed(per_scenario):
    assert R.table_cell("we_roll", 0.01, math.nan, R.NOT_DEFINED) == "0.0100 (ratio not defined)"
    assert R.table_cell("we_roll", 0.01, math.nan, R.FAILED) == "0.0100 (passive failed)"
    assert R.table_cell("we_roll", 0.01, 0.5, "") == "0.0100 (0.50)"
    assert R.table_cell("peak_force", 12e3, math.nan, "") == "12.0"


def test_the_heat_map_marks_not_defined_apart_from_failed(per_scenario, tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(R, "_save", lambda fig, path: figures.append(fig) or path)
    scenarios = [SimpleNamespace(name=n) for n in ("paper", "bump-both", "pothole", "load-step", "ssp-only")]
    missing = R.missing_ratios(per_scenario, ["ssp-only"])
    R.fig_heatmap(R.scores(per_scenario), missing, scenarios, list(CONTROLLERS),
                  {c: c.upper() for c in CONTROLLERS}, tmp_path / "heatmap.png")
    (fig,) = figures
    axes = dict(zip(sm.HEADLINE, fig.axes))
    columns = len(scenarios)

    def cells(key):  # rows cbc, other; columns the scenarios
        texts = [t.get_text() for t in axes[key].texts]
        return [texts[i * columns:(i + 1) * columns] for i in range(2)]

    assert cells("we_roll") == [["0.50", "n.d.", "1.00", "x", "n/a"], ["0.50", "n.d.", "x", "x", "n/a"]]
    assert cells("wk_az") == [["1.00", "1.00", "1.00", "x", "n/a"], ["1.00", "1.00", "x", "x", "n/a"]]
    assert "n.d.: not defined" in axes["we_roll"].get_title(loc="left")
