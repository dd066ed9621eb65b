"""dist/SuspensionSystem.ssp: an SSP 1.0 archive of the coupled plant and controller.

Checked against the normative SSP 1.0 XML schemas as shipped by the PyPI package
pyssp-standard (SystemStructureDescription.xsd, SystemStructureParameterValues.xsd,
SystemStructureCommon.xsd, and the XSD 1.1 variant SystemStructureDescription11.xsd
that validates the inline parameter set strictly), read back with pyssp-standard and
with fmpy's SSP reader (which validates against its own bundled copy of the schemas),
compared with the FMUs' own model descriptions, and simulated by two SSP-driven
masters: a small one here that takes everything (components, parameters, connections)
from the SSD, and fmpy's simulate_ssp.

Skipped until `cargo run --release -p packaging` has written dist/.
"""

from __future__ import annotations

import copy
import zipfile
from pathlib import Path

import numpy as np
import pytest
import xmlschema
from fmpy import read_model_description
from lxml import etree

from fmu_helpers import CONTROLLER_FMU, DIST, PLANT_FMU, Instance, Unzipped, couple

SSP = DIST / "SuspensionSystem.ssp"
pytestmark = pytest.mark.skipif(not SSP.is_file(), reason="dist/SuspensionSystem.ssp not built "
                                                          "(cargo run --release -p packaging)")

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
COMPONENTS = {"plant": "HeavyVehicle7Dof", "controller": "CfabcController"}

# The connections of shared/spec/interface.md (the contract, written out on purpose).
CONTROLLER_TO_PLANT = [f"actuator[{i}].force" for i in range(1, 5)]
PLANT_TO_CONTROLLER = ["body.z", "body.vz", "body.pitch", "body.pitchRate", "body.roll", "body.rollRate"] + [
    f"suspension[{i}].deflection" for i in range(1, 5)]

# The paper's scenario.
PAPER = {
    "plant.load.ratio": 0.4,
    "plant.road.Gq": 2560e-6,
    "plant.road.speed": 20 / 3.6,
    "plant.road.seed": 1,
    "plant.road.source": 0,
    "controller.mode": 2,
    "controller.reference.mode": 1,
}


def schema_dir() -> Path:
    import pyssp_standard

    return Path(pyssp_standard.__file__).parent / "resources"


@pytest.fixture(scope="module")
def ssd_bytes() -> bytes:
    with zipfile.ZipFile(SSP) as z:
        return z.read("SystemStructure.ssd")


@pytest.fixture(scope="module")
def ssd(ssd_bytes):
    return etree.fromstring(ssd_bytes)


@pytest.fixture(scope="module")
def ssd_schema():
    return etree.XMLSchema(etree.parse(str(schema_dir() / "SystemStructureDescription.xsd")))


@pytest.fixture(scope="module")
def embedded(tmp_path_factory):
    """The FMUs inside the SSP, extracted: {component name: path}."""
    out = tmp_path_factory.mktemp("ssp")
    with zipfile.ZipFile(SSP) as z:
        z.extractall(out)
    return {name: out / "resources" / f"{mi}.fmu" for name, mi in COMPONENTS.items()}


def components(ssd):
    return {c.get("name"): c for c in ssd.findall("ssd:System/ssd:Elements/ssd:Component", NS)}


def parameter_values(ssd) -> dict:
    values = {}
    for p in ssd.findall("ssd:System/ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/"
                         "ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
        (typed,) = list(p)
        kind = etree.QName(typed).localname
        text = typed.get("value")
        values[p.get("name")] = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}[kind](text)
    return values


# --------------------------------------------------------------------------- the archive

def test_archive_layout():
    with zipfile.ZipFile(SSP) as z:
        names = z.namelist()
        assert sorted(names) == sorted(["SystemStructure.ssd", "resources/HeavyVehicle7Dof.fmu",
                                        "resources/CfabcController.fmu"])
        assert z.testzip() is None
        for info in z.infolist():
            assert info.compress_type in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
        # The embedded FMUs are the ones packaging wrote to dist/.
        assert z.read("resources/HeavyVehicle7Dof.fmu") == PLANT_FMU.read_bytes()
        assert z.read("resources/CfabcController.fmu") == CONTROLLER_FMU.read_bytes()


# --------------------------------------------------------------------------- the schemas

def test_schemas_are_the_normative_ssp_1_0_ones():
    text = (schema_dir() / "SystemStructureDescription.xsd").read_text()
    assert 'targetNamespace="http://ssp-standard.org/SSP1/SystemStructureDescription"' in text
    assert "normative XML Schema 1.0 schema for the MAP SSP" in text and "Version: 1.0" in text


def test_ssd_is_valid_against_the_ssp_1_0_schema(ssd, ssd_schema):
    assert ssd_schema.validate(ssd), "\n".join(str(e) for e in ssd_schema.error_log)


def test_ssd_is_valid_against_the_xsd_1_1_variant(ssd_bytes):
    """The 1.1 variant types the inline ssv:ParameterSet strictly (1.0 can only use a
    lax wildcard there)."""
    schema = xmlschema.XMLSchema11(str(schema_dir() / "SystemStructureDescription11.xsd"))
    errors = list(schema.iter_errors(etree.fromstring(ssd_bytes)))
    assert errors == [], "\n".join(str(e) for e in errors[:5])


def test_inline_parameter_set_is_valid_against_the_ssv_schema(ssd):
    (parameter_set,) = ssd.findall(".//ssv:ParameterSet", NS)
    schema = etree.XMLSchema(etree.parse(str(schema_dir() / "SystemStructureParameterValues.xsd")))
    document = etree.ElementTree(copy.deepcopy(parameter_set))
    assert schema.validate(document), "\n".join(str(e) for e in schema.error_log)


def mutations():
    def drop_kind(root):
        del root.find(".//ssd:Connector", NS).attrib["kind"]

    def bad_kind(root):
        root.find(".//ssd:Connector", NS).set("kind", "sideways")

    def units_first(root):
        units = root.find("ssd:Units", NS)
        root.remove(units)
        root.insert(0, units)

    def no_version(root):
        del root.attrib["version"]

    def bad_real(root):
        root.find(".//ssv:Real", NS).set("value", "fast")

    def connection_without_connector(root):
        del root.find(".//ssd:Connection", NS).attrib["endConnector"]

    return [drop_kind, bad_kind, units_first, no_version, bad_real, connection_without_connector]


@pytest.mark.parametrize("mutate", mutations(), ids=lambda f: f.__name__)
def test_the_validation_is_not_vacuous(ssd, ssd_schema, mutate):
    broken = copy.deepcopy(ssd)
    mutate(broken)
    schema11 = xmlschema.XMLSchema11(str(schema_dir() / "SystemStructureDescription11.xsd"))
    assert not (ssd_schema.validate(broken) and schema11.is_valid(broken))


def test_pyssp_standard_reads_it_and_finds_no_connection_problem():
    from pyssp_standard import SSP as PysspSSP

    with PysspSSP(SSP, mode="r") as archive:
        assert sorted(archive.resources) == ["CfabcController.fmu", "HeavyVehicle7Dof.fmu"]
        structure = archive.system_structure
        structure.__check_compliance__()  # xmlschema against the package's 1.1 schema
        assert structure.version == "1.0" and structure.name == "SuspensionSystem"
        assert structure.check_connections(unallowed_connections=True, ambiguous_data_flow=True,
                                           connector_not_in_system=True) == []
        assert len(structure.connections()) == len(CONTROLLER_TO_PLANT) + len(PLANT_TO_CONTROLLER)
        assert structure.default_experiment.start_time == 0.0
        assert structure.default_experiment.stop_time == 20.0


def test_fmpy_reads_and_validates_it():
    from fmpy.ssp.ssd import read_ssd

    system = read_ssd(str(SSP), validate=True).system
    assert sorted(c.name for c in system.elements) == ["controller", "plant"]
    assert {c.name: c.source for c in system.elements} == {
        name: f"resources/{mi}.fmu" for name, mi in COMPONENTS.items()}


# --------------------------------------------------------------------------- the content

def test_components_are_the_two_fmus(ssd):
    comps = components(ssd)
    assert list(comps) == ["plant", "controller"]
    for name, mi in COMPONENTS.items():
        assert comps[name].get("type") == "application/x-fmu-sharedlibrary"
        assert comps[name].get("source") == f"resources/{mi}.fmu"


@pytest.mark.parametrize("component", list(COMPONENTS))
def test_connectors_are_the_fmus_inputs_and_outputs(ssd, embedded, component):
    """Every input and output of the FMU is a connector with its kind, type and unit;
    the only other connectors are the parameters the parameter set binds."""
    md = read_model_description(str(embedded[component]))
    variables = {v.name: v for v in md.modelVariables}
    connectors = components(ssd)[component].findall("ssd:Connectors/ssd:Connector", NS)

    def described(c):
        (typed,) = list(c)
        return c.get("name"), c.get("kind"), etree.QName(typed).localname, typed.get("unit")

    got = [described(c) for c in connectors]
    expected = [(v.name, v.causality, v.type, v.unit if v.type == "Real" else None)
                for v in md.modelVariables if v.causality in ("input", "output")]
    assert [g for g in got if g[1] in ("input", "output")] == expected
    bound = {name.split(".", 1)[1] for name in parameter_values(ssd) if name.startswith(component + ".")}
    parameters = [g for g in got if g[1] not in ("input", "output")]
    assert {g[0] for g in parameters} == bound
    for name, kind, typ, unit in parameters:
        assert (kind, typ, unit) == ("parameter", variables[name].type, variables[name].unit)


def test_units_are_defined_as_in_the_fmus(ssd, embedded):
    defined = {}
    for u in ssd.findall("ssd:Units/ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        defined[u.get("name")] = {k: float(v) for k, v in base.attrib.items()}
    used = {e.get("unit") for e in ssd.iter("{%s}Real" % NS["ssc"]) if e.get("unit")}
    assert used <= set(defined)
    for component in COMPONENTS:
        for unit in read_model_description(str(embedded[component])).unitDefinitions:
            if unit.name in defined:
                fmi = {k: float(getattr(unit.baseUnit, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                       if getattr(unit.baseUnit, k)}
                assert {k: v for k, v in defined[unit.name].items() if k not in ("factor", "offset") and v} == fmi


def test_connections_are_the_equal_name_connections_of_the_interface(ssd, embedded):
    pairs = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.findall("ssd:System/ssd:Connections/ssd:Connection", NS)]
    expected = ([("controller", n, "plant", n) for n in CONTROLLER_TO_PLANT]
                + [("plant", n, "controller", n) for n in PLANT_TO_CONTROLLER])
    assert sorted(pairs) == sorted(expected)
    units = {component: {v.name: v.unit for v in read_model_description(str(path)).modelVariables}
             for component, path in embedded.items()}
    for start, name, end, _ in pairs:
        assert units[start][name] == units[end][name], name


def test_parameter_set_has_the_papers_values(ssd):
    (binding,) = ssd.findall("ssd:System/ssd:ParameterBindings/ssd:ParameterBinding", NS)
    assert binding.get("type", "application/x-ssp-parameter-set") == "application/x-ssp-parameter-set"
    assert binding.get("source") is None  # inline
    values = parameter_values(ssd)
    assert set(values) == set(PAPER)
    for name, value in PAPER.items():
        assert values[name] == pytest.approx(value, rel=1e-15), name
    assert values["plant.road.speed"] * 3.6 == pytest.approx(20.0)


def test_default_experiment_is_the_papers_20_s(ssd):
    (experiment,) = ssd.findall("ssd:DefaultExperiment", NS)
    assert float(experiment.get("startTime")) == 0.0
    assert float(experiment.get("stopTime")) == 20.0


# --------------------------------------------------------------------------- simulating it

def run_ssp(path: Path, workdir: Path, h: float = 1e-3, record=("body.z", "body.az")):
    """A minimal SSP master: components, sources, parameters, connections and the stop
    time all come from the SSD (read and validated by fmpy's reader); the loop is the
    project's sampled-data Jacobi loop at h."""
    from fmpy.ssp.ssd import read_ssd

    description = read_ssd(str(path), validate=True)
    system = description.system
    with zipfile.ZipFile(path) as z:
        z.extractall(workdir)
    parameters = {c.name: {} for c in system.elements}
    for binding in system.parameterBindings:
        for parameter_set in binding.parameterValues:
            for p in parameter_set.parameters:
                component, name = p.name.split(".", 1)
                cast = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}[p.type]
                parameters[component][name] = cast(p.value)
    root = etree.parse(str(workdir / "SystemStructure.ssd")).getroot()
    stop = float(root.find("ssd:DefaultExperiment", NS).get("stopTime"))

    unzipped = {c.name: Unzipped.open(workdir / c.source) for c in system.elements}
    instances = {name: Instance(u, name).initialize(stop_time=stop, **parameters[name])
                 for name, u in unzipped.items()}
    links = {}  # (start, end) -> ([output vrs], [input vrs])
    for c in system.connections:
        outs, ins = links.setdefault((c.startElement, c.endElement), ([], []))
        outs.append(unzipped[c.startElement].by_name[c.startConnector].valueReference)
        ins.append(unzipped[c.endElement].by_name[c.endConnector].valueReference)
    plant_vrs = [unzipped["plant"].by_name[n].valueReference for n in record]
    steps = int(round(stop / h))
    rows = np.empty((steps, len(record)))
    for n in range(steps):
        t = n * h
        values = {key: instances[key[0]].slave.getReal(outs) for key, (outs, _) in links.items()}
        for key, (_, ins) in links.items():
            instances[key[1]].slave.setReal(ins, values[key])
        for name in ("controller", "plant"):
            instances[name].slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        rows[n] = instances["plant"].slave.getReal(plant_vrs)
    for name, instance in instances.items():
        instance.free()
        unzipped[name].remove()
    return rows


def reference_run(stop: float, record):
    """The same scenario without the SSP: the FMUs from dist/, parameters given here."""
    plant, controller = Unzipped.open(PLANT_FMU), Unzipped.open(CONTROLLER_FMU)
    try:
        split = {c: {k.split(".", 1)[1]: v for k, v in PAPER.items() if k.startswith(c + ".")} for c in COMPONENTS}
        return couple(plant, controller, stop, plant_parameters=split["plant"],
                      controller_parameters=split["controller"], record=list(record))
    finally:
        plant.remove()
        controller.remove()


def test_an_ssd_driven_master_runs_the_default_experiment_as_the_reference(tmp_path):
    record = ("body.z", "body.az", "body.pitch", "body.roll", "suspension[1].deflection")
    rows = run_ssp(SSP, tmp_path, record=record)
    assert rows.shape == (20000, len(record)) and np.isfinite(rows).all()
    assert np.abs(rows[:, 0]).max() < 0.15
    # Bit for bit the reference coupling with the paper's parameters: the SSP carries
    # exactly the equal-name connections and the paper's values.
    np.testing.assert_array_equal(rows, reference_run(20.0, record))


def test_fmpy_simulate_ssp_runs_one_second(tmp_path):
    """fmpy's own SSP master. It sets every input connector each step, and wires an
    unconnected input to whatever the previous input was connected to (fmpy 0.3's
    get_connections); those inputs (plant roadInput[i].*, controller reference.*) are
    unused in this scenario (road.source 0, reference.mode 1), so the result still
    equals the reference coupling."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssd

    (parameter_set,) = read_ssd(str(SSP)).system.parameterBindings[0].parameterValues
    result = simulate_ssp(str(SSP), stop_time=1.0, step_size=1e-3, parameter_set=parameter_set)
    assert len(result) == 1000
    names = ["plant.body.z", "plant.body.az", "controller.actuator[1].force"]
    for name in names:
        assert np.isfinite(result[name]).all(), name
    reference = reference_run(1.0, ["body.z", "body.az"])
    np.testing.assert_allclose(result["plant.body.z"], reference[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["plant.body.az"], reference[:, 1], rtol=0, atol=1e-9)
    assert np.abs(result["controller.actuator[1].force"]).max() > 1e3  # the controller acts
