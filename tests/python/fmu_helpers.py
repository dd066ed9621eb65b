"""Small helpers over fmpy's FMU2Slave for the FMU tests: open an instance, address
variables by name, step, and capture log lines; build the PythonFMUs of tests/python."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ctypes import byref

import numpy as np

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

REPO = Path(__file__).resolve().parents[2]
DIST = REPO / "dist"
PLANT_FMU = DIST / "HeavyVehicle7Dof.fmu"
CONTROLLER_FMU = DIST / "CfabcController.fmu"
#: what every PythonFMU script of tests/python imports, packed into each of their FMUs
PYTHONFMU_SUPPORT = Path(__file__).resolve().parent / "pythonfmu_support.py"


def build_pythonfmu(source: Path, out: Path, *project_files: Path) -> subprocess.CompletedProcess:
    """``python -m pythonfmu build`` of ``source`` into ``out``, packing PYTHONFMU_SUPPORT and
    ``project_files``. pythonfmu imports the script before it packs anything, so the support's
    folder is on PYTHONPATH for the build."""
    path = os.pathsep.join(filter(None, (str(PYTHONFMU_SUPPORT.parent), os.environ.get("PYTHONPATH"))))
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=path)
    cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(source), str(PYTHONFMU_SUPPORT),
           *map(str, project_files), "-d", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)


@dataclass
class Unzipped:
    path: Path
    directory: str
    description: object
    by_name: dict = field(default_factory=dict)

    @classmethod
    def open(cls, fmu: Path) -> "Unzipped":
        if not fmu.exists():
            raise FileNotFoundError(f"{fmu} is missing: run `cargo run --release -p packaging` first")
        description = read_model_description(str(fmu))
        directory = extract(str(fmu), tempfile.mkdtemp(prefix="fmu-test-"))
        return cls(fmu, directory, description, {v.name: v for v in description.modelVariables})

    def remove(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


class Instance:
    """One FMU2Slave instance with name-based access and a log capture."""

    def __init__(self, unzipped: Unzipped, name: str = "instance", guid: str | None = None, logging: bool = False):
        self.unzipped = unzipped
        self.log: list[tuple[int, str, str, str]] = []
        self.slave = FMU2Slave(
            guid=guid or unzipped.description.guid,
            unzipDirectory=unzipped.directory,
            modelIdentifier=unzipped.description.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.callbacks = capturing_callbacks(self.log)
        self.slave.instantiate(loggingOn=logging, callbacks=self.callbacks, visible=False)
        self.time = 0.0

    def messages(self) -> str:
        return "\n".join(message for _, _, message, _ in self.log)

    def variable(self, name: str):
        return self.unzipped.by_name[name]

    def set(self, **values) -> None:
        self.set_named(values)

    def set_named(self, values: dict) -> None:
        for name, value in values.items():
            v = self.variable(name)
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [float(value)])
            elif v.type == "Integer":
                self.slave.setInteger([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [bool(value)])
            else:
                raise TypeError(f"{name}: unsupported type {v.type}")

    def get(self, name: str):
        v = self.variable(name)
        if v.type == "Real":
            return self.slave.getReal([v.valueReference])[0]
        if v.type == "Integer":
            return self.slave.getInteger([v.valueReference])[0]
        return self.slave.getBoolean([v.valueReference])[0]

    def reals(self, names: list[str]) -> list[float]:
        return self.slave.getReal([self.variable(n).valueReference for n in names])

    def initialize(self, start_time: float = 0.0, stop_time: float | None = None, **parameters) -> "Instance":
        self.slave.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.set_named(parameters)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.time = start_time
        return self

    def step(self, h: float, n: int = 1) -> None:
        for _ in range(n):
            self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
            self.time += h

    def free(self) -> None:
        self.slave.freeInstance()


def outputs_of(unzipped: Unzipped) -> list[str]:
    return [v.name for v in unzipped.description.modelVariables if v.causality == "output" and v.type == "Real"]


#: every logger handed to fmpy's native proxy, for the life of the process: the proxy keeps
#: the last one in a global that all later fmpy calls use (its default callbacks included),
#: so a logger freed with its test would be called after it is gone (a segfault)
_PROXIED_LOGGERS: list = []


def capturing_callbacks(sink: list) -> fmi2CallbackFunctions:
    """Callbacks whose logger appends (status, category, message, instance name) to `sink`;
    fmpy's native proxy formats the variadic message before it reaches Python."""

    def logger(_env, instance, status, category, message):
        sink.append((status, (category or b"").decode(), (message or b"").decode(), (instance or b"").decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    _PROXIED_LOGGERS.append(callbacks)
    addLoggerProxy(byref(callbacks))
    return callbacks


def equal_name_connections(source: Unzipped, sink: Unzipped) -> list[tuple[int, int]]:
    """(output vr of source, input vr of sink) for every pair with the same name."""
    outputs = {v.name: v for v in source.description.modelVariables if v.causality == "output" and v.type == "Real"}
    return [
        (outputs[v.name].valueReference, v.valueReference)
        for v in sink.description.modelVariables
        if v.causality == "input" and v.type == "Real" and v.name in outputs
    ]


def couple(plant: Unzipped, controller: Unzipped, stop_time: float, h: float = 1e-3,
           plant_parameters: dict | None = None, controller_parameters: dict | None = None,
           record: list[str] | None = None, record_controller: list[str] | None = None, on_step=None):
    """The project's reference co-simulation loop (the native runner uses the same):
    t_n = n*h; get plant outputs, get controller outputs, set controller inputs, set plant
    inputs, step the controller, step the plant. Returns the plant outputs named in `record`
    followed by the controller outputs named in `record_controller` after each step, as an
    array of shape (steps, len(record) + len(record_controller))."""
    p = Instance(plant, "plant").initialize(stop_time=stop_time, **(plant_parameters or {}))
    c = Instance(controller, "controller").initialize(stop_time=stop_time, **(controller_parameters or {}))
    to_controller = equal_name_connections(plant, controller)
    to_plant = equal_name_connections(controller, plant)
    p_out, c_in = [a for a, _ in to_controller], [b for _, b in to_controller]
    c_out, p_in = [a for a, _ in to_plant], [b for _, b in to_plant]
    record = record or ["body.az", "body.pitchAcc", "body.rollAcc", "body.z"]
    record_vrs = [plant.by_name[n].valueReference for n in record]
    controller_vrs = [controller.by_name[n].valueReference for n in record_controller or []]
    steps = int(round(stop_time / h))
    rows = np.empty((steps, len(record) + len(controller_vrs)))
    for n in range(steps):
        t = n * h
        measured = p.slave.getReal(p_out)
        commanded = c.slave.getReal(c_out)
        c.slave.setReal(c_in, measured)
        p.slave.setReal(p_in, commanded)
        c.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        p.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        rows[n, : len(record_vrs)] = p.slave.getReal(record_vrs)
        if controller_vrs:
            rows[n, len(record_vrs):] = c.slave.getReal(controller_vrs)
        if on_step is not None:
            on_step(n, p, c)
    p.free()
    c.free()
    return rows
