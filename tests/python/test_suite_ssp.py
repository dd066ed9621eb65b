"""SSP systems as the plant and the controller of the suite and the sweep (issue 16, item 2).

The systems here are small SSP archives written by the test: one component, our own
plant (or controller) FMU from dist/, behind system connectors of the same names with
identity connections, so that a run through the system must equal the run of the bare
FMU bit for bit. The plant wrapper exposes every parameter of the FMU but the bump
profile's (``road.profile.*``), so the suite can run the random-road scenarios through it
and must report the event scenarios as not applicable, naming those parameters.

The runs need dist/*.fmu (``cargo run --release -p packaging``) and a cosim-run that
reads SSP (``cosim-run describe``); they are skipped, saying so, while it does not.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import pandas as pd
import pytest
from cfabc_study import suite, sweep, systems
from cfabc_study import suite_metrics as sm
from cfabc_study.suite_scenarios import load_scenario
from conftest import REPO

DIST = REPO / "dist"
PLANT = DIST / "HeavyVehicle7Dof.fmu"
CONTROLLER = DIST / "CfabcController.fmu"
SCENARIOS = REPO / "scenarios"
needs_fmus = pytest.mark.skipif(not (PLANT.is_file() and CONTROLLER.is_file()), reason="dist/*.fmu not built")

#: what the plant wrapper leaves out: the bump profile of the event scenarios
OMITTED = ("road.profile.start", "road.profile.length", "road.profile.height", "road.profile.side")
#: a scenario the wrapper can run (a random road with the 40 % overload) and one it cannot
RUNNABLE = ("paper",)
EVENT = "bump-both-20"
SHORT = "0.5"
BUILTIN = ("passive", "cbc", "cfabc", "cfabc-leso")


def run_suite(*args, timeout=900):
    env = dict(os.environ, PYTHONPATH=str(REPO / "study"))
    return subprocess.run([sys.executable, "-m", "cfabc_study", "suite", *args], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=timeout)


def suite_args(*args) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    suite.add_arguments(p)
    return p.parse_args(list(args))


def one_line_error(proc) -> str:
    assert proc.returncode != 0, proc.stdout[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


# --------------------------------------------------------------------------- writing wrappers

def wrapper_ssd(system: str, component: str, fmu_name: str, connectors: list[tuple[str, str, str]]) -> str:
    """An SSD of one component behind system connectors of the same names: (name, kind, type)
    with kind input / parameter (system -> component) or output / calculatedParameter
    (component -> system)."""
    q = quoteattr
    own = "".join(f"<ssd:Connector name={q(n)} kind={q(k)}><ssc:{t}/></ssd:Connector>" for n, k, t in connectors)
    links = []
    for name, kind, _ in connectors:
        if kind in ("input", "parameter"):
            links.append(f"<ssd:Connection startConnector={q(name)} endElement={q(component)} "
                         f"endConnector={q(name)}/>")
        else:
            links.append(f"<ssd:Connection startElement={q(component)} startConnector={q(name)} endConnector={q(name)}/>")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
            f'version="1.0" name={q(system)} generationTool="tests/python/test_suite_ssp.py">\n'
            f'<ssd:System name={q(system)}><ssd:Connectors>{own}</ssd:Connectors>\n'
            f'<ssd:Elements><ssd:Component name={q(component)} type="application/x-fmu-sharedlibrary" '
            f'source={q("resources/" + fmu_name)}><ssd:Connectors>{own}</ssd:Connectors></ssd:Component>'
            f'</ssd:Elements>\n<ssd:Connections>{"".join(links)}</ssd:Connections></ssd:System>\n'
            '</ssd:SystemStructureDescription>\n')


def write_wrapper(folder: Path, system: str, component: str, fmu: Path, connectors) -> Path:
    """The wrapper as a folder (SystemStructure.ssd beside resources/<fmu>)."""
    (folder / "resources").mkdir(parents=True)
    (folder / "resources" / fmu.name).write_bytes(fmu.read_bytes())
    (folder / systems.SSD).write_text(wrapper_ssd(system, component, fmu.name, connectors))
    return folder


def archive(folder: Path, path: Path) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(folder).as_posix())
    return path


def plant_connectors(omit=OMITTED) -> list[tuple[str, str, str]]:
    """Our interface of the plant: the actuator inputs, every output, every parameter but ``omit``."""
    info = suite.read_fmu(PLANT)
    out = [(n, "input", "Real") for n in suite.ACTUATORS]
    for v in info.variables.values():
        if v.causality in ("output", "parameter", "calculatedParameter") and v.name not in omit:
            out.append((v.name, v.causality, v.type))
    return out


def controller_connectors() -> list[tuple[str, str, str]]:
    """The controller's measurements and forces only: its mode and reference stay at their
    defaults (CFABC, terrain-following), which are those the suite sets for its own CFABC."""
    return [(n, "input", "Real") for n in suite.MEASUREMENTS] + [(n, "output", "Real") for n in suite.ACTUATORS]


@pytest.fixture(scope="module")
def wrappers(tmp_path_factory) -> dict[str, Path]:
    if not (PLANT.is_file() and CONTROLLER.is_file()):
        pytest.skip("dist/*.fmu not built")
    root = tmp_path_factory.mktemp("wrappers")
    plant_dir = write_wrapper(root / "Adapter", "Adapter", "truck", PLANT, plant_connectors())
    controller_dir = write_wrapper(root / "WrappedCfabc", "WrappedCfabc", "cfabc", CONTROLLER,
                                   controller_connectors())
    no_gq = write_wrapper(root / "NoGq", "NoGq", "truck", PLANT, plant_connectors((*OMITTED, "road.Gq")))
    return {"plant_dir": plant_dir, "plant": archive(plant_dir, root / "adapter.ssp"),
            "controller": archive(controller_dir, root / "wrapped-cfabc.ssp"),
            "no_gq": archive(no_gq, root / "no-gq.ssp")}


@pytest.fixture(scope="module")
def runner(wrappers) -> Path:
    """The runner, if it reads SSP (``cosim-run describe``); else the SSP runs are skipped."""
    path = sweep.find_runner(None, build=True)
    probe = subprocess.run([str(path), "describe", str(wrappers["plant"])], capture_output=True, text=True,
                           timeout=120)
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["no message"])[-1]
        pytest.skip(f"{path} does not describe SSP systems yet: {last}")
    return path


# --------------------------------------------------------------------------- no runner needed

def test_the_wrappers_are_valid_ssp(wrappers):
    import pyssp_standard
    from lxml import etree

    schema = etree.XMLSchema(etree.parse(str(Path(pyssp_standard.__file__).parent / "resources"
                                             / "SystemStructureDescription.xsd")))
    for key in ("plant", "controller"):
        with zipfile.ZipFile(wrappers[key]) as z:
            doc = etree.fromstring(z.read(systems.SSD))
        assert schema.validate(doc), (key, schema.error_log)


def test_a_folder_is_snapshotted_deterministically(wrappers, tmp_path):
    folder = wrappers["plant_dir"]
    first = systems.zip_folder(folder)
    os.utime(folder / systems.SSD, (1e9, 1e9))  # another time stamp, the same contents
    assert systems.zip_folder(folder) == first
    with zipfile.ZipFile(io.BytesIO(first)) as z:
        infos = z.infolist()
        names = [i.filename for i in infos]
        assert names == sorted(names) == [systems.SSD, f"resources/{PLANT.name}"]
        assert {i.date_time for i in infos} == {systems.ZIP_EPOCH}
        assert z.read(f"resources/{PLANT.name}") == PLANT.read_bytes()
    assert systems.is_system(folder) and systems.is_system(wrappers["plant"]) and not systems.is_system(PLANT)
    assert systems.snapshot_name(folder) == "Adapter.ssp"
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "linked").mkdir()
    (tmp_path / "linked" / systems.SSD).write_text("<x/>")
    (tmp_path / "linked" / "resources").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(systems.SspError, match="is a link to a folder"):
        systems.zip_folder(tmp_path / "linked")


@needs_fmus
def test_every_scenario_needs_the_measurements_and_the_forces():
    info = suite.read_fmu(PLANT)
    suite.qualify_plant(info)
    deaf = dataclasses.replace(info, variables={k: v for k, v in info.variables.items()
                                                if k not in ("body.z", "actuator[3].force")})
    with pytest.raises(suite.SuiteError, match=r"missing outputs body\.z; missing inputs actuator\[3\]\.force"):
        suite.qualify_plant(deaf)


@needs_fmus
def test_a_plant_fmu_lacking_a_scenario_parameter_cannot_run_that_scenario():
    info = suite.read_fmu(PLANT)
    bump, paper = load_scenario(SCENARIOS / f"{EVENT}.toml"), load_scenario(SCENARIOS / "paper.toml")
    assert suite.applicability(info, bump) == suite.applicability(info, paper) == ""
    lacking = dataclasses.replace(info, variables={k: v for k, v in info.variables.items()
                                                   if k not in (*OMITTED, "tire[2].force")})
    why = suite.applicability(lacking, bump)
    assert why == (f"plant {PLANT.name}: no parameter {', '.join(OMITTED)}; no output tire[2].force")
    assert suite.applicability(lacking, paper) == f"plant {PLANT.name}: no output tire[2].force"
    slow = dict(info.variables)
    slow["road.speed"] = dataclasses.replace(slow["road.speed"], max=5.0)  # paper: 20 km/h = 5.56 m/s
    why = suite.applicability(dataclasses.replace(info, variables=slow), paper)
    assert why == f"plant {PLANT.name}: road.speed = 5.55556 is outside the plant's range [-inf, 5.0]"


@needs_fmus
def test_the_plan_of_a_plant_fmu_lacking_the_profile_leaves_the_events_out(tmp_path):
    """The improvement for FMUs: a plant FMU without road.profile.* runs the random roads."""
    lacking = tmp_path / "lacking.fmu"
    with zipfile.ZipFile(PLANT) as src, zipfile.ZipFile(lacking, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = re.sub(rb'<ScalarVariable[^>]*name="road\.profile\.[^"]*".*?</ScalarVariable>\s*', b"", data,
                              flags=re.S)
            dst.writestr(info, data)
    plan = suite.plan_from_args(suite_args("--plant", str(lacking), "--scenarios", f"paper,{EVENT}",
                                           "--out", str(tmp_path / "out")))
    assert plan.not_applicable == {EVENT: f"plant lacking.fmu: no parameter {', '.join(OMITTED)}"}
    assert {t.scenario.name for t in plan.tasks} == {"paper", EVENT}  # rows for both, runs for one


def test_a_malformed_ssp_is_one_line(tmp_path):
    junk = tmp_path / "junk.ssp"
    junk.write_bytes(b"not a zip archive")
    proc = run_suite("--plant", str(junk), "--scenarios", "paper", "--out", str(tmp_path / "out"))
    line = one_line_error(proc)
    assert proc.returncode == 1 and "junk.ssp" in line and "cfabc-describe" not in line
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- through cosim-run

def test_a_broken_ssd_is_one_line(tmp_path, wrappers, runner):
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(wrappers["plant"]) as src, zipfile.ZipFile(broken, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            dst.writestr(info, data[: len(data) // 2] if info.filename == systems.SSD else data)
    for option in ("--plant", "--controller"):  # the command line's one line: test_a_malformed_ssp_is_one_line
        with pytest.raises(suite.SuiteError) as err:
            suite.plan_from_args(suite_args(option, str(broken), "--scenarios", "paper", "--out", str(tmp_path),
                                            "--runner", str(runner)))
        text = str(err.value)
        assert "\n" not in text and text.startswith(f"cannot describe {broken}: ") and "cfabc-describe" not in text


def test_describe_reads_a_folder_as_its_archive(wrappers, runner):
    folder = systems.describe(runner, wrappers["plant_dir"])
    packed = systems.describe(runner, wrappers["plant"])
    assert folder["kind"] == packed["kind"] == "ssp"
    assert folder["variables"] == packed["variables"]
    info = suite.read_fmu(wrappers["plant"], runner=lambda: runner)
    assert info.kind == "ssp" and info.model_identifier == "Adapter" and not info.python_fmu
    assert [c.model_identifier for c in info.components] == ["HeavyVehicle7Dof"]
    fmu = suite.read_fmu(PLANT)
    exposed = {n for n, _, _ in plant_connectors()}
    assert set(info.variables) == exposed and not exposed & set(OMITTED)
    assert {n: v.causality for n, v in info.variables.items()} == {n: k for n, k, _ in plant_connectors()}
    for name in ("road.speed", "body.mass", "suspension[3].lx", "road.seed"):  # starts from the component
        assert float(info.variables[name].start) == float(fmu.variables[name].start), name


def test_a_parameter_connector_that_feeds_nothing_is_not_exposed(wrappers, runner, tmp_path):
    """A system connector connected to nothing would swallow the scenario's value (cosim-run
    refuses to set it), so the scenarios that set it are not applicable either."""
    folder = tmp_path / "Dangling"
    write_wrapper(folder, "Dangling", "truck", PLANT, plant_connectors())
    ssd = (folder / systems.SSD).read_text()
    loose = "".join(f'<ssd:Connector name="{n}" kind="parameter"><ssc:Real/></ssd:Connector>' for n in OMITTED[:3])
    (folder / systems.SSD).write_text(ssd.replace("<ssd:System name=\"Dangling\"><ssd:Connectors>",
                                                  "<ssd:System name=\"Dangling\"><ssd:Connectors>" + loose, 1))
    plan = suite.plan_from_args(suite_args("--plant", str(folder), "--scenarios", f"paper,{EVENT}",
                                           "--out", str(tmp_path / "out"), "--runner", str(runner)))
    assert plan.not_applicable == {EVENT: (
        f"plant Dangling: no parameter {OMITTED[3]}; the parameter connectors "
        f"{', '.join(OMITTED[:3])} feed no component")}


def test_the_plan_snapshots_a_folder_system_as_its_zip(wrappers, runner, tmp_path):
    plan = suite.plan_from_args(suite_args("--plant", str(wrappers["plant_dir"]), "--scenarios", f"paper,{EVENT}",
                                           "--out", str(tmp_path), "--runner", str(runner)))
    assert plan.files["plant-Adapter.ssp"] == systems.zip_folder(wrappers["plant_dir"])
    assert plan.settings.plant == str((tmp_path / "fmus" / "plant-Adapter.ssp").resolve())
    assert list(plan.not_applicable) == [EVENT]
    assert plan.fmus["plant"]["kind"] == "ssp" and plan.fmus["plant"]["sha256"] == suite.digest(
        plan.files["plant-Adapter.ssp"])


@pytest.fixture(scope="module")
def suites(tmp_path_factory, wrappers, runner):
    """The suite with the SSP plant and an SSP controller; and the same tasks of our four
    strategies run one by one (``suite.run_task``, no cluster) with the bare plant FMU."""
    through = tmp_path_factory.mktemp("through-ssp")
    direct = tmp_path_factory.mktemp("direct")
    proc = run_suite("--plant", str(wrappers["plant"]), "--controller", str(wrappers["controller"]),
                     "--scenarios", ",".join([*RUNNABLE, EVENT]), "--max-duration", SHORT, "--no-progress",
                     "--workers", "1", "--out", str(through), "--runner", str(runner))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = pd.read_csv(through / "results.csv", keep_default_na=False, na_values=["nan", "NaN", ""],
                          float_precision="round_trip")
    (direct / "series").mkdir()
    settings = suite.Settings(str(runner), str(PLANT), str(direct / "series"))
    tasks = suite.make_tasks([load_scenario(SCENARIOS / f"{n}.toml") for n in RUNNABLE],
                             suite.builtin_controllers(CONTROLLER), None, float(SHORT))
    fmu = pd.DataFrame([suite.run_task(t, settings) for t in tasks])
    return through, results, proc, direct, fmu


def test_the_ssp_plant_runs_the_scenarios_it_can_bit_for_bit_like_the_fmu(suites):
    through, ssp, _, direct, fmu = suites
    ran = ssp[ssp["scenario"] != EVENT]
    assert (ran["status"] == "ok").all(), ran.loc[ran["status"] != "ok", ["scenario", "controller", "message"]]
    assert sorted(set(ran["controller"])) == sorted([*BUILTIN, "wrappedcfabc"])
    assert len(fmu) == len(RUNNABLE) * len(BUILTIN) and (fmu["status"] == "ok").all()
    ssp_rows = ran.set_index(["scenario", "controller"])
    for _, row in fmu.iterrows():
        other = ssp_rows.loc[(row["scenario"], row["controller"])]
        for k in sm.METRICS:
            assert other[k] == row[k], (row["scenario"], row["controller"], k, other[k], row[k])
        a = pd.read_parquet(through / "series" / other["series"])
        b = pd.read_parquet(direct / "series" / row["series"])
        assert list(a.columns) == list(b.columns)
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    # behaviour, not only bookkeeping: the overload of the paper scenario sags the passive truck
    paper = fmu[(fmu["scenario"] == "paper") & (fmu["controller"] == "passive")].iloc[0]
    assert paper["ride_height"] < -1e-3 and paper["peak_force"] == 0


def test_an_ssp_controller_runs_like_the_fmu_it_wraps(suites):
    _, ssp, _, _, _ = suites
    rows = ssp[ssp["scenario"] != EVENT].set_index(["scenario", "controller"])
    for scenario in RUNNABLE:
        wrapped, ours = rows.loc[(scenario, "wrappedcfabc")], rows.loc[(scenario, "cfabc")]
        assert bool(wrapped["external"]) and not bool(ours["external"])
        for k in sm.METRICS:
            assert wrapped[k] == ours[k], (scenario, k)


def test_a_scenario_the_ssp_plant_cannot_run_is_not_applicable(suites):
    through, ssp, proc, _, _ = suites
    event = ssp[ssp["scenario"] == EVENT]
    assert len(event) == len(BUILTIN) + 1
    assert (event["status"] == suite.STATUS_NOT_APPLICABLE).all() and event["series"].fillna("").eq("").all()
    expected = f"plant adapter.ssp: no parameter {', '.join(OMITTED)}"
    assert (event["message"] == expected).all(), event["message"].tolist()
    assert event[list(sm.METRICS)].isna().all().all()
    assert f"{EVENT}: not applicable: {expected}" in proc.stdout
    meta = json.loads((through / "suite.json").read_text())
    assert meta["runs"] == len(RUNNABLE) * (len(BUILTIN) + 1) and meta["failed"] == 0
    assert meta["not_applicable"] == {EVENT: expected}
    report = (through / "report.md").read_text()
    section = report.split("## Not applicable", 1)[1].split("\n## ", 1)[0]
    assert f"| `{EVENT}` | {expected} |" in section
    assert "## Failed runs" not in report
    block = report.split(f"\n### {EVENT}\n", 1)[1].split("\n### ", 1)[0]
    assert block.count("| not applicable |") == len(BUILTIN) + 1
    assert "SSP system of truck (HeavyVehicle7Dof, FMI 2.0)" in report
    assert not (through / "figures" / f"trace-{EVENT}.png").exists()  # nothing ran to draw


def test_the_snapshot_holds_the_archives_that_ran(suites, wrappers):
    through, ssp, _, _, _ = suites
    snapshot = through / "fmus"
    assert (snapshot / "plant-adapter.ssp").read_bytes() == wrappers["plant"].read_bytes()
    assert (snapshot / "wrappedcfabc-wrapped-cfabc.ssp").read_bytes() == wrappers["controller"].read_bytes()
    meta = json.loads((through / "suite.json").read_text())
    assert meta["fmus"]["plant"]["sha256"] == suite.digest(wrappers["plant"].read_bytes())
    assert meta["fmus"]["wrappedcfabc"]["kind"] == "ssp"


# --------------------------------------------------------------------------- the sweep

def test_the_sweep_runs_an_ssp_plant_like_the_fmu(wrappers, runner):
    scenario = sweep.Scenario(0, 2, 0.4, "C", 40.0, 3)
    rows = {}
    for key, plant in (("ssp", wrappers["plant"]), ("fmu", PLANT)):
        settings = sweep.RunSettings(str(runner), str(plant), str(CONTROLLER), 0.5, 1e-3)
        rows[key] = sweep.run_scenario(scenario, settings)
        assert rows[key]["error"] == "", rows[key]["error"]
    for k in sweep.METRICS:
        assert rows["ssp"][k] == rows["fmu"][k], k
    assert rows["fmu"]["peak_force"] > 0


def test_the_sweep_refuses_a_plant_without_a_design_variable(wrappers, runner, tmp_path):
    args = sweep.build_parser().parse_args(["--plant", str(wrappers["no_gq"]), "--runner", str(runner),
                                            "--out", str(tmp_path)])
    with pytest.raises(sweep.SweepError, match=r"plant no-gq.ssp has no road\.Gq \(the sweep sets"):
        sweep.plan_from_args(args)
    args = sweep.build_parser().parse_args(["--plant", str(wrappers["plant"]), "--runner", str(runner),
                                            "--set", "plant:road.profile.start=3", "--out", str(tmp_path)])
    with pytest.raises(sweep.SweepError, match=r"road\.profile\.start: no such variable in plant"):
        sweep.plan_from_args(args)
    ok = sweep.build_parser().parse_args(["--plant", str(wrappers["plant"]), "--runner", str(runner),
                                          "--set", "plant:road.n0=0.1", "--out", str(tmp_path)])
    assert sweep.plan_from_args(ok).settings.plant == str(wrappers["plant"].resolve())

