"""The linear model of the CFABC+LESO loop (cfabc_study.leso_analysis) against the FMUs and
against the physics it claims, and the suite report's discussion sections."""

from __future__ import annotations

import pytest
from cfabc_study import leso_analysis as la
from cfabc_study import suite_report
from conftest import REPO

DIST = REPO / "dist"
PLANT = DIST / "HeavyVehicle7Dof.fmu"
CONTROLLER = DIST / "CfabcController.fmu"
RUNNER = REPO / "target" / "release" / "cosim-run"
needs_fmus = pytest.mark.skipif(not (PLANT.is_file() and CONTROLLER.is_file()), reason="dist/*.fmu not built")
needs_runner = pytest.mark.skipif(not RUNNER.is_file(), reason="target/release/cosim-run not built")
STEP = 1e-3


@pytest.fixture(scope="module")
def model():
    v = la.Vehicle.from_fmu(PLANT)
    g = la.Gains.from_fmu(CONTROLLER)
    return v, g, la.plant(v)


@needs_fmus
def test_passive_modes_are_those_parameters_md_derives(model):
    v, _, p = model
    ms = la.modes(la.closed_loop(p, None, STEP), v)
    body = [m for m in ms if m.body > 0.9]
    hop = la.wheel_hop(ms)
    assert len(body) == 3 and len(hop) == 4, ms
    # parameters.md: body heave 1.29, pitch 1.21, roll 1.29 Hz; wheel hop 8.6 / 8.1 Hz
    assert all(1.1 < m.freq < 1.4 for m in body), body
    assert all(7.5 < m.freq < 9.0 for m in hop), hop


@needs_fmus
@needs_runner
def test_the_linear_loop_is_what_cosim_run_computes(model):
    v, g, p = model
    setup = la.Setup(RUNNER, PLANT, CONTROLLER, REPO / "scenarios")
    val = la.validate(setup, v, g, p, STEP)
    # a sign, a unit or a missing term anywhere in the LESO, the law or the allocation is
    # tens of per cent; the model's only approximations are in the road's sampling
    assert val.force_peak > 10e3 and val.az_peak > 1.0, val
    assert val.force_error < 2e-3 * val.force_peak, val
    assert val.az_error < 2e-3 * val.az_peak, val


@needs_fmus
def test_the_default_observer_pulls_the_wheel_hop_into_the_wk_band(model):
    v, g, p = model
    passive = la.wheel_hop(la.modes(la.closed_loop(p, None, STEP), v))
    leso = la.wheel_hop(la.modes(la.closed_loop(p, la.leso_controller(g), STEP), v))
    slow = la.wheel_hop(la.modes(la.closed_loop(p, la.leso_controller(g, wo=30.0), STEP), v))
    assert g.wo == 100.0
    # three of the four wheel-hop modes (all but warp, which the three channels cannot drive)
    lowered = [m for m in leso if m.freq < 6.0]
    assert len(lowered) == 3, leso
    assert max(m.damping for m in lowered) < min(m.damping for m in passive), (leso, passive)
    assert all(m.freq > 7.5 for m in slow), slow


@needs_fmus
def test_a_position_gain_like_k2_sig_at_small_errors_destabilises_the_lowered_wheel_hop(model):
    _, g, p = model
    assert la.least_damped(la.closed_loop(p, la.leso_controller(g), STEP))[0] < 0
    gain, freq = la.find_hopf(p, g, STEP)
    assert 20.0 < gain < 200.0 and 4.0 < freq < 5.5, (gain, freq)
    assert la.least_damped(la.closed_loop(p, la.leso_controller(g, extra_gain=0.9 * gain), STEP))[0] < 0
    assert la.least_damped(la.closed_loop(p, la.leso_controller(g, extra_gain=1.1 * gain), STEP))[0] > 0


def test_the_discussion_sections_are_read_in_name_order(tmp_path):
    assert suite_report.discussion_sections(tmp_path) == []
    folder = tmp_path / suite_report.DOCS_DISCUSSION
    folder.mkdir()
    (folder / "b.md").write_text("### B\n")
    (folder / "a.md").write_text("### A\n")
    (folder / "notes.txt").write_text("not markdown")
    assert suite_report.discussion_sections(tmp_path) == ["### A\n", "### B\n"]
