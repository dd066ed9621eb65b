"""Summary plots of a sweep table (``cfabc_study.sweep``), PNG through matplotlib's Agg.

* ``load_ratio.png``: RMS body accelerations and the ride-height error against the
  load ratio, one line per controller (mean over every other factor, band = one
  standard deviation);
* ``heatmap.png``: a metric over road class x speed, one panel per controller (mean
  over load ratios and seeds), on one colour scale so panels compare directly.

The figures are built with ``matplotlib.figure.Figure`` rather than pyplot: no global
backend or figure registry, so plotting from a worker thread or next to another
module's pyplot figures is safe, and the canvas is Agg whatever backend is set.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

#: continuous factors with more distinct values than this are binned (Monte Carlo)
MAX_LEVELS = 12
BINS = 6

LABELS = {
    "rms_az": ("RMS body vertical acceleration", "m/s$^2$", 1.0),
    "rms_pitch_acc": ("RMS pitch acceleration", "rad/s$^2$", 1.0),
    "rms_roll_acc": ("RMS roll acceleration", "rad/s$^2$", 1.0),
    "max_deflection": ("max |suspension deflection|", "mm", 1e3),
    "peak_force": ("peak |actuator force|", "kN", 1e-3),
    "heave_error": ("mean heave error, final window", "mm", 1e3),
}
LOAD_PANELS = ("rms_az", "rms_pitch_acc", "rms_roll_acc", "heave_error")


def _variants(df):
    """A label per row: the mode, plus the gain set when there are several."""
    several = df["gain_set"].nunique() > 1
    return df["mode_name"] + (" g" + (df["gain_set"] + 1).astype(str) if several else "")


def _gain_note(fig, df) -> None:
    """With several gain sets, say below the plot what g1, g2, ... are."""
    if df["gain_set"].nunique() < 2:
        return
    sets = df.drop_duplicates("gain_set").sort_values("gain_set")
    text = "; ".join(f"g{g + 1}: {gains or 'start values'}" for g, gains in zip(sets["gain_set"], sets["gains"],
                                                                             strict=True))
    fig.supxlabel(text, fontsize="small")


def _variant_order(df) -> list[str]:
    """Variants in mode order (passive, CBC, CFABC, CFABC+LESO), then gain set."""
    keyed = df.assign(variant=_variants(df)).drop_duplicates("variant")
    return keyed.sort_values(["mode", "gain_set"])["variant"].tolist()


def _levels(values, max_levels: int = MAX_LEVELS):
    """(level of each value, sorted level centres): exact values, or equal bins."""
    values = np.asarray(values, dtype=float)
    unique = np.unique(values)
    if len(unique) <= max_levels:
        return values, unique
    edges = np.linspace(unique[0], unique[-1], BINS + 1)
    idx = np.clip(np.digitize(values, edges[1:-1]), 0, BINS - 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return centres[idx], centres


def plot_load_ratio(df, path: Path) -> Path:
    df = df.assign(variant=_variants(df), level=_levels(df["load_ratio"])[0])
    panels = [m for m in LOAD_PANELS if m in df and df[m].notna().any()]
    fig = Figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(2, 2, squeeze=False).ravel()
    for ax, metric in zip(axes, panels, strict=False):  # spare axes are hidden below
        title, unit, scale = LABELS[metric]
        for variant in _variant_order(df):
            group = df[df["variant"] == variant]
            stats = group.groupby("level")[metric].agg(["mean", "std", "count"]).sort_index()
            x = stats.index.to_numpy(dtype=float)
            mean = stats["mean"].to_numpy() * scale
            std = np.nan_to_num(stats["std"].to_numpy() * scale)  # one sample: no band
            (line,) = ax.plot(x, mean, marker="o", label=variant)
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.15, linewidth=0)
        ax.set_title(title)
        ax.set_xlabel("load ratio r (-)")
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    if panels:
        axes[0].legend(title="controller", fontsize="small")
    n = len(df)
    fig.suptitle(f"Metrics against the load ratio ({n} runs; mean over road class, speed and seed, band = 1 std)")
    _gain_note(fig, df)
    fig.savefig(path, dpi=110)
    return path


def plot_heatmap(df, path: Path, metric: str = "rms_az") -> Path:
    title, unit, scale = LABELS[metric]
    df = df.assign(variant=_variants(df), speed_level=_levels(df["speed_kmh"])[0])
    roads = df.groupby("road_class")["gq"].first().sort_values()
    speeds = np.unique(df["speed_level"])
    variants = _variant_order(df)
    tables = []
    for variant in variants:
        g = df[df["variant"] == variant]
        t = g.pivot_table(index="road_class", columns="speed_level", values=metric, aggfunc="mean")
        tables.append(t.reindex(index=roads.index, columns=speeds).to_numpy(dtype=float) * scale)
    finite = np.concatenate([t[np.isfinite(t)] for t in tables]) if tables else np.array([])
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 10:
        norm = LogNorm(finite.min(), finite.max())  # road classes step Gq by 4x: a log scale reads evenly
    elif finite.size:
        norm = Normalize(finite.min(), finite.max())
    else:
        norm = Normalize(0.0, 1.0)
    # up to three panels in a row, more in a near-square grid
    ncols = max(1, len(variants) if len(variants) <= 3 else math.ceil(math.sqrt(len(variants))))
    nrows = -(-len(variants) // ncols) or 1
    width = max(8.0, 1.6 + (0.8 * len(speeds) + 1.4) * ncols + 1.2)
    fig = Figure(figsize=(width, 1.4 + (0.5 * len(roads) + 1.0) * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    image = None
    for ax, variant, table in zip(axes, variants, tables, strict=False):  # spare axes hidden below
        image = ax.imshow(np.ma.masked_invalid(table), norm=norm, cmap="viridis", aspect="auto", origin="lower")
        ax.set_xticks(range(len(speeds)), [f"{v:g}" for v in np.round(speeds, 1)])
        ax.set_yticks(range(len(roads)), [f"{r} ({g * 1e6:g})" for r, g in roads.items()])
        ax.set_xlabel("speed (km/h)")
        ax.set_title(variant)
        for (i, j), value in np.ndenumerate(table):
            if np.isfinite(value):
                ax.text(j, i, f"{value:.3g}", ha="center", va="center", fontsize="x-small",
                        color="white" if norm(value) < 0.6 else "black")
    for ax in axes[len(variants):]:
        ax.set_visible(False)
    axes[0].set_ylabel("road class (Gq(n0), 1e-6 m$^3$)")
    if image is not None:
        bar = fig.colorbar(image, ax=axes[: len(variants)].tolist(), label=f"{title} ({unit})")
        if isinstance(norm, LogNorm):  # a log bar over less than two decades shows too few labels
            bar.set_ticks(np.geomspace(norm.vmin, norm.vmax, 6), labels=[
                f"{t:.3g}" for t in np.geomspace(norm.vmin, norm.vmax, 6)])
            bar.ax.minorticks_off()
    fig.suptitle(f"{title}: road class x speed\n(mean over load ratio and seed, {len(df)} runs)")
    _gain_note(fig, df)
    fig.savefig(path, dpi=110)
    return path


def write_all(df, out: Path, metric: str = "rms_az") -> list[Path]:
    """Both figures into ``out`` from the rows that ran (no error)."""
    out.mkdir(parents=True, exist_ok=True)
    return [plot_load_ratio(df, out / "load_ratio.png"), plot_heatmap(df, out / "heatmap.png", metric)]
