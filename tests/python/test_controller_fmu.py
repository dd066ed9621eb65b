"""CfabcController through fmpy: validation, coupling with the plant by equal names in
every mode, and FMU-state round trips mid-run."""

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmu_helpers import CONTROLLER_FMU, PLANT_FMU, Instance, Unzipped, couple, equal_name_connections

MODES = {"passive": 0, "cbc": 1, "cfabc": 2, "cfabc-leso": 3}


@pytest.fixture(scope="module")
def fmus():
    plant, controller = Unzipped.open(PLANT_FMU), Unzipped.open(CONTROLLER_FMU)
    yield plant, controller
    plant.remove()
    controller.remove()


@pytest.fixture(scope="module")
def runs(fmus):
    plant, controller = fmus
    return {name: couple(plant, controller, 20.0, controller_parameters={"mode": mode}, record_controller=["heave.reference"]) for name, mode in MODES.items()}


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_both_fmus_validate():
    assert validate_fmu(str(CONTROLLER_FMU)) == []
    assert validate_fmu(str(PLANT_FMU)) == []


def test_the_interface_connects_by_equal_names(fmus):
    plant, controller = fmus
    measured = {controller.description.modelVariables[0].name}
    names_to_controller = {
        v.name for v in controller.description.modelVariables if v.valueReference in {b for _, b in equal_name_connections(plant, controller)} and v.causality == "input"
    }
    assert measured <= names_to_controller
    expected = {"body.z", "body.vz", "body.pitch", "body.pitchRate", "body.roll", "body.rollRate"} | {
        f"suspension[{i}].deflection" for i in range(1, 5)
    }
    assert names_to_controller == expected
    assert len(equal_name_connections(controller, plant)) == 4


def test_every_mode_runs_20_s_finite(runs):
    for name, rows in runs.items():
        assert np.all(np.isfinite(rows)), name
        assert np.max(np.abs(rows[:, 3])) < 0.2, name


@pytest.mark.parametrize("channel", [0, 1, 2], ids=["vertical", "pitch", "roll"])
@pytest.mark.parametrize("mode", ["cbc", "cfabc"])
def test_active_control_beats_passive(runs, mode, channel):
    assert rms(runs[mode][:, channel]) < rms(runs["passive"][:, channel])


def ride_height_error(rows):
    """Mean heave error over the last 5 s: body heave against the terrain reference."""
    last_5_s = slice(-5000, None)
    return float(np.mean(rows[last_5_s, 3] - rows[last_5_s, 4]))


def test_cfabc_holds_ride_height_better_than_equal_gain_cbc(runs):
    assert abs(ride_height_error(runs["cfabc"])) < 0.01
    assert abs(ride_height_error(runs["cbc"])) > 0.02
    assert abs(ride_height_error(runs["cfabc-leso"])) < 0.01


def test_controller_state_round_trips_bit_identically_mid_run(fmus):
    plant, controller = fmus
    snapshots = {}
    names = [v.name for v in controller.description.modelVariables if v.causality == "output" and v.type == "Real"]

    def probe(n, p, c):
        if n == 2000:
            state = c.slave.getFMUstate()
            snapshots["state"] = state
            snapshots["bytes"] = c.slave.serializeFMUstate(state)
            snapshots["before"] = c.reals(names)
            c.slave.doStep(currentCommunicationPoint=(n + 1) * 1e-3, communicationStepSize=1e-3)
            snapshots["stepped"] = c.reals(names)
            c.slave.setFMUstate(state)
            snapshots["restored"] = c.reals(names)
            restored = c.slave.deSerializeFMUstate(snapshots["bytes"])
            c.slave.setFMUstate(restored)
            snapshots["deserialized"] = c.reals(names)
            c.slave.freeFMUstate(restored)
            c.slave.freeFMUstate(state)

    reference = couple(plant, controller, 3.0)
    probed = couple(plant, controller, 3.0, on_step=probe)
    as_bits = lambda x: np.asarray(x).view(np.uint64)
    assert np.array_equal(as_bits(snapshots["before"]), as_bits(snapshots["restored"]))
    assert np.array_equal(as_bits(snapshots["before"]), as_bits(snapshots["deserialized"]))
    assert not np.array_equal(as_bits(snapshots["before"]), as_bits(snapshots["stepped"]))
    assert np.array_equal(as_bits(reference), as_bits(probed)), "the run continues as if never interrupted"


def test_bad_controller_parameters_fail_initialization_with_a_message(fmus):
    _, controller = fmus
    for name, value, needle in [("nominal.mass", -1.0, "nominal.mass"), ("heave.k1", -3.0, "heave.k1"), ("nominal.lx[1]", 2.0, "")]:
        inst = Instance(controller, "bad")
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.set_named({name: value})
        if name == "nominal.lx[1]":
            # lx = [2, 2.8, -2, -2] is still a valid geometry; only a singular M fails.
            inst.set_named({"nominal.lx[2]": 2.0, "nominal.lx[3]": 2.0, "nominal.lx[4]": 2.0})
            needle = "singular"
        with pytest.raises(Exception):
            inst.slave.exitInitializationMode()
        assert needle in inst.messages(), inst.messages()
        inst.free()
