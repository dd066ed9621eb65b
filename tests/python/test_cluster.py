"""What a task carries to a worker and what it finds there (issue 18, ``cluster``), without a
second machine: files by content in the worker's own folder, the runner's version check,
tasks that read no path of the client's, and the rows the client keeps for a rerun.
tests/cluster/run.sh runs the same on a scheduler and workers that cannot see the checkout.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pandas as pd
import pytest
from cfabc_study import cluster, suite, sweep
from cfabc_study.suite_scenarios import load_scenario
from conftest import REPO
from test_sweep import FMUS, RUNNER, needs_fmus, needs_runner_or_cargo, run_sweep

needs_runner = pytest.mark.skipif(not RUNNER.is_file(), reason="target/release/cosim-run not built")


@pytest.fixture
def worker_folder(tmp_path, monkeypatch) -> Path:
    """A fresh worker: its own folder, nothing copied yet."""
    monkeypatch.setattr(cluster, "cache_folder", lambda: tmp_path / "worker")
    monkeypatch.setattr(cluster, "_copies", {})
    return tmp_path / "worker"


def ref_of(data: bytes, client_path: str) -> cluster.FileRef:
    return cluster.FileRef(client_path, Path(client_path).name, cluster.sha256(data), len(data))


def test_a_file_is_written_once_per_content_and_checked(worker_folder):
    data = b"PK\x03\x04 an archive"
    ref = ref_of(data, "/the/client/chose/plant.fmu")
    path = cluster.local_copy(ref, data)
    assert path == worker_folder / ref.sha256 / "plant.fmu" and path.read_bytes() == data
    written = path.stat().st_mtime_ns
    assert cluster.local_copy(ref, data) == path and path.stat().st_mtime_ns == written
    # the same content under another name sits beside it
    assert cluster.local_copy(dataclasses.replace(ref, name="ours.fmu"), data) == path.with_name("ours.fmu")
    # a damaged copy (another process's, say) is written again once this process has not checked it
    path.write_bytes(b"damaged")
    cluster._copies.clear()
    assert cluster.local_copy(ref, data).read_bytes() == data
    # bytes that are not what the client hashed are refused, and nothing is written
    other = ref_of(b"another file", "/the/client/chose/controller.fmu")
    with pytest.raises(cluster.ClusterError, match="not those the client sent"):
        cluster.local_copy(other, data)
    assert not (worker_folder / other.sha256).exists()


def test_a_task_sees_local_copies_and_reports_the_client_paths(worker_folder):
    data = b"PK\x03\x04 plant"
    ref = ref_of(data, "/the/client/chose/plant.fmu")
    local = cluster.on_worker(cluster.Remote((ref,)), {ref.sha256: data})
    assert local.runner is None  # a LocalCluster's task runs the client's runner
    copy = local.path(ref.path)
    assert Path(copy).parent.parent == worker_folder
    assert local.restore(f"cannot load FMU {copy}: bad") == f"cannot load FMU {ref.path}: bad"
    with pytest.raises(KeyError):  # never a fall-back to a path of the client's
        local.path("/the/client/chose/controller.fmu")
    with pytest.raises(cluster.ClusterError, match="plant.fmu did not arrive"):
        cluster.on_worker(cluster.Remote((ref,)), {})


def test_a_worker_refuses_a_runner_of_another_version_in_one_line(worker_folder, monkeypatch):
    monkeypatch.setattr(cluster, "_own_runner", lambda: ("/opt/cfabc/bin/cosim-run", "cosim-run 9.9.9"))
    local = cluster.on_worker(cluster.Remote((), "cosim-run 9.9.9", own_runner=True), {})
    assert local.runner == "/opt/cfabc/bin/cosim-run"
    with pytest.raises(cluster.ClusterError) as err:
        cluster.on_worker(cluster.Remote((), "cosim-run 0.1.0", own_runner=True), {})
    text = str(err.value)
    assert "\n" not in text and "runs cosim-run 9.9.9, the client cosim-run 0.1.0" in text


def test_the_workers_are_checked_before_any_run(monkeypatch):
    from dask.distributed import Client, LocalCluster

    # in-process workers: the patched lookup is theirs too
    monkeypatch.setattr(cluster, "_own_runner", lambda: ("/opt/cfabc/bin/cosim-run", "cosim-run 9.9.9"))
    with LocalCluster(n_workers=1, processes=False, dashboard_address=":0") as lc, Client(lc) as client:
        reports = cluster.check_workers(client, "cosim-run 9.9.9", 30)
        assert [r["version"] for r in reports.values()] == ["cosim-run 9.9.9"]
        with pytest.raises(cluster.ClusterError) as err:
            cluster.check_workers(client, "cosim-run 0.1.0", 30)
    assert "\n" not in str(err.value) and "install the same cfabc-study wheel" in str(err.value)
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as lc, Client(lc) as client:
        with pytest.raises(cluster.ClusterError, match=r"no worker joined the scheduler .* within 0.5 s"):
            cluster.check_workers(client, "cosim-run 0.1.0", 0.5)


def test_outside_a_checkout_the_runner_is_the_installed_one(tmp_path, monkeypatch):
    monkeypatch.setattr(cluster, "package_checkout", lambda: None)
    fake = tmp_path / "cosim-run"
    fake.write_text("#!/bin/sh\necho 'cosim-run 0.1.0'\n")
    fake.chmod(0o755)
    monkeypatch.setenv(cluster.RUNNER_VARIABLE, str(fake))
    assert sweep.find_runner(None, build=False) == fake
    assert cluster.worker_runner() == fake and cluster.runner_version(fake) == "cosim-run 0.1.0"
    monkeypatch.delenv(cluster.RUNNER_VARIABLE)
    monkeypatch.setattr(cluster.sysconfig, "get_path", lambda name: str(tmp_path / "nothing"))
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    with pytest.raises(sweep.SweepError, match="install the cfabc-study wheel, or pass --runner"):
        sweep.find_runner(None, build=False)
    with pytest.raises(cluster.ClusterError, match="install the cfabc-study wheel"):
        cluster.worker_runner()


def test_the_result_cache_gives_back_every_bit(tmp_path):
    cache = cluster.ResultCache(tmp_path / "cache")
    row = {"a": 0.1 + 0.2, "b": math.nan, "c": -1, "d": "x", "e": True, "f": 5e-324}
    cache.save("k", row)
    again = cache.load("k")
    assert again["a"] == 0.1 + 0.2 and math.isnan(again["b"]) and again["f"] == 5e-324
    assert {k: v for k, v in again.items() if k != "b"} == {k: v for k, v in row.items() if k != "b"}
    assert cache.saved == 1 and cache.load("missing") is None
    cache.path("k").write_text('{"a": 1')  # cut short while written by something else
    assert cache.load("k") is None


# --------------------------------------------------------------------------- tasks on the runner

@pytest.fixture
def shipped(tmp_path, worker_folder):
    """The FMUs as a client ships them, from paths the worker never sees."""
    client = tmp_path / "client"
    refs = [ref_of(p.read_bytes(), str(client / p.name)) for p in FMUS]
    blobs = {r.sha256: p.read_bytes() for r, p in zip(refs, FMUS, strict=True)}
    return client, cluster.Remote(tuple(refs)), blobs


@needs_fmus
@needs_runner
def test_a_sweep_task_runs_from_the_bytes_it_was_sent(shipped):
    client, remote, blobs = shipped
    plant, controller = (r.path for r in remote.files)
    scenario = sweep.Scenario(0, 2, 0.4, "C", 40.0, 3)
    row = sweep.run_scenario_remote(scenario, sweep.RunSettings(str(RUNNER), plant, controller, 0.5, 1e-3),
                                    remote, blobs)
    assert row["error"] == "" and row["peak_force"] > 0
    direct = sweep.run_scenario(scenario, sweep.RunSettings(str(RUNNER), str(FMUS[0]), str(FMUS[1]), 0.5, 1e-3))
    assert all(row[k] == direct[k] for k in sweep.METRICS)
    assert not client.exists()


@needs_fmus
@needs_runner
def test_a_suite_task_returns_its_series_and_writes_nothing_of_the_client(shipped, tmp_path):
    client, remote, blobs = shipped
    plant, controller = (r.path for r in remote.files)
    scenario = load_scenario(REPO / "scenarios" / "bump-right-20.toml")
    cfabc = suite.builtin_controllers(Path(controller))[2]
    task = suite.make_tasks([scenario], [cfabc], None, 0.5)[0]
    row = suite.run_task_remote(task, suite.Settings(str(RUNNER), plant, str(client / "series")), remote, blobs)
    data = row.pop(suite.SERIES_DATA)
    assert row["status"] == "ok" and row["series"] == task.series_name and data[:4] == b"PAR1"
    assert not client.exists()
    # the very bytes run_task writes on the client
    (tmp_path / "series").mkdir()
    here = dataclasses.replace(task, controller=dataclasses.replace(cfabc, path=str(FMUS[1])))
    direct = suite.run_task(here, suite.Settings(str(RUNNER), str(FMUS[0]), str(tmp_path / "series")))
    assert (tmp_path / "series" / task.series_name).read_bytes() == data
    assert all(row[k] == direct[k] for k in ("rms_az", "peak_force", "ride_height"))


@needs_fmus
@needs_runner_or_cargo
def test_a_sweep_keeps_its_rows_and_the_same_command_runs_only_what_is_missing(tmp_path):
    args = ["--load-ratios", "0,0.4", "--road-classes", "paper", "--speeds", "20", "--modes", "passive,cfabc",
            "--duration", "0.5", "--workers", "1", "--no-progress", "--out", str(tmp_path)]
    first = run_sweep(*args)
    assert first.returncode == 0, first.stderr[-2000:]
    table = pd.read_parquet(tmp_path / "sweep.parquet")
    kept = sorted((tmp_path / "cache").glob("*.json"))
    assert len(kept) == 4
    for path in kept[:2]:  # as if the first invocation had been cut short after two rows
        path.unlink()
    second = run_sweep(*args)
    assert second.returncode == 0, second.stderr[-2000:]
    assert "2 of 4 runs from" in second.stdout and "sweep: 2 runs in" in second.stdout
    again = pd.read_parquet(tmp_path / "sweep.parquet")
    physics = [c for c in table.columns if c not in ("wall_time", "real_time_factor", "task_seconds", "worker_pid")]
    pd.testing.assert_frame_equal(again[physics], table[physics], check_exact=True)
    assert len(list((tmp_path / "cache").glob("*.json"))) == 4

