"""The sensitivity study's report: ``sensitivity.md`` and its figures, from the run table.

``write_all`` saves the run table as Parquet, reads it back, and computes every figure
and number from what it read (``sensitivity_analysis``), so that the report shows what
the saved table holds and nothing else. Only the run counts and wall times of the
phases come from the run log (``sensitivity.json``).
"""

from __future__ import annotations

from .report import render_markdown
from .sensitivity import FACTORS, Factor


def _num(v: float) -> str:
    return f"{v:.4g}"


def _range(f: Factor) -> str:
    return f"{_num(f.lo * f.scale)} - {_num(f.hi * f.scale)}"


def factor_table(nominal: dict[str, float] | None = None) -> str:
    """The factors, their ranges and the basis of each, as a Markdown table."""
    head = ["factor", "key", "unit", "reconstruction", "range", "sampled", "basis"]
    rows = []
    for f in FACTORS:
        unit = f.shown_unit or f.unit
        value = _num(nominal[f.key] * f.scale) if nominal and f.key in nominal else "-"
        rows.append([f.label, f"`{f.key}`", unit, value, _range(f), "log-uniform" if f.log else "uniform", f.basis])
    return render_markdown(head, rows)
