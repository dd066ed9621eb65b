"""HeavyVehicle7Dof through fmpy: validation, the default experiment, statics, FMU state,
reset, independent instances and misuse."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_helpers import PLANT_FMU, Instance, Unzipped, outputs_of

STATIONS = range(1, 5)
H = 1e-3


@pytest.fixture(scope="module")
def plant():
    unzipped = Unzipped.open(PLANT_FMU)
    yield unzipped
    unzipped.remove()


def test_validates_without_problems():
    assert validate_fmu(str(PLANT_FMU)) == []


def test_default_experiment_runs_in_co_simulation():
    result = simulate_fmu(str(PLANT_FMU), fmi_type="CoSimulation", output=["body.z", "body.az", "road[1].z"])
    assert result["time"][-1] == pytest.approx(20.0)
    assert np.all(np.isfinite(result["body.z"]))
    # The 40 % overload from t = 0 makes the body sag (about 5 cm in all), the class-E road shakes it.
    assert -0.08 < np.mean(result["body.z"][-5000:]) < -0.03
    assert np.std(result["road[1].z"]) > 0.005


def statics(plant_params):
    """Forces that hold the static overload, from the parameters alone."""
    lx = np.array([plant_params[f"suspension[{i}].lx"] for i in STATIONS])
    ly = np.array([plant_params[f"suspension[{i}].ly"] for i in STATIONS])
    ka = np.array([plant_params[f"suspension[{i}].ka"] for i in STATIONS])
    eps = np.array([plant_params[f"suspension[{i}].eps"] for i in STATIONS])
    kw = np.array([plant_params[f"tire[{i}].kw"] for i in STATIONS])
    m = np.vstack([np.ones(4), -lx, ly])
    weight = plant_params["load.ratio"] * plant_params["body.mass"] * plant_params["gravity"]
    net = np.linalg.pinv(m) @ np.array([weight, 0.0, 0.0])
    return lx, ly, ka, eps, kw, net


def start_values(unzipped, names):
    return {n: unzipped.by_name[n].start for n in names}


def param_names():
    return [f"suspension[{i}].{f}" for i in STATIONS for f in ("lx", "ly", "ka", "eps")] + [
        f"tire[{i}].kw" for i in STATIONS
    ] + ["load.ratio", "body.mass", "gravity"]


def run_static(plant, forces, seconds=15.0):
    inst = Instance(plant, "static").initialize(**{"road.source": 1})
    inst.set_named({f"actuator[{i}].force": f for i, f in zip(STATIONS, forces)})
    inst.step(0.01, int(seconds / 0.01))
    values = dict(zip(["z", "pitch", "roll"], inst.reals(["body.z", "body.pitch", "body.roll"])))
    values["deflection"] = inst.reals([f"suspension[{i}].deflection" for i in STATIONS])
    inst.free()
    return values


def test_allocated_overload_force_leaves_only_the_tyre_sag(plant):
    """pinv(M) times the overload weight cancels the overload on the body, so the
    suspensions stay at their nominal length; the body still sinks by the tyre compression
    that carrying the extra weight needs (the issue's "zero heave" omits the tyres)."""
    params = {n: float(plant.by_name[n].start) for n in param_names()}
    lx, ly, ka, eps, kw, net = statics(params)
    values = run_static(plant, net)
    wheel = -net / kw
    # The body plane through the four wheel positions (they are coplanar for this load).
    solution, *_ = np.linalg.lstsq(np.vstack([np.ones(4), -lx, ly]).T, wheel, rcond=None)
    assert np.max(np.abs(values["deflection"])) < 1e-3
    assert values["z"] == pytest.approx(solution[0], abs=1e-3)
    assert values["pitch"] == pytest.approx(solution[1], abs=1e-3)
    assert values["roll"] == pytest.approx(solution[2], abs=1e-3)


def test_overload_force_plus_spring_compensation_holds_the_body_at_zero(plant):
    params = {n: float(plant.by_name[n].start) for n in param_names()}
    lx, ly, ka, eps, kw, net = statics(params)
    extension = net / kw  # body at zero, wheels pressed down by the tyre load
    forces = net + ka * extension + eps * ka * extension**3
    values = run_static(plant, forces)
    assert abs(values["z"]) < 1e-3
    assert abs(values["pitch"]) < 1e-3
    assert abs(values["roll"]) < 1e-3


def trajectory(inst, names, steps):
    rows = []
    for _ in range(steps):
        inst.step(H)
        rows.append(inst.reals(names))
    return np.array(rows)


def test_fmu_state_and_serialization_continue_bit_identically(plant):
    names = outputs_of(plant)
    inst = Instance(plant, "state").initialize()
    inst.set(**{"actuator[1].force": 1000.0})
    inst.step(H, 300)
    saved = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(saved)
    t_saved = inst.time
    reference = trajectory(inst, names, 200)

    inst.slave.setFMUstate(saved)
    inst.time = t_saved
    again = trajectory(inst, names, 200)
    assert np.array_equal(reference.view(np.uint64), again.view(np.uint64))

    restored = inst.slave.deSerializeFMUstate(blob)
    inst.slave.setFMUstate(restored)
    inst.time = t_saved
    from_bytes = trajectory(inst, names, 200)
    assert np.array_equal(reference.view(np.uint64), from_bytes.view(np.uint64))
    inst.slave.freeFMUstate(saved)
    inst.slave.freeFMUstate(restored)
    inst.free()


def test_reset_reproduces_the_first_run_bit_for_bit(plant):
    names = outputs_of(plant)
    inst = Instance(plant, "reset").initialize(**{"road.seed": 7})
    first = trajectory(inst, names, 300)
    inst.slave.reset()
    inst.initialize(**{"road.seed": 7})
    second = trajectory(inst, names, 300)
    assert np.array_equal(first.view(np.uint64), second.view(np.uint64))
    inst.free()


def test_two_instances_do_not_interfere(plant):
    names = outputs_of(plant)
    alone = Instance(plant, "alone").initialize(**{"road.seed": 3})
    expected = trajectory(alone, names, 200)
    alone.free()

    a = Instance(plant, "a").initialize(**{"road.seed": 3})
    b = Instance(plant, "b with spaces").initialize(**{"road.seed": 4, "load.ratio": 0.1})
    rows = []
    for _ in range(200):
        a.step(H)
        b.step(H)
        rows.append(a.reals(names))
    assert np.array_equal(expected.view(np.uint64), np.array(rows).view(np.uint64))
    assert not np.array_equal(np.array(rows), trajectory(b, names, 1).repeat(200, axis=0))
    a.free()
    b.free()


def expect_error(inst, call, *needles):
    before = len(inst.log)
    with pytest.raises(FMICallException):
        call()
    text = "\n".join(m for _, _, m, _ in inst.log[before:])
    for needle in needles:
        assert needle in text, text


def test_misuse_returns_errors_with_a_log_line_and_the_instance_survives(plant):
    inst = Instance(plant, "misuse")
    expect_error(inst, lambda: inst.slave.doStep(0.0, H), "illegal call sequence")
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    expect_error(inst, lambda: inst.slave.setReal([999999], [1.0]), "unknown Real value reference 999999")
    vr_force = plant.by_name["actuator[1].force"].valueReference
    expect_error(inst, lambda: inst.slave.setReal([vr_force], [float("nan")]), "actuator[1].force", "not a finite")
    vr_mass = plant.by_name["body.mass"].valueReference
    inst.slave.setReal([vr_mass], [-5.0])
    expect_error(inst, inst.slave.exitInitializationMode, "body.mass")
    inst.slave.setReal([vr_mass], [24000.0])
    inst.slave.exitInitializationMode()
    expect_error(inst, lambda: inst.slave.doStep(0.0, 0.0), "communicationStepSize")
    expect_error(inst, lambda: inst.slave.doStep(0.0, -H), "communicationStepSize")
    expect_error(inst, lambda: inst.slave.doStep(0.5, H), "does not match")
    expect_error(inst, lambda: inst.slave.setReal([vr_mass], [30000.0]), "body.mass", "after initialization")
    inst.slave.doStep(0.0, H)
    assert np.all(np.isfinite(inst.reals(outputs_of(plant))))
    inst.free()


def test_wrong_guid_is_refused(plant):
    with pytest.raises(Exception):
        Instance(plant, "wrong guid", guid="{00000000-0000-0000-0000-000000000000}")


def test_initialization_mode_sees_the_parameters_set_so_far(plant):
    """Calculated values in Initialization Mode follow the parameters already set, and a
    combination that is not valid yet is reported (warning) and refused at exit."""
    inst = Instance(plant, "init mode", logging=True)
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    default = inst.get("tire[1].staticLoad")
    inst.set(**{"body.mass": 30000.0})
    heavier = inst.get("tire[1].staticLoad")
    assert heavier > default * 1.1
    inst.set(**{"body.mass": -1.0})
    assert any(status == 1 and "body.mass" in message for status, _, message, _ in inst.log)
    assert inst.get("tire[1].staticLoad") == heavier, "the last valid values stay readable"
    with pytest.raises(FMICallException):
        inst.slave.exitInitializationMode()
    inst.set(**{"body.mass": 30000.0})
    inst.slave.exitInitializationMode()
    assert inst.get("tire[1].staticLoad") == heavier
    inst.free()
