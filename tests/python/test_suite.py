"""The scenario suite (``python -m cfabc_study suite``): scenario files, the plant's
bump profile, the interface check, and the whole suite with controllers nobody here
tuned (the PythonFMU skyhook of the swap tests, the modal PID of modal_pid/, and a
controller that fails mid-run), with short runs.

The FMU parts need dist/*.fmu (``cargo run --release -p packaging``) and the native
runner (built by the suite with cargo if target/release/cosim-run is missing).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cfabc_study import metrics as mt
from cfabc_study import suite, suite_metrics, suite_scenarios
from cfabc_study.suite_scenarios import ScenarioError, load_folder, load_scenario
from conftest import REPO

from fmu_helpers import PLANT_FMU, Instance, Unzipped, build_pythonfmu

DIST = REPO / "dist"
SCENARIOS = REPO / "scenarios"
FMUS = [DIST / "HeavyVehicle7Dof.fmu", DIST / "CfabcController.fmu"]
needs_fmus = pytest.mark.skipif(not all(p.is_file() for p in FMUS), reason="dist/*.fmu not built")
RUNNER = REPO / "target" / "release" / "cosim-run"
needs_runner = pytest.mark.skipif(not RUNNER.is_file() and not (REPO / "runner" / "Cargo.toml").is_file(),
                                  reason="no runner and no runner crate")
HERE = Path(__file__).resolve().parent
SOURCES = {"Skyhook": HERE / "skyhook" / "skyhook.py", "ModalPid": HERE / "modal_pid" / "modal_pid.py",
           "Failing": HERE / "failing" / "failing.py"}
#: the simulated seconds of each run in the whole-suite test: long enough for the front
#: wheels to pass the events at 20 km/h (they reach them at 1.8 s)
SHORT = 2.5


def run_suite(*args, timeout=1800):
    env = dict(os.environ, PYTHONPATH=str(REPO / "study"))
    return subprocess.run([sys.executable, "-m", "cfabc_study", "suite", *args], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=timeout)


def assert_one_line_error(proc, *fragments):
    assert proc.returncode != 0, proc.stdout[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for frag in fragments:
        assert frag in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------------------- scenario files

def test_every_scenario_file_loads_and_the_suite_covers_the_issue():
    scenarios = load_folder(SCENARIOS)
    assert len(scenarios) == len(list(SCENARIOS.glob("*.toml"))) + len(list(SCENARIOS.glob("*.json")))
    by_name = {s.name: s for s in scenarios}
    paper = by_name["paper"]
    assert (paper.road.gq, paper.road.speed_kmh, paper.load.ratio, paper.load.time) == (2560e-6, 20.0, 0.4, 0.0)
    random = [s for s in scenarios if s.group == "random-road"]
    points = {(s.road.road_class, s.road.speed_kmh, s.load.ratio) for s in random}
    assert points == {(c, v, r) for c in "ABCDE" for v in (20.0, 40.0, 60.0) for r in (0.0, 0.4)}
    for s in random:
        lo, hi = s.road.class_bounds
        assert (lo, hi) == suite_scenarios.ISO8608_BOUNDS[s.road.road_class]
        # the class mean: bounds are a factor 4 apart and ISO 8608's mean is their geometric mean
        assert lo <= s.road.gq <= hi and s.road.gq == pytest.approx(hi / 2)
    events = {(s.road.event, s.road.side, s.road.speed_kmh) for s in scenarios if s.group == "discrete-event"}
    assert events == {(e, side, v) for e, side in (("bump", "both"), ("bump", "right"), ("pothole", "left"))
                      for v in (20.0, 40.0)}
    for s in scenarios:
        if s.group == "discrete-event":
            assert s.road.shape == "half-sine" and s.road.length > 0 and s.load.ratio == 0
            assert (s.road.height > 0) == (s.road.event == "bump")
    step = by_name["load-step"]
    assert (step.load.ratio, step.load.time, step.load.x, step.load.y) == (0.4, 5.0, 0.0, 0.0)
    offset = by_name["offset-load"]
    assert offset.load.time == 5.0 and offset.load.x != 0 and offset.load.y != 0


def test_plant_values_of_a_random_road_and_an_event():
    paper = load_scenario(SCENARIOS / "paper.toml")
    v = paper.plant_values(seed=7)
    assert v["road.source"] == 0 and v["road.seed"] == 7 and v["road.Gq"] == 2560e-6
    assert v["road.speed"] == 20.0 / 3.6 and v["load.ratio"] == 0.4
    assert paper.plant_values()["road.seed"] == 1
    pothole = load_scenario(SCENARIOS / "pothole-left-40.toml").plant_values()
    assert pothole["road.source"] == 2 and pothole["road.profile.side"] == 2
    assert pothole["road.profile.height"] == -0.05 and pothole["road.profile.length"] == 0.6
    assert "road.seed" not in pothole and "road.Gq" not in pothole


def test_json_and_toml_describe_the_same_scenario(tmp_path):
    import tomllib

    data = tomllib.loads((SCENARIOS / "bump-right-20.toml").read_text())
    path = tmp_path / "bump-right-20.json"
    path.write_text(json.dumps(data))
    assert load_scenario(path) == load_scenario(SCENARIOS / "bump-right-20.toml")


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD_FILES = [
    ("iso-c-40-nominal", ('gq = 256e-6', 'gq = 600e-6'), "road.gq: 0.0006 m3 is outside class C"),
    ("iso-c-40-nominal", ('class_bounds = [128e-6, 512e-6]', 'class_bounds = [100e-6, 512e-6]'),
     "road.class_bounds: [0.0001, 0.000512] are not the ISO 8608 bounds of class C"),
    ("iso-c-40-nominal", ('class = "C"', 'class = "Z"'), "road.class: 'Z' is not one of A, B"),
    ("iso-c-40-nominal", ('seed = 1 ', 'seed = 1.5 '), "road.seed: must be a whole number"),
    ("iso-c-40-nominal", ('speed_kmh = 40.0', 'speed_kmh = "fast"'), "road.speed_kmh: must be a number"),
    ("iso-c-40-nominal", ('speed_kmh = 40.0', 'speed_kmh = 0.0'), "road.speed_kmh: 0 is not in (0, 300]"),
    ("iso-c-40-nominal", ('nc = 0.011', 'nc = 0.011\ncolour = "red"'), "road.colour: unknown key"),
    ("iso-c-40-nominal", ('correlation = 0.6', 'correlation = 1.5'), "road.correlation: 1.5 is not in [-1, 1]"),
    ("iso-c-40-nominal", ('name = "iso-c-40-nominal"', 'name = "iso-c-40"'),
     "scenario.name: 'iso-c-40' must equal the file name 'iso-c-40-nominal'"),
    ("iso-c-40-nominal", ('step = 0.001', 'step = 0.003'), "scenario.duration: 20 s is not a whole number of steps"),
    ("iso-c-40-nominal", ('group = "random-road"\n', ''), "scenario.group: missing"),
    ("iso-c-40-nominal", ('[load]', '[loads]'), "unknown table [loads]"),
    ("iso-c-40-nominal", ('ratio = 0.0', 'ratio = -1.0'), "load.ratio: -1 is not in (-1, 1]"),
    ("iso-c-40-nominal", ('x = 0.0', 'x = 0.0 0'), "not valid TOML"),
    ("bump-right-20", ('side = "right"', 'side = "middle"'), "road.side: 'middle' is not one of both, right, left"),
    ("bump-right-20", ('height = 0.06', 'height = -0.06'), "road.height: -0.06 is not in (0, 1]"),
    ("bump-right-20", ('height = 0.06', 'depth = 0.06'), "road.depth: a bump has a height, not a depth"),
    ("bump-right-20", ('shape = "half-sine"', 'shape = "square"'), "road.shape: 'square' is not one of half-sine"),
    ("pothole-left-20", ('length = 0.6', 'length = 0.0'), "road.length: 0 is not in (0, 100]"),
    ("load-step", ('time = 5.0', 'time = 25.0'), "load.time: 25 s is not before the end of the run (20 s)"),
]


@pytest.mark.parametrize("stem, edit, message", BAD_FILES, ids=[m.split(":")[0] for _, _, m in BAD_FILES])
def test_a_bad_file_is_one_line_naming_file_and_key(tmp_path, stem, edit, message):
    path = tmp_path / f"{stem}.toml"
    path.write_text(_edit((SCENARIOS / f"{stem}.toml").read_text(), *edit))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    text = str(err.value)
    assert "\n" not in text and text.startswith(str(path)), text
    assert message in text, text


def test_bad_json_and_duplicates(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"scenario": {"name": "broken",}')
    with pytest.raises(ScenarioError, match=r"broken.json: not valid JSON: .* \(line 1\)"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="ends in .toml or .json"):
        load_scenario(tmp_path / "paper.yaml")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ScenarioError, match="no scenario files"):
        load_folder(tmp_path / "empty")
    twin = tmp_path / "twins"
    twin.mkdir()
    (twin / "paper.toml").write_text((SCENARIOS / "paper.toml").read_text())
    (twin / "paper.json").write_text(json.dumps(__import__("tomllib").loads((SCENARIOS / "paper.toml").read_text())))
    with pytest.raises(ScenarioError, match="scenario 'paper' is also defined in"):
        load_folder(twin)
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        suite_scenarios.select(load_folder(SCENARIOS), ["paper", "nope"])
    assert {s.group for s in suite_scenarios.select(load_folder(SCENARIOS), ["discrete-event"])} == {
        "discrete-event"}


def test_the_command_refuses_a_bad_scenario_folder_in_one_line(tmp_path):
    (tmp_path / "paper.toml").write_text(_edit((SCENARIOS / "paper.toml").read_text(), "gq = 2560e-6", "gq = 1e-3"))
    proc = run_suite("--scenario-dir", str(tmp_path), "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "paper.toml: road.gq: 0.001 m3 is outside class E")
    assert proc.returncode == 1 and not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, fragment", [
    (("--scenarios", "paper,nope"), "unknown scenario 'nope'"),
    (("--seeds", "x"), "invalid seeds"),
    (("--max-duration", "-1"), "must be positive"),
    (("--workers", "2", "--scheduler", "tcp://127.0.0.1:1"), "not with --scheduler"),
    (("--plant", "/no/such/plant.fmu"), "FMU not found: /no/such/plant.fmu"),
])
def test_bad_options_are_one_line(args, fragment, tmp_path):
    proc = run_suite(*args, "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, fragment)


# --------------------------------------------------------------------------- the bump profile

def _plant_road(h: float, steps: int, every: int, **parameters) -> np.ndarray:
    """road[1..4].z of the plant alone after every `every` steps of h (t_n = n h)."""
    plant = Unzipped.open(PLANT_FMU)
    try:
        p = Instance(plant, "profile").initialize(**parameters)
        names = [f"road[{i}].z" for i in (1, 2, 3, 4)]
        rows = []
        for n in range(steps):
            p.slave.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
            if (n + 1) % every == 0:
                rows.append(p.reals(names))
        p.free()
        return np.array(rows)
    finally:
        plant.remove()


BUMP = {"road.source": 2, "road.speed": 20 / 3.6, "road.profile.start": 3.0, "road.profile.length": 1.0,
        "road.profile.height": 0.06, "road.profile.side": 0, "load.ratio": 0.0}


@needs_fmus
def test_the_bump_follows_its_formula():
    """At the road grid points (the 1 ms communication points) the front wheels' road is
    H sin(pi (s - s0) / L) with s = v t; the rear wheels see it one wheelbase later."""
    road = _plant_road(1e-3, 2500, 1, **BUMP)
    t = np.arange(1, 2501) * 1e-3
    v, s0, length, height = BUMP["road.speed"], BUMP["road.profile.start"], 1.0, 0.06

    def formula(s):
        u = (s - s0) / length
        return np.where((u > 0) & (u < 1), height * np.sin(np.pi * np.clip(u, 0, 1)), 0.0)

    np.testing.assert_allclose(road[:, 0], formula(v * t), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(road[:, 0], road[:, 1])  # both tracks
    assert road[:, 0].max() > 0.0599
    # rear: a wheelbase (4.8 m) behind, interpolated between grid points (error < 1e-5 m)
    np.testing.assert_allclose(road[:, 2], formula(v * t - 4.8), rtol=0, atol=1e-5)
    assert road[:, 2].max() > 0.059


@needs_fmus
def test_the_bump_is_bit_identical_for_1_ms_and_0_37_ms_steps():
    # 37 ms = 37 steps of 1 ms = 100 steps of 0.37 ms; 2.5 s covers front and rear wheels
    a = _plant_road(1e-3, 37 * 67, 37, **{**BUMP, "road.profile.side": 1})
    b = _plant_road(0.37e-3, 100 * 67, 100, **{**BUMP, "road.profile.side": 1})
    np.testing.assert_array_equal(a, b)
    assert a[:, 0].max() > 0.05 and a[:, 2].max() > 0.05  # the right wheels met it
    assert not a[:, 1].any() and not a[:, 3].any()  # the left ones did not


# --------------------------------------------------------------------------- the interface check

def fake_fmu(path: Path, variables: list[tuple[str, str, str | None]], version: str = "2.0") -> Path:
    """An FMU holding only a model description: (name, causality, unit) Real variables."""
    rows = []
    for i, (name, causality, unit) in enumerate(variables, start=1):
        unit_attr = f' unit="{unit}"' if unit else ""
        if version.startswith("2"):
            rows.append(f'<ScalarVariable name="{name}" valueReference="{i}" causality="{causality}">'
                        f'<Real{unit_attr} start="0"/></ScalarVariable>')
        else:
            rows.append(f'<Float64 name="{name}" valueReference="{i}" causality="{causality}"{unit_attr} start="0"/>')
    xml = (f'<?xml version="1.0"?><fmiModelDescription fmiVersion="{version}" modelName="Fake" '
           f'generationTool="test"><CoSimulation modelIdentifier="Fake"/>'
           f'<ModelVariables>{"".join(rows)}</ModelVariables></fmiModelDescription>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml)
    return path


ACTUATORS = [(f"actuator[{i}].force", "output", "N") for i in (1, 2, 3, 4)]


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_controller_that_speaks_the_interface_qualifies(tmp_path, version):
    path = fake_fmu(tmp_path / "ok.fmu", ACTUATORS + [("body.vz", "input", "m/s"), ("body.roll", "input", "rad"),
                                                       ("gain", "parameter", None)], version)
    assert suite.qualify_controller(suite.read_fmu(path)) == (["body.vz", "body.roll"], [])


@pytest.mark.parametrize("variables, fragments", [
    (ACTUATORS, ["missing inputs", "body.z", "suspension[4].deflection"]),
    (ACTUATORS[:2] + ACTUATORS[3:] + [("body.vz", "input", "m/s")], ["missing output actuator[3].force"]),
    (ACTUATORS + [("body.vz", "input", "km/h")], ["body.vz is in km/h, not m/s"]),
    ([(n, c, "kN") if n == "actuator[2].force" else (n, c, u) for n, c, u in ACTUATORS]
     + [("body.z", "input", "m")], ["actuator[2].force is in kN, not N"]),
], ids=["no-measurement", "no-actuator-3", "wrong-unit-in", "wrong-unit-out"])
def test_a_controller_lacking_something_is_refused_by_name(tmp_path, variables, fragments):
    path = fake_fmu(tmp_path / "bad.fmu", variables)
    with pytest.raises(suite.SuiteError) as err:
        suite.qualify_controller(suite.read_fmu(path))
    text = str(err.value)
    assert "\n" not in text and "bad.fmu does not speak the interface" in text
    for frag in fragments:
        assert frag in text, text


@needs_fmus
def test_the_command_refuses_a_missing_controller_in_one_line(tmp_path):
    proc = run_suite("--controller", "/no/such/controller.fmu", "--out", str(tmp_path / "out"))
    assert_one_line_error(proc, "FMU not found: /no/such/controller.fmu")


@needs_fmus
def test_the_command_refuses_a_controller_lacking_an_input_in_one_line(tmp_path):
    path = fake_fmu(tmp_path / "deaf.fmu", ACTUATORS)
    proc = run_suite("--controller", str(path), "--scenarios", "paper", "--out", str(tmp_path / "out"))
    line = assert_one_line_error(proc, "deaf.fmu does not speak the interface", "missing inputs", "body.z")
    assert proc.returncode == 1 and "interface.md" in line
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_not_an_fmu(tmp_path):
    path = tmp_path / "x.fmu"
    path.write_bytes(b"not a zip")
    with pytest.raises(suite.SuiteError, match="cannot read .*x.fmu as an FMU"):
        suite.read_fmu(path)


def test_the_runner_error_line_becomes_status_time_and_message():
    row = suite.parse_failure("cosim-run: error: controller Failing: fmi2DoStep returned Fatal at t = 0.05 s: "
                              "the FMU logged no message")
    assert (row["failed_fmu"], row["fmi_status"], row["fail_time"]) == ("controller", "Fatal", 0.05)
    assert row["message"] == "fmi2DoStep: the FMU logged no message"
    other = suite.parse_failure("cosim-run: error: cannot instantiate controller X: boom")
    assert other["status"] == "error" and math.isnan(other["fail_time"]) and "boom" in other["message"]


# --------------------------------------------------------------------------- the whole suite

@pytest.fixture(scope="module")
def external_fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("external")
    fmus = {}
    for model, source in SOURCES.items():
        proc = build_pythonfmu(source, out)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        fmus[model] = out / f"{model}.fmu"
    return fmus


@pytest.fixture(scope="module")
def whole_suite(tmp_path_factory, external_fmus):
    out = tmp_path_factory.mktemp("suite")
    docs = tmp_path_factory.mktemp("docs")
    proc = run_suite("--controller", *(str(p) for p in external_fmus.values()), "--max-duration", str(SHORT),
                     "--out", str(out), "--docs", str(docs))
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    results = pd.read_csv(out / "results.csv", keep_default_na=False, na_values=["nan", "NaN", ""],
                          float_precision="round_trip")
    return out, docs, proc, results


@needs_fmus
@needs_runner
def test_every_scenario_runs_with_every_controller(whole_suite):
    out, _, proc, results = whole_suite
    scenarios = load_folder(SCENARIOS)
    # its output is a pipe: the progress comes as a few lines, not as frames of a bar
    assert re.search(r"^(\d+) of \1 done \(100 %", proc.stdout, re.M) and "\r" not in proc.stdout
    expected = {"passive", "cbc", "cfabc", "cfabc-leso", "skyhook", "modalpid", "failing"}
    assert set(results["controller"]) == expected
    for c in expected:
        assert sorted(results.loc[results["controller"] == c, "scenario"]) == sorted(s.name for s in scenarios), c
    good = results[results["controller"] != "failing"]
    assert (good["status"] == "ok").all(), good.loc[good["status"] != "ok", ["scenario", "controller", "message"]]
    assert (good["duration"] == SHORT).all()
    # behaviour, not just bookkeeping: passive pushes nothing, the others do, and both
    # external laws ride better than passive in the paper's scenario
    assert (good.loc[good["controller"] == "passive", "peak_force"] == 0).all()
    assert (good.loc[good["controller"] != "passive", "peak_force"] > 0).all()
    paper = good[good["scenario"] == "paper"].set_index("controller")
    for c in ("skyhook", "modalpid", "cfabc"):
        assert paper.loc[c, "rms_az"] < 0.9 * paper.loc["passive", "rms_az"], c


@needs_fmus
@needs_runner
def test_a_controller_failing_mid_run_is_reported_and_the_suite_finishes(whole_suite):
    out, _, proc, results = whole_suite
    failing = results[results["controller"] == "failing"]
    assert len(failing) == len(load_folder(SCENARIOS))
    odd = failing.loc[failing["status"] != "error", ["scenario", "status", "message"]]
    assert odd.empty, odd.to_string()
    assert (failing["failed_fmu"] == "controller").all() and (failing["fmi_status"] == "Fatal").all()
    assert (failing["fail_time"] == 0.05).all()  # Failing's fault.time
    assert failing["message"].str.contains("fmi2DoStep").all()
    report = (out / "report.md").read_text()
    section = report.split("## Failed runs", 1)[1].split("\n## ", 1)[0]
    assert section.count("| Failing |") == len(failing)
    assert "| Failing | paper | 1 | error | controller | Fatal | 0.05 |" in section
    assert "Failing in paper: error at t = 0.05 s" in proc.stdout


def recompute(series: pd.DataFrame, step: float) -> dict[str, float]:
    """The metrics from a saved series, written out again here (the weighting filters are the
    study's, tested in test_study_metrics.py)."""
    t = series["time"].to_numpy()
    col = lambda n: series[n].to_numpy()  # noqa: E731
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    defl = np.column_stack([col(f"suspension[{i}].deflection") for i in (1, 2, 3, 4)])
    forces = np.column_stack([col(f"actuator[{i}].force") for i in (1, 2, 3, 4)])
    wk = mt.weight(col("body.az"), 1 / step, mt.WK)
    first = series.iloc[0]
    lx = np.array([first[f"suspension[{i}].lx"] for i in (1, 2, 3, 4)])
    ly = np.array([first[f"suspension[{i}].ly"] for i in (1, 2, 3, 4)])
    a, b, w = lx.max(), -lx.min(), ly.max()  # CG to front and rear axle, half track
    front = np.where(lx > 0, (b + first["load.x"]) / (a + b), (a - first["load.x"]) / (a + b))
    side = np.where(ly > 0, (w + first["load.y"]) / (2 * w), (w - first["load.y"]) / (2 * w))
    extra = first["load.ratio"] * first["body.mass"] * 9.81 * front * side
    on = (t >= first["load.time"])[:, None]
    static = np.array([first[f"tire[{i}].staticLoad"] for i in (1, 2, 3, 4)])
    dyn = np.column_stack([col(f"tire[{i}].force") for i in (1, 2, 3, 4)]) - on * extra
    last = t >= t[-1] - min(5.0, t[-1] / 2) - 1e-9
    return {
        "rms_az": rms(col("body.az")), "rms_pitch_acc": rms(col("body.pitchAcc")),
        "rms_roll_acc": rms(col("body.rollAcc")), "wk_az": rms(wk),
        "we_pitch": rms(mt.weight(col("body.pitchAcc"), 1 / step, mt.WE)),
        "we_roll": rms(mt.weight(col("body.rollAcc"), 1 / step, mt.WE)),
        "vdv_z": float((np.sum(wk ** 4) * step) ** 0.25), "peak_az": float(np.abs(col("body.az")).max()),
        "travel_used": float(np.abs(defl).max() / first["suspension.travelLimit"]),
        "tyre_load": float(np.sqrt(np.mean((dyn / (static + on * extra)) ** 2, axis=0)).max()),
        "peak_force": float(np.abs(forces).max()), "saturation": float(np.mean((np.abs(forces) >= 79999.92).any(1))),
        "ride_height": float(defl.mean(axis=1)[last].mean()), "mean_pitch": float(col("body.pitch")[last].mean()),
        "mean_roll": float(col("body.roll")[last].mean()),
    }


def report_cells(report: str, scenario: str) -> dict[str, list[str]]:
    """controller label -> the cells of the scenario's metric table in report.md."""
    block = report.split(f"\n### {scenario}\n", 1)[1].split("\n### ", 1)[0].split("\n## ", 1)[0]
    rows = [ln for ln in block.splitlines() if ln.startswith("| ") and not ln.startswith("| controller")]
    return {cells[0]: cells[1:] for cells in ([c.strip() for c in ln.strip("|").split("|")] for ln in rows)}


@needs_fmus
@needs_runner
def test_the_report_numbers_are_those_of_the_saved_series(whole_suite):
    out, docs, _, results = whole_suite
    report = (out / "report.md").read_text()
    keys = list(suite_metrics.METRICS)
    ok = results[results["status"] == "ok"]
    recomputed = {}
    for _, row in ok.iterrows():
        series = pd.read_parquet(out / "series" / row["series"])
        assert len(series) == round(row["duration"] / row["step"]) + 1
        again = recompute(series, row["step"])
        for k in keys:
            assert row[k] == pytest.approx(again[k], rel=1e-12, abs=1e-15), (row["scenario"], row["controller"], k)
        recomputed[(row["scenario"], row["controller"])] = again
    labels = dict(zip(results["controller"], results["label"]))
    for scenario in sorted(set(results["scenario"])):
        cells = report_cells(report, scenario)
        passive = recomputed[(scenario, "passive")]
        for c, label in labels.items():
            if (scenario, c) not in recomputed:
                assert cells[label][0].startswith("failed"), (scenario, c)
                continue
            row = ok[(ok["scenario"] == scenario) & (ok["controller"] == c)].iloc[0]
            for k, cell in zip(keys, cells[label]):
                m = suite_metrics.METRICS[k]
                value, _, ratio = cell.partition(" (")
                assert value == m.fmt.format(row[k] * m.scale), (scenario, c, k, cell)
                expected = suite_metrics.normalised(k, recomputed[(scenario, c)][k], passive[k])
                if ratio == "ratio not defined)":  # passive's value is zero or below the floor
                    assert m.normalise is not None and not math.isfinite(expected), (scenario, c, k)
                elif ratio:
                    assert float(ratio.rstrip(")")) == pytest.approx(expected, abs=0.0051), (scenario, c, k)
                else:  # every normalised metric says its ratio or why there is none
                    assert m.normalise is None, (scenario, c, k)
    # the score table: geometric means of the ratios over the scenarios
    score = report.split("## Score", 1)[1].split("By scenario group", 1)[0]
    for c in ("cfabc", "skyhook", "modalpid"):
        line = next(ln for ln in score.splitlines() if ln.startswith(f"| {labels[c]} |"))
        shown = [float(x) for x in re.findall(r"\| ([0-9.]+) \(n = \d+\)", line)]
        for k, value in zip(suite_metrics.HEADLINE, shown):
            ratios = [suite_metrics.normalised(k, recomputed[(s, c)][k], recomputed[(s, "passive")][k])
                      for s in set(results["scenario"])]
            ratios = [r for r in ratios if math.isfinite(r)]
            assert value == pytest.approx(float(np.exp(np.mean(np.log(ratios)))), abs=0.0051), (c, k)
    # docs/suite.md carries the same tables
    assert report_cells((docs / "suite.md").read_text(), "paper") == report_cells(report, "paper")


@needs_fmus
@needs_runner
def test_figures_and_tables_are_written(whole_suite):
    out, docs, _, _ = whole_suite
    for name in ("results.csv", "results.parquet", "metrics.csv", "scores.csv", "suite.json", "report.md"):
        assert (out / name).stat().st_size > 0, name
    events = [s.name for s in load_folder(SCENARIOS) if s.group == "discrete-event"]
    pngs = ["heatmap.png"] + [f"bars-{g}.png" for g in suite_scenarios.GROUPS] + [f"trace-{e}.png" for e in events]
    for folder in (out / "figures", docs / "suite"):
        for name in pngs:
            assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", folder / name
    for md, root in ((out / "report.md", out), (docs / "suite.md", docs)):
        for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md.read_text()):
            assert (root / link).is_file(), (md, link)
    meta = json.loads((out / "suite.json").read_text())
    assert meta["runs"] == 7 * len(load_folder(SCENARIOS)) and meta["failed"] == len(load_folder(SCENARIOS))


@needs_fmus
@needs_runner
def test_seeds_and_an_existing_scheduler(tmp_path, whole_suite):  # after whole_suite: the runner is built
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        proc = run_suite("--scheduler", cluster.scheduler_address, "--scenarios", "iso-a-20-nominal,bump-both-20",
                         "--seeds", "3-4", "--max-duration", "0.5", "--no-progress", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert cluster.scheduler_address in proc.stdout
    results = pd.read_csv(tmp_path / "results.csv")
    random = results[results["scenario"] == "iso-a-20-nominal"]
    assert sorted(random["seed"]) == [3] * 4 + [4] * 4  # each seed with each of our four strategies
    assert (results.loc[results["scenario"] == "bump-both-20", "seed"] == -1).sum() == 4  # seedless: once
    # different seeds, different roads; the scenario's metric is their mean
    passive = random[random["controller"] == "passive"].set_index("seed")
    assert passive.loc[3, "rms_az"] != passive.loc[4, "rms_az"]
    per_scenario = pd.read_csv(tmp_path / "metrics.csv").set_index(["scenario", "controller"])
    assert per_scenario.loc[("iso-a-20-nominal", "passive"), "rms_az"] == pytest.approx(passive["rms_az"].mean())


@needs_fmus
@needs_runner
@pytest.mark.skipif(not (DIST / "fmi3" / "HeavyVehicle7Dof.fmu").is_file(), reason="dist/fmi3 not built")
def test_the_fmi3_pair_scores_like_the_fmi2_pair(tmp_path, whole_suite):  # after whole_suite: runner built
    tables = {}
    for fmi in ("2", "3"):
        proc = run_suite("--fmi", fmi, "--scenarios", "bump-right-20,iso-b-40-overload", "--max-duration", "2.5",
                         "--no-progress", "--out", str(tmp_path / fmi))
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
        tables[fmi] = pd.read_csv(tmp_path / fmi / "results.csv", float_precision="round_trip")
    assert (tables["3"]["status"] == "ok").all() and len(tables["3"]) == 8
    for k in suite_metrics.METRICS:  # one library serves both standards: the same bits
        np.testing.assert_array_equal(tables["2"][k].to_numpy(), tables["3"][k].to_numpy(), err_msg=k)
    # and the same numbers as the whole suite's FMI 2.0 runs of those scenarios
    _, _, _, results = whole_suite
    whole = results.set_index(["scenario", "controller"])
    for _, row in tables["3"].iterrows():
        assert row["rms_az"] == whole.loc[(row["scenario"], row["controller"]), "rms_az"]
