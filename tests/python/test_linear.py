"""`python -m cfabc_study linearize`: the plant linearized from its exact directional
derivatives, its modes against the spec, and a measured sine response against the linear
transfer function. Quick settings."""

import numpy as np
import pytest

from fmu_helpers import CONTROLLER_FMU, PLANT_FMU

pytestmark = pytest.mark.skipif(not PLANT_FMU.is_file(), reason="dist/*.fmu not built")


@pytest.fixture(scope="module")
def nominal():
    from cfabc_study import linear

    return linear.linearize(PLANT_FMU, "nominal", {"load.ratio": 0.0})


def test_a_is_a_second_order_system_at_the_nominal_equilibrium(nominal):
    assert np.all(np.isfinite(nominal.A)) and np.all(np.isfinite(nominal.B))
    assert np.array_equal(nominal.A[:7], np.hstack([np.zeros((7, 7)), np.eye(7)]))
    assert np.max(np.abs(nominal.x0)) < 1e-12, "states are deviations from the nominal equilibrium"
    # The damping block at rest is the linear dampers': heave row, body.vz column.
    ca = 2 * 2.4e4 + 2 * 3.2e4
    assert nominal.A[7, 7] == pytest.approx(-ca / 24000.0, rel=1e-12)
    # Body acceleration per newton of actuator force: 1/m, and none from the road.
    assert nominal.D[0, :4] == pytest.approx([1 / 24000.0] * 4, rel=1e-12)
    assert np.all(nominal.D[0, 4:] == 0.0)


def test_the_modes_are_those_the_spec_gives(nominal):
    from cfabc_study import linear

    modes = {m.name.split(" (")[0]: m for m in linear.modes(nominal)}
    assert len(linear.modes(nominal)) == 7
    for name, hz in linear.SPEC_HZ.items():
        assert modes[name].undamped_hz == pytest.approx(hz, rel=0.03), name
        assert 0.05 < modes[name].damping < 0.6, name


def test_the_overload_equilibrium_sags_as_the_spec_says():
    from cfabc_study import linear

    loaded = linear.linearize(PLANT_FMU, "overload", {"load.ratio": 0.4})
    # About 4.1 cm in the suspensions plus 1.3 cm in the tyres (parameters.md).
    assert -0.060 < loaded.x0[0] < -0.050
    assert np.max(np.abs(loaded.x0[7:])) == 0.0


def test_a_measured_passive_sine_follows_the_linear_transfer_function(nominal):
    from cfabc_study import linear

    f = 8.0
    linear_gain = abs(linear.frequency_response(nominal, np.array([f]), np.ones(4))[0, 0])
    measured = abs(linear.sine_response(PLANT_FMU, CONTROLLER_FMU, 0, f, 0.005, periods=8, settle=1.0))
    assert measured == pytest.approx(linear_gain, rel=0.05)


def test_the_command_writes_the_report(tmp_path):
    from cfabc_study.cli import main

    assert main(["linearize", "--quick", "--no-sweeps", "--docs", str(tmp_path)]) == 0
    text = (tmp_path / "linear.md").read_text()
    for needle in ["## Modes", "### A", "### D", "ca + cb sgn(v)", "transmissibility"]:
        assert needle in text, needle
    assert (tmp_path / "figures" / "linear_transmissibility.png").stat().st_size > 10_000
