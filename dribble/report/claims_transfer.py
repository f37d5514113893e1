"""The paper's claims on knowledge transfer (section 6): the source's quality matters (experiment iv), and
Figure 5's mean-reward remarks, on every run's final-window values."""
from __future__ import annotations

import math

import pandas as pd

from .. import stats as st
from .claim_registry import ClaimInputs, ClaimSpec, claim
from .configuration import PAPER_BEST, SOURCE_ORDER, Configuration, learned
from .formatting import interval, number, p_value
from .verdicts import REPRODUCED, RUNS, UNDECIDED, Claim, Comparison, ordering_claim

QUALITY = dict(statistic="each run's final-window t_DP and %t_FS, with each other source against the best one",
               test="two-sided permutation tests of Welch's t",
               tolerance=f"any p < {st.ALPHA:g} / m (Bonferroni over the m comparisons); no difference cannot "
                         "contradict")


@claim("source_quality_cosh", statement="CoSh: the knowledge transfer result depends on the source's quality "
                                        "(experiment iv)", **QUALITY)
def source_quality_cosh(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _source_quality_claim(x, spec, "CoSh")


@claim("source_quality_nash", statement="NASh: the knowledge transfer result depends on the source's quality "
                                        "(experiment iv)", **QUALITY)
def source_quality_nash(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _source_quality_claim(x, spec, "NASh")


def _source_quality_claim(x: ClaimInputs, spec: ClaimSpec, family: str) -> Claim:
    """With some source other than the best one, the final-window t_DP or %t_FS over runs differs from the
    best source's (two-sided permutation tests of Welch's t, Bonferroni over the m comparisons). A
    difference can be shown, its absence cannot: the claim is reproduced or undecided, never contradicted."""
    by_source: dict[str, Configuration] = {}
    for c in learned(x.configs, family, source=None):
        if c.q_init == PAPER_BEST[family]:
            by_source.setdefault(c.source, c)
    if "best" not in by_source or len(by_source) < 2 or any(c.runs < 2 for c in by_source.values()):
        return spec.not_checked(f"needs {family} {PAPER_BEST[family]} runs with the best and another source")
    runs = x.runs
    ref = runs[by_source["best"].label]
    others = sorted((s for s in by_source if s != "best"),
                    key=lambda s: SOURCE_ORDER.index(s) if s in SOURCE_ORDER else 9)
    results = []
    for s in others:
        r = runs[by_source[s].label]
        for col in ("t_dp", "pct_t_fs"):
            a, b = r[col].to_numpy(), ref[col].to_numpy()
            p = min(1.0, 2 * min(st.permutation_test(a, b, "less"), st.permutation_test(a, b, "greater")))
            results.append((s, col, p, st.difference(a, b), st.cohens_d(a, b)))
    m = len(results)
    level = st.ALPHA / m
    status = REPRODUCED if any(p < level for *_, p, _, _ in results) else UNDECIDED
    sizes = [abs(d) for *_, d in results if not math.isnan(d)]
    needed = None
    if status == UNDECIDED and sizes and max(sizes) > 0:
        needed = st.runs_needed(max(sizes), alpha=level / 2)
    ours = "; ".join(f"{s} source {col} {number(float(runs[by_source[s].label][col].mean()))} vs best "
                     f"{number(float(ref[col].mean()))}" for s, col, *_ in results)
    ci = "; ".join(f"{s} - best {col} {number(iv.estimate)} {interval(iv)}" for s, col, _, iv, _ in results)
    test = (f"two-sided permutation tests of Welch's t, p = {', '.join(p_value(p) for *_, p, _, _ in results)} "
            f"(any < {level:.3g}, Bonferroni over {m}, reproduces; no difference cannot contradict)")
    return Claim(spec.statement, status, "final-window values over runs: " + ours, spec.key,
                 min(c.runs for c in by_source.values()), RUNS, ci, test, needed)


REWARDS = dict(statistic="each run's final-window mean reward of the agent", test="one-sided permutation tests of "
               "Welch's t, one per comparison", tolerance=f"every p < {st.ALPHA:g}; one significant the other way "
               "contradicts")
REWARDS_NEED = "needs trained DL, CoSh and NASh runs (at least 2 each)"


def _final_rewards(x: ClaimInputs) -> dict[str, pd.DataFrame] | None:
    """Figure 5's methods' run-level final-window values by family, None unless each has 2 runs or more."""
    picks = x.picks
    if not all(picks.values()) or any(c.runs < 2 for c in picks.values()):
        return None
    return {f: x.runs[c.label] for f, c in picks.items()}


def _reward_ordering(x: ClaimInputs, spec: ClaimSpec, col: str, order: tuple[str, str, str]) -> Claim:
    """The final mean reward ``col`` of the three methods falls in ``order`` (highest first)."""
    v = _final_rewards(x)
    if v is None:
        return spec.not_checked(REWARDS_NEED)
    return ordering_claim(spec.key, spec.statement, [
        Comparison(f"{a} > {b}: {col}", v[a][col].to_numpy(), v[b][col].to_numpy(), "greater")
        for a, b in zip(order, order[1:])], RUNS, "final-window mean reward over runs")


@claim("reward_x", statement="NASh has the highest final mean reward of Agent_x and DL the lowest", **REWARDS)
def reward_x(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _reward_ordering(x, spec, "reward_x", ("NASh", "CoSh", "DL"))


@claim("reward_y", statement="DL has the highest final mean reward of Agent_y and NASh the lowest", **REWARDS)
def reward_y(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _reward_ordering(x, spec, "reward_y", ("DL", "CoSh", "NASh"))


@claim("reward_theta", statement="DL has the highest final mean reward of Agent_θ and NASh the lowest", **REWARDS)
def reward_theta(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _reward_ordering(x, spec, "reward_theta", ("DL", "CoSh", "NASh"))


@claim("transfer_rewards_fall", statement="With transfer, the early mean rewards of Agent_y and Agent_θ are the "
                                          "highest and end lower than they started",
       statistic="per run of CoSh and NASh: the final-window mean reward against the mean of the first episodes "
                 "(a tenth of the smoothing window)",
       test="one-sided paired sign-flip tests, one per comparison",
       tolerance=f"every p < {st.ALPHA:g}; one significant the other way contradicts")
def transfer_rewards_fall(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    v = _final_rewards(x)
    if v is None:
        return spec.not_checked(REWARDS_NEED)
    early_n = max(1, x.settings.smooth // 10)
    comparisons = []
    for f in ("CoSh", "NASh"):
        train = x.picks[f].train
        early = train[train["episode"] <= early_n].groupby("run")[["reward_y", "reward_theta"]].mean()
        for col in ("reward_y", "reward_theta"):
            late = v[f][col].reindex(early.index)
            comparisons.append(Comparison(f"{f} {col} final < first {early_n} episodes", late.to_numpy(),
                                          early[col].to_numpy(), "less", paired=True))
    return ordering_claim(spec.key, spec.statement, comparisons, RUNS,
                          "per run: final-window mean against the mean of the first episodes")
