"""Ride, handling and actuator metrics, including ISO 2631-1 weighting.

The frequency weightings are built from the transfer functions of ISO 2631-1
Annex A (parameters as tabulated in ISO 8041): a band-limiting second-order
Butterworth high-pass (f1) and low-pass (f2), the acceleration-velocity
transition (f3, f4, Q4) and the upward step (f5, Q5, f6, Q6).  They are
applied in the time domain: each analog section is mapped to a digital
biquad by the bilinear transform (``scipy.signal.bilinear``), with its
characteristic frequencies pre-warped so that corners stay where the
standard puts them, and the cascade is run with ``sosfilt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

INF = math.inf
BUTTERWORTH_Q = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Weighting:
    """Parameters of an ISO 2631-1 frequency weighting (Hz, -)."""

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float = INF
    q5: float = 1.0
    f6: float = INF
    q6: float = 1.0
    k: float = 1.0


#: vertical (z) whole-body vibration, seated / standing
WK = Weighting("Wk", f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91)
#: rotational vibration (roll, pitch, yaw) on a seat; no upward step
WE = Weighting("We", f1=0.4, f2=100.0, f3=1.0, f4=1.0, q4=0.63)


def _w(f: float) -> float:
    return 2.0 * math.pi * f


def analog_sections(wt: Weighting) -> list[tuple[np.ndarray, np.ndarray]]:
    """The weighting's analog factors as (b, a) polynomials in s, highest power first."""
    w1, w2 = _w(wt.f1), _w(wt.f2)
    sections = [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / BUTTERWORTH_Q, w1 * w1])),  # high-pass
        (np.array([w2 * w2]), np.array([1.0, w2 / BUTTERWORTH_Q, w2 * w2])),  # low-pass
    ]
    if math.isfinite(wt.f4):  # acceleration-velocity transition
        w3, w4 = _w(wt.f3), _w(wt.f4)
        b = np.array([1.0 / w3, 1.0]) if math.isfinite(wt.f3) else np.array([1.0])
        sections.append((b, np.array([1.0 / (w4 * w4), 1.0 / (wt.q4 * w4), 1.0])))
    if math.isfinite(wt.f5) and math.isfinite(wt.f6):  # upward step
        w5, w6 = _w(wt.f5), _w(wt.f6)
        sections.append((np.array([1.0, w5 / wt.q5, w5 * w5]), np.array([1.0, w6 / wt.q6, w6 * w6])))
    return sections


def weighting_response(wt: Weighting, f) -> np.ndarray:
    """Analytic |H(j 2 pi f)| of the weighting."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.full(s.shape, wt.k, dtype=complex)
    for b, a in analog_sections(wt):
        h *= np.polyval(b, s) / np.polyval(a, s)
    return np.abs(h)


def _prewarped(wt: Weighting, fs: float) -> Weighting:
    def warp(f: float) -> float:
        if not math.isfinite(f):
            return f
        if f >= 0.5 * fs:
            raise ValueError(f"{wt.name}: corner {f} Hz is at or above the Nyquist frequency of fs = {fs} Hz")
        return fs / math.pi * math.tan(math.pi * f / fs)

    return Weighting(wt.name, warp(wt.f1), warp(wt.f2), warp(wt.f3), warp(wt.f4), wt.q4,
                     warp(wt.f5), wt.q5, warp(wt.f6), wt.q6, wt.k)


def _signal():
    """scipy.signal, imported when a filter is first needed: it takes seconds, and every
    command line (the sweep's and the suite's too) imports this module through the CLI."""
    from scipy import signal

    return signal


def weighting_sos(wt: Weighting, fs: float, prewarp: bool = True) -> np.ndarray:
    """Second-order sections of the digital weighting filter at sample rate fs."""
    src = _prewarped(wt, fs) if prewarp else wt
    rows = []
    for b, a in analog_sections(src):
        # every section has a second-order denominator, so bilinear gives biquads
        bz, az = _signal().bilinear(b, a, fs)
        rows.append(np.concatenate([bz, az]) / az[0])
    sos = np.array(rows)
    sos[0, :3] *= wt.k
    return sos


def weight(x, fs: float, wt: Weighting) -> np.ndarray:
    """The frequency-weighted signal (zero initial state)."""
    return _signal().sosfilt(weighting_sos(wt, fs), np.asarray(x, dtype=float))


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def weighted_rms(x, fs: float, wt: Weighting) -> float:
    return rms(weight(x, fs, wt))


def vdv(x, dt: float) -> float:
    """Vibration dose value (integral of x^4 dt)^(1/4), in m/s^1.75 for an acceleration."""
    x = np.asarray(x, dtype=float)
    return float(np.sum(x ** 4) * dt) ** 0.25


def max_abs(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else math.nan


def travel_usage(deflections, travel_limit: float) -> float:
    """Largest |suspension deflection| over all stations as a fraction of the travel limit."""
    return max_abs(deflections) / travel_limit


def tyre_load_ratio(dynamic_force, static_load) -> float:
    """RMS dynamic tyre load over the static load (one station)."""
    return rms(dynamic_force) / float(static_load)


def saturated_fraction(flags) -> float:
    """Fraction of samples where any of the given flags (samples x flags, or 1-D) is set."""
    f = np.asarray(flags) != 0
    if f.ndim > 1:
        f = f.any(axis=tuple(range(1, f.ndim)))
    return float(np.mean(f)) if f.size else math.nan


def mean_over_last(t, x, window: float) -> float:
    """Mean of x over the last ``window`` seconds of the record."""
    t = np.asarray(t, dtype=float)
    sel = t >= t[-1] - window - 1e-9
    return float(np.mean(np.asarray(x, dtype=float)[sel]))


def increment_std(x) -> float:
    """Standard deviation of the step-to-step increments (a roughness measure)."""
    return float(np.std(np.diff(np.asarray(x, dtype=float))))


def reduction_percent(reference: float, value: float) -> float:
    """How much lower ``value`` is than ``reference``, in percent of the reference."""
    return 100.0 * (reference - value) / reference
