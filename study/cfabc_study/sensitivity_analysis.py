"""What the sensitivity study's run table says: reductions, Morris and Sobol' indices, the
share of the factor space that reaches the paper, the closest point, the gain family.

Every function takes the run table (one row per run, ``sensitivity.py``) or the point
table made from it (``points``), so the report can be rebuilt from the Parquet file alone.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd

from . import metrics as mt
from . import names as N
from .sensitivity_design import BASELINES, FACTORS, MORRIS_LEVELS, STRATEGIES, problem
from .study import PAPER_REDUCTION

#: the per-run metrics a point carries for each strategy (as METRIC_strategy)
POINT_METRICS = ("rms_heave_acc", "rms_pitch_acc", "rms_roll_acc", "wk_rms_heave_acc", "ride_height_error",
                 "peak_actuator_force", "saturated_fraction", "hardening_fraction", "max_deflection", "finite")
#: SALib's bootstrap draws: fixed, so that the same table always gives the same report (not 0:
#: SALib 1.6's sobol.analyze tests ``if seed:`` and leaves a seed of 0 unseeded)
ANALYSIS_SEED = 1
#: a factor goes to the Sobol' phase if its Morris mu*, relative to the largest mu* of the
#: same output, reaches this for at least one of the six reductions (fixed with the ranges)
SELECT_THRESHOLD = 0.25
MIN_SOBOL_FACTORS = 2
DESIGN_PHASES = ("morris", "sobol")


def reduction_column(baseline: str, channel: str) -> str:
    return f"red_{baseline}_{channel}"


REDUCTIONS = tuple(reduction_column(b, c) for b in BASELINES for c in N.CHANNELS)


def points(table: pd.DataFrame) -> pd.DataFrame:
    """One row per (phase, point, seed): factor values, SALib coordinates, each strategy's
    metrics as METRIC_STRATEGY and CFABC's reductions against each CBC (percent)."""
    idx = ["phase", "point", "seed"]
    per_run = [m for m in POINT_METRICS if m in table.columns]
    wide = table.set_index([*idx, "strategy"])[per_run].unstack("strategy")
    wide.columns = [f"{metric}_{strategy}" for metric, strategy in wide.columns]
    fixed = [f.key for f in FACTORS] + [c for c in table.columns if c.startswith("x_")] + ["gain_scale"]
    out = table.groupby(idx, sort=True)[fixed].first().join(wide).reset_index()
    for b in BASELINES:
        for c in N.CHANNELS:
            ref, cf = f"rms_{c}_acc_{b}", f"rms_{c}_acc_cfabc"
            if ref in out.columns and cf in out.columns:
                out[reduction_column(b, c)] = mt.reduction_percent(out[ref], out[cf])
    return out


def distance(pts: pd.DataFrame, baseline: str = "cbc") -> pd.Series:
    """Euclidean distance in percentage points from the paper's three reductions."""
    sq = sum((pts[reduction_column(baseline, c)] - PAPER_REDUCTION[c]) ** 2 for c in N.CHANNELS)
    return np.sqrt(sq)


def phase_factors(pts: pd.DataFrame, phase: str) -> list[str]:
    """The factors a phase sampled (those with SALib coordinates), in FACTORS order."""
    sub = pts[pts["phase"] == phase]
    return [f.key for f in FACTORS if f"x_{f.key}" in sub.columns and len(sub) and sub[f"x_{f.key}"].notna().all()]


def _design(pts: pd.DataFrame, phase: str) -> tuple[list[str], pd.DataFrame]:
    sub = pts[pts["phase"] == phase].sort_values("point").reset_index(drop=True)
    return phase_factors(pts, phase), sub


def morris_indices(table: pd.DataFrame, outputs: Sequence[str] = REDUCTIONS) -> dict[str, pd.DataFrame]:
    """Morris mu, mu*, sigma and mu*'s confidence per factor, for each output; trajectories
    with a failed run are left out."""
    from SALib.analyze import morris

    names, sub = _design(points(table), "morris")
    out: dict[str, pd.DataFrame] = {}
    if not names:
        return out
    size = len(names) + 1
    X = sub[[f"x_{n}" for n in names]].to_numpy(dtype=float)
    for col in outputs:
        Y = sub[col].to_numpy(dtype=float)
        keep = np.isfinite(Y.reshape(-1, size)).all(axis=1)
        if not keep.any():
            continue
        rows = np.repeat(keep, size)
        with warnings.catch_warnings():  # one trajectory has no sigma: NaN, said in the report
            warnings.simplefilter("ignore", RuntimeWarning)
            si = morris.analyze(problem(names), X[rows], Y[rows], num_levels=MORRIS_LEVELS, seed=ANALYSIS_SEED)
        out[col] = pd.DataFrame({k: np.asarray(si[k], dtype=float) for k in ("mu", "mu_star", "sigma", "mu_star_conf")},
                                index=pd.Index(names, name="factor"))
    return out


def select_factors(screening: dict[str, pd.DataFrame], at_most: int) -> list[str]:
    """The factors for the Sobol' phase: relative mu* (to the largest of the same output) at
    least SELECT_THRESHOLD for some reduction, highest first, at most ``at_most``, at least
    MIN_SOBOL_FACTORS (the highest ranked) when the screening has that many."""
    scores: dict[str, float] = {}
    for df in screening.values():
        top = df["mu_star"].max()
        if not (top > 0):
            continue
        for name, value in (df["mu_star"] / top).fillna(0.0).items():
            scores[name] = max(scores.get(name, 0.0), float(value))
    ranked = sorted(scores, key=lambda n: (-scores[n], [f.key for f in FACTORS].index(n)))
    chosen = [n for n in ranked if scores[n] >= SELECT_THRESHOLD][:at_most]
    if len(chosen) < MIN_SOBOL_FACTORS:
        chosen = ranked[:min(max(MIN_SOBOL_FACTORS, len(chosen)), at_most, len(ranked))]
    if not chosen:  # no usable screening (every run failed): the first factors
        chosen = [f.key for f in FACTORS][:max(1, min(at_most, MIN_SOBOL_FACTORS))]
    return chosen


def selection_scores(screening: dict[str, pd.DataFrame]) -> pd.Series:
    """Each factor's largest relative mu* over the outputs (what ``select_factors`` ranks)."""
    rel = [df["mu_star"] / df["mu_star"].max() for df in screening.values() if df["mu_star"].max() > 0]
    return pd.concat(rel, axis=1).max(axis=1).sort_values(ascending=False) if rel else pd.Series(dtype=float)


def sobol_indices(table: pd.DataFrame, outputs: Sequence[str] = REDUCTIONS) -> dict[str, pd.DataFrame]:
    """First- and total-order Sobol' indices with confidence per factor, for each output;
    base samples with a failed run are left out (their whole block of D + 2 rows)."""
    from SALib.analyze import sobol

    names, sub = _design(points(table), "sobol")
    out: dict[str, pd.DataFrame] = {}
    if not names:
        return out
    block = len(names) + 2
    for col in outputs:
        Y = sub[col].to_numpy(dtype=float)
        keep = np.isfinite(Y.reshape(-1, block)).all(axis=1)
        if not keep.any():
            continue
        with warnings.catch_warnings():  # tiny designs (the tests) give NaN intervals
            warnings.simplefilter("ignore", RuntimeWarning)
            si = sobol.analyze(problem(names), Y[np.repeat(keep, block)], calc_second_order=False,
                               seed=ANALYSIS_SEED)
        out[col] = pd.DataFrame({k: np.asarray(si[k], dtype=float) for k in ("S1", "S1_conf", "ST", "ST_conf")},
                                index=pd.Index(names, name="factor"))
    return out


def design_points(pts: pd.DataFrame) -> pd.DataFrame:
    return pts[pts["phase"].isin(DESIGN_PHASES)]


def closest_point(pts: pd.DataFrame, baseline: str = "cbc") -> pd.Series:
    """The design point (Morris or Sobol') whose three reductions are nearest the paper's;
    the first of equals. With no finite point, the first design point."""
    design = design_points(pts)
    d = distance(design, baseline)
    pick = d.idxmin() if d.notna().any() else design.index[0]
    row = design.loc[pick].copy()
    row["distance"] = float(d.loc[pick])
    return row


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k / n (meaningful also at k = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def shares(pts: pd.DataFrame, phase: str, baseline: str) -> dict[str, float]:
    """How many points of a phase reach the paper's reductions, per channel and all three,
    and how many show CFABC ahead (reduction > 0) on all three."""
    sub = pts[pts["phase"] == phase]
    cols = {c: sub[reduction_column(baseline, c)] for c in N.CHANNELS}
    valid = np.logical_and.reduce([v.notna().to_numpy() for v in cols.values()]) if len(sub) else np.array([], bool)
    n = int(valid.sum())
    out: dict[str, float] = {"n": n}
    reach_all = np.ones(n, dtype=bool)
    ahead_all = np.ones(n, dtype=bool)
    for c, v in cols.items():
        vals = v.to_numpy(dtype=float)[valid]
        reach = vals >= PAPER_REDUCTION[c]
        out[f"reach_{c}"] = int(reach.sum())
        out[f"ahead_{c}"] = int((vals > 0).sum())
        reach_all &= reach
        ahead_all &= vals > 0
    out["reach_all"] = int(reach_all.sum())
    out["ahead_all"] = int(ahead_all.sum())
    out["reach_all_lo"], out["reach_all_hi"] = wilson(out["reach_all"], n)
    return out


def gain_family(table: pd.DataFrame) -> pd.DataFrame:
    """The Pareto phase per (strategy, gain scale): mean and spread over the seeds."""
    fam = table[table["phase"] == "pareto"].copy()
    fam["abs_ride_height_error"] = fam["ride_height_error"].abs()
    cols = ["wk_rms_heave_acc", "peak_actuator_force", "abs_ride_height_error", "saturated_fraction",
            "hardening_fraction", "rms_heave_acc"]
    g = fam.groupby(["strategy", "gain_scale"])[cols]
    out = g.mean().join(g.std(ddof=1).add_suffix("_std")).join(g.size().rename("seeds")).reset_index()
    out["pareto"] = pareto_front(out["peak_actuator_force"].to_numpy(), out["wk_rms_heave_acc"].to_numpy())
    return out


def pareto_front(cost_a, cost_b) -> np.ndarray:
    """True where no other point is at least as good in both costs and better in one."""
    a, b = np.asarray(cost_a, dtype=float), np.asarray(cost_b, dtype=float)
    front = np.zeros(a.size, dtype=bool)
    for i in range(a.size):
        if not (np.isfinite(a[i]) and np.isfinite(b[i])):
            continue
        dominated = (a <= a[i]) & (b <= b[i]) & ((a < a[i]) | (b < b[i]))
        front[i] = not dominated.any()
    return front


def mechanism(pts: pd.DataFrame) -> dict[str, float]:
    """The paper's mechanism made measurable over the design points: how often CBC spends more
    time than CFABC in the hardening region, and whether that goes with a larger reduction."""
    from scipy.stats import spearmanr

    design = design_points(pts)
    out: dict[str, float] = {"n": float(len(design))}
    for s in STRATEGIES:
        col = f"hardening_fraction_{s}"
        out[f"median_{s}"] = float(design[col].median()) if col in design else math.nan
    for b in BASELINES:
        diff = design[f"hardening_fraction_{b}"] - design["hardening_fraction_cfabc"]
        out[f"more_{b}"] = float((diff > 0).mean()) if len(diff) else math.nan
        for c in N.CHANNELS:
            red = design[reduction_column(b, c)]
            ok = diff.notna() & red.notna()
            rho = math.nan
            if ok.sum() > 2 and diff[ok].nunique() > 1 and red[ok].nunique() > 1:
                rho = float(spearmanr(diff[ok], red[ok]).statistic)
            out[f"rho_{b}_{c}"] = rho
    return out
