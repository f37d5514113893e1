"""The paper's claims on DL's learning and on the Q initializations (section 6, Figures 2 and 5)."""
from __future__ import annotations

import numpy as np

from .. import reference
from .. import stats as st
from .. import thresholds as th
from .claim_registry import ClaimInputs, ClaimSpec, claim
from .claim_tolerances import ASYMPTOTE_SLACK
from .configuration import PAPER_BEST, Q_ORDER, Configuration, best_of, identical_runs, learned
from .formatting import episodes_text
from .verdicts import BY_CONSTRUCTION, NOT_CHECKED, RUNS, Claim, Comparison, ordering_claim, value_claim

ASYMPTOTE_RESAMPLES = 2000  # resamples of whole mean curves (runs x episodes) for the asymptote's CI
IDENTICAL_RUNS = ("the three initializations give identical runs (see Q initialization): the claim cannot hold "
                  "in this profile")
ORDERING = "one-sided permutation tests of Welch's t, one per comparison"
EVERY_P = f"every p < {st.ALPHA:g}; one significant the other way contradicts"


@claim("dl_asymptote", statement=f"DL reaches its asymptote after about {reference.CLAIMS['dl_asymptote']} episodes",
       paper_value=reference.CLAIMS["dl_asymptote"], statistic="the episode DL's mean smoothed F settles",
       test=f"bootstrap CI over runs ({ASYMPTOTE_RESAMPLES} resamples of the mean curve)",
       tolerance=f"the CI within +-{ASYMPTOTE_SLACK} episodes of the paper's value")
def dl_asymptote(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    dl, p0 = best_of(x.configs, "DL"), spec.paper_value
    if dl is None or dl.episodes < p0 or dl.runs < 2:
        return spec.not_checked(f"needs DL runs of at least {p0} episodes")
    at, iv = _settle_interval(dl, x.settings.smooth)
    return value_claim(spec.key, spec.statement, iv, p0, p0 - ASYMPTOTE_SLACK, p0 + ASYMPTOTE_SLACK, RUNS,
                       "settle episode of the mean smoothed F", 0,
                       f"{dl.label}: smoothed F settles (within 10 % of its range) from episode {episodes_text(at)}",
                       how=f"bootstrap CI over runs ({ASYMPTOTE_RESAMPLES} resamples of the mean curve)")


def _settle_interval(dl: Configuration, smooth: int) -> tuple[int | None, st.Interval]:
    """The episode the mean smoothed F of ``dl`` settles (None: never), and its CI over resampled runs."""
    curves = th.run_curves(dl.train, "fitness")
    smoothed = th.smooth_rows(curves.to_numpy(), smooth)
    episodes = curves.columns.to_numpy()[curves.shape[1] - smoothed.shape[1]:]
    at = th.settle_episode(th.mean_curve(dl.train, "fitness", smooth))
    rng = np.random.default_rng(st.SEED)
    n = len(smoothed)
    draws = rng.integers(0, n, size=(ASYMPTOTE_RESAMPLES, n)) + n * np.arange(ASYMPTOTE_RESAMPLES)[:, None]
    counts = np.bincount(draws.ravel(), minlength=ASYMPTOTE_RESAMPLES * n).reshape(ASYMPTOTE_RESAMPLES, n)
    boot = th.settle_episodes(counts @ smoothed / n, episodes)
    lo, hi = st._percentile(boot, st.LEVEL)
    return at, st.Interval(float("inf") if at is None else float(at), lo, hi, n)


BEST_INIT = dict(statistic="each run's final-window reward sum", test=ORDERING + ", the best against each other",
                 tolerance=EVERY_P)


@claim("best_init_dl", statement="DL: zeros is the best of the three initializations", paper_value=PAPER_BEST["DL"],
       **BEST_INIT)
def best_init_dl(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return best_init_claim(spec.key, spec.statement, learned(x.configs, "DL"), "DL")


@claim("best_init_cosh", statement="CoSh: pessimistic is the best initialization", paper_value=PAPER_BEST["CoSh"],
       **BEST_INIT)
def best_init_cosh(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return best_init_claim(spec.key, spec.statement, learned(x.configs, "CoSh"), "CoSh")


@claim("best_init_nash", statement="NASh: optimistic is the best initialization", paper_value=PAPER_BEST["NASh"],
       **BEST_INIT)
def best_init_nash(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return best_init_claim(spec.key, spec.statement, learned(x.configs, "NASh"), "NASh")


def best_init_claim(key: str, text: str, found: list[Configuration], family: str) -> Claim:
    """The paper's best initialization of ``family`` has a higher final-window reward sum than each other one."""
    inits = {c.q_init for c in found}
    if not set(Q_ORDER) <= inits:
        return Claim(text, NOT_CHECKED, f"needs {family} runs with the three initializations", key)
    found = [c for c in found if c.q_init in Q_ORDER]
    if identical_runs(found):
        return Claim(text, BY_CONSTRUCTION, IDENTICAL_RUNS, key, found[0].runs, RUNS,
                     test="not tested: every run is the same for the three initializations")
    score = {c.q_init: c.run_level["reward_sum"].to_numpy() for c in found}
    best = PAPER_BEST[family]
    return ordering_claim(key, text, [Comparison(f"{best} > {q}: reward sum", score[best], score[q], "greater")
                                      for q in Q_ORDER if q != best], RUNS,
                          "final-window reward sum, mean over runs")


@claim("dl_init_tradeoff",
       statement="DL: pessimistic favours ball control (lower %t_FS), optimistic favours speed (lower t_DP)",
       statistic="each run's final-window %t_FS and t_DP", test=ORDERING, tolerance=EVERY_P)
def dl_init_tradeoff(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    by_q = {c.q_init: c for c in learned(x.configs, "DL")}
    if not set(Q_ORDER) <= set(by_q):
        return spec.not_checked("needs DL runs with the three initializations")
    if identical_runs([by_q[q] for q in Q_ORDER]):
        return Claim(spec.statement, BY_CONSTRUCTION, IDENTICAL_RUNS, spec.key, by_q["zeros"].runs, RUNS,
                     test="not tested: every run is the same for the three initializations")
    pess, opt = x.runs[by_q["pessimistic"].label], x.runs[by_q["optimistic"].label]
    return ordering_claim(spec.key, spec.statement, [
        Comparison("pessimistic < optimistic: %t_FS", pess["pct_t_fs"].to_numpy(), opt["pct_t_fs"].to_numpy(), "less"),
        Comparison("optimistic < pessimistic: t_DP", opt["t_dp"].to_numpy(), pess["t_dp"].to_numpy(), "less")],
        RUNS, "final-window values, mean over runs")
