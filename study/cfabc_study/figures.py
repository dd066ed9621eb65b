"""The counterparts of the paper's figures, as PNG (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from . import names as N  # noqa: E402
from .study import StudyResult, geometry, true_disturbance  # noqa: E402

FIGURES = {
    "road": "fig2_road_inputs.png",
    "attitude": "fig3_attitude.png",
    "acceleration": "fig4_accelerations.png",
    "disturbance": "fig5_lumped_disturbance.png",
    "psd": "psd_vertical_acceleration.png",
    "sweep": "cbc_gain_sweep.png",
}

STYLE = {
    "passive": dict(color="0.45", lw=1.0),
    "cbc": dict(color="tab:blue", lw=1.0),
    "cbc-high": dict(color="tab:purple", lw=1.0, ls="--"),
    "cbc-matched": dict(color="tab:orange", lw=1.0),
    "cfabc": dict(color="tab:red", lw=1.2),
    "cfabc-leso": dict(color="tab:green", lw=1.0, ls="--"),
}
SHORT = {"passive": "Passive", "cbc": "CBC (equal gains)", "cbc-high": "CBC (high gains)",
         "cbc-matched": "CBC (matched ride height)", "cfabc": "CFABC", "cfabc-leso": "CFABC + LESO"}


def _compared(result: StudyResult) -> list[str]:
    """Passive, CBC and CFABC as in the paper, plus the matched CBC when there is one."""
    want = ["passive", "cbc", "cbc-matched", "cfabc"]
    return [k for k in want if k in result.records and result.records[k] is not None]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _title(result: StudyResult, what: str) -> str:
    return f"{what} (seed {result.seeds[0]})"


def fig_road(result: StudyResult, path: Path) -> Path:
    rec = next(r for r in result.records.values() if r is not None)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for ax, (i, side) in zip(axes, ((2, "left"), (1, "right"))):
        ax.plot(rec.t, rec[N.road_z(i)] * 1e3, lw=0.9, color="tab:brown", label=f"front {side} ({N.STATION_LABELS[i]})")
        rear = i + 2
        ax.plot(rec.t, rec[N.road_z(rear)] * 1e3, lw=0.7, color="tab:gray", alpha=0.8,
                label=f"rear {side} ({N.STATION_LABELS[rear]}, delayed)")
        ax.set_ylabel("road height [mm]")
        ax.set_title(f"{side.capitalize()} wheel track")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(result, "Road inputs, ISO 8608 class E, 20 km/h"))
    return _save(fig, path)


def _multi(result: StudyResult, path: Path, rows, title: str, references=None) -> Path:
    keys = _compared(result)
    fig, axes = plt.subplots(len(rows), 1, figsize=(9, 7.5), sharex=True)
    for j, (ax, (name, scale, ylabel, sub)) in enumerate(zip(axes, rows)):
        for k in keys:
            rec = result.records[k]
            ax.plot(rec.t, rec[name] * scale, label=SHORT.get(k, k), **STYLE.get(k, {}))
        ref_rec = result.records.get("cfabc")
        if references and ref_rec is not None and ref_rec.has(references[j]):
            ax.plot(ref_rec.t, ref_rec[references[j]] * scale, color="k", lw=0.8, ls=":",
                    label="terrain reference (CFABC run)")
        ax.set_ylabel(ylabel)
        ax.set_title(sub)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(result, title))
    return _save(fig, path)


def fig_attitude(result: StudyResult, path: Path) -> Path:
    deg = 180.0 / np.pi
    return _multi(result, path, [
        (N.BODY_Z, 1e3, "heave [mm]", "(a) Vertical displacement"),
        (N.BODY_ROLL, deg, "roll [deg]", "(b) Roll angle"),
        (N.BODY_PITCH, deg, "pitch [deg]", "(c) Pitch angle"),
    ], "Body attitude: passive, CBC and CFABC",
        references=[N.channel("heave", "reference"), N.channel("roll", "reference"), N.channel("pitch", "reference")])


def fig_acceleration(result: StudyResult, path: Path) -> Path:
    return _multi(result, path, [
        (N.BODY_AZ, 1.0, "vertical acc. [m/s²]", "(a) Vertical acceleration"),
        (N.BODY_ROLL_ACC, 1.0, "roll acc. [rad/s²]", "(b) Roll acceleration"),
        (N.BODY_PITCH_ACC, 1.0, "pitch acc. [rad/s²]", "(c) Pitch acceleration"),
    ], "Body accelerations: passive, CBC and CFABC")


def fig_disturbance(result: StudyResult, path: Path) -> Path:
    rec = result.records.get("cfabc")
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    if rec is None:
        for ax in axes:
            ax.text(0.5, 0.5, "no CFABC run", ha="center", va="center", transform=ax.transAxes)
        return _save(fig, path)
    truth = true_disturbance(rec, geometry(rec), result.feedthrough)
    units = {"heave": "m/s²", "pitch": "rad/s²", "roll": "rad/s²"}
    for ax, c in zip(axes, N.CHANNELS):
        ax.plot(rec.t, truth[c], color="0.6", lw=0.6, label="true  x'' − F − β·U applied")
        ax.plot(rec.t, rec[N.channel(c, "leso")], color="tab:green", lw=0.8, label="LESO estimate z3")
        ax.plot(rec.t, rec[N.channel(c, "network")], color="tab:red", lw=1.4, label="RBF network W·H")
        ax.set_ylabel(f"{c} [{units[c]}]")
        ax.set_title(f"{c.capitalize()} channel")
        ax.grid(alpha=0.3)
        # the true value is wideband; keep the view on the estimates
        lo = np.nanmin([np.percentile(truth[c], 0.5), rec[N.channel(c, "network")].min(), np.percentile(rec[N.channel(c, "leso")], 0.5)])
        hi = np.nanmax([np.percentile(truth[c], 99.5), rec[N.channel(c, "network")].max(), np.percentile(rec[N.channel(c, "leso")], 99.5)])
        pad = 0.1 * (hi - lo if hi > lo else 1.0)
        ax.set_ylim(lo - pad, hi + pad)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(result, "Lumped disturbance in CFABC: true vs network vs LESO"))
    return _save(fig, path)


def fig_psd(result: StudyResult, path: Path) -> Path:
    fs = 1.0 / result.scenario.step
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for k in _compared(result):
        rec = result.records[k]
        n = len(rec.t)
        f, p = signal.welch(rec[N.BODY_AZ], fs=fs, nperseg=min(n, int(4 * fs)), detrend="constant")
        sel = (f > 0) & (f <= 50)
        ax.loglog(f[sel], p[sel], label=SHORT.get(k, k), **STYLE.get(k, {}))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD of vertical acc. [(m/s²)²/Hz]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(_title(result, "Body vertical acceleration spectrum (Welch)"))
    return _save(fig, path)


def fig_sweep(result: StudyResult, path: Path) -> Path:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    if not result.sweep:
        for ax in (ax1, ax2):
            ax.text(0.5, 0.5, "no sweep", ha="center", va="center", transform=ax.transAxes)
        return _save(fig, path)
    scales = np.array([sp.scale for sp in result.sweep])
    worst = np.array([sp.worst for sp in result.sweep]) * 1e3
    mean = np.array([np.mean(np.abs(sp.ride_errors)) for sp in result.sweep]) * 1e3
    ax1.loglog(scales, np.where(np.isfinite(worst), worst, np.nan), "o-", color="tab:blue", label="CBC, worst seed")
    ax1.loglog(scales, mean, "s--", color="tab:blue", alpha=0.6, ms=4, label="CBC, mean over seeds")
    if np.isfinite(result.tolerance):
        ax1.axhline(result.tolerance * 1e3, color="tab:red", ls="--", label="tolerance (CFABC's worst seed)")
    if "cfabc" in result.metrics:
        ax1.axhline(np.mean([abs(m["ride_height_error"]) for m in result.metrics["cfabc"]]) * 1e3,
                    color="tab:red", ls=":", label="CFABC, mean over seeds")
    if result.matched:
        g = result.strategies[result.matched].cbc_gains[0][1] / result.strategies["cbc"].cbc_gains[0][1] \
            if "cbc" in result.strategies else None
        if g:
            ax1.axvline(g, color="tab:orange", lw=1.0, label="matched CBC")
    ax1.yaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    ax1.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax1.set_xlabel("CBC gain scale (k1, kb1 x CFABC's)")
    ax1.set_ylabel("|ride-height error| [mm]")
    ax1.grid(alpha=0.3, which="both")
    ax1.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xticks(scales)
        ax.set_xticklabels([f"{s:g}" for s in scales])
        ax.minorticks_off()
    rms = np.array([np.nanmean(sp.rms["heave"]) for sp in result.sweep])
    ax2.plot(scales, rms, "o-", color="tab:blue", label="CBC (mean over seeds)")
    if "cfabc" in result.metrics:
        ax2.axhline(np.mean([m["rms_heave_acc"] for m in result.metrics["cfabc"]]), color="tab:red", ls="--", label="CFABC")
    if "passive" in result.metrics:
        ax2.axhline(np.mean([m["rms_heave_acc"] for m in result.metrics["passive"]]), color="0.45", ls=":", label="passive")
    ax2.set_xlabel("CBC gain scale (k1, kb1 x CFABC's)")
    ax2.set_ylabel("RMS vertical acc. [m/s²]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    fig.suptitle("Fair protocol: CBC gain sweep")
    return _save(fig, path)


def write_all(result: StudyResult, folder: Path) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    makers = {"road": fig_road, "attitude": fig_attitude, "acceleration": fig_acceleration,
              "disturbance": fig_disturbance, "psd": fig_psd, "sweep": fig_sweep}
    return {k: makers[k](result, folder / FIGURES[k]) for k in FIGURES}
