"""Where the FMI 2.0 and FMI 3.0 FMUs of the FMI 3.0 tests come from, and a plain fmpy
master for either standard that makes the calls of the native runner (runner/src/sim.rs).

The pair is `dist/*.fmu` and `dist/fmi3/*.fmu` as `cargo run --release -p packaging`
writes them (or the same below `$CFABC_DIST`). Without `dist/fmi3/`, both pairs are
built from one `cargo build --profile fmu` into `target/fmi3-test/dist/`, so that the
FMI 2.0 and FMI 3.0 files always carry the same library.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import tempfile
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from conftest import REPO

PLANT, CONTROLLER = "HeavyVehicle7Dof.fmu", "CfabcController.fmu"
CRATES = {"HeavyVehicle7Dof": "fmu_plant", "CfabcController": "fmu_controller"}
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
RUNNER = TARGET / "release" / "cosim-run"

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


def _complete(folder: Path) -> bool:
    return all((folder / name).is_file() for name in (PLANT, CONTROLLER))


def _build(out: Path) -> None:
    """Both pairs from one build: FMI 2.0 in `out`, FMI 3.0 in `out/fmi3`."""
    proc = subprocess.run(["cargo", "build", "--profile", "fmu", "-p", "fmu-plant", "-p", "fmu-controller"],
                          cwd=REPO, capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    built = TARGET / "fmu"
    for ident, crate in CRATES.items():
        for version, folder, dest in (("2", "linux64", out / f"{ident}.fmu"),
                                      ("3", "x86_64-linux", out / "fmi3" / f"{ident}.fmu")):
            with tempfile.TemporaryDirectory(prefix="fmi3-stage-") as tmp:
                stage = Path(tmp)
                proc = subprocess.run([str(built / f"{ident}-describe"), str(stage), "--fmi", version],
                                      capture_output=True, text=True, timeout=600)
                assert proc.returncode == 0, proc.stderr
                (stage / "binaries" / folder).mkdir(parents=True)
                shutil.copy(built / f"lib{crate}.so", stage / "binaries" / folder / f"{ident}.so")
                dest.parent.mkdir(parents=True, exist_ok=True)
                with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
                    for p in sorted(stage.rglob("*")):
                        if p.is_file():
                            z.write(p, p.relative_to(stage).as_posix())


@lru_cache(maxsize=None)
def pair_dirs() -> dict[int, Path]:
    """{2: folder of the FMI 2.0 pair, 3: folder of the FMI 3.0 pair}."""
    dist = Path(os.environ.get("CFABC_DIST", REPO / "dist"))
    if _complete(dist) and _complete(dist / "fmi3"):
        return {2: dist, 3: dist / "fmi3"}
    out = TARGET / "fmi3-test" / "dist"
    _build(out)
    return {2: out, 3: out / "fmi3"}


def fmu(version: int, name: str) -> Path:
    return pair_dirs()[version] / name


def same_library(name: str) -> bool:
    """Whether the FMI 2.0 and FMI 3.0 files of `name` carry the same Linux library."""
    libs = []
    for version, folder in ((2, "linux64"), (3, "x86_64-linux")):
        with zipfile.ZipFile(fmu(version, name)) as z:
            libs.append(z.read(f"binaries/{folder}/{Path(name).stem}.so"))
    return libs[0] == libs[1]


@lru_cache(maxsize=None)
def runner() -> Path:
    """The release runner, built when missing (or refreshed when cargo is at hand)."""
    if shutil.which("cargo") or not RUNNER.is_file():
        proc = subprocess.run(["cargo", "build", "--release", "-p", "cosim-runner"], cwd=REPO,
                              capture_output=True, text=True, timeout=1800)
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert RUNNER.is_file(), f"{RUNNER} was not built"
    return RUNNER


# ------------------------------------------------------------------ a plain fmpy master

#: FMI 3.0 types exchanged as the FMI 2.0 families (what the native runner does)
FAMILY3 = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
FAMILY2 = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}


class Side:
    """One FMU of the pair, FMI 2.0 or 3.0 as its model description says."""

    def __init__(self, path: Path, role: str, workdir: Path):
        self.md = read_model_description(str(path))
        self.fmi3 = self.md.fmiVersion.startswith("3.")
        self.family = FAMILY3 if self.fmi3 else FAMILY2
        self.vars = {v.name: v for v in self.md.modelVariables}
        unzip = extract(str(path), unzipdir=str(workdir / role))
        slave = FMU3Slave if self.fmi3 else FMU2Slave
        self.slave = slave(guid=self.md.guid, unzipDirectory=unzip,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=role)
        self.outputs = [v for v in self.md.modelVariables
                        if v.causality == "output" and v.type in self.family and not v.dimensions]
        s = self.slave
        self.get = dict(zip(("Real", "Integer", "Boolean"), (s.getFloat64, s.getInt32, s.getBoolean) if self.fmi3
                            else (s.getReal, s.getInteger, s.getBoolean)))
        self.put = dict(zip(("Real", "Integer", "Boolean"), (s.setFloat64, s.setInt32, s.setBoolean) if self.fmi3
                            else (s.setReal, s.setInteger, s.setBoolean)))
        self.values: dict[str, float] = {}

    def group(self, variables) -> dict[str, list]:
        out = {"Real": [], "Integer": [], "Boolean": []}
        for v in variables:
            out[self.family[v.type]].append(v)
        return out

    def instantiate(self) -> None:
        if self.fmi3:
            self.slave.instantiate(loggingOn=False, eventModeUsed=False, earlyReturnAllowed=False)
        else:
            self.slave.instantiate(loggingOn=False)

    def setup(self, stop: float) -> None:
        self.stop = stop
        if not self.fmi3:
            self.slave.setupExperiment(tolerance=None, startTime=0.0, stopTime=stop)

    def enter_initialization(self) -> None:
        if self.fmi3:
            self.slave.enterInitializationMode(tolerance=None, startTime=0.0, stopTime=self.stop)
        else:
            self.slave.enterInitializationMode()

    def do_step(self, t: float, h: float) -> None:
        if self.fmi3:
            _, terminate, early, _ = self.slave.doStep(t, h)
            assert not terminate and not early, f"fmi3DoStep at t = {t}: terminate {terminate}, early {early}"
        else:
            self.slave.doStep(t, h)

    def read(self) -> None:
        for family, vs in self.group(self.outputs).items():
            if vs:
                for v, x in zip(vs, self.get[family]([v.valueReference for v in vs])):
                    self.values[v.name] = float(x)

    def set(self, variables, source: "Side") -> None:
        convert = {"Real": float, "Integer": int, "Boolean": bool}
        for family, vs in self.group(variables).items():
            if vs:
                self.put[family]([v.valueReference for v in vs], [convert[family](source.values[v.name]) for v in vs])

    def set_start(self, name: str, text: str) -> bool:
        v = self.vars.get(name)
        if v is None or v.causality not in ("parameter", "input") or v.variability == "constant":
            return False
        family = self.family[v.type]
        value = {"Real": float, "Integer": int, "Boolean": lambda x: x.strip().lower() in ("1", "true")}[family](text)
        self.put[family]([v.valueReference], [value])
        return True


def fmpy_master(plant: Path, controller: Path, stop: float, h: float, start_values: dict[str, str]):
    """The native runner's algorithm in fmpy; every output after initialization and after
    every step, as {"time": ..., name: ...} in the CSV column order of cosim-run."""
    n_steps = round(stop / h)
    with tempfile.TemporaryDirectory(prefix="fmpy-master-") as tmp:
        sides = [Side(p, r, Path(tmp)) for p, r in ((plant, "plant"), (controller, "controller"))]
        p, c = sides
        inputs = {}
        for to, frm in ((c, p), (p, c)):  # controller inputs first: the order of step (c)
            names = {v.name for v in frm.outputs}
            inputs[id(to)] = [v for v in to.md.modelVariables if v.causality == "input" and v.name in names]
        try:
            for s in sides:
                s.instantiate()
            for s in sides:
                s.setup(stop)
            for name, text in start_values.items():
                assert sum(s.set_start(name, text) for s in sides) >= 1, name
            for s in sides:
                s.enter_initialization()
            for s in sides:
                s.slave.exitInitializationMode()
            columns = [v.name for s in sides for v in s.outputs]
            rows = np.empty((n_steps + 1, 1 + len(columns)))

            def record(k: int, t: float) -> None:
                merged = {**p.values, **c.values}
                rows[k, 0] = t
                rows[k, 1:] = [merged[name] for name in columns]

            p.read()
            c.read()
            record(0, 0.0)
            for n in range(n_steps):
                t = n * h
                c.set(inputs[id(c)], p)
                p.set(inputs[id(p)], c)
                c.do_step(t, h)
                p.do_step(t, h)
                p.read()
                c.read()
                record(n + 1, (n + 1) * h)
            for s in sides:
                s.slave.terminate()
        finally:
            for s in sides:
                s.slave.freeInstance()
    return {"time": rows[:, 0], **{name: rows[:, j + 1] for j, name in enumerate(columns)}}


def read_csv_exact(path: Path) -> dict[str, np.ndarray]:
    """A cosim-run CSV, every value through Python's correctly rounded float()."""
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        data = np.array([[float(x) for x in row] for row in reader])
    assert data.shape[1] == len(header)
    return {name: data[:, j] for j, name in enumerate(header)}


def first_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> str | None:
    """None when both have the same columns and every value has the same bits."""
    if list(a) != list(b):
        return f"different columns: {sorted(set(a) ^ set(b)) or 'same names, other order'}"
    for name, x in a.items():
        y = b[name]
        if x.shape != y.shape:
            return f"{name}: {x.shape} against {y.shape} samples"
        bad = x.view(np.uint64) != y.view(np.uint64)
        if bad.any():
            k = int(np.argmax(bad))
            worst = float(np.max(np.abs(x - y)))
            return f"{name} differs first at sample {k}: {x[k]!r} vs {y[k]!r} (max |difference| {worst:.3g})"
    return None
