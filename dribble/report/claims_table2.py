"""The paper's claims read off Table 2 (section 6): NASh's shorter t_DP, D-RL against RL-FLC, the sources;
and the method-level reading of NASh's speed (every run's final-window t_DP).

The Table 2 claims of learned methods are judged against the paper's best-of-5 procedure run on our runs,
or (N <= 5) on the test episodes of each best run's row; the sources' on their test episodes (a fixed
controller's episodes are samples of the controller itself)."""
from __future__ import annotations

from .. import reference
from .. import stats as st
from .claim_registry import ClaimInputs, ClaimSpec, claim
from .claim_tolerances import SPEEDUP_POINTS
from .configuration import FAMILY_ORDER, PAPER_BEST, SOURCE_ORDER, find
from .formatting import number
from .tables import table2_episodes
from .verdicts import (EPISODES, RUNS, Claim, Comparison, ordering_claim, paper_d, paper_row, procedure_claim,
                       value_claim)

PAPER = reference.CLAIMS
# The paper's rows D-RL is compared with (``reference.IDENTITY``): found by what a job ran, not by its label.
RLFLC = {"learner": "rl_flc", "transfer": "none", "q_init": "zeros", "source": "best"}
DL_ZEROS = {"learner": "decentralized", "transfer": "none", "q_init": PAPER_BEST["DL"], "source": "best"}
T2_UNIT_NOTE = "unit: the test episodes of each best run (Table 2), a statement about the tested policies"
PROCEDURE = ("the paper's best-of-5 procedure on our runs (the paper's value outside the central 95 % of the "
             "statistic's distribution contradicts); with N <= 5, the test episodes of each best run")
ORDERING = dict(test="one-sided permutation tests of Welch's t, one per comparison",
                tolerance=f"every p < {st.ALPHA:g}; one significant the other way contradicts")


def _rlflc_fewer_faults() -> float:
    """The paper's difference of RL-FLC's and DL zeros' %t_FS (its Table 2 rows)."""
    ref = reference.table2()
    return float(ref["pct_t_fs"].iat[reference.row_index(RLFLC)] - ref["pct_t_fs"].iat[reference.row_index(DL_ZEROS)])


FEWER = _rlflc_fewer_faults()
SHORTER = dict(statistic="100 (1 - NASh / other t_DP) of the Table 2 rows", test=PROCEDURE,
               tolerance=f"with N <= 5, the CI within +-{SPEEDUP_POINTS:g} points of the paper's value")


@claim("nash_shorter_than_dl", statement=f"NASh's t_DP (Table 2) is {PAPER['nash_shorter_than_dl']:g} % shorter "
                                         "than DL's", paper_value=PAPER["nash_shorter_than_dl"], **SHORTER)
def nash_shorter_than_dl(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _shorter_claim(x, spec, "DL")


@claim("nash_shorter_than_cosh", statement=f"NASh's t_DP (Table 2) is {PAPER['nash_shorter_than_cosh']:g} % "
                                           "shorter than CoSh's", paper_value=PAPER["nash_shorter_than_cosh"],
       **SHORTER)
def nash_shorter_than_cosh(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _shorter_claim(x, spec, "CoSh")


def _shorter_claim(x: ClaimInputs, spec: ClaimSpec, other: str) -> Claim:
    """NASh's Table 2 t_DP is the paper's share shorter than ``other``'s."""
    picks, labels, window = x.picks, x.labels, x.settings.window
    if labels["NASh"] not in x.tested or labels[other] not in x.tested:
        return spec.not_checked(f"needs Table 2 rows of NASh and {other}")
    a = table2_episodes(picks["NASh"], window)["t_dp"].to_numpy()
    b = table2_episodes(picks[other], window)["t_dp"].to_numpy()
    pa, pb = paper_row(picks["NASh"]), paper_row(picks[other])
    best_n = (f"best of N (our Table 2 rows): {labels['NASh']} {number(a.mean())} s, {labels[other]} "
              f"{number(b.mean())} s, {number(100 * (1 - a.mean() / b.mean()), 1)} % shorter"
              + (f"; the paper's rows: {pa['t_dp_s']:.2f} s and {pb['t_dp_s']:.2f} s"
                 if pa is not None and pb is not None else ""))
    found = procedure_claim(spec.key, spec.statement, [picks["NASh"], picks[other]], window, [
        (f"% shorter, 100 (1 - NASh / {other} t_DP)", lambda u, v: 100 * (1 - u["t_dp"] / v["t_dp"]),
         spec.paper_value, 1)], best_n)
    if found is not None:
        return found
    r = st.ratio(a, b)
    iv = st.Interval(1 - r.estimate, 1 - r.hi, 1 - r.lo, r.n)
    p0 = spec.paper_value / 100
    return value_claim(spec.key, spec.statement, iv, p0, p0 - SPEEDUP_POINTS / 100, p0 + SPEEDUP_POINTS / 100,
                       EPISODES, "% shorter, 100 (1 - mean NASh / mean " + other + ")", 1,
                       f"{labels['NASh']} {number(a.mean())} s ({len(a)} episodes), {labels[other]} "
                       f"{number(b.mean())} s ({len(b)} episodes); {T2_UNIT_NOTE}", scale=100.0)


@claim("nash_fastest", statement="NASh learns faster dribbling than DL and CoSh (final-window t_DP over all runs)",
       statistic="each run's final-window t_DP", **ORDERING)
def nash_fastest(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    labels, runs = x.labels, x.runs
    if not all(labels.values()) or any(runs[labels[f]].shape[0] < 2 for f in FAMILY_ORDER):
        return spec.not_checked("needs DL, CoSh and NASh runs")
    nash = runs[labels["NASh"]]["t_dp"].to_numpy()
    return ordering_claim(spec.key, spec.statement, [
        Comparison(f"NASh < {f}: t_DP", nash, runs[labels[f]]["t_dp"].to_numpy(), "less") for f in ("DL", "CoSh")],
        RUNS, "mean final-window t_DP (s) over runs; the method-level reading of Table 2's ordering")


@claim("drl_vs_rlflc", statement=f"D-RL is faster and commits fewer faults than RL-FLC (paper: "
                                 f"{PAPER['drl_faster_than_rlflc']:g} % faster, {FEWER:.1f} points fewer)",
       paper_value=(PAPER["drl_faster_than_rlflc"], FEWER), statistic="% faster in t_DP and points fewer %t_FS, "
       "DL zeros against RL-FLC (Table 2 rows)", test=PROCEDURE + " (one-sided permutation tests)",
       tolerance=f"with N <= 5, every p < {st.ALPHA:g}")
def drl_vs_rlflc(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    dl, window = x.picks["DL"], x.settings.window
    rlflc = find(x.configs, x.tested, learner=RLFLC["learner"])
    if x.labels["DL"] not in x.tested or rlflc is None:
        return spec.not_checked("needs Table 2 rows of DL zeros and RL-FLC")
    d, f = table2_episodes(dl, window), table2_episodes(rlflc, window)
    pd_, pf = paper_row(dl), paper_row(rlflc)
    best_n = (f"best of N (our Table 2 rows): {dl.label} {number(d['t_dp'].mean())} s, "
              f"{number(d['pct_t_fs'].mean())} %; {rlflc.label} {number(f['t_dp'].mean())} s, "
              f"{number(f['pct_t_fs'].mean())} %"
              + (f"; the paper's rows: {pd_['t_dp_s']:.2f} s, {pd_['pct_t_fs']:.2f} % and {pf['t_dp_s']:.2f} s, "
                 f"{pf['pct_t_fs']:.2f} %" if pd_ is not None and pf is not None else ""))
    faster, fewer = spec.paper_value
    found = procedure_claim(spec.key, spec.statement, [dl, rlflc], window, [
        ("% faster, 100 (1 - D-RL / RL-FLC t_DP)", lambda u, v: 100 * (1 - u["t_dp"] / v["t_dp"]), faster, 1),
        ("points fewer faults, RL-FLC - D-RL %t_FS", lambda u, v: v["pct_t_fs"] - u["pct_t_fs"], fewer, 2)], best_n)
    if found is not None:
        return found
    return ordering_claim(spec.key, spec.statement, [
        Comparison(f"{dl.label} < {rlflc.label}: {col}", d[col].to_numpy(), f[col].to_numpy(), "less",
                   paper_d(dl, rlflc, col)) for col in ("t_dp", "pct_t_fs")], EPISODES, T2_UNIT_NOTE)


SOURCES = dict(statistic="the t_DP and %t_FS of each source's test episodes", **ORDERING)


@claim("sources_fast", statement="Sources: the fast source is the quickest and loses the ball most", **SOURCES)
def sources_fast(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _source_ordering(x, spec, [("fast", "best", "t_dp", "less"), ("fast", "slow", "t_dp", "less"),
                                      ("fast", "best", "pct_t_fs", "greater"), ("fast", "slow", "pct_t_fs", "greater")])


@claim("sources_slow", statement="Sources: the slow source is the slowest and loses the ball least", **SOURCES)
def sources_slow(x: ClaimInputs, spec: ClaimSpec) -> Claim:
    return _source_ordering(x, spec, [("slow", "best", "t_dp", "greater"), ("slow", "fast", "t_dp", "greater"),
                                      ("slow", "best", "pct_t_fs", "less"), ("slow", "fast", "pct_t_fs", "less")])


def _source_episodes(x: ClaimInputs) -> tuple[dict, dict] | None:
    """Each source's Table 2 configuration and test episodes, None unless the three sources have a row."""
    src = {s: find(x.configs, x.tested, learner="source_only", source=s) for s in SOURCE_ORDER}
    if not all(src.values()):
        return None
    return src, {s: table2_episodes(c, x.settings.window) for s, c in src.items()}


def _source_ordering(x: ClaimInputs, spec: ClaimSpec, comparisons: list[tuple[str, str, str, str]]) -> Claim:
    """Every comparison ``(source, other, column, alternative)`` of the sources' test episodes holds."""
    found = x.shared(_source_episodes)
    if found is None:
        return spec.not_checked("needs Table 2 rows of the three sources")
    src, ep = found
    return ordering_claim(spec.key, spec.statement, [
        Comparison(f"{s} {'<' if alt == 'less' else '>'} {o}: {col}", ep[s][col].to_numpy(), ep[o][col].to_numpy(),
                   alt, paper_d(src[s], src[o], col)) for s, o, col, alt in comparisons],
        EPISODES, "unit: test episodes of each source (a fixed controller)")
