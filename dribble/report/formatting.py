"""Numbers as the report's text writes them ("never", "n/a", "mean ± SE [CI]")."""
from __future__ import annotations

import math

import pandas as pd

from .. import stats as st


def _fmt(v) -> str:
    return "never" if v is None or (isinstance(v, float) and (math.isnan(v) or math.isinf(v))) else f"{v:g}"


def _num(v: float, digits: int = 2) -> str:
    if v is None or math.isnan(v):
        return "n/a"
    if math.isinf(v):
        return "never" if v > 0 else "-inf"
    return f"{v:.{digits}f}"


def _interval(iv: st.Interval, digits: int = 2, scale: float = 1.0) -> str:
    if not iv.defined:
        return "CI undefined"
    return f"[{_num(scale * iv.lo, digits)}, {_num(scale * iv.hi, digits)}]"


def _p(p: float) -> str:
    return "n/a" if p is None or math.isnan(p) else (f"{p:.3f}" if p >= 0.001 else "< 0.001")


def _pct(r: float) -> str:
    return "n/a" if math.isnan(r) else f"{100 * r:.1f} %"


def _cell(r, m: str, digits: int) -> str:
    """mean ± SE [95 % CI] of a run-level measure."""
    se = "" if pd.isna(r[f"{m}_se"]) else f" ± {r[f'{m}_se']:.{digits}f}"
    ci = "" if pd.isna(r[f"{m}_lo"]) else f" [{r[f'{m}_lo']:.{digits}f}, {r[f'{m}_hi']:.{digits}f}]"
    return f"{r[m]:.{digits}f}{se}{ci}"
