"""PythonFMUs that import packages beyond the standard library, inside ``cosim-run`` (issue 16).

(a) A PythonFMU *plant* that imports numpy (numpy_plant/numpy_plant.py), coupled with
    CfabcController by ``cosim-run``: its CSV is the exact zero-order-hold discretization
    of its linear model, driven by the controller's recorded forces, and the runner exits 0.
    It used to write the CSV and then abort at exit (SIGABRT, "free(): corrupted unsorted
    chunks"): PythonFMU 0.7's binary, never unloaded, assigns to its destroyed global
    ``std::shared_ptr<PyState>`` in its ELF destructor at exit, and numpy's libgfortran's
    finalizer is the next free() that notices.
(b) A PythonFMU *controller* that imports numpy (numpy_controller/numpy_controller.py, the
    skyhook law as matrix algebra) runs in the suite with the packages of the Python that
    runs the suite, and matches the standard-library skyhook it restates.
(c) A controller whose import fails at instantiation has the Python error in its row.

The FMUs are built here with ``python -m pythonfmu build``. Needs dist/*.fmu
(``cargo run --release -p packaging``) and the native runner.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cfabc_study import pythonfmu_env
from cfabc_study.sweep import find_runner
from conftest import REPO
from fmu_helpers import build_pythonfmu
from scipy.linalg import expm

HERE = Path(__file__).resolve().parent
DIST = REPO / "dist"
CONTROLLER = DIST / "CfabcController.fmu"
pytestmark = pytest.mark.skipif(not (CONTROLLER.is_file() and (DIST / "HeavyVehicle7Dof.fmu").is_file()),
                                reason="dist/*.fmu not built (cargo run --release -p packaging)")

H = 1e-3
STOP = 0.2
LX = np.array([2.8, 2.8, -2.0, -2.0])
LY = np.array([-1.0, 1.0, -1.0, 1.0])
STATES = ["body.z", "body.pitch", "body.roll", "body.vz", "body.pitchRate", "body.rollRate"]
FORCES = [f"actuator[{i}].force" for i in (1, 2, 3, 4)]
DEFLECTIONS = [f"suspension[{i}].deflection" for i in (1, 2, 3, 4)]
#: the module the broken controller imports: next to its source when it is built, not in its FMU
BUILD_ONLY = "cfabc_build_only_helper"


def build(source: Path, out: Path, model: str) -> Path:
    proc = build_pythonfmu(source, out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out / f"{model}.fmu"


@pytest.fixture(scope="module")
def runner() -> Path:
    return find_runner(None, build=True)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("pythonfmus")
    broken_src = tmp_path_factory.mktemp("broken-src")
    # the numpy controller with one more import, of a module that exists where it is built
    # (pythonfmu build imports the source) and not where it runs: a file the user forgot to pack
    source = (HERE / "numpy_controller" / "numpy_controller.py").read_text()
    (broken_src / "numpy_controller.py").write_text(f"import {BUILD_ONLY}  # noqa: F401\n{source}")
    (broken_src / f"{BUILD_ONLY}.py").write_text("")
    broken_out = out / "broken"
    broken_out.mkdir()
    return {
        "plant": build(HERE / "numpy_plant" / "numpy_plant.py", out, "NumpyPlant"),
        "controller": build(HERE / "numpy_controller" / "numpy_controller.py", out, "NumpyController"),
        "skyhook": build(HERE / "skyhook" / "skyhook.py", out, "Skyhook"),
        "broken": build(broken_src / "numpy_controller.py", broken_out, "NumpyController"),
    }


# --------------------------------------------------------------------------- (a) the numpy plant

@pytest.fixture(scope="module")
def plant_run(fmus, runner, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("plant-run")
    csv = tmp / "run.csv"
    outputs = [f"plant:{n}" for n in STATES + DEFLECTIONS] + [f"controller:{n}" for n in FORCES]
    env = pythonfmu_env.runner_environment(pythonfmu_env.shared_libpython())
    proc = subprocess.run([str(runner), "--plant", str(fmus["plant"]), "--controller", str(CONTROLLER),
                           "--stop-time", repr(STOP), "--step", repr(H), "--csv", str(csv),
                           "--outputs", ",".join(outputs)],
                          capture_output=True, text=True, env=env, cwd=tmp, timeout=120)
    return proc, csv


def test_numpy_plant_csv_is_its_exact_discretization(plant_run):
    proc, csv = plant_run
    assert csv.is_file(), proc.stderr
    data = pd.read_csv(csv, float_precision="round_trip")
    assert len(data) == round(STOP / H) + 1
    assert np.allclose(data["time"], np.arange(len(data)) * H, rtol=0, atol=1e-12)
    # the same model, independently: scipy's expm of the augmented matrix
    mass, iy, ix, k, c, z0 = 24000.0, 1.5e5, 2.4e4, 5.0e5, 3.0e4, 0.05
    j = np.column_stack([np.ones(4), -LX, LY])
    m_inv = np.diag([1 / mass, 1 / iy, 1 / ix])
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-k * m_inv @ j.T @ j, -c * m_inv @ j.T @ j]])
    b = np.vstack([np.zeros((3, 4)), m_inv @ j.T])
    e = expm(np.block([[a, b], [np.zeros((4, 10))]]) * H)
    ad, bd = e[:6, :6], e[:6, 6:]
    forces = data[FORCES].to_numpy()
    # coupled, not just stepped: the controller pushed, and the plant moved off its free response
    assert np.abs(forces).max() > 1e3
    x = np.zeros((len(data), 6))
    x[0, 0] = z0
    for n in range(len(data) - 1):
        # step n: the plant holds the force the controller output at t_n (row n)
        x[n + 1] = ad @ x[n] + bd @ forces[n]
    # to 1e-9 of each state's range (roll stays at 0: the start and the forces are symmetric)
    error = np.abs(data[STATES].to_numpy() - x).max(axis=0)
    assert np.all(error <= 1e-9 * np.abs(x).max(axis=0) + 1e-15), dict(zip(STATES, error))
    assert np.allclose(data[DEFLECTIONS].to_numpy(), x[:, :3] @ j.T, rtol=1e-9, atol=1e-15)
    # the body settles from its 5 cm start: the struts and the controller take energy out
    assert abs(x[-1, 0]) < z0


def test_numpy_plant_runs_exit_0(plant_run, fmus, runner, tmp_path):
    """The exit status of successful runs is 0, for several command lines: the heap's layout
    at exit, which decided whether the teardown's use after free aborted, changes with them."""
    proc, _ = plant_run
    statuses = {"with --outputs, 0.2 s": proc.returncode}
    env = pythonfmu_env.runner_environment(pythonfmu_env.shared_libpython())
    for stop, outputs in ((0.001, None), (0.01, None), (0.01, "plant:body.z")):
        cmd = [str(runner), "--plant", str(fmus["plant"]), "--controller", str(CONTROLLER), "--stop-time",
               repr(stop), "--step", repr(H), "--csv", str(tmp_path / "run.csv")]
        run = subprocess.run(cmd + (["--outputs", outputs] if outputs else []), capture_output=True, text=True,
                             env=env, cwd=tmp_path, timeout=120)
        assert (tmp_path / "run.csv").is_file() and "cosim-run: error" not in run.stderr, run.stderr[-500:]
        statuses[f"{outputs or 'all outputs'}, {stop:g} s"] = run.returncode
    assert set(statuses.values()) == {0}, statuses


# --------------------------------------------------------------------------- (b), (c) the suite

@pytest.fixture(scope="module")
def suite_rows(fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("suite")
    env = dict(os.environ, PYTHONPATH=str(REPO / "study"))
    proc = subprocess.run([sys.executable, "-m", "cfabc_study", "suite", "--controller", str(fmus["controller"]),
                           str(fmus["skyhook"]), str(fmus["broken"]), "--scenarios", "paper",
                           "--max-duration", "0.5", "--workers", "1", "--no-progress", "--out", str(out)],
                          capture_output=True, text=True, env=env, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = pd.read_csv(out / "results.csv", keep_default_na=False, na_values=["nan", "NaN", ""],
                       float_precision="round_trip")
    rows["message"] = rows["message"].fillna("")  # a run that succeeded has none
    # by key: the broken controller has the numpy one's model identifier, so it is "numpycontroller-2"
    return proc, rows.set_index("controller")


def test_a_numpy_controller_runs_in_the_suite(fmus, suite_rows):
    _, rows = suite_rows
    numpy_row, skyhook = rows.loc["numpycontroller"], rows.loc["skyhook"]
    assert numpy_row["status"] == "ok", numpy_row["message"]
    # the same law as the standard-library skyhook, so the same ride, to rounding
    for metric in ("rms_az", "rms_pitch_acc", "rms_roll_acc", "peak_force"):
        assert numpy_row[metric] == pytest.approx(skyhook[metric], rel=1e-9), metric
    assert numpy_row["rms_az"] < 0.9 * rows.loc["passive", "rms_az"]


def test_the_numpy_controller_gets_past_its_imports(suite_rows):
    """Before the fix of the environment its every run failed at instantiation (the
    embedded interpreter saw no numpy); now it runs, whatever its exit status says."""
    _, rows = suite_rows
    assert "cannot instantiate" not in rows.loc["numpycontroller", "message"], rows.loc["numpycontroller", "message"]
    assert rows.loc["skyhook", "status"] == "ok", rows.loc["skyhook", "message"]


def test_a_controller_that_cannot_import_shows_its_python_error(suite_rows):
    proc, rows = suite_rows
    row = rows.loc["numpycontroller-2"]
    assert row["status"] == "error"
    assert "cannot instantiate controller NumpyController" in row["message"]
    assert f"ModuleNotFoundError: No module named '{BUILD_ONLY}'" in row["message"], row["message"]
    assert "no message" not in row["message"]
    assert f"No module named '{BUILD_ONLY}'" in proc.stdout  # the suite's summary of failed runs


def test_the_runner_environment_carries_this_interpreter(tmp_path):
    env = pythonfmu_env.runner_environment("/x/libpython.so", {"LD_PRELOAD": "/y/other.so", "KEEP": "1"})
    assert env["KEEP"] == "1"
    assert env["LD_PRELOAD"] == "/x/libpython.so /y/other.so"
    assert env["PYTHONHOME"].split(":")[0] == sys.base_prefix
    path = env["PYTHONPATH"].split(os.pathsep)
    assert [p for p in path if "site-packages" in p] == [p for p in sys.path if "site-packages" in p]
    assert str(Path(np.__file__).parents[1]) in path  # where this numpy comes from
