"""Checks of tests/cluster/run.sh: what the workers see, and tables compared bit for bit.

    check.py workers ADDRESS CHECKOUT N     N workers, none of which sees the checkout
    check.py same sweep|suite|sensitivity A B
    check.py rows SWEEP_OUT N               N rows, each scenario once, none failed
    check.py one-line STDERR_FILE TEXT...   exactly one line, holding every TEXT
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

#: columns that say when and where a run ran, not what it computed
TIMING = {"wall_time", "real_time_factor", "task_seconds", "worker_pid", "computed_at", "cached"}
TABLES = {"sweep": "sweep.parquet", "suite": "results.parquet", "sensitivity": "sensitivity_runs.parquet"}


def fail(message: str) -> None:
    print(f"check.py: FAILED: {message}", file=sys.stderr)
    raise SystemExit(1)


def seen_by_worker(checkout: str) -> dict:
    """Runs on a worker: where its package and runner are, and what it sees of the checkout."""
    import os
    import shutil

    import cfabc_study
    from cfabc_study import cluster

    root = Path(checkout)
    return {"package": cfabc_study.__file__, "runner": str(cluster.worker_runner()),
            "checkout": sorted(os.listdir(root)) if root.is_dir() else None,
            "dist": (root / "dist").exists(), "cargo": shutil.which("cargo")}


def workers(address: str, checkout: str, n: str) -> None:
    from dask.distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(int(n), timeout=60)
        seen = client.run(seen_by_worker, checkout)
    if len(seen) != int(n):
        fail(f"{len(seen)} workers, expected {n}")
    for worker, facts in sorted(seen.items()):
        inside = [k for k in ("package", "runner") if facts[k].startswith(checkout.rstrip("/") + "/")]
        if facts["checkout"] or facts["dist"] or inside:
            fail(f"worker {worker} sees the checkout: {facts}")
        print(f"    worker {worker}: cfabc_study {facts['package']}, runner {facts['runner']}, "
              f"{checkout} empty, cargo {facts['cargo'] or 'absent'}")


def bits_equal(a: pd.Series, b: pd.Series) -> bool:
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        return np.array_equal(a.to_numpy(np.float64).view(np.uint64), b.to_numpy(np.float64).view(np.uint64))
    return a.dtype == b.dtype and a.equals(b)


def same(kind: str, a: str, b: str) -> None:
    ta, tb = (pd.read_parquet(Path(x) / TABLES[kind]) for x in (a, b))
    if list(ta.columns) != list(tb.columns) or len(ta) != len(tb):
        fail(f"{kind}: tables differ in shape: {ta.shape} {tb.shape}")
    columns = [c for c in ta.columns if c not in TIMING]
    differ = [c for c in columns if not bits_equal(ta[c], tb[c])]
    if differ:
        fail(f"{kind}: columns {differ} differ between {a} and {b}")
    extra = ""
    if kind == "suite":  # every time series, byte for byte
        names = sorted(p.name for p in (Path(a) / "series").glob("*.parquet"))
        if names != sorted(p.name for p in (Path(b) / "series").glob("*.parquet")) or not names:
            fail("suite: the series files differ")
        for name in names:
            if (Path(a) / "series" / name).read_bytes() != (Path(b) / "series" / name).read_bytes():
                fail(f"suite: series/{name} differs")
        for table in ("metrics.csv", "scores.csv"):
            if (Path(a) / table).read_bytes() != (Path(b) / table).read_bytes():
                fail(f"suite: {table} differs")
        extra = f", {len(names)} series files and metrics.csv, scores.csv byte for byte"
    print(f"    {kind}: {len(ta)} rows x {len(columns)} columns bit for bit equal{extra} "
          f"(not compared: {', '.join(sorted(TIMING & set(ta.columns)))})")


def rows(out: str, n: str) -> None:
    table = pd.read_parquet(Path(out) / "sweep.parquet")
    if len(table) != int(n) or sorted(table["scenario"]) != list(range(int(n))):
        fail(f"{out}: {len(table)} rows, scenarios {sorted(table['scenario'])}, expected each of 0..{int(n) - 1} once")
    if (table["error"] != "").any():
        fail(f"{out}: failed rows: {table.loc[table['error'] != '', 'error'].tolist()}")
    by_pid = table.groupby("worker_pid").size().to_dict()
    print(f"    {out}: {len(table)} rows, each scenario once, none failed; rows by worker pid: {by_pid}")


def one_line(path: str, *texts: str) -> None:
    lines = Path(path).read_text().strip().splitlines()
    if len(lines) != 1 or not all(t in lines[0] for t in texts):
        fail(f"stderr is not one line holding {texts}: {lines}")
    print(f"    stderr: {lines[0]}")


if __name__ == "__main__":
    commands = {"workers": workers, "same": same, "rows": rows, "one-line": one_line}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        fail(__doc__)
    commands[sys.argv[1]](*sys.argv[2:])
    # The verdict is printed. Skip the interpreter's teardown: pyarrow's thread pool was seen
    # to abort in it now and then ("terminate called without an active exception", SIGABRT
    # after a table compared equal), which says nothing about the cluster under test.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
