"""What our FMUs add to an fmpy co-simulation: the paper run against trivial FMUs.

    .venv/bin/python bench/fmpy_overhead.py [--repeats 7] [--duration 20] [--json OUT]

The same fmpy master loop (t_n = n h: get the plant outputs, get the controller
outputs, set the controller inputs, set the plant inputs, doStep the controller,
doStep the plant) drives two pairs:

* real: dist/HeavyVehicle7Dof.fmu + dist/CfabcController.fmu in the paper's scenario
  (CFABC, mode 2; every other parameter at its start value);
* trivial: target/bench-fmus/TrivialPlant.fmu + TrivialController.fmu, which have the
  same connected ports on the same FMI runtime and no physics
  (bench/package_trivial_fmus.py builds them).

So the ratio real / trivial is what the physics and the control law cost on top of
fmpy and the C ABI (goal: at most 1.15). Two loops are timed:

* ``wrapper``: fmpy's FMU2Slave.getReal / setReal / doStep, the loop the README shows
  and most users write (lists converted to ctypes arrays on every call);
* ``raw``: the same calls on preallocated ctypes buffers through FMU2Slave's raw
  fmi2GetReal / fmi2SetReal / fmi2DoStep, as cfabc_study.master does. Less Python per
  step, so the physics weighs more: the stricter ratio.

Runs of the two pairs are interleaved and each is repeated. Each run is timed by
the wall clock and by this process's CPU time (``time.process_time``): on a shared
machine the wall clock also counts the time other processes hold the core, the
CPU time does not, so the headline ratio is the median of the CPU times, with
the wall-clock median and best beside it. This prints figures; it is not a test
and asserts nothing about them.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

REPO = Path(__file__).resolve().parents[1]

#: plant outputs the loop reads every step: the ten the controller needs, then the
#: three accelerations a study records (the trivial plant has all thirteen)
PLANT_READ = (
    "body.z", "body.vz", "body.pitch", "body.pitchRate", "body.roll", "body.rollRate",
    *(f"suspension[{i}].deflection" for i in range(1, 5)),
    "body.az", "body.pitchAcc", "body.rollAcc",
)
N_TO_CONTROLLER = 10
CONTROLLER_READ = tuple(f"actuator[{i}].force" for i in range(1, 5))


@dataclass(frozen=True)
class Pair:
    label: str
    plant: Path
    controller: Path
    controller_integers: dict = field(default_factory=dict)


@dataclass
class Timing:
    """The repeats of one loop over one pair: wall-clock and CPU seconds."""

    pair: str
    loop: str
    steps: int
    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)

    def figures(self) -> dict[str, float]:
        return {"wall_median": statistics.median(self.wall), "wall_best": min(self.wall),
                "cpu_median": statistics.median(self.cpu), "cpu_best": min(self.cpu)}

    def us_per_step(self, seconds: float) -> float:
        return seconds / self.steps * 1e6


class Clock:
    """Wall-clock and process CPU time of a block."""

    def __enter__(self):
        self.wall0, self.cpu0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.wall0
        self.cpu = time.process_time() - self.cpu0


class Opened:
    """One instance of an FMU, instantiated and ready for its parameters."""

    def __init__(self, path: Path, workdir: Path, name: str):
        self.md = read_model_description(str(path), validate=False)
        unzip = workdir / path.stem
        if not unzip.exists():
            extract(str(path), unzipdir=str(unzip))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip),
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)

    def vrs(self, names) -> list[int]:
        missing = [n for n in names if n not in self.vr]
        if missing:
            raise SystemExit(f"fmpy_overhead: {self.md.coSimulation.modelIdentifier} lacks {', '.join(missing)}")
        return [self.vr[n] for n in names]

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def _open_pair(pair: Pair, workdir: Path) -> tuple[Opened, Opened]:
    plant = Opened(pair.plant, workdir, "plant")
    ctrl = Opened(pair.controller, workdir, "controller")
    for name, value in pair.controller_integers.items():
        ctrl.slave.setInteger(ctrl.vrs([name]), [value])
    for fmu in (plant, ctrl):
        fmu.slave.enterInitializationMode()
        fmu.slave.exitInitializationMode()
    return plant, ctrl


def loop_wrapper(plant: Opened, ctrl: Opened, n_steps: int, h: float) -> tuple[Clock, float]:
    """The README's loop through fmpy's list-based wrappers; returns (times, last body.az)."""
    p_out = plant.vrs(PLANT_READ)
    c_out = ctrl.vrs(CONTROLLER_READ)
    c_in = ctrl.vrs(PLANT_READ[:N_TO_CONTROLLER])
    p_in = plant.vrs(CONTROLLER_READ)
    p, c = plant.slave, ctrl.slave
    y_plant = []
    with Clock() as clock:
        for n in range(n_steps):
            t = n * h
            y_plant = p.getReal(p_out)
            y_ctrl = c.getReal(c_out)
            c.setReal(c_in, y_plant[:N_TO_CONTROLLER])
            p.setReal(p_in, y_ctrl)
            c.doStep(t, h)
            p.doStep(t, h)
    return clock, y_plant[PLANT_READ.index("body.az")] if y_plant else float("nan")


def loop_raw(plant: Opened, ctrl: Opened, n_steps: int, h: float) -> tuple[Clock, float]:
    """The same exchange on preallocated ctypes buffers (cfabc_study.master's way)."""
    def vr_array(vrs):
        return (fmi2ValueReference * len(vrs))(*vrs)

    p_out, c_out = vr_array(plant.vrs(PLANT_READ)), vr_array(ctrl.vrs(CONTROLLER_READ))
    c_in, p_in = vr_array(ctrl.vrs(PLANT_READ[:N_TO_CONTROLLER])), vr_array(plant.vrs(CONTROLLER_READ))
    y_plant, y_ctrl = (fmi2Real * len(PLANT_READ))(), (fmi2Real * len(CONTROLLER_READ))()
    n_p, n_c = len(PLANT_READ), len(CONTROLLER_READ)
    p_get, p_set, p_do = plant.slave.fmi2GetReal, plant.slave.fmi2SetReal, plant.slave.fmi2DoStep
    c_get, c_set, c_do = ctrl.slave.fmi2GetReal, ctrl.slave.fmi2SetReal, ctrl.slave.fmi2DoStep
    pc, cc = plant.slave.component, ctrl.slave.component
    with Clock() as clock:
        for n in range(n_steps):
            t = n * h
            p_get(pc, p_out, n_p, y_plant)
            c_get(cc, c_out, n_c, y_ctrl)
            # the first ten plant outputs are the controller's inputs, in order
            c_set(cc, c_in, N_TO_CONTROLLER, y_plant)
            p_set(pc, p_in, n_c, y_ctrl)
            c_do(cc, t, h, 1)
            p_do(pc, t, h, 1)
    return clock, y_plant[PLANT_READ.index("body.az")]


LOOPS = {"wrapper": loop_wrapper, "raw": loop_raw}


def run_once(pair: Pair, loop: str, n_steps: int, h: float, workdir: Path) -> tuple[Clock, float]:
    plant, ctrl = _open_pair(pair, workdir)
    try:
        return LOOPS[loop](plant, ctrl, n_steps, h)
    finally:
        ctrl.close()
        plant.close()


def measure(pairs: list[Pair], loops: list[str], repeats: int, duration: float, h: float,
            workdir: Path, verbose: bool = True) -> dict[tuple[str, str], Timing]:
    n_steps = round(duration / h)
    timings = {(p.label, loop): Timing(p.label, loop, n_steps) for p in pairs for loop in loops}
    for pair in pairs:  # warm-up: page in the libraries, fill caches
        run_once(pair, loops[0], min(n_steps, 1000), h, workdir)
    for r in range(repeats):
        for loop in loops:
            for pair in pairs:  # interleaved, so slow phases of a shared machine hit both
                clock, az = run_once(pair, loop, n_steps, h, workdir)
                if az != az:  # NaN: the run is broken, the timing meaningless
                    raise SystemExit(f"fmpy_overhead: {pair.label} returned NaN")
                timings[(pair.label, loop)].wall.append(clock.wall)
                timings[(pair.label, loop)].cpu.append(clock.cpu)
                if verbose:
                    print(f"  repeat {r + 1}/{repeats} {loop:<7} {pair.label:<7} {clock.wall:7.3f} s wall "
                          f"{clock.cpu:7.3f} s CPU (last body.az {az:+.4f})", flush=True)
    return timings


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="fmpy loop over our FMUs against trivial FMUs (prints figures)")
    ap.add_argument("--dist", type=Path, default=REPO / "dist", help="real FMUs (default: %(default)s)")
    ap.add_argument("--trivial", type=Path, default=REPO / "target" / "bench-fmus",
                    help="trivial FMUs (default: %(default)s; bench/package_trivial_fmus.py writes them)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default: 20)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step (default: 0.001)")
    ap.add_argument("--repeats", type=int, default=7, help="timed runs per pair and loop (default: 7)")
    ap.add_argument("--loops", default="wrapper,raw", help="comma list of wrapper,raw (default: both)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    loops = [s for s in args.loops.split(",") if s]
    if not loops or any(s not in LOOPS for s in loops):
        ap.error(f"--loops: choose from {', '.join(LOOPS)}")
    if args.repeats < 1 or not args.duration > 0 or not args.step > 0:
        ap.error("--repeats, --duration and --step must be positive")
    pairs = [
        Pair("trivial", args.trivial / "TrivialPlant.fmu", args.trivial / "TrivialController.fmu"),
        Pair("real", args.dist / "HeavyVehicle7Dof.fmu", args.dist / "CfabcController.fmu", {"mode": 2}),
    ]
    for pair in pairs:
        for path in (pair.plant, pair.controller):
            if not path.is_file():
                hint = ("bench/package_trivial_fmus.py" if pair.label == "trivial"
                        else "cargo run --release -p packaging")
                print(f"fmpy_overhead: FMU not found: {path} (build it with {hint})", file=sys.stderr)
                return 1

    print(f"fmpy overhead: {args.duration:g} s at {args.step * 1e3:g} ms, {args.repeats} repeats, "
          f"loops {', '.join(loops)}; Python {platform.python_version()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="fmpy-overhead-") as tmp:
        timings = measure(pairs, loops, args.repeats, args.duration, args.step, Path(tmp))

    report: dict = {"duration": args.duration, "step": args.step, "repeats": args.repeats,
                    "python": platform.python_version(), "loops": {}}
    print()
    print(f"{'loop':<8} {'pair':<8} {'CPU med s':>9} {'CPU best':>8} {'wall med':>8} {'wall best':>9} "
          f"{'us/step':>8} {'x real time':>11}")
    for loop in loops:
        entry: dict = {}
        for label in ("trivial", "real"):
            tm = timings[(label, loop)]
            f = tm.figures()
            entry[label] = {**f, "wall": tm.wall, "cpu": tm.cpu, "us_per_step": tm.us_per_step(f["cpu_median"])}
            print(f"{loop:<8} {label:<8} {f['cpu_median']:9.3f} {f['cpu_best']:8.3f} {f['wall_median']:8.3f} "
                  f"{f['wall_best']:9.3f} {tm.us_per_step(f['cpu_median']):8.2f} "
                  f"{args.duration / f['cpu_median']:11.1f}")
        triv, real = entry["trivial"], entry["real"]
        for key in ("cpu_median", "wall_median", "wall_best"):
            entry[f"ratio_{key}"] = real[key] / triv[key]
        entry["physics_us_per_step"] = real["us_per_step"] - triv["us_per_step"]
        report["loops"][loop] = entry
    print()
    for loop in loops:
        e = report["loops"][loop]
        verdict = "met" if e["ratio_cpu_median"] <= 1.15 else "MISSED"
        print(f"{loop:<8} real / trivial = {e['ratio_cpu_median']:.3f} (CPU time, median; wall clock "
              f"{e['ratio_wall_median']:.3f} median, {e['ratio_wall_best']:.3f} best); the FMUs' physics and "
              f"control law {e['physics_us_per_step']:.2f} us per step; goal <= 1.15: {verdict}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
