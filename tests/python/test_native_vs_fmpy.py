"""The native runner (target/release/cosim-run, rust-fmi) against a plain fmpy master.

Both masters run the same fixed algorithm (runner/src/sim.rs):

* instantiate both FMUs; setupExperiment(no tolerance, start 0, stop), the start
  values, enterInitializationMode, exitInitializationMode, each phase for both;
* for n = 0 .. N-1, t_n = n * h: (a) get the plant's connected outputs, (b) the
  controller's, (c) set the controller's inputs from (a) and the plant's from
  (b), (d) doStep(controller, t_n, h), doStep(plant, t_n, h);
* record every output after initialization and after every step.

The FMUs are deterministic and both masters make the same calls with the same
arguments, so every recorded output must agree to 1e-12 (in practice: exactly).
The first test runs 2 s of the paper's scenario through both; the second compares
the 20 s CSV that the Rust integration tests write (target/native-master/paper.csv)
when it is there.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from conftest import REPO

DIST = REPO / "dist"
FMUS = (DIST / "HeavyVehicle7Dof.fmu", DIST / "CfabcController.fmu")
ROLES = ("plant", "controller")
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
RUNNER = TARGET / "release" / "cosim-run"
TOL = 1e-12

# The paper's scenario (section 4), explicit although these are the FMUs' defaults;
# the same list as runner/tests/common/mod.rs.
PAPER = {
    "load.ratio": "0.4",
    "road.Gq": "0.00256",
    "road.seed": "1",
    "road.speed": repr(20.0 / 3.6),
    "mode": "2",
    "reference.mode": "1",
}

pytestmark = pytest.mark.skipif(
    not all(p.is_file() for p in FMUS), reason="dist/*.fmu not built (cargo run --release -p packaging)"
)


def runner() -> Path:
    """The release runner, built when missing (or refreshed when cargo is at hand)."""
    if shutil.which("cargo") or not RUNNER.is_file():
        proc = subprocess.run(["cargo", "build", "--release", "-p", "cosim-runner"], cwd=REPO,
                              capture_output=True, text=True, timeout=1800)
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert RUNNER.is_file(), f"{RUNNER} was not built"
    return RUNNER


class Side:
    """One FMU of the pair: its variables and an FMU2Slave."""

    def __init__(self, path: Path, role: str, workdir: Path):
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        unzip = extract(str(path), unzipdir=str(workdir / role))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=role)
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output" and v.type != "String"]
        self.values: dict[str, float] = {}

    def group(self, variables):
        """(reals, integers, booleans) in declaration order; Enumerations travel as Integers."""
        out = ([], [], [])
        for v in variables:
            out[{"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}[v.type]].append(v)
        return out

    def read(self):
        reals, ints, bools = self.group(self.outputs)
        for vs, get in ((reals, self.slave.getReal), (ints, self.slave.getInteger), (bools, self.slave.getBoolean)):
            if vs:
                for v, x in zip(vs, get([v.valueReference for v in vs])):
                    self.values[v.name] = float(x)

    def set(self, variables, source: "Side"):
        reals, ints, bools = self.group(variables)
        if reals:
            self.slave.setReal([v.valueReference for v in reals], [source.values[v.name] for v in reals])
        if ints:
            self.slave.setInteger([v.valueReference for v in ints], [int(source.values[v.name]) for v in ints])
        if bools:
            self.slave.setBoolean([v.valueReference for v in bools], [source.values[v.name] != 0 for v in bools])

    def set_start(self, name: str, text: str) -> bool:
        v = self.vars.get(name)
        if v is None or v.causality not in ("parameter", "input") or v.variability == "constant":
            return False
        vr = [v.valueReference]
        if v.type == "Real":
            self.slave.setReal(vr, [float(text)])
        elif v.type in ("Integer", "Enumeration"):
            self.slave.setInteger(vr, [int(text)])
        elif v.type == "Boolean":
            self.slave.setBoolean(vr, [text.strip().lower() in ("1", "true")])
        else:
            self.slave.setString(vr, [text])
        return True


def fmpy_master(stop: float, h: float, start_values: dict[str, str]) -> dict[str, np.ndarray]:
    n_steps = round(stop / h)
    with tempfile.TemporaryDirectory(prefix="fmpy-master-") as tmp:
        sides = [Side(p, r, Path(tmp)) for p, r in zip(FMUS, ROLES)]
        plant, controller = sides
        # Connections: controller inputs first, then plant inputs (the order of step (c)).
        inputs = {}
        for to, frm in ((controller, plant), (plant, controller)):
            names = {v.name for v in frm.outputs}
            inputs[id(to)] = [v for v in to.md.modelVariables if v.causality == "input" and v.name in names]
        assert len(inputs[id(controller)]) == 10 and len(inputs[id(plant)]) == 4
        try:
            for s in sides:
                s.slave.instantiate(loggingOn=False)
            for s in sides:
                s.slave.setupExperiment(tolerance=None, startTime=0.0, stopTime=stop)
            for name, text in start_values.items():
                assert sum(s.set_start(name, text) for s in sides) >= 1, name
            for s in sides:
                s.slave.enterInitializationMode()
            for s in sides:
                s.slave.exitInitializationMode()
            columns = [v.name for s in sides for v in s.outputs]
            rows = np.empty((n_steps + 1, 1 + len(columns)))

            def record(k: int, t: float):
                rows[k, 0] = t
                merged = {**plant.values, **controller.values}
                rows[k, 1:] = [merged[c] for c in columns]

            plant.read()
            controller.read()
            record(0, 0.0)
            for n in range(n_steps):
                t = n * h
                controller.set(inputs[id(controller)], plant)
                plant.set(inputs[id(plant)], controller)
                controller.slave.doStep(t, h)
                plant.slave.doStep(t, h)
                plant.read()
                controller.read()
                record(n + 1, (n + 1) * h)
            for s in sides:
                s.slave.terminate()
        finally:
            for s in sides:
                s.slave.freeInstance()
    return {"time": rows[:, 0], **{c: rows[:, j + 1] for j, c in enumerate(columns)}}


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    assert data.shape[1] == len(header)
    return {name: data[:, j] for j, name in enumerate(header)}


def compare(native: dict[str, np.ndarray], reference: dict[str, np.ndarray]) -> float:
    """Asserts every column equal to 1e-12 (absolute or relative); returns the largest difference."""
    assert list(native) == list(reference), "the two masters recorded different columns"
    worst = 0.0
    for name, x in native.items():
        y = reference[name]
        assert x.shape == y.shape, name
        assert np.all(np.isfinite(x)), f"{name} is not finite"
        diff = np.abs(x - y)
        bad = diff > TOL * np.maximum(1.0, np.abs(y))
        if bad.any():
            k = int(np.argmax(bad))
            pytest.fail(f"{name} differs at t = {reference['time'][k]} s: native {x[k]!r}, fmpy {y[k]!r}")
        worst = max(worst, float(diff.max()))
    return worst


def test_native_runner_equals_fmpy_master_on_2s_of_the_paper_scenario(tmp_path):
    stop, h = 2.0, 1e-3
    csv, js = tmp_path / "native.csv", tmp_path / "native.json"
    args = [str(runner()), "--plant", str(FMUS[0]), "--controller", str(FMUS[1]),
            "--stop-time", repr(stop), "--step", repr(h), "--csv", str(csv), "--json", str(js)]
    for name, text in PAPER.items():
        args += ["--start-values", f"{name}={text}"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    native = read_csv(csv)
    assert len(native["time"]) == 2001
    worst = compare(native, fmpy_master(stop, h, PAPER))
    print(f"native vs fmpy, 2 s, {len(native) - 1} outputs: max |difference| = {worst:.3g}")
    assert '"mean_heave_error_last_5s": ' in js.read_text()


NATIVE_PAPER = TARGET / "native-master" / "paper.csv"


def _native_paper_state() -> str | None:
    """Why the Rust test's CSV cannot be compared, or None when it can."""
    if not NATIVE_PAPER.is_file():
        return f"{NATIVE_PAPER} missing: run `cargo test -p cosim-runner` first"
    fmus = [p for p in FMUS if p.is_file()]
    if fmus and NATIVE_PAPER.stat().st_mtime < max(p.stat().st_mtime for p in fmus):
        return f"{NATIVE_PAPER} is older than dist/*.fmu: run `cargo test -p cosim-runner` again"
    return None


@pytest.mark.skipif(_native_paper_state() is not None, reason=str(_native_paper_state()))
def test_rust_integration_test_csv_equals_fmpy_master_on_the_20s_paper_run():
    native = read_csv(NATIVE_PAPER)
    assert len(native["time"]) == 20001
    worst = compare(native, fmpy_master(20.0, 1e-3, PAPER))
    print(f"native (cargo test) vs fmpy, 20 s, {len(native) - 1} outputs: max |difference| = {worst:.3g}")
