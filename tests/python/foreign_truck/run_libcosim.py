"""Runs an SSP archive in libcosim (libcosimpy) and writes the recorded variables as CSV.

    python run_libcosim.py SYSTEM.ssp OUT.csv --step 0.001 --stop 5 \
        [--set controller.mode=2] [--record truck.Chassis.Heave ...]

Run as its own process by the tests: libcosim and the PythonFMU components then live and
die outside pytest. Values are written with repr() (round-trip exact). The rows are the
communication points t_1 .. t_N after each step (the last-value observer). libcosim's
time is an integer count of nanoseconds; the FMUs see t_n = ns / 1e9 and the step size
t_{n+1} - t_n in doubles (what ``time`` here repeats for t_n).
"""

from __future__ import annotations

import argparse
import csv
import sys

from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("ssp")
    ap.add_argument("out")
    ap.add_argument("--step", type=float, required=True)
    ap.add_argument("--stop", type=float, required=True)
    ap.add_argument("--set", action="append", default=[], help="component.variable=value (Integer or Real)")
    ap.add_argument("--record", action="append", default=[], help="component.variable (Real)")
    args = ap.parse_args(argv)
    log_output_level(CosimLogLevel.WARNING)

    step_ns = round(args.step * 1e9)
    steps = round(args.stop / args.step)
    execution = CosimExecution.from_ssp_file(args.ssp, step_size=step_ns)
    variables = {}
    for info in execution.slave_infos():
        name = info.name.decode()
        for v in execution.slave_variables(info.index):
            variables[f"{name}.{v.name.decode()}"] = (info.index, v.reference, v.type)

    def lookup(name):
        if name not in variables:
            raise SystemExit(f"run_libcosim: no variable {name} in {args.ssp}")
        return variables[name]

    for item in args.set:
        name, _, text = item.partition("=")
        index, reference, kind = lookup(name)
        if kind == CosimVariableType.INTEGER.value:
            execution.integer_initial_value(index, reference, int(text))
        elif kind == CosimVariableType.REAL.value:
            execution.real_initial_value(index, reference, float(text))
        else:
            raise SystemExit(f"run_libcosim: {name} is neither Integer nor Real")

    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    recorded = [lookup(name) for name in args.record]
    for name, (_, _, kind) in zip(args.record, recorded):
        if kind != CosimVariableType.REAL.value:
            raise SystemExit(f"run_libcosim: {name} is not Real")
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *args.record])
        for _ in range(steps):
            if not execution.step(1):
                raise SystemExit(f"run_libcosim: the step failed at {execution.status().current_time} ns")
            time_ns = execution.status().current_time
            row = [observer.last_real_values(index, [reference])[0] for index, reference, _ in recorded]
            w.writerow([repr(time_ns / 1e9), *map(repr, row)])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
