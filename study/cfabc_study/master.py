"""A fixed-step co-simulation master for two FMUs, built on fmpy.

Each FMU may be FMI 2.0 or FMI 3.0 Co-Simulation, whichever its
modelDescription.xml declares (``fmiVersion``); the pair may mix the two.  FMI
3.0 Float64, Int32 and Boolean play the part of FMI 2.0 Real, Integer and
Boolean.  An FMI 3.0 FMU is instantiated without Event Mode (so it is never
sent to Step Mode), gets its start values and then
``fmi3EnterInitializationMode(start 0)`` in place of ``fmi2SetupExperiment``,
and steps with ``fmi3DoStep``; its independent variable ``time`` is not an
output and is never connected.

The two FMUs are coupled by equal names: every input of one whose name equals
an output of the other is connected (``shared/spec/interface.md``).  The loop
is sampled-data Jacobi at the communication step h: at t_k both FMUs'
outputs are read, each FMU's inputs are set from the other's outputs at t_k,
then both do the step t_k -> t_k + h.

fmpy's per-call overhead dominates a 1 ms loop, so every exchange is one
``fmi2GetReal`` / ``fmi2SetReal`` (``fmi3GetFloat64`` / ``fmi3SetFloat64``)
per FMU per step on preallocated ctypes buffers (value references looked up
once from ``read_model_description``), and the controller's outputs are handed
to the plant from the very buffer they were read into.
"""

from __future__ import annotations

import ctypes
import time
import zipfile
from collections import deque
from dataclasses import dataclass, field
from functools import partial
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
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

#: FMI 3.0 types exchanged as the FMI 2.0 type families (Enumerations stay FMI 2.0 only)
FAMILY = {"Float64": "Real", "Int32": "Integer"}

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
    def fmi3(self) -> bool:
        """True for an FMI 3.0 FMU, False for FMI 2.0."""
        return self.md.fmiVersion.startswith("3.")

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
        """The type family: Real, Integer or Boolean (FMI 3.0 Float64 and Int32 are
        Real and Integer); any other type by its own name."""
        typ = self.variables[name].type
        return FAMILY.get(typ, typ) if self.fmi3 else typ

    def start(self, name: str):
        return self.variables[name].start


def fmi_version_of(path: Path) -> str:
    """The fmiVersion of an FMU file (StudyError if it cannot be read)."""
    try:
        return read_model_description(str(path), validate=False).fmiVersion
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise StudyError(f"cannot read {path}: {exc}") from None


def load_fmu(path: Path, workdir: Path) -> Fmu:
    """Read and extract a co-simulation FMU (FMI 2.0 or 3.0) into ``workdir``."""
    path = Path(path)
    if not path.is_file():
        raise StudyError(f"FMU not found: {path} (build it with `cargo run --release -p packaging`)")
    try:
        md = read_model_description(str(path), validate=False)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise StudyError(f"cannot read {path}: {exc}") from None
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        raise StudyError(f"{path} is not an FMI 2.0 or FMI 3.0 co-simulation FMU (fmiVersion {md.fmiVersion})")
    # FMI 2.0 and 3.0 files of one model share a stem: keep their directories apart.
    unzip = Path(workdir) / f"{path.stem}-fmi{md.fmiVersion[0]}"
    if not unzip.exists():
        extract(str(path), unzipdir=str(unzip))
    return Fmu(path=path, unzip_dir=unzip, md=md, variables={v.name: v for v in md.modelVariables})


def connections(source: Fmu, sink: Fmu) -> list[str]:
    """Names that are an output of ``source`` and an input of ``sink`` (Real only)."""
    outs = {n for n in source.names("output") if source.type_of(n) == "Real"}
    return [n for n in sink.names("input") if n in outs and sink.type_of(n) == "Real"]


class _Slave:
    """One instance of an FMU with collected log messages and fast Real/Boolean ports.

    The raw fmpy functions of either standard are bound once (``getter``,
    ``setter``, ``stepper``), so the stepping loop is the same for both."""

    def __init__(self, fmu: Fmu, instance_name: str):
        self.fmu = fmu
        self.log: deque[str] = deque(maxlen=64)
        kwargs = dict(guid=fmu.md.guid, unzipDirectory=str(fmu.unzip_dir),
                      modelIdentifier=fmu.model_identifier, instanceName=instance_name)
        if fmu.fmi3:
            # The FMI 3.0 logger names no instance; this callback is this instance's own
            # (fmpy keeps the ctypes wrapper alive).
            self.slave = FMU3Slave(**kwargs)
            self.slave.instantiate(loggingOn=False, eventModeUsed=False, earlyReturnAllowed=False,
                                   logMessage=self._on_log3)
        else:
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
            self.slave = FMU2Slave(**kwargs)
            self.slave.instantiate(callbacks=self.callbacks, loggingOn=False)
        self.c = self.slave.component

    def _on_log(self, env, instance, status, category, message):
        text = message.decode("utf-8", "replace") if message else ""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.log.append(f"[{label}] {text}")

    def _on_log3(self, env, status, category, message):
        self._on_log(env, None, status, category, message)

    def setup(self, start: float) -> None:
        """fmi2SetupExperiment; FMI 3.0 takes the start time at enterInitializationMode."""
        self._start = start
        if not self.fmu.fmi3:
            self.slave.setupExperiment(startTime=start)

    def enter_initialization(self) -> None:
        if self.fmu.fmi3:
            self.slave.enterInitializationMode(startTime=self._start)
        else:
            self.slave.enterInitializationMode()

    def getter(self, port: "_Port"):
        """A call without arguments that reads ``port`` from this instance into its buffer."""
        return self._bind(port, "fmi3GetFloat64" if port.real else "fmi3GetBoolean",
                          "fmi2GetReal" if port.real else "fmi2GetBoolean")

    def setter(self, vr: "_Port", values: "_Port"):
        """A call without arguments that sets ``vr``'s variables from ``values``' buffer."""
        return self._bind(vr, "fmi3SetFloat64", "fmi2SetReal", values.buf)

    def _bind(self, port: "_Port", fmi3_name: str, fmi2_name: str, buf=None):
        buf = port.buf if buf is None else buf
        if self.fmu.fmi3:
            return partial(getattr(self.slave, fmi3_name), self.c, port.vr, port.n, buf, port.n)
        return partial(getattr(self.slave, fmi2_name), self.c, port.vr, port.n, buf)

    def stepper(self, h: float):
        """``do(t)``: one communication step t -> t + h. An FMI 3.0 FMU that asks to
        terminate (or returns early, which is not allowed) raises StudyError."""
        if not self.fmu.fmi3:
            do2 = self.slave.fmi2DoStep
            c = self.c
            return lambda t: do2(c, t, h, 1)
        do3 = self.slave.fmi3DoStep
        c, no_prior = self.c, fmi3Boolean(True)
        flags = [fmi3Boolean() for _ in range(3)]
        last = fmi3Float64()
        refs = [ctypes.byref(f) for f in flags] + [ctypes.byref(last)]
        terminate, early = flags[1], flags[2]

        def do(t):
            do3(c, t, h, no_prior, *refs)
            if terminate.value or early.value:
                what = "asked to terminate" if terminate.value else f"returned early at t = {last.value} s"
                raise StudyError(f"{self.fmu.model_identifier}: fmi3DoStep at t = {t} s {what}")

        return do

    def last_error(self) -> str:
        for line in reversed(self.log):
            if not line.startswith("[OK]"):
                return line
        return self.log[-1] if self.log else "no log message"

    def set_values(self, values: dict) -> None:
        """Set parameters / inputs by name, one call per type family."""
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
        s = self.slave
        setters = ((s.setFloat64, s.setInt32, s.setBoolean) if self.fmu.fmi3
                   else (s.setReal, s.setInteger, s.setBoolean))
        for typ, setter in zip(("Real", "Integer", "Boolean"), setters):
            if groups[typ][0]:
                setter(*groups[typ])

    def get_values(self, names: list[str]) -> dict:
        out = {}
        s = self.slave
        getters = ((s.getFloat64, s.getInt32, s.getBoolean) if self.fmu.fmi3
                   else (s.getReal, s.getInteger, s.getBoolean))
        for typ, getter in zip(("Real", "Integer", "Boolean"), getters):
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


class _Port:
    """A preallocated vr array and value buffer for one get or set of Reals
    (fmi2Real / fmi3Float64, both C doubles) or Booleans (fmi2Boolean is a C int,
    fmi3Boolean a C bool)."""

    def __init__(self, fmu: Fmu, names: list[str], real: bool = True):
        self.names = names
        self.n = len(names)
        self.real = real
        self.vr = (fmi2ValueReference * max(self.n, 1))(*[fmu.vr(n) for n in names])
        ctype = fmi2Real if real else (fmi3Boolean if fmu.fmi3 else fmi2Boolean)
        self.buf = (ctype * max(self.n, 1))()
        self.view = np.ctypeslib.as_array(self.buf)[: self.n]


def _RealPort(fmu: Fmu, names: list[str]) -> _Port:
    return _Port(fmu, names)


def _BoolPort(fmu: Fmu, names: list[str]) -> _Port:
    return _Port(fmu, names, real=False)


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
            s.setup(0.0)
            s.set_values(params)
        pin, cin = _RealPort(plant, p_read), _RealPort(controller, c_read)
        cfl = _BoolPort(controller, c_flags)
        pafter = _RealPort(plant, p_after)
        n_to_ctrl, n_to_plant = len(to_ctrl), len(to_plant)
        ctrl_in, plant_in = _RealPort(controller, to_ctrl), _RealPort(plant, to_plant)
        # raw functions bound to their buffers (fmpy's wrappers still check the status);
        # the controller's inputs are set from the plant's read buffer and vice versa
        p_get, c_get, c_getb = p.getter(pin), c.getter(cin), c.getter(cfl)
        p_get_after = p.getter(pafter)
        c_set, p_set = c.setter(ctrl_in, pin), p.setter(plant_in, cin)
        p_do, c_do = p.stepper(h), c.stepper(h)

        for s in (p, c):
            current = s
            s.enter_initialization()
        # consistent initial inputs: controller sees the plant's initial outputs
        current = p
        p_get()
        current = c
        if n_to_ctrl:
            c_set()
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
            p_get()
            current = c
            c_get()
            if cfl.n:
                c_getb()
            rec_p[k] = pv
            rec_c[k] = cv
            rec_f[k] = fv
            if n_to_ctrl:
                c_set()
            current = p
            if n_to_plant:
                p_set()
            applied[k] = cv[:n_to_plant]
            if pafter.n:
                p_get_after()
                rec_a[k] = av
            if k == n_steps:
                break
            t = k * h
            p_do(t)
            current = c
            c_do(t)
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
    is absent (which in FMI 2.0 and 3.0 means: depends on every input)."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(fmu.path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = root.find("ModelVariables")
    if fmu.fmi3:
        # FMI 3.0: <Output valueReference=".." dependencies="vr vr .."/>
        by_vr = {int(v.get("valueReference")): v.get("name") for v in variables}
        for u in root.findall("ModelStructure/Output"):
            if by_vr.get(int(u.get("valueReference"))) == name:
                deps = u.get("dependencies")
                return None if deps is None else [by_vr[int(vr)] for vr in deps.split()]
        return None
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
