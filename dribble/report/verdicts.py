"""How a claim of the paper is judged: the :class:`Claim` (its verdict, what was measured, the statistic,
CI and test it rests on) and the rules that reach a verdict (an ordering of means, a value against a CI,
the paper's best-of-5 procedure run on our runs)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .. import reference
from .. import stats as st
from .configuration import Configuration
from .formatting import interval, number, p_value
from .tables import BEST_OF, MEASURES, best_of_k, central, paper_index, percentile_of, run_values

REPRODUCED, CONTRADICTED, UNDECIDED = "reproduced", "contradicted", "undecided"
INFORMATION = "information"  # a measurement beside a claim (another threshold than the paper's): no verdict
BY_CONSTRUCTION, NOT_CHECKED = "fails by construction", "not checked"
RUNS = "runs"                 # the statistical unit: each run's final-window mean (all runs of the method)
EPISODES = "test episodes"    # the episodes of a Table 2 row: one best run's policy


@dataclass
class Claim:
    """A claim of the paper as a hypothesis: what it says, the verdict, what we measured, and the
    statistic, CI and test the verdict rests on."""

    text: str
    status: str  # reproduced | contradicted | undecided | fails by construction | not checked | information
    ours: str
    key: str = ""
    n: int | None = None        # samples per group the verdict rests on
    unit: str = RUNS            # what a sample is (RUNS, EPISODES)
    ci: str = ""                # the statistic and its 95 % CI, beside the paper's value
    test: str = ""              # the test and its p-values, or the rule for a CI
    needed: int | None = None   # samples per group that would decide an undecided claim at 80 % power

    @property
    def verdict(self) -> str:
        if self.status == UNDECIDED and self.n is not None:
            return f"undecided with {self.n} {self.unit if self.unit == RUNS else 'episodes'}"
        return self.status

    @property
    def needed_text(self) -> str:
        if self.status != UNDECIDED:
            return ""
        unit = "runs" if self.unit == RUNS else "test episodes"
        if self.needed is None:
            if "CI undefined" in self.ci:
                return ("The CI is undefined: in most resamples neither time is finite (the threshold is not reached "
                        "within the episodes run)")
            return "More samples cannot be sized: no effect observed (equal, or constant, values)"
        return f"About {self.needed} {unit} per group would decide it (80 % power)"


@dataclass
class Comparison:
    """One directional comparison: mean(a) is ``alternative`` ("less", "greater") than mean(b)."""

    name: str
    a: np.ndarray
    b: np.ndarray
    alternative: str
    paper_d: float | None = None
    paired: bool = False

    def run(self) -> dict:
        a, b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        other = "greater" if self.alternative == "less" else "less"
        if self.paired:
            d = a - b
            p, q = st.sign_flip_test(d, self.alternative), st.sign_flip_test(d, other)
            iv = st.paired_difference(d)
            eff = float(d.mean() / d.std(ddof=1)) if len(d) > 1 and d.std(ddof=1) > 0 else float("nan")
        else:
            p, q = st.permutation_test(a, b, self.alternative), st.permutation_test(a, b, other)
            iv = st.difference(a, b)
            eff = st.cohens_d(a, b)
        sizes = [abs(x) for x in (eff, self.paper_d) if x is not None and not math.isnan(x)]
        needed = st.runs_needed(max(sizes), paired=self.paired) if sizes else None
        if needed is not None and needed <= min(len(a), len(b)):
            # the paper's larger effect asks for fewer samples than we have: the observed effect decides
            needed = st.runs_needed(abs(eff), paired=self.paired) if not math.isnan(eff) else None
        return {"p": p, "p_other": q, "diff": iv, "d": eff, "needed": needed}


def ordering_claim(key: str, text: str, comparisons: list[Comparison], unit: str, note: str = "") -> Claim:
    """Every comparison must hold (intersection-union: each one-sided test at alpha); the claim is
    contradicted when one is significant the other way (at alpha / m, m comparisons)."""
    results = [c.run() for c in comparisons]
    m, alpha = len(results), st.ALPHA
    if all(r["p"] < alpha for r in results):
        status = REPRODUCED
    elif any(r["p_other"] < alpha / m for r in results):
        status = CONTRADICTED
    else:
        status = UNDECIDED
    open_ = [r["needed"] for r in results if r["p"] >= alpha]
    needed = None if not open_ or any(n is None for n in open_) else max(open_)
    n = min(min(len(c.a), len(c.b)) for c in comparisons)
    kind = "paired sign-flip test" if comparisons[0].paired else "permutation test of Welch's t"
    ours = "; ".join(f"{c.name}: {number(np.mean(c.a))} vs {number(np.mean(c.b))}" for c in comparisons)
    ci = "; ".join(f"{c.name.split(':')[0]} diff {number(r['diff'].estimate)} {interval(r['diff'])}"
                   for c, r in zip(comparisons, results))
    test = (f"one-sided {kind} per comparison, p = " + ", ".join(p_value(r["p"]) for r in results)
            + (f" (all < {alpha:g} to reproduce; the other way < {alpha / m:.3g} contradicts)" if m > 1 else ""))
    return Claim(text, status, ours + (f" ({note})" if note else ""), key, n, unit, ci, test, needed)


def value_claim(key: str, text: str, iv: st.Interval, paper: float, low: float, high: float, unit: str,
                 name: str, digits: int = 2, ours: str = "", scale: float = 1.0,
                 how: str = f"bootstrap CI ({st.RESAMPLES} resamples)") -> Claim:
    """The paper's value against the CI: contradicted when outside it; reproduced when inside it
    and the CI lies within the declared tolerance [low, high] around it; else undecided."""
    if not iv.defined:
        status = UNDECIDED
    elif not iv.contains(paper):
        status = CONTRADICTED
    elif low <= iv.lo and iv.hi <= high:
        status = REPRODUCED
    else:
        status = UNDECIDED
    needed = st.runs_to_decide_value(iv, paper, min(paper - low, high - paper)) if status == UNDECIDED else None
    ci = (f"{name} {number(scale * iv.estimate, digits)} {interval(iv, digits, scale)} "
          f"(paper {number(scale * paper, digits)})")
    test = (f"{how}: the paper's value outside it contradicts; inside it, with "
            f"the CI within [{number(scale * low, digits)}, {number(scale * high, digits)}], reproduces")
    return Claim(text, status, ours or ci, key, iv.n, unit, ci, test, needed)


def paper_row(c: Configuration) -> pd.Series | None:
    """The paper's Table 2 row of the method ``c`` ran (by its identity)."""
    i = paper_index(c)
    return None if i is None else reference.table2().iloc[i]


def paper_d(a: Configuration, b: Configuration, column: str) -> float | None:
    """Cohen's d of the paper's Table 2 rows of ``a`` and ``b`` (means and SDs), None without both rows."""
    ra, rb = paper_row(a), paper_row(b)
    if ra is None or rb is None:
        return None
    mean = "t_dp_s" if column == "t_dp" else "pct_t_fs"
    return st.paper_d(ra[mean], ra[f"{column}_sd"], rb[mean], rb[f"{column}_sd"])


def _procedure_draws(c: Configuration, window: tuple[int, int]) -> pd.DataFrame | None:
    """The distribution of the per-row Table 2 row the paper's procedure gives ``c`` (:func:`.tables.best_of_k`):
    one row a group of 5 runs; None when undefined (nothing trained, or a group's best run not tested)."""
    draws = best_of_k(run_values(c, window, per_row=True))
    return None if draws.empty or draws[list(MEASURES)].isna().to_numpy().any() else draws


def _paired(draws: list[pd.DataFrame]) -> list[pd.DataFrame]:
    """Draw i of a claim: each method's best-of-5 row of a group of its own. The first method's groups in their
    order, each other method's under a seeded permutation (so that no draw pairs the same run numbers, which
    share their random streams), a method with one group (N <= 5) the same in every draw."""
    count = max(len(d) for d in draws)
    out = []
    for j, d in enumerate(draws):
        if len(d) == 1:
            order = np.zeros(count, dtype=np.int64)
        else:
            order = np.arange(count) if j == 0 else np.random.default_rng([st.SEED, j]).permutation(len(d))
        out.append(d.iloc[order].reset_index(drop=True))
    return out


def procedure_claim(key: str, text: str, methods: list[Configuration], window: tuple[int, int],
                     statistics: list[tuple], ours: str) -> Claim | None:
    """A Table 2 claim judged against the paper's procedure run on our runs: for :data:`.tables.GROUPS` draws,
    each method's Table 2 row as the paper made it (the best of 5 random runs by the final-window reward sum),
    and each statistic ``(name, f(a, b), paper's value, digits)`` of those rows. Contradicted when a paper's
    value lies outside the central 95 % of its statistic's distribution, else reproduced. None (the caller
    keeps the test-episode verdict) when there is only one group (N <= 5 for every method) or a draw is
    undefined (:func:`_procedure_draws`)."""
    draws = [_procedure_draws(c, window) for c in methods]
    if any(d is None for d in draws) or all(len(d) == 1 for d in draws):
        return None
    rows = _paired(draws)
    shown, outside = [], False
    for name, f, p0, digits in statistics:
        v = np.asarray(f(*rows), dtype=float)
        lo, hi = central(v)
        outside = outside or not (lo <= p0 <= hi)
        shown.append(f"{name}: best of {BEST_OF} median {number(float(np.median(v)), digits)} "
                     f"[{number(lo, digits)}, {number(hi, digits)}] (paper {number(p0, digits)}, at its "
                     f"{percentile_of(v, p0):.1f} percentile)")
    runs = ", ".join(f"{c.label} {c.runs}" for c in methods)
    test = (f"the paper's procedure on our runs: {len(rows[0])} draws of a random group of {BEST_OF} of each "
            f"method's N runs (N: {runs}; seed {st.SEED}), each group's best run by the final-window reward sum "
            "giving the method's Table 2 row; the paper's value outside the central 95 % of the statistic's "
            "distribution over the draws contradicts, inside it reproduces")
    return Claim(text, CONTRADICTED if outside else REPRODUCED, ours, key, min(c.runs for c in methods), RUNS,
                 "; ".join(shown), test)
