"""The claims as tables: summary.md's (a table, then each claim's details) and claims.csv's."""
from __future__ import annotations

import pandas as pd

from .verdicts import RUNS, Claim


def claims_markdown(claim_list: list[Claim]) -> list[str]:
    """The claims as a table (verdict, N, statistic and CI, test), then the details of each."""
    lines = ["| Claim | Verdict | N per group | Statistic [95 % CI] (paper) | Test |", "|---|---|---|---|---|"]
    for c in claim_list:
        n = "" if c.n is None else f"{c.n} {'runs' if c.unit == RUNS else 'episodes'}"
        lines.append(f"| {c.text} | **{c.verdict}** | {n} | {c.ci or '—'} | {c.test or '—'} |")
    lines += ["", "Details:", ""]
    for c in claim_list:
        extra = f" {c.needed_text}." if c.needed_text else ""
        lines.append(f"- **{c.verdict}**: {c.text}. Ours: {c.ours}.{extra}")
    counts: dict[str, int] = {}
    for c in claim_list:
        counts[c.status] = counts.get(c.status, 0) + 1
    lines += ["", "Verdicts: " + ", ".join(f"{k} {v}" for k, v in counts.items()) + ".", ""]
    return lines


def claims_frame(claim_list: list[Claim]) -> pd.DataFrame:
    """The claims as a table (claims.csv)."""
    return pd.DataFrame([{"key": c.key, "claim": c.text, "status": c.status, "verdict": c.verdict, "n": c.n,
                          "unit": c.unit, "statistic_ci": c.ci, "test": c.test, "needed": c.needed, "ours": c.ours}
                         for c in claim_list])
