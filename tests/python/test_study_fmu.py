"""A short version of the paper's study through fmpy and the packaged FMUs.

Skipped until ``cargo run --release -p packaging`` has written dist/*.fmu.
"""

import csv
import os
import subprocess
import sys

import pytest

from conftest import REPO

DIST = REPO / "dist"
FMUS = [DIST / "HeavyVehicle7Dof.fmu", DIST / "CfabcController.fmu"]
pytestmark = pytest.mark.skipif(not all(p.is_file() for p in FMUS), reason="dist/*.fmu not built")

ACTIVE = ("cbc", "cbc-high", "cfabc", "cfabc-leso")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    env = dict(os.environ, PYTHONPATH=str(REPO / "study"))
    proc = subprocess.run([sys.executable, "-m", "cfabc_study", "paper", "--quick", "--out", str(out),
                           "--dist", str(DIST)], capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with (out / "runs.csv").open() as f:
        runs = {row["strategy"]: row for row in csv.DictReader(f)}
    return out, proc.stdout, runs


def value(runs, strategy, metric):
    return float(runs[strategy][metric])


def test_progress_line_per_run_and_table(quick):
    out, stdout, runs = quick
    assert stdout.count(" seed ") >= len(runs)
    assert "RMS body accelerations" in stdout
    for name in ("table.csv", "table.md", "table.txt", "runs.csv", "comparison.csv", "results.md"):
        assert (out / name).stat().st_size > 0, name


@pytest.mark.parametrize("strategy", ACTIVE)
def test_every_active_strategy_beats_passive_on_vertical_rms(quick, strategy):
    _, _, runs = quick
    assert value(runs, strategy, "rms_heave_acc") < value(runs, "passive", "rms_heave_acc")


def test_cfabc_holds_ride_height_better_than_equal_gain_cbc(quick):
    _, _, runs = quick
    assert abs(value(runs, "cfabc", "ride_height_error")) < abs(value(runs, "cbc", "ride_height_error"))


def test_network_estimate_is_smoother_than_leso(quick):
    _, _, runs = quick
    assert value(runs, "cfabc", "heave_network_incr_std") < value(runs, "cfabc", "heave_leso_incr_std")


def test_runs_are_finite(quick):
    _, _, runs = quick
    for strategy, row in runs.items():
        assert float(row["finite"]) == 1.0, strategy


def test_every_figure_is_written(quick):
    from cfabc_study.figures import FIGURES

    out, _, _ = quick
    for name in FIGURES.values():
        path = out / "figures" / name
        assert path.is_file() and path.stat().st_size > 1000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
