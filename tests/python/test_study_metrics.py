"""The study's metrics against analytic cases (ISO 2631-1 weightings, RMS, VDV, tyre load)."""

import math

import numpy as np
import pytest
from scipy import signal

from cfabc_study import metrics as mt

FS = 1000.0


def sine_gain(wt, f, fs=FS, seconds=40.0):
    """Steady-state gain of the time-domain weighting filter for a sine at f."""
    t = np.arange(0.0, seconds, 1.0 / fs)
    x = np.sin(2 * np.pi * f * t)
    y = mt.weight(x, fs, wt)
    settled = t >= seconds / 2  # the 0.4 Hz band limit has decayed long before
    return mt.rms(y[settled]) / mt.rms(x[settled])


@pytest.mark.parametrize("f, table", [(1.0, 0.482), (5.0, 1.039)])
def test_wk_gain_matches_iso_2631_table(f, table):
    assert sine_gain(mt.WK, f) == pytest.approx(table, rel=0.01)
    assert float(mt.weighting_response(mt.WK, f)) == pytest.approx(table, rel=0.01)


@pytest.mark.parametrize("f, table", [(0.5, 0.418), (2.0, 0.531), (4.0, 0.967), (8.0, 1.036), (16.0, 0.768)])
def test_wk_follows_the_table_elsewhere(f, table):
    assert float(mt.weighting_response(mt.WK, f)) == pytest.approx(table, rel=0.01)


def test_we_at_1hz_per_the_standards_formula():
    # We: band limits 0.4 / 100 Hz, a-v transition f3 = f4 = 1 Hz, Q4 = 0.63, no upward step.
    # At f = f3 = f4 the transition is |1 + j| / |j / Q4| = sqrt(2) * 0.63; the 0.4 Hz
    # Butterworth high-pass adds 6.25 / sqrt(27.5625 + 12.5); the 100 Hz low-pass ~1.
    expected = math.sqrt(2) * 0.63 * 6.25 / math.sqrt((1 - 6.25) ** 2 + 2 * 6.25)
    expected *= abs(1.0 / (1 - 0.01 ** 2 + 1j * math.sqrt(2) * 0.01))
    assert expected == pytest.approx(0.880, abs=0.001)
    assert float(mt.weighting_response(mt.WE, 1.0)) == pytest.approx(expected, rel=1e-9)
    assert sine_gain(mt.WE, 1.0) == pytest.approx(expected, rel=0.01)


def test_we_at_its_iso_8041_reference_frequency():
    # ISO 8041 gives We's value at the reference frequency 100 rad/s (15.915 Hz) as 0.06287
    assert float(mt.weighting_response(mt.WE, 100 / (2 * np.pi))) == pytest.approx(0.06287, rel=0.002)


def test_digital_filter_matches_analog_up_to_50_hz():
    f = np.logspace(-1, np.log10(50.0), 40)
    for wt in (mt.WK, mt.WE):
        _, h = signal.sosfreqz(mt.weighting_sos(wt, FS), worN=f, fs=FS)
        np.testing.assert_allclose(np.abs(h), mt.weighting_response(wt, f), rtol=0.02)


def test_weighting_rejects_a_sample_rate_below_the_band_limit():
    with pytest.raises(ValueError):
        mt.weighting_sos(mt.WK, 150.0)


def test_rms_of_a_sine():
    a, f = 2.5, 3.0
    t = np.arange(0.0, 10.0, 1.0 / FS)  # whole periods
    assert mt.rms(a * np.sin(2 * np.pi * f * t)) == pytest.approx(a / math.sqrt(2), rel=1e-9)


def test_vdv_of_a_sine():
    a, f, T = 1.7, 2.0, 8.0
    t = np.arange(0.0, T, 1.0 / FS)
    x = a * np.sin(2 * np.pi * f * t)
    assert mt.vdv(x, 1.0 / FS) == pytest.approx(a * (3 * T / 8) ** 0.25, rel=1e-9)


def test_weighted_rms_of_a_sine_is_gain_times_rms():
    a, f = 1.0, 5.0
    t = np.arange(0.0, 30.0, 1.0 / FS)
    x = a * np.sin(2 * np.pi * f * t)
    y = mt.weight(x, FS, mt.WK)[t >= 10]
    assert mt.rms(y) == pytest.approx(1.039 * a / math.sqrt(2), rel=0.01)


def test_tyre_load_ratio_of_a_known_signal():
    static = 50e3
    t = np.arange(0.0, 10.0, 1.0 / FS)
    dyn = 4e3 * np.sin(2 * np.pi * 2.0 * t) + 3e3 * np.sign(np.sin(2 * np.pi * 0.5 * t))
    # RMS of a 2 Hz sine and an orthogonal 0.5 Hz square wave (odd harmonics only) add in quadrature: sqrt(4e3^2/2 + 3e3^2)
    expected = math.sqrt(4e3 ** 2 / 2 + 3e3 ** 2) / static
    assert mt.tyre_load_ratio(dyn, static) == pytest.approx(expected, rel=1e-3)


def test_travel_usage_and_saturation_fraction():
    defl = np.array([[0.01, -0.06], [0.03, 0.02]])
    assert mt.travel_usage(defl, 0.12) == pytest.approx(0.5)
    flags = np.array([[0, 0], [1, 0], [0, 1], [0, 0]])
    assert mt.saturated_fraction(flags) == pytest.approx(0.5)


def test_mean_over_last_window_and_increments():
    t = np.arange(0.0, 20.0 + 1e-9, 1e-3)
    x = np.where(t >= 15.0, 2.0, 0.0)
    assert mt.mean_over_last(t, x, 5.0) == pytest.approx(2.0)
    rng = np.random.default_rng(0)
    smooth = np.cumsum(np.full(1000, 1e-3))
    rough = smooth + rng.normal(0, 1e-2, 1000)
    assert mt.increment_std(smooth) < mt.increment_std(rough)


def test_reduction_percent():
    assert mt.reduction_percent(1.0, 0.81) == pytest.approx(19.0)
