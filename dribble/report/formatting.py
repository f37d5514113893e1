"""Numbers as the report's text writes them ("never", "n/a", "mean ± SE [CI]")."""
from __future__ import annotations

import math

import pandas as pd

from .. import stats as st


def episodes_text(v) -> str:
    """An episode count, or "never" for a time to threshold that was not reached (None, NaN, inf)."""
    return "never" if v is None or (isinstance(v, float) and (math.isnan(v) or math.isinf(v))) else f"{v:g}"


def number(v: float, digits: int = 2) -> str:
    """A value with ``digits`` decimals; "n/a" when undefined, "never" for a time that is +inf."""
    if v is None or math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return "never" if v > 0 else "-inf"
    return f"{v:.{digits}f}"


def interval(iv: st.Interval, digits: int = 2, scale: float = 1.0) -> str:
    """A CI as "[lo, hi]" (times ``scale``: 100 for percent)."""
    if not iv.defined:
        return "CI undefined"
    return f"[{number(scale * iv.lo, digits)}, {number(scale * iv.hi, digits)}]"


def p_value(p: float) -> str:
    """A p-value to three decimals, "< 0.001" below that."""
    return "n/a" if p is None or math.isnan(p) else (f"{p:.3f}" if p >= 0.001 else "< 0.001")


def percent(r: float) -> str:
    """A ratio as a percentage to one decimal ("26.6 %")."""
    return "n/a" if math.isnan(r) else f"{100 * r:.1f} %"


def mean_se_ci(r, m: str, digits: int) -> str:
    """mean ± SE [95 % CI] of a run-level measure."""
    se = "" if pd.isna(r[f"{m}_se"]) else f" ± {r[f'{m}_se']:.{digits}f}"
    ci = "" if pd.isna(r[f"{m}_lo"]) else f" [{r[f'{m}_lo']:.{digits}f}, {r[f'{m}_hi']:.{digits}f}]"
    return f"{r[m]:.{digits}f}{se}{ci}"
