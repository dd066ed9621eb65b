"""The sweep command: designs, a 4-scenario sweep on a 2-worker LocalCluster, CLI errors.

The sweep itself needs dist/*.fmu (``cargo run --release -p packaging``) and the
native runner; if target/release/cosim-run is missing the sweep builds it with
cargo, which the first run of this module may take a minute for.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import pandas as pd
import pytest
from cfabc_study import sweep
from conftest import REPO

DIST = REPO / "dist"
FMUS = [DIST / "HeavyVehicle7Dof.fmu", DIST / "CfabcController.fmu"]
needs_fmus = pytest.mark.skipif(not all(p.is_file() for p in FMUS), reason="dist/*.fmu not built")
RUNNER = REPO / "target" / "release" / "cosim-run"
needs_runner_or_cargo = pytest.mark.skipif(
    not RUNNER.is_file() and not (REPO / "runner" / "Cargo.toml").is_file(), reason="no runner and no runner crate")


def run_sweep(*args, timeout=900):
    env = dict(os.environ, PYTHONPATH=str(REPO / "study"))
    return subprocess.run([sys.executable, "-m", "cfabc_study.sweep", *args], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=timeout)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for frag in fragments:
        assert frag in lines[0], lines[0]


# --------------------------------------------------------------------------- designs

def test_grid_is_the_full_factorial_with_modes_innermost():
    f = sweep.Factors(load_ratios=(0.0, 0.4), road_classes=("C", "paper"), speeds=(20.0,), seeds=(1, 2),
                      modes=(0, 2))
    s = sweep.grid_design(f)
    assert len(s) == 2 * 2 * 1 * 2 * 2
    assert [x.index for x in s] == list(range(len(s)))
    assert (s[0].mode, s[1].mode) == (0, 2) and s[0].load_ratio == s[1].load_ratio
    assert {x.gq for x in s} == {256e-6, 2560e-6}


def test_montecarlo_is_paired_reproducible_and_in_range():
    f = sweep.Factors(load_ratios=(0.0, 0.6), road_classes=("A", "F"), speeds=(10.0, 60.0), modes=(1, 2, 3))
    a = sweep.montecarlo_design(f, 5, design_seed=7)
    assert a == sweep.montecarlo_design(f, 5, design_seed=7)
    assert a != sweep.montecarlo_design(f, 5, design_seed=8)
    assert len(a) == 15
    for k in range(5):  # every mode sees the same operating point
        point = {(x.load_ratio, x.road_class, x.speed_kmh, x.seed) for x in a[3 * k: 3 * k + 3]}
        assert len(point) == 1
    assert all(0.0 <= x.load_ratio <= 0.6 and 10.0 <= x.speed_kmh <= 60.0 and 1 <= x.seed < 2**31 for x in a)


def test_start_values_are_in_si_units():
    s = sweep.Scenario(0, 3, 0.25, "E", 36.0, 9, (("heave.k1", 4.0),))
    values = dict(s.start_values())
    assert float(values["road.speed"]) == pytest.approx(10.0)
    assert float(values["road.Gq"]) == 4096e-6
    assert values["mode"] == "3" and values["road.seed"] == "9" and float(values["heave.k1"]) == 4.0


def test_list_options_take_commas_and_spaces():
    args = sweep.build_parser().parse_args(["--load-ratios", "0", "0.2,0.4", "--modes", "0", "cfabc", "--seeds", "3-4"])
    assert args.load_ratios == (0.0, 0.2, 0.4)
    assert args.modes == (0, 2)
    assert args.seeds == (3, 4)


def test_option_parsers():
    assert sweep._seeds("1,3-5") == (1, 3, 4, 5)
    assert sweep._modes("passive,2,CFABC-LESO") == (0, 2, 3)
    assert sweep._road_classes("a,Paper,F") == ("A", "paper", "F")
    assert sweep._gain_set("heave.cbcK1=6,heave.cbcKb1=12") == (("heave.cbcK1", 6.0), ("heave.cbcKb1", 12.0))


def test_runner_lookup_without_runner_or_crate(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "repo_root", lambda: tmp_path)
    with pytest.raises(sweep.SweepError, match="native runner not found"):
        sweep.find_runner(None, build=False)
    with pytest.raises(sweep.SweepError, match="runner crate is missing"):
        sweep.find_runner(None, build=True)
    fake = tmp_path / "cosim-run"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    assert sweep.find_runner(fake, build=False) == fake


# --------------------------------------------------------------------------- a sweep

@pytest.fixture(scope="module")
def four(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    proc = run_sweep("--design", "grid", "--load-ratios", "0,0.4", "--road-classes", "paper", "--speeds", "20",
                     "--seeds", "1", "--modes", "passive,cfabc", "--duration", "2", "--workers", "2",
                     "--out", str(out), "--dist", str(DIST))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out, proc


@needs_fmus
@needs_runner_or_cargo
def test_four_scenarios_on_two_workers(four):
    out, proc = four
    assert "2 workers" in proc.stdout
    table = pd.read_parquet(out / "sweep.parquet")
    assert len(table) == 4
    assert (table["error"] == "").all()
    for column in sweep.METRICS:
        assert table[column].map(math.isfinite).all(), column
    assert sorted(table["mode"]) == [0, 0, 2, 2]
    assert sorted(set(table["load_ratio"])) == [0.0, 0.4]
    # the overload moves the body: the load ratio reached the plant
    passive = table[table["mode"] == 0].set_index("load_ratio")
    assert passive.loc[0.4, "heave_error"] < passive.loc[0.0, "heave_error"] - 5e-3
    # passive means no actuator force, CFABC pushes
    assert (table.loc[table["mode"] == 0, "peak_force"] == 0).all()
    assert (table.loc[table["mode"] == 2, "peak_force"] > 0).all()


@needs_fmus
@needs_runner_or_cargo
def test_files_are_written(four):
    out, _ = four
    for name in ("sweep.parquet", "sweep.csv", "sweep.json", "load_ratio.png", "heatmap.png"):
        assert (out / name).stat().st_size > 0, name
    csv = pd.read_csv(out / "sweep.csv", keep_default_na=False)
    assert len(csv) == 4
    assert (out / "load_ratio.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@needs_fmus
@needs_runner_or_cargo
def test_a_failing_run_is_a_row_and_a_non_zero_exit(tmp_path):
    # a negative internal step is rejected when the controller initializes
    proc = run_sweep("--load-ratios", "0.4", "--road-classes", "E", "--speeds", "20", "--modes", "cfabc",
                     "--set", "controller.step=-1", "--duration", "0.1", "--workers", "1", "--no-progress",
                     "--out", str(tmp_path))
    assert_one_line_error(proc, "1 of 1 runs failed")
    table = pd.read_csv(tmp_path / "sweep.csv", keep_default_na=False)
    assert len(table) == 1 and table.loc[0, "error"] != ""


@needs_fmus
@needs_runner_or_cargo
def test_existing_scheduler(tmp_path, four):  # after `four`: the runner is built by then
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        proc = run_sweep("--scheduler", cluster.scheduler_address, "--load-ratios", "0.2", "--road-classes", "B",
                         "--speeds", "30", "--modes", "cbc,cfabc-leso", "--duration", "0.5", "--no-progress",
                         "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert cluster.scheduler_address in proc.stdout
    table = pd.read_parquet(tmp_path / "sweep.parquet")
    assert sorted(table["mode_name"]) == ["cbc", "cfabc-leso"] and (table["error"] == "").all()


# --------------------------------------------------------------------------- CLI errors

def test_missing_fmus(tmp_path):
    proc = run_sweep("--dist", str(tmp_path), "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "FMU not found", "HeavyVehicle7Dof.fmu")
    assert not (tmp_path / "out").exists()


def test_not_an_fmu(tmp_path):
    for name in ("HeavyVehicle7Dof.fmu", "CfabcController.fmu"):
        (tmp_path / name).write_bytes(b"not a zip archive")
    proc = run_sweep("--dist", str(tmp_path))
    assert_one_line_error(proc, "cannot read", "HeavyVehicle7Dof.fmu")


@needs_fmus
def test_missing_runner(tmp_path):
    proc = run_sweep("--runner", str(tmp_path / "cosim-run"), "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "native runner not found")


@needs_fmus
@pytest.mark.parametrize("args, fragment", [
    (("--set", "load.ratio=0.3"), "set by the design"),
    (("--set", "no.such.variable=1"), "no such variable"),
    (("--gains", "heave.kOops=1"), "no such variable"),
    (("--set", "engine:mode=1"), "prefix"),
    (("--samples", "4"), "montecarlo only"),
    (("--scheduler", "tcp://127.0.0.1:1", "--workers", "2"), "not with --scheduler"),
    (("--duration", "1.0005"), "not a multiple"),
])
def test_inconsistent_options(args, fragment, tmp_path):
    proc = run_sweep(*args, "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, fragment)
    assert proc.returncode == 1


@pytest.mark.parametrize("args, fragment", [
    (("--design", "latin"), "--design"),
    (("--load-ratios", "0,x"), "invalid load ratios"),
    (("--load-ratios", "-0.1"), "invalid load ratios"),
    (("--road-classes", "C,Z"), "unknown road class 'Z'"),
    (("--speeds", "0"), "invalid speeds"),
    (("--seeds", "one"), "invalid seeds"),
    (("--modes", "skyhook"), "unknown mode 'skyhook'"),
    (("--gains", "heave.k1"), "NAME=VALUE"),
    (("--gains", "heave.k1=fast"), "not a number"),
    (("--set", "mode"), "NAME=VALUE"),
    (("--workers", "0"), "at least 1"),
    (("--samples", "-2"), "at least 1"),
    (("--duration", "-3"), "must be positive"),
    (("--frobnicate",), "--frobnicate"),
])
def test_bad_options(args, fragment):
    proc = run_sweep(*args)
    assert_one_line_error(proc, fragment)
    assert proc.returncode == 2
