"""The suite's metrics, computed from one run's saved time series alone.

A run's series (``series/*.parquet``) holds every sample t_0 .. t_N of the signals
below plus the plant's constants the metrics need (static tyre loads, travel limit,
geometry, the load case), so :func:`compute` can recompute every reported number from
that file: the report's figures and tables never use anything else.

The definitions are those of the paper study (``study.compute_metrics``) except where a
third-party controller cannot supply what they read: saturation is the time any
applied force is at the 80 kN per-actuator rating of parameters.md (our controller's
own saturation flags also count its generalized-force limits), and ride height is the
mean suspension deflection over the final window (the study measures it against
CfabcController's terrain reference, which no other controller has).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import metrics as mt
from . import names as N

#: per-actuator rating of parameters.md: the saturation threshold for every controller
ACTUATOR_RATING = 80e3
#: a force within this fraction of the rating counts as at the rating
RATING_TOLERANCE = 1e-6
#: final window of the ride-height and attitude means, s (or half of a shorter run)
RIDE_WINDOW = 5.0

#: signals recorded every step, and the controller's outputs among them
PLANT_SIGNALS = ([N.BODY_AZ, N.BODY_PITCH, N.BODY_PITCH_ACC, N.BODY_ROLL, N.BODY_ROLL_ACC]
                 + [N.deflection(i) for i in N.STATIONS] + [N.tire_force(i) for i in N.STATIONS]
                 + [N.road_z(i) for i in N.STATIONS])
CONTROLLER_SIGNALS = [N.actuator_force(i) for i in N.STATIONS]
#: plant constants recorded as columns (constant over the run; Parquet stores them in a few bytes)
PLANT_CONSTANTS = ([N.tire_static_load(i) for i in N.STATIONS] + [N.TRAVEL_LIMIT, N.BODY_MASS]
                   + [N.plant_lx(i) for i in N.STATIONS] + [N.plant_ly(i) for i in N.STATIONS]
                   + [N.LOAD_RATIO, N.LOAD_TIME, N.LOAD_X, N.LOAD_Y])


@dataclass(frozen=True)
class Metric:
    label: str
    unit: str
    #: display value = value * scale
    scale: float
    fmt: str
    #: "ratio": normalised by passive as value / passive; "magnitude": |value| / |passive|
    #: when passive's magnitude is at least `floor` (else undefined); None: not normalised
    #: (passive has no force, so a ratio is meaningless)
    normalise: str | None
    floor: float = 0.0
    short: str = ""


METRICS: dict[str, Metric] = {
    "rms_az": Metric("RMS vertical acc.", "m/s2", 1.0, "{:.3f}", "ratio", short="z''"),
    "rms_pitch_acc": Metric("RMS pitch acc.", "rad/s2", 1.0, "{:.4f}", "ratio", short="pitch''"),
    "rms_roll_acc": Metric("RMS roll acc.", "rad/s2", 1.0, "{:.4f}", "ratio", short="roll''"),
    "wk_az": Metric("Wk-weighted RMS vertical", "m/s2", 1.0, "{:.3f}", "ratio", short="Wk z''"),
    "we_pitch": Metric("We-weighted RMS pitch", "rad/s2", 1.0, "{:.4f}", "ratio", short="We pitch''"),
    "we_roll": Metric("We-weighted RMS roll", "rad/s2", 1.0, "{:.4f}", "ratio", short="We roll''"),
    "vdv_z": Metric("VDV vertical (Wk)", "m/s1.75", 1.0, "{:.3f}", "ratio", short="VDV"),
    "peak_az": Metric("peak vertical acc.", "m/s2", 1.0, "{:.2f}", "ratio", short="peak z''"),
    "travel_used": Metric("travel used", "% of limit", 100.0, "{:.0f}", "ratio", short="travel"),
    "tyre_load": Metric("RMS dyn. tyre load", "% of static", 100.0, "{:.1f}", "ratio", short="tyre"),
    "peak_force": Metric("peak actuator force", "kN", 1e-3, "{:.1f}", None, short="peak F"),
    "saturation": Metric("time at 80 kN rating", "%", 100.0, "{:.1f}", None, short="sat"),
    "ride_height": Metric("ride height", "mm", 1e3, "{:+.1f}", "magnitude", 1e-3, short="ride"),
    "mean_pitch": Metric("mean pitch", "mrad", 1e3, "{:+.2f}", "magnitude", 1e-4, short="pitch"),
    "mean_roll": Metric("mean roll", "mrad", 1e3, "{:+.2f}", "magnitude", 1e-4, short="roll"),
}

#: the metrics of the heat map, the per-scenario bars and the score summary
HEADLINE = ("wk_az", "we_pitch", "we_roll", "tyre_load", "travel_used")


def window(duration: float) -> float:
    return min(RIDE_WINDOW, 0.5 * duration)


def static_loads(series) -> tuple[np.ndarray, np.ndarray]:
    """(nominal static tyre loads, extra static load of the load case) per station, N.

    The extra load r m g at (x_L, y_L) is shared by the lever rule per axle and per
    side, as in the paper study."""
    first = series.iloc[0]
    nominal = np.array([first[N.tire_static_load(i)] for i in N.STATIONS], dtype=float)
    lx = np.array([first[N.plant_lx(i)] for i in N.STATIONS], dtype=float)
    ly = np.array([first[N.plant_ly(i)] for i in N.STATIONS], dtype=float)
    a, b, w = lx.max(), -lx.min(), ly.max()
    x_l, y_l = float(first[N.LOAD_X]), float(first[N.LOAD_Y])
    front = np.where(lx > 0, (b + x_l) / (a + b), (a - x_l) / (a + b))
    side = np.where(ly > 0, (w + y_l) / (2 * w), (w - y_l) / (2 * w))
    extra = float(first[N.LOAD_RATIO]) * float(first[N.BODY_MASS]) * N.GRAVITY * front * side
    return nominal, extra


def compute(series, step: float) -> dict[str, float]:
    """Every metric of :data:`METRICS` from one run's series (a DataFrame with ``time``)."""
    t = series["time"].to_numpy(dtype=float)
    col = {c: series[c].to_numpy(dtype=float) for c in series.columns}
    fs = 1.0 / step
    m: dict[str, float] = {}
    az = col[N.BODY_AZ]
    m["rms_az"] = mt.rms(az)
    m["rms_pitch_acc"] = mt.rms(col[N.BODY_PITCH_ACC])
    m["rms_roll_acc"] = mt.rms(col[N.BODY_ROLL_ACC])
    wk = mt.weight(az, fs, mt.WK)
    m["wk_az"] = mt.rms(wk)
    m["we_pitch"] = mt.weighted_rms(col[N.BODY_PITCH_ACC], fs, mt.WE)
    m["we_roll"] = mt.weighted_rms(col[N.BODY_ROLL_ACC], fs, mt.WE)
    m["vdv_z"] = mt.vdv(wk, step)
    m["peak_az"] = mt.max_abs(az)
    defl = np.column_stack([col[N.deflection(i)] for i in N.STATIONS])
    m["travel_used"] = mt.travel_usage(defl, float(col[N.TRAVEL_LIMIT][0]))
    nominal, extra = static_loads(series)
    on = (t >= float(col[N.LOAD_TIME][0]))[:, None]
    dynamic = np.column_stack([col[N.tire_force(i)] for i in N.STATIONS]) - on * extra[None, :]
    actual = nominal[None, :] + on * extra[None, :]
    m["tyre_load"] = float(np.sqrt(np.mean((dynamic / actual) ** 2, axis=0)).max())
    forces = np.column_stack([col[N.actuator_force(i)] for i in N.STATIONS])
    m["peak_force"] = mt.max_abs(forces)
    m["saturation"] = mt.saturated_fraction(np.abs(forces) >= ACTUATOR_RATING * (1.0 - RATING_TOLERANCE))
    span = window(float(t[-1] - t[0]))
    m["ride_height"] = mt.mean_over_last(t, defl.mean(axis=1), span)
    m["mean_pitch"] = mt.mean_over_last(t, col[N.BODY_PITCH], span)
    m["mean_roll"] = mt.mean_over_last(t, col[N.BODY_ROLL], span)
    return m


def normalised(key: str, value: float, passive: float) -> float:
    """``value`` relative to passive's, as :data:`METRICS` says (NaN when undefined)."""
    how = METRICS[key].normalise
    if how is None or not (math.isfinite(value) and math.isfinite(passive)):
        return math.nan
    if how == "ratio":
        return value / passive if passive > 0 else math.nan
    return abs(value) / abs(passive) if abs(passive) >= METRICS[key].floor else math.nan
