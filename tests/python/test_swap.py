"""Swap tests: each of our FMUs works with a partner it was not built with.

(a) CfabcController drives a plant of a different vehicle: another instance of
    HeavyVehicle7Dof with a 30 t body, a longer wheelbase and a wider track, all set
    through the master; the controller keeps its 24 t nominal model (or is told the
    30 t values) and must stay stable for 20 s.
(b) HeavyVehicle7Dof is driven by a controller from another FMU toolchain: the
    skyhook damper of skyhook/skyhook.py, written with PythonFMU to the interface of
    shared/spec/interface.md and built into an FMU here; it must beat passive on RMS
    vertical acceleration.

The coupling loop is fmu_helpers.couple (t_n = n h, h = 1 ms: get plant outputs, get
controller outputs, set controller inputs, set plant inputs, step the controller,
step the plant). Skipped until `cargo run --release -p packaging` has written dist/.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmu_helpers import CONTROLLER_FMU, PLANT_FMU, Instance, Unzipped, build_pythonfmu, couple

pytestmark = pytest.mark.skipif(not (PLANT_FMU.is_file() and CONTROLLER_FMU.is_file()),
                                reason="dist/*.fmu not built (cargo run --release -p packaging)")

SKYHOOK_SOURCE = Path(__file__).resolve().parent / "skyhook" / "skyhook.py"
H = 1e-3
STOP = 20.0
STEPS = int(round(STOP / H))

# The paper's scenario (also the plant's defaults), set explicitly.
PAPER_ROAD = {"load.ratio": 0.4, "road.Gq": 2560e-6, "road.speed": 20 / 3.6, "road.seed": 1}

# (a) A different vehicle: 30 t nominal body instead of 24 t, wheelbase 5.6 m instead of
# 4.8 m (front axle 3.2 m ahead of the CG, rear 2.4 m behind), half track 1.1 m instead
# of 1.0 m. Inertias scale with the mass and with the square of the wheelbase / track.
MASS_30T = 30000.0
LX_30T = (3.2, 3.2, -2.4, -2.4)
LY_30T = (-1.1, 1.1, -1.1, 1.1)
IY_30T = 1.5e5 * (MASS_30T / 24000.0) * (5.6 / 4.8) ** 2
IX_30T = 2.4e4 * (MASS_30T / 24000.0) * (2.2 / 2.0) ** 2

VEHICLE_30T = {"body.mass": MASS_30T, "body.Iy": IY_30T, "body.Ix": IX_30T, **PAPER_ROAD}
for _i in range(4):
    VEHICLE_30T[f"suspension[{_i + 1}].lx"] = LX_30T[_i]
    VEHICLE_30T[f"suspension[{_i + 1}].ly"] = LY_30T[_i]

NOMINAL_30T = {"nominal.mass": MASS_30T, "nominal.Iy": IY_30T, "nominal.Ix": IX_30T}
for _i in range(4):
    NOMINAL_30T[f"nominal.lx[{_i + 1}]"] = LX_30T[_i]
    NOMINAL_30T[f"nominal.ly[{_i + 1}]"] = LY_30T[_i]

# Geometry of the paper's vehicle, which the skyhook law uses.
LX = (2.8, 2.8, -2.0, -2.0)
LY = (-1.0, 1.0, -1.0, 1.0)

PLANT_RECORD = ["body.z", "body.pitch", "body.roll", "body.az", "body.vz", "body.pitchRate", "body.rollRate"] + [
    f"suspension[{i}].deflection" for i in range(1, 5)]
Z, PITCH, ROLL, AZ, VZ, Q, P = range(7)
DEFLECTION = slice(7, 11)


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def plant():
    u = Unzipped.open(PLANT_FMU)
    yield u
    u.remove()


@pytest.fixture(scope="module")
def controller():
    u = Unzipped.open(CONTROLLER_FMU)
    yield u
    u.remove()


def run_passive(plant: Unzipped, parameters: dict) -> np.ndarray:
    """The plant alone, actuator forces at their start value 0: RMS body.az per step."""
    p = Instance(plant, "passive").initialize(stop_time=STOP, **parameters)
    vrs = [plant.by_name[n].valueReference for n in PLANT_RECORD]
    rows = np.empty((STEPS, len(vrs)))
    for n in range(STEPS):
        p.slave.doStep(currentCommunicationPoint=n * H, communicationStepSize=H)
        rows[n] = p.slave.getReal(vrs)
    p.free()
    return rows


# --------------------------------------------------------------------------- (a)

@pytest.fixture(scope="module")
def nominal_vehicle(plant, controller):
    """The paper's 24 t vehicle under CFABC: the yardstick for the 30 t runs."""
    return couple(plant, controller, STOP, plant_parameters=dict(PAPER_ROAD), record=PLANT_RECORD,
                  record_controller=["heave.reference"])


@pytest.fixture(scope="module")
def passive_30t(plant):
    return run_passive(plant, VEHICLE_30T)


@pytest.mark.parametrize("nominal", ["controller-defaults", "controller-told-30t"])
def test_controller_stays_stable_on_a_30t_vehicle(plant, controller, nominal_vehicle, passive_30t, nominal):
    controller_parameters = {} if nominal == "controller-defaults" else dict(NOMINAL_30T)
    seen = {}

    def check_parameters(n, p, c):
        if n == 0:  # the master's settings reached both instances
            seen["mass"] = p.get("body.mass")
            seen["lx1"] = p.get("suspension[1].lx")
            seen["ly2"] = p.get("suspension[2].ly")
            seen["Iy"] = p.get("body.Iy")
            seen["nominal.mass"] = c.get("nominal.mass")

    rows = couple(plant, controller, STOP, plant_parameters=VEHICLE_30T, controller_parameters=controller_parameters,
                  record=PLANT_RECORD, record_controller=["heave.reference", "actuator[1].force",
                                                           "actuator[2].force", "actuator[3].force",
                                                           "actuator[4].force"],
                  on_step=check_parameters)
    assert seen["mass"] == MASS_30T and seen["lx1"] == 3.2 and seen["ly2"] == 1.1 and seen["Iy"] == IY_30T
    assert seen["nominal.mass"] == (24000.0 if nominal == "controller-defaults" else MASS_30T)

    assert np.isfinite(rows).all()
    z, reference = rows[:, Z], rows[:, len(PLANT_RECORD)]
    forces = rows[:, len(PLANT_RECORD) + 1:]
    heave_error = z[1000:] - reference[1000:]  # after the first second (overload step at t = 0)
    print(f"\n30 t vehicle, {nominal}: max |body.z| {np.abs(z).max() * 100:.1f} cm, "
          f"max |z - reference| {np.abs(heave_error).max() * 100:.1f} cm, RMS {rms(heave_error) * 100:.1f} cm, "
          f"max |pitch| {np.abs(rows[:, PITCH]).max():.4f} rad, max |roll| {np.abs(rows[:, ROLL]).max():.4f} rad, "
          f"RMS az {rms(rows[:, AZ]):.3f} m/s2 (passive {rms(passive_30t[:, AZ]):.3f}), "
          f"max |F| {np.abs(forces).max() / 1e3:.1f} kN")

    # Bounded: body heave follows the terrain reference within a few cm, the body stays
    # within the suspension working space, the attitude stays small.
    assert np.abs(heave_error).max() < 0.05
    assert rms(heave_error) < 0.02
    assert np.abs(z).max() < 0.15
    assert np.abs(rows[:, PITCH]).max() < 0.05 and np.abs(rows[:, ROLL]).max() < 0.1
    assert np.abs(rows[:, DEFLECTION]).max() < 0.12  # suspension.travelLimit
    assert np.abs(forces).max() <= 80e3 + 1e-6  # actuator.rating

    # Not drifting off: the last 5 s are no worse than the nominal vehicle's last 5 s by
    # more than half, and the tracking is comparable to the nominal vehicle's overall.
    nominal_error = nominal_vehicle[1000:, Z] - nominal_vehicle[1000:, len(PLANT_RECORD)]
    assert rms(heave_error[-5000:]) < 1.5 * rms(nominal_error[-5000:]) + 0.005
    assert rms(heave_error) < 1.5 * rms(nominal_error) + 0.005

    # And the controller still does its job on this vehicle: better ride than passive.
    assert rms(rows[:, AZ]) < rms(passive_30t[:, AZ])


# --------------------------------------------------------------------------- (b)

@pytest.fixture(scope="module")
def skyhook_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("skyhook")
    proc = build_pythonfmu(SKYHOOK_SOURCE, out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    fmu = out / "Skyhook.fmu"
    assert fmu.is_file(), proc.stdout + proc.stderr
    return fmu


@pytest.fixture(scope="module")
def skyhook(skyhook_fmu):
    u = Unzipped.open(skyhook_fmu)
    yield u
    u.remove()


@pytest.fixture(scope="module")
def passive_paper(plant):
    return run_passive(plant, PAPER_ROAD)


def test_skyhook_fmu_is_valid_and_from_pythonfmu(skyhook_fmu, skyhook):
    assert validate_fmu(str(skyhook_fmu)) == []
    assert skyhook.description.generationTool.startswith("PythonFMU")
    assert skyhook.description.coSimulation.modelIdentifier == "Skyhook"


def test_skyhook_meets_the_interface_contract(plant, skyhook):
    """Every skyhook input is a plant output and every skyhook output a plant input, with
    the same name, type and unit (interface.md: connect equal names)."""
    plant_vars = plant.by_name
    inputs = [v for v in skyhook.description.modelVariables if v.causality == "input"]
    outputs = [v for v in skyhook.description.modelVariables if v.causality == "output"]
    assert {v.name for v in inputs} == {"body.vz", "body.pitchRate", "body.rollRate"}
    assert {v.name for v in outputs} == {f"actuator[{i}].force" for i in range(1, 5)}
    for v, causality in [(v, "output") for v in inputs] + [(v, "input") for v in outputs]:
        partner = plant_vars[v.name]
        assert partner.causality == causality, v.name
        assert (partner.type, partner.unit) == (v.type, v.unit), v.name


def test_skyhook_beats_passive_on_vertical_acceleration(plant, skyhook, passive_paper):
    forces = [f"actuator[{i}].force" for i in range(1, 5)]
    rows = couple(plant, skyhook, STOP, plant_parameters=dict(PAPER_ROAD), record=PLANT_RECORD,
                  record_controller=forces)
    assert np.isfinite(rows).all()
    active, passive = rms(rows[:, AZ]), rms(passive_paper[:, AZ])
    print(f"\nRMS body.az over {STOP:g} s: passive {passive:.3f} m/s2, skyhook {active:.3f} m/s2 "
          f"({(1 - active / passive) * 100:.0f} % lower); max |F| {np.abs(rows[:, len(PLANT_RECORD):]).max() / 1e3:.1f} kN")
    assert active < 0.9 * passive

    # The forces are the skyhook law of the measurements one step earlier (the FMU computes
    # them in doStep and holds them): F_i = -c (vz - lx_i q + ly_i p), c = 3e4 N.s/m.
    f = rows[:, len(PLANT_RECORD):]
    for i in range(4):
        velocity = rows[:-1, VZ] - LX[i] * rows[:-1, Q] + LY[i] * rows[:-1, P]
        expected = np.clip(-3.0e4 * velocity, -80e3, 80e3)
        np.testing.assert_allclose(f[1:, i], expected, rtol=1e-12, atol=1e-9)


def test_skyhook_with_zero_gain_is_passive(plant, skyhook, passive_paper):
    """With c = 0 (set through the master) the coupled run is the passive plant exactly:
    the coupling itself adds nothing."""
    rows = couple(plant, skyhook, STOP, plant_parameters=dict(PAPER_ROAD), controller_parameters={"skyhook.c": 0.0},
                  record=PLANT_RECORD)
    np.testing.assert_array_equal(rows, passive_paper)
