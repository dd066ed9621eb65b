"""Sweep throughput on dask.distributed with 1 and 2 workers (scenarios per second).

    .venv/bin/python bench/sweep_throughput.py [--scenarios 8] [--duration 5] [--repeats 5] [--json OUT]

The same scenarios (a grid over load ratio and controller mode on the paper's road)
run through ``cfabc_study.sweep.run_on``, i.e. exactly what ``sweep`` does: one
task per scenario, each the native runner in a subprocess. Each worker count gets
its own LocalCluster, all started first (start-up is reported, not timed into the
throughput), each warmed up with one task per worker (imports, page cache); then
the timed sweeps of the worker counts alternate, so that a busy phase of a shared
machine hits all of them alike.
For reference the same scenarios also run without dask, one after another and in
1 and 2 lanes of plain threads (each waiting on its runner subprocess): the gap
between those and the dask figures is what dask costs, and the 2 / 1 lanes ratio
is what the machine itself allows two runner processes at once.
Goal: 2 workers at least 1.8 times the throughput of 1. This prints figures; it is
not a test and asserts nothing about them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "study"))

from cfabc_study import sweep  # noqa: E402  (needs the path above)


def scenarios(n: int) -> list[sweep.Scenario]:
    """n runs cycling through load ratios and the active modes on the paper's road."""
    loads, modes = (0.0, 0.2, 0.4, 0.6), (1, 2, 3, 0)
    return [sweep.Scenario(i, modes[(i // len(loads)) % len(modes)], loads[i % len(loads)], "paper", 20.0, 1 + i)
            for i in range(n)]


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


class CpuShare:
    """How much CPU other processes took while a block ran: the machine's busy time
    (/proc/stat) minus this process's and its waited-for children's (os.times: the
    runner subprocesses and the dask worker processes, once the cluster is closed)."""

    @staticmethod
    def _machine() -> tuple[float, float]:
        with open("/proc/stat") as f:
            ticks = [int(x) for x in f.readline().split()[1:9]]
        hz = os.sysconf("SC_CLK_TCK")
        idle = ticks[3] + ticks[4]
        return (sum(ticks) - idle) / hz, sum(ticks) / hz

    @staticmethod
    def _own() -> float:
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system

    def __enter__(self):
        self.busy0, self.total0 = self._machine()
        self.own0 = self._own()
        return self

    def __exit__(self, *exc):
        busy1, total1 = self._machine()
        self.available = total1 - self.total0
        self.others = max(0.0, (busy1 - self.busy0) - (self._own() - self.own0))
        self.others_percent = 100.0 * self.others / self.available if self.available > 0 else float("nan")


def bench_serial(runs: list[sweep.Scenario], settings: sweep.RunSettings, repeats: int) -> dict:
    seconds = []
    rows: list[dict] = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows = [sweep.run_scenario(s, settings) for s in runs]
        seconds.append(time.perf_counter() - t0)
    bad = [r["error"] for r in rows if r["error"]]
    if bad:
        raise SystemExit(f"sweep_throughput: a run failed: {bad[0]}")
    return {"seconds": seconds, "task_seconds": statistics.mean(r["task_seconds"] for r in rows),
            "runner_wall_time": statistics.mean(r["wall_time"] for r in rows)}


def bench_ceiling(counts: list[int], runs: list[sweep.Scenario], settings: sweep.RunSettings,
                  repeats: int) -> dict[int, list[float]]:
    """The same runs in w lanes of plain threads (each waiting on its runner
    subprocess), no dask: what the machine itself gives w parallel runner processes,
    the ceiling of any scheduler's speed-up."""
    out: dict[int, list[float]] = {w: [] for w in counts}
    for _ in range(repeats):
        for w in counts:
            with ThreadPoolExecutor(max_workers=w) as pool:
                t0 = time.perf_counter()
                rows = list(pool.map(lambda s: sweep.run_scenario(s, settings), runs))
                out[w].append(time.perf_counter() - t0)
            bad = [r["error"] for r in rows if r["error"]]
            if bad:
                raise SystemExit(f"sweep_throughput: a run failed: {bad[0]}")
    return out


def bench_workers(counts: list[int], runs: list[sweep.Scenario], settings: sweep.RunSettings,
                  repeats: int) -> dict[int, dict]:
    """Every worker count on its own LocalCluster, all up at once, the timed sweeps
    interleaved so that a busy phase of a shared machine hits every count alike."""
    out: dict[int, dict] = {}
    with ExitStack() as stack:
        clients = {}
        for w in counts:
            t0 = time.perf_counter()
            clients[w] = stack.enter_context(sweep.dask_client(workers=w))
            warm = [sweep.Scenario(10_000 + k, 2, 0.4, "paper", 20.0, 1) for k in range(w)]
            sweep.run_on(clients[w], warm, settings, show_progress=False)
            out[w] = {"startup": time.perf_counter() - t0, "seconds": [], "task_seconds": [], "pids": set()}
        for _ in range(repeats):
            for w, client in clients.items():
                t1 = time.perf_counter()
                rows = sweep.run_on(client, runs, settings, show_progress=False)
                out[w]["seconds"].append(time.perf_counter() - t1)
                bad = [r["error"] for r in rows if r["error"]]
                if bad:
                    raise SystemExit(f"sweep_throughput: a run failed: {bad[0]}")
                out[w]["task_seconds"] += [r["task_seconds"] for r in rows]
                out[w]["pids"] |= {r["worker_pid"] for r in rows}
    for r in out.values():
        r["workers_used"] = len(r.pop("pids"))
        r["mean_task_seconds"] = statistics.mean(r.pop("task_seconds"))
    return out


def measure(runs: list[sweep.Scenario], settings: sweep.RunSettings, counts: list[int], repeats: int) -> dict:
    """Every figure, printed as it comes; returns them for the JSON."""
    serial = bench_serial(runs, settings, repeats)
    s_best = min(serial["seconds"])
    print(f"  serial, no dask: {s_best:6.3f} s best ({len(runs) / s_best:6.2f} scenarios/s); per run "
          f"{serial['task_seconds'] * 1e3:.1f} ms in the subprocess, of which the runner's own "
          f"simulation {serial['runner_wall_time'] * 1e3:.1f} ms", flush=True)
    report: dict = {"scenarios": len(runs), "duration": settings.duration, "repeats": repeats,
                    "cores": sweep.default_workers(), "serial": serial, "workers": {}, "ceiling": {}}
    for w, seconds in bench_ceiling(counts, runs, settings, repeats).items():
        median = statistics.median(seconds)
        report["ceiling"][str(w)] = {"seconds": seconds, "median": median, "throughput_median": len(runs) / median}
        print(f"  {w} lane{'s' if w > 1 else ' '}, plain threads, no dask: {min(seconds):6.3f} s best, "
              f"{median:6.3f} s median ({len(runs) / median:6.2f} scenarios/s)", flush=True)
    for w, r in bench_workers(counts, runs, settings, repeats).items():
        best, median = min(r["seconds"]), statistics.median(r["seconds"])
        r.update(best=best, median=median, throughput_best=len(runs) / best, throughput_median=len(runs) / median)
        report["workers"][str(w)] = r
        print(f"  {w} worker{'s' if w > 1 else ' '}: {best:6.3f} s best, {median:6.3f} s median "
              f"({r['throughput_best']:6.2f} / {r['throughput_median']:6.2f} scenarios/s; "
              f"{r['workers_used']} used; {r['mean_task_seconds'] * 1e3:.1f} ms per task; "
              f"cluster up in {r['startup']:.1f} s)", flush=True)
    if "1" in report["workers"] and "2" in report["workers"]:
        one, two = report["workers"]["1"], report["workers"]["2"]
        report["speedup_best"] = two["throughput_best"] / one["throughput_best"]
        report["speedup_median"] = two["throughput_median"] / one["throughput_median"]
        verdict = "met" if report["speedup_median"] >= 1.8 else "MISSED"
        print(f"  2 / 1 workers: {report['speedup_median']:.2f}x (median), {report['speedup_best']:.2f}x (best); "
              f"goal >= 1.8: {verdict}; load average now {load_average()}")
        if "1" in report["ceiling"] and "2" in report["ceiling"]:
            c1, c2 = report["ceiling"]["1"], report["ceiling"]["2"]
            report["ceiling_speedup_median"] = c2["throughput_median"] / c1["throughput_median"]
            print(f"  the machine's own ceiling, 2 / 1 lanes without dask: {report['ceiling_speedup_median']:.2f}x "
                  f"(median)")
    report["load_average_end"] = load_average()
    return report



def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="sweep throughput with 1 and 2 dask workers (prints figures)")
    ap.add_argument("--scenarios", type=int, default=8, help="runs per sweep (default: 8)")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated s per run (default: 5)")
    ap.add_argument("--repeats", type=int, default=5, help="timed sweeps per worker count (default: 5)")
    ap.add_argument("--workers", default="1,2", help="worker counts (default: 1,2)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    counts = [int(w) for w in args.workers.split(",") if w]
    if args.scenarios < 1 or args.repeats < 1 or not args.duration > 0 or not counts or min(counts) < 1:
        ap.error("--scenarios, --repeats, --duration and --workers must be positive")
    try:
        runner = sweep.find_runner(None, build=True)
        dist = REPO / "dist"
        for fmu in ("HeavyVehicle7Dof.fmu", "CfabcController.fmu"):
            sweep.fmu_variable_names(dist / fmu)
    except sweep.SweepError as exc:
        print(f"sweep_throughput: {exc}", file=sys.stderr)
        return 1
    settings = sweep.RunSettings(str(runner), str(dist / "HeavyVehicle7Dof.fmu"), str(dist / "CfabcController.fmu"),
                                 args.duration, 1e-3)
    runs = scenarios(args.scenarios)
    print(f"sweep throughput: {len(runs)} scenarios of {args.duration:g} s, best and median of {args.repeats}; "
          f"{sweep.default_workers()} cores; load average {load_average()}", flush=True)

    with CpuShare() as share:
        report = measure(runs, settings, counts, args.repeats)
    report["others_cpu_percent"] = share.others_percent
    print(f"  other processes took {share.others:.1f} of the {share.available:.1f} CPU-seconds available "
          f"during the measurement ({share.others_percent:.0f} %)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
