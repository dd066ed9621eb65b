"""Command-line errors: one clear line on stderr and a non-zero exit."""

import os
import subprocess
import sys

import pytest

from conftest import REPO


def run_cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(REPO / "study"))
    return subprocess.run([sys.executable, "-m", "cfabc_study", *args], capture_output=True, text=True,
                          env=env, cwd=cwd or REPO, timeout=120)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for frag in fragments:
        assert frag in lines[0], lines[0]


def test_missing_fmu_folder(tmp_path):
    proc = run_cli("paper", "--quick", "--dist", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "FMU not found", "HeavyVehicle7Dof.fmu")
    assert not (tmp_path / "out").exists()


def test_missing_controller_fmu(tmp_path):
    (tmp_path / "HeavyVehicle7Dof.fmu").write_bytes(b"not really an FMU")
    proc = run_cli("paper", "--quick", "--dist", str(tmp_path), "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "FMU not found", "CfabcController.fmu")


def test_broken_fmu_is_one_line(tmp_path):
    for name in ("HeavyVehicle7Dof.fmu", "CfabcController.fmu"):
        (tmp_path / name).write_bytes(b"not a zip archive")
    proc = run_cli("run", "--dist", str(tmp_path), "--duration", "0.01")
    assert_one_line_error(proc, "HeavyVehicle7Dof.fmu")


def test_unknown_strategy_in_paper(tmp_path):
    proc = run_cli("paper", "--strategies", "cfabc,skyhook", "--out", str(tmp_path))
    assert_one_line_error(proc, "unknown strategy 'skyhook'")


def test_unknown_strategy_in_run():
    proc = run_cli("run", "--strategy", "lqr")
    assert_one_line_error(proc, "lqr")


@pytest.mark.parametrize("args, fragment", [
    (("paper", "--frobnicate"), "--frobnicate"),
    (("paper", "--seeds", "many"), "invalid seeds"),
    (("paper", "--duration", "-3"), "must be positive"),
    (("paper", "--sweep", "1,x"), "gain scales"),
    (("paper", "--jobs", "0"), "at least 1"),
    (("teleport",), "teleport"),
    ((), "required"),
])
def test_bad_options(args, fragment):
    proc = run_cli(*args)
    assert_one_line_error(proc, fragment)
    assert proc.returncode == 2


def test_strategies_listing():
    proc = run_cli("strategies")
    assert proc.returncode == 0, proc.stderr
    for key in ("passive", "cbc", "cbc-high", "cfabc", "cfabc-leso"):
        assert key in proc.stdout
