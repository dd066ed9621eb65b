"""A fixed-step FMI 2.0 co-simulation master for two FMUs, built on fmpy.

The two FMUs are coupled by equal names: every input of one whose name equals
an output of the other is connected (``shared/spec/interface.md``).  The loop
is sampled-data Jacobi at the communication step h: at t_k both FMUs'
outputs are read, each FMU's inputs are set from the other's outputs at t_k,
then both do the step t_k -> t_k + h.

fmpy's per-call overhead dominates a 1 ms loop, so every exchange is one
``fmi2GetReal`` / ``fmi2SetReal`` per FMU per step on preallocated ctypes
buffers (value references looked up once from ``read_model_description``),
and the controller's outputs are handed to the plant from the very buffer
they were read into.
"""

from __future__ import annotations

import ctypes
import time
import zipfile
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2ValueReference,
)
from fmpy.fmi1 import FMICallException

STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


class StudyError(Exception):
    """An error the command line reports as one line."""


@dataclass
class Fmu:
    """An FMU extracted once, with its variables by name."""

    path: Path
    unzip_dir: Path
    md: object
    variables: dict

    @property
    def model_identifier(self) -> str:
        return self.md.coSimulation.modelIdentifier

    @property
    def default_step(self) -> float | None:
        de = self.md.defaultExperiment
        return float(de.stepSize) if de is not None and de.stepSize is not None else None

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def has(self, name: str) -> bool:
        return name in self.variables

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise StudyError(f"{self.model_identifier} has no variable '{name}'") from None

    def type_of(self, name: str) -> str:
        return self.variables[name].type

    def start(self, name: str):
        return self.variables[name].start


def load_fmu(path: Path, workdir: Path) -> Fmu:
    """Read and extract an FMU (co-simulation, FMI 2.0) into ``workdir``."""
    path = Path(path)
    if not path.is_file():
        raise StudyError(f"FMU not found: {path} (build it with `cargo run --release -p packaging`)")
    try:
        md = read_model_description(str(path), validate=False)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise StudyError(f"cannot read {path}: {exc}") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise StudyError(f"{path} is not an FMI 2.0 co-simulation FMU")
    unzip = Path(workdir) / path.stem
    if not unzip.exists():
        extract(str(path), unzipdir=str(unzip))
    return Fmu(path=path, unzip_dir=unzip, md=md, variables={v.name: v for v in md.modelVariables})


def connections(source: Fmu, sink: Fmu) -> list[str]:
    """Names that are an output of ``source`` and an input of ``sink`` (Real only)."""
    outs = {n for n in source.names("output") if source.type_of(n) == "Real"}
    return [n for n in sink.names("input") if n in outs and sink.type_of(n) == "Real"]


class _Slave:
    """One instance of an FMU with collected log messages and fast Real/Boolean ports."""

    def __init__(self, fmu: Fmu, instance_name: str):
        self.fmu = fmu
        self.log: deque[str] = deque(maxlen=64)
        self._logger = fmi2CallbackLoggerTYPE(self._on_log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # formats printf-style messages before they reach Python
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(self.callbacks))
        except Exception:  # pragma: no cover - the proxy is optional
            pass
        self.slave = FMU2Slave(guid=fmu.md.guid, unzipDirectory=str(fmu.unzip_dir),
                               modelIdentifier=fmu.model_identifier, instanceName=instance_name)
        self.slave.instantiate(callbacks=self.callbacks, loggingOn=False)
        self.c = self.slave.component

    def _on_log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.log.append(f"[{label}] {text}")

    def last_error(self) -> str:
        for line in reversed(self.log):
            if not line.startswith("[OK]"):
                return line
        return self.log[-1] if self.log else "no log message"

    def set_values(self, values: dict) -> None:
        """Set parameters / inputs by name, one call per type."""
        groups: dict[str, tuple[list[int], list]] = {"Real": ([], []), "Integer": ([], []), "Boolean": ([], [])}
        for name, value in values.items():
            if not self.fmu.has(name):
                raise StudyError(f"{self.fmu.model_identifier} has no variable '{name}'")
            typ = self.fmu.type_of(name)
            if typ not in groups:
                raise StudyError(f"{self.fmu.model_identifier}: cannot set '{name}' of type {typ}")
            conv = {"Real": float, "Integer": int, "Boolean": bool}[typ]
            groups[typ][0].append(self.fmu.vr(name))
            groups[typ][1].append(conv(value))
        if groups["Real"][0]:
            self.slave.setReal(*groups["Real"])
        if groups["Integer"][0]:
            self.slave.setInteger(*groups["Integer"])
        if groups["Boolean"][0]:
            self.slave.setBoolean(*groups["Boolean"])

    def get_values(self, names: list[str]) -> dict:
        out = {}
        for typ, getter in (("Real", self.slave.getReal), ("Integer", self.slave.getInteger),
                            ("Boolean", self.slave.getBoolean)):
            sel = [n for n in names if self.fmu.has(n) and self.fmu.type_of(n) == typ]
            if sel:
                out.update(zip(sel, getter([self.fmu.vr(n) for n in sel])))
        return out

    def free(self) -> None:
        try:
            self.slave.terminate()
        except Exception:
            pass
        try:
            self.slave.freeInstance()
        except Exception:
            pass


class _RealPort:
    """A preallocated vr array and value buffer for one fmi2GetReal / fmi2SetReal."""

    def __init__(self, fmu: Fmu, names: list[str]):
        self.names = names
        self.n = len(names)
        self.vr = (fmi2ValueReference * max(self.n, 1))(*[fmu.vr(n) for n in names])
        self.buf = (fmi2Real * max(self.n, 1))()
        self.view = np.ctypeslib.as_array(self.buf)[: self.n]


class _BoolPort:
    def __init__(self, fmu: Fmu, names: list[str]):
        self.names = names
        self.n = len(names)
        self.vr = (fmi2ValueReference * max(self.n, 1))(*[fmu.vr(n) for n in names])
        self.buf = (fmi2Boolean * max(self.n, 1))()
        self.view = np.ctypeslib.as_array(self.buf)[: self.n]


@dataclass
class RunSpec:
    """What to run: parameters by name, duration, step and what to record."""

    plant_params: dict = field(default_factory=dict)
    controller_params: dict = field(default_factory=dict)
    duration: float = 20.0
    step: float = 1e-3
    plant_record: list[str] = field(default_factory=list)
    controller_record: list[str] = field(default_factory=list)
    controller_flags: list[str] = field(default_factory=list)
    #: plant variables read once after initialization (calculated parameters, outputs)
    plant_once: list[str] = field(default_factory=list)
    controller_once: list[str] = field(default_factory=list)
    #: plant outputs read again after the new inputs are set at each point
    #: (direct feedthrough, e.g. the body accelerations and the actuator force)
    plant_after_input: list[str] = field(default_factory=list)
    name: str = "run"


@dataclass
class RunRecord:
    """Recorded time series of one coupled run (N + 1 samples at t_k = k h)."""

    name: str
    t: np.ndarray
    signals: dict
    #: the plant's inputs held over [t_k, t_k+1] (N + 1 rows; the last repeats)
    applied: dict
    #: plant outputs re-read after the inputs of t_k were set
    after_input: dict
    once: dict
    missing: list
    elapsed: float
    connected_to_controller: list
    connected_to_plant: list
    log: list

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise StudyError(f"the run did not record '{name}' (not in the FMUs?)") from None

    def has(self, name: str) -> bool:
        return name in self.signals


def simulate(plant: Fmu, controller: Fmu, spec: RunSpec) -> RunRecord:
    """Run the coupled pair with a fixed communication step."""
    h = float(spec.step)
    n_steps = int(round(spec.duration / h))
    if n_steps < 1 or abs(n_steps * h - spec.duration) > 1e-9 * max(1.0, spec.duration):
        raise StudyError(f"duration {spec.duration} s is not a positive multiple of the step {h} s")

    to_ctrl = connections(plant, controller)
    to_plant = connections(controller, plant)
    missing = []

    def present(fmu: Fmu, names: list[str]) -> list[str]:
        ok = [n for n in names if fmu.has(n)]
        missing.extend(n for n in names if not fmu.has(n))
        return ok

    p_read = to_ctrl + [n for n in present(plant, spec.plant_record) if n not in to_ctrl]
    c_read = to_plant + [n for n in present(controller, spec.controller_record) if n not in to_plant]
    c_flags = present(controller, spec.controller_flags)
    p_after = present(plant, spec.plant_after_input)

    p = c = None
    t0 = time.perf_counter()
    try:
        p = _Slave(plant, f"{spec.name}.plant")
        c = _Slave(controller, f"{spec.name}.controller")
        current = p
        for s, params in ((p, spec.plant_params), (c, spec.controller_params)):
            current = s
            s.slave.setupExperiment(startTime=0.0)
            s.set_values(params)
        pin, cin = _RealPort(plant, p_read), _RealPort(controller, c_read)
        cfl = _BoolPort(controller, c_flags)
        pafter = _RealPort(plant, p_after)
        # raw functions (fmpy's wrappers still check the status)
        p_get, p_set, p_do = p.slave.fmi2GetReal, p.slave.fmi2SetReal, p.slave.fmi2DoStep
        c_get, c_set, c_do = c.slave.fmi2GetReal, c.slave.fmi2SetReal, c.slave.fmi2DoStep
        c_getb = c.slave.fmi2GetBoolean
        pc, cc = p.c, c.c
        n_to_ctrl, n_to_plant = len(to_ctrl), len(to_plant)
        ctrl_in_vr = _RealPort(controller, to_ctrl).vr
        plant_in_vr = _RealPort(plant, to_plant).vr

        for s in (p, c):
            current = s
            s.slave.enterInitializationMode()
        # consistent initial inputs: controller sees the plant's initial outputs
        current = p
        p_get(pc, pin.vr, pin.n, pin.buf)
        current = c
        if n_to_ctrl:
            c_set(cc, ctrl_in_vr, n_to_ctrl, pin.buf)
        for s in (p, c):
            current = s
            s.slave.exitInitializationMode()
        once = {}
        current = p
        once.update(p.get_values(present(plant, spec.plant_once)))
        current = c
        once.update(c.get_values(present(controller, spec.controller_once)))

        rec_p = np.empty((n_steps + 1, pin.n))
        rec_c = np.empty((n_steps + 1, cin.n))
        rec_f = np.empty((n_steps + 1, cfl.n), dtype=np.int8)
        rec_a = np.empty((n_steps + 1, pafter.n))
        applied = np.empty((n_steps + 1, n_to_plant))
        pv, cv, fv, av = pin.view, cin.view, cfl.view, pafter.view
        for k in range(n_steps + 1):
            current = p
            p_get(pc, pin.vr, pin.n, pin.buf)
            current = c
            c_get(cc, cin.vr, cin.n, cin.buf)
            if cfl.n:
                c_getb(cc, cfl.vr, cfl.n, cfl.buf)
            rec_p[k] = pv
            rec_c[k] = cv
            rec_f[k] = fv
            if n_to_ctrl:
                c_set(cc, ctrl_in_vr, n_to_ctrl, pin.buf)
            current = p
            if n_to_plant:
                p_set(pc, plant_in_vr, n_to_plant, cin.buf)
            applied[k] = cv[:n_to_plant]
            if pafter.n:
                p_get(pc, pafter.vr, pafter.n, pafter.buf)
                rec_a[k] = av
            if k == n_steps:
                break
            t = k * h
            p_do(pc, t, h, 1)
            current = c
            c_do(cc, t, h, 1)
    except FMICallException as exc:
        who = current.fmu.model_identifier if current is not None else "FMU"
        detail = current.last_error() if current is not None else ""
        raise StudyError(f"{spec.name}: {who} {exc.function} failed ({STATUS[exc.status]}): {detail}") from None
    except StudyError:
        raise
    except Exception as exc:
        raise StudyError(f"{spec.name}: {type(exc).__name__}: {exc}") from None
    finally:
        logs = []
        for s in (c, p):
            if s is not None:
                logs += list(s.log)
                s.free()
    elapsed = time.perf_counter() - t0

    signals = {name: rec_p[:, j].copy() for j, name in enumerate(p_read)}
    signals.update({name: rec_c[:, j].copy() for j, name in enumerate(c_read)})
    signals.update({name: rec_f[:, j].astype(bool) for j, name in enumerate(c_flags)})
    return RunRecord(
        name=spec.name,
        t=np.arange(n_steps + 1) * h,
        signals=signals,
        applied={name: applied[:, j].copy() for j, name in enumerate(to_plant)},
        after_input={name: rec_a[:, j].copy() for j, name in enumerate(p_after)},
        once=once,
        missing=missing,
        elapsed=elapsed,
        connected_to_controller=to_ctrl,
        connected_to_plant=to_plant,
        log=logs,
    )


def output_dependencies(fmu: Fmu, name: str) -> list[str] | None:
    """The declared dependencies of an output: names, or None when the attribute
    is absent (which in FMI 2.0 means: depends on every input)."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(fmu.path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = root.find("ModelVariables")
    by_index = [sv.get("name") for sv in variables.findall("ScalarVariable")]
    outputs = root.find("ModelStructure/Outputs")
    if outputs is None:
        return None
    for u in outputs.findall("Unknown"):
        if by_index[int(u.get("index")) - 1] == name:
            deps = u.get("dependencies")
            if deps is None:
                return None
            return [by_index[int(i) - 1] for i in deps.split()]
    return None
