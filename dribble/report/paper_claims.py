"""The claims of the paper's section 6 as hypotheses: each a declared statistic, test and verdict."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .. import reference
from .. import stats as st
from .. import thresholds as th
from .configuration import FAMILY_ORDER, PAPER_BEST, Q_ORDER, SOURCE_ORDER, Configuration, best_of, find, learned
from .fitness import RESAMPLES, Fitness, resampled
from .formatting import episodes_text, interval, number, p_value
from .settings import Settings
from .tables import (BEST_OF, MEASURES, best_of_k, central, paper_index, percentile_of, run_level, run_values,
                     table2_episodes)

# Claim checks: how close counts as "reproduced" (declared here so that the summary can say it).
RATIO_FACTOR = 1.5        # time-to-threshold ratios within a factor 1.5 of the paper's
ASYMPTOTE_SLACK = 300     # DL's asymptote within the paper's 1500 +- 300 episodes ("about 1500")
SPEEDUP_POINTS = 10.0     # a t_DP reduction within 10 percentage points of the paper's
ASYMPTOTE_RESAMPLES = 2000  # resamples of whole mean curves (runs x episodes) for the asymptote's CI
# The paper's rows D-RL is compared with (``reference.IDENTITY``): found by what a job ran, not by its label.
RLFLC = {"learner": "rl_flc", "transfer": "none", "q_init": "zeros", "source": "best"}
DL_ZEROS = {"learner": "decentralized", "transfer": "none", "q_init": PAPER_BEST["DL"], "source": "best"}
IDENTICAL_RUNS = ("the three initializations give identical runs (see Q initialization): the claim cannot hold "
                  "in this profile")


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


def _ordering_claim(key: str, text: str, comparisons: list[Comparison], unit: str, note: str = "") -> Claim:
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


def _value_claim(key: str, text: str, iv: st.Interval, paper: float, low: float, high: float, unit: str,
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
    ci = f"{name} {number(scale * iv.estimate, digits)} {interval(iv, digits, scale)} (paper {number(scale * paper, digits)})"
    test = (f"{how}: the paper's value outside it contradicts; inside it, with "
            f"the CI within [{number(scale * low, digits)}, {number(scale * high, digits)}], reproduces")
    return Claim(text, status, ours or ci, key, iv.n, unit, ci, test, needed)


def _paper_row(c: Configuration) -> pd.Series | None:
    """The paper's Table 2 row of the method ``c`` ran (by its identity)."""
    i = paper_index(c)
    return None if i is None else reference.table2().iloc[i]


def _paper_d(a: Configuration, b: Configuration, column: str) -> float | None:
    """Cohen's d of the paper's Table 2 rows of ``a`` and ``b`` (means and SDs), None without both rows."""
    ra, rb = _paper_row(a), _paper_row(b)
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


def _procedure_claim(key: str, text: str, methods: list[Configuration], window: tuple[int, int],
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


def claims(configs: dict[str, Configuration], table: pd.DataFrame, training: pd.DataFrame, settings: Settings,
           fit: Fitness | None = None) -> list[Claim]:
    """Every claim of the paper's section 6 as a hypothesis on run-level values (for Table 2's claims, on
    the distribution of the paper's best-of-5 procedure over our runs, or with N <= 5 on the test
    episodes of each best run; for the time to threshold, on the mean curves of ``fit``, the F of
    Figure 5's comparison), with its verdict."""
    out: list[Claim] = []
    paper = reference.CLAIMS
    tested = set(table["method"]) if len(table) else set()
    runs = {c.label: run_level(c.train) for c in configs.values() if len(c.train)}

    # DL: asymptote after about 1500 episodes.
    text = f"DL reaches its asymptote after about {paper['dl_asymptote']} episodes"
    dl = best_of(configs, "DL")
    if dl is not None and dl.episodes >= paper["dl_asymptote"] and dl.runs >= 2:
        curves = th.run_curves(dl.train, "fitness")
        smooth = th.smooth_rows(curves.to_numpy(), settings.smooth)
        episodes = curves.columns.to_numpy()[curves.shape[1] - smooth.shape[1]:]
        at = th.settle_episode(th.mean_curve(dl.train, "fitness", settings.smooth))
        rng = np.random.default_rng(st.SEED)
        n = len(smooth)
        draws = rng.integers(0, n, size=(ASYMPTOTE_RESAMPLES, n)) + n * np.arange(ASYMPTOTE_RESAMPLES)[:, None]
        counts = np.bincount(draws.ravel(), minlength=ASYMPTOTE_RESAMPLES * n).reshape(ASYMPTOTE_RESAMPLES, n)
        boot = th.settle_episodes(counts @ smooth / n, episodes)
        lo, hi = st._percentile(boot, st.LEVEL)
        iv = st.Interval(float("inf") if at is None else float(at), lo, hi, n)
        p0 = paper["dl_asymptote"]
        out.append(_value_claim("dl_asymptote", text, iv, p0, p0 - ASYMPTOTE_SLACK, p0 + ASYMPTOTE_SLACK, RUNS,
                                "settle episode of the mean smoothed F", 0,
                                f"{dl.label}: smoothed F settles (within 10 % of its range) from episode {episodes_text(at)}",
                                how=f"bootstrap CI over runs ({ASYMPTOTE_RESAMPLES} resamples of the mean curve)"))
    else:
        out.append(Claim(text, NOT_CHECKED, f"needs DL runs of at least {paper['dl_asymptote']} episodes", "dl_asymptote"))

    # Initializations: DL zeros best; pessimistic -> control, optimistic -> speed; CoSh pess., NASh opt.
    for family, text in (("DL", "DL: zeros is the best of the three initializations"),
                         ("CoSh", "CoSh: pessimistic is the best initialization"),
                         ("NASh", "NASh: optimistic is the best initialization")):
        out.append(_best_init_claim(learned(configs, family), family, text))
    out.append(_init_tradeoff_claim(learned(configs, "DL"), runs))

    # Time to threshold and its ratios (Figure 5), as the authors timed them.
    picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
    out += _threshold_claims(picks, fit, settings)

    # Table 2: NASh's t_DP against DL's and CoSh's: the paper's best-of-5 procedure on our runs, or (N <= 5)
    # the episodes of each best run's row.
    labels = {f: (c.label if c is not None else None) for f, c in picks.items()}
    t2_unit_note = "unit: the test episodes of each best run (Table 2), a statement about the tested policies"
    for other, key in (("DL", "nash_shorter_than_dl"), ("CoSh", "nash_shorter_than_cosh")):
        text = f"NASh's t_DP (Table 2) is {paper[key]:g} % shorter than {other}'s"
        if labels["NASh"] in tested and labels[other] in tested:
            a = table2_episodes(picks["NASh"], settings.window)["t_dp"].to_numpy()
            b = table2_episodes(picks[other], settings.window)["t_dp"].to_numpy()
            pa, pb = _paper_row(picks["NASh"]), _paper_row(picks[other])
            best_n = (f"best of N (our Table 2 rows): {labels['NASh']} {number(a.mean())} s, {labels[other]} "
                      f"{number(b.mean())} s, {number(100 * (1 - a.mean() / b.mean()), 1)} % shorter"
                      + (f"; the paper's rows: {pa['t_dp_s']:.2f} s and {pb['t_dp_s']:.2f} s"
                         if pa is not None and pb is not None else ""))
            claim = _procedure_claim(key, text, [picks["NASh"], picks[other]], settings.window, [
                (f"% shorter, 100 (1 - NASh / {other} t_DP)", lambda x, y: 100 * (1 - x["t_dp"] / y["t_dp"]),
                 paper[key], 1)], best_n)
            if claim is None:
                r = st.ratio(a, b)
                iv = st.Interval(1 - r.estimate, 1 - r.hi, 1 - r.lo, r.n)
                p0 = paper[key] / 100
                claim = _value_claim(key, text, iv, p0, p0 - SPEEDUP_POINTS / 100, p0 + SPEEDUP_POINTS / 100,
                                     EPISODES, "% shorter, 100 (1 - mean NASh / mean " + other + ")", 1,
                                     f"{labels['NASh']} {number(a.mean())} s ({len(a)} episodes), {labels[other]} "
                                     f"{number(b.mean())} s ({len(b)} episodes); {t2_unit_note}", scale=100.0)
            out.append(claim)
        else:
            out.append(Claim(text, NOT_CHECKED, f"needs Table 2 rows of NASh and {other}", key))

    # The method, not the tested policy: every run's final-window t_DP.
    text = "NASh learns faster dribbling than DL and CoSh (final-window t_DP over all runs)"
    if all(labels.values()) and all(runs[labels[f]].shape[0] >= 2 for f in FAMILY_ORDER):
        nash = runs[labels["NASh"]]["t_dp"].to_numpy()
        out.append(_ordering_claim("nash_fastest", text, [
            Comparison(f"NASh < {f}: t_DP", nash, runs[labels[f]]["t_dp"].to_numpy(), "less") for f in ("DL", "CoSh")],
            RUNS, "mean final-window t_DP (s) over runs; the method-level reading of Table 2's ordering"))
    else:
        out.append(Claim(text, NOT_CHECKED, "needs DL, CoSh and NASh runs", "nash_fastest"))

    # D-RL against RL-FLC (Table 2 rows): the paper's best-of-5 procedure on our runs, or (N <= 5) the best
    # runs' test episodes.
    # The paper's numbers: its text's speed-up, and the difference of the two rows of Table 2 in %t_FS.
    ref = reference.table2()
    fewer = ref["pct_t_fs"].iat[reference.row_index(RLFLC)] - ref["pct_t_fs"].iat[reference.row_index(DL_ZEROS)]
    text = (f"D-RL is faster and commits fewer faults than RL-FLC (paper: {paper['drl_faster_than_rlflc']:g} % faster, "
            f"{fewer:.1f} points fewer)")
    rlflc = find(configs, tested, learner=RLFLC["learner"])
    if labels["DL"] in tested and rlflc is not None:
        d = table2_episodes(picks["DL"], settings.window)
        f = table2_episodes(rlflc, settings.window)
        pd_, pf = _paper_row(picks["DL"]), _paper_row(rlflc)
        best_n = (f"best of N (our Table 2 rows): {labels['DL']} {number(d['t_dp'].mean())} s, "
                  f"{number(d['pct_t_fs'].mean())} %; {rlflc.label} {number(f['t_dp'].mean())} s, "
                  f"{number(f['pct_t_fs'].mean())} %"
                  + (f"; the paper's rows: {pd_['t_dp_s']:.2f} s, {pd_['pct_t_fs']:.2f} % and {pf['t_dp_s']:.2f} s, "
                     f"{pf['pct_t_fs']:.2f} %" if pd_ is not None and pf is not None else ""))
        claim = _procedure_claim("drl_vs_rlflc", text, [picks["DL"], rlflc], settings.window, [
            ("% faster, 100 (1 - D-RL / RL-FLC t_DP)", lambda x, y: 100 * (1 - x["t_dp"] / y["t_dp"]),
             paper["drl_faster_than_rlflc"], 1),
            ("points fewer faults, RL-FLC - D-RL %t_FS", lambda x, y: y["pct_t_fs"] - x["pct_t_fs"], fewer, 2)],
            best_n)
        out.append(claim if claim is not None else _ordering_claim("drl_vs_rlflc", text, [
            Comparison(f"{labels['DL']} < {rlflc.label}: {col}", d[col].to_numpy(), f[col].to_numpy(), "less",
                       _paper_d(picks["DL"], rlflc, col)) for col in ("t_dp", "pct_t_fs")],
            EPISODES, t2_unit_note))
    else:
        out.append(Claim(text, NOT_CHECKED, "needs Table 2 rows of DL zeros and RL-FLC", "drl_vs_rlflc"))

    # Sources (fixed controllers: their test episodes are samples of the controller itself).
    src = {s: find(configs, tested, learner="source_only", source=s) for s in SOURCE_ORDER}
    if all(src.values()):
        ep = {s: table2_episodes(c, settings.window) for s, c in src.items()}

        def cmp(s, o, col, alt):
            return Comparison(f"{s} {'<' if alt == 'less' else '>'} {o}: {col}", ep[s][col].to_numpy(),
                              ep[o][col].to_numpy(), alt, _paper_d(src[s], src[o], col))

        note = "unit: test episodes of each source (a fixed controller)"
        out.append(_ordering_claim("sources_fast", "Sources: the fast source is the quickest and loses the ball most",
                                   [cmp("fast", "best", "t_dp", "less"), cmp("fast", "slow", "t_dp", "less"),
                                    cmp("fast", "best", "pct_t_fs", "greater"),
                                    cmp("fast", "slow", "pct_t_fs", "greater")], EPISODES, note))
        out.append(_ordering_claim("sources_slow", "Sources: the slow source is the slowest and loses the ball least",
                                   [cmp("slow", "best", "t_dp", "greater"), cmp("slow", "fast", "t_dp", "greater"),
                                    cmp("slow", "best", "pct_t_fs", "less"),
                                    cmp("slow", "fast", "pct_t_fs", "less")], EPISODES, note))
    else:
        for key, text in (("sources_fast", "Sources: the fast source is the quickest and loses the ball most"),
                          ("sources_slow", "Sources: the slow source is the slowest and loses the ball least")):
            out.append(Claim(text, NOT_CHECKED, "needs Table 2 rows of the three sources", key))
    out += _source_quality_claims(configs, runs)
    out += _reward_claims(configs, runs, settings.smooth)
    return out



def _threshold_claims(picks: dict[str, Configuration | None], fit: Fitness | None, settings: Settings) -> list[Claim]:
    """NASh's time to threshold and its ratios to DL's and CoSh's (section 6, Figure 5), under the
    authors' rules (:mod:`.fitness`): the mean curves' times, the CI a bootstrap of the runs (each
    resample's mean curves smoothed and timed again). Judged at the paper's threshold; the sweep's
    other thresholds are shown as information."""
    paper = reference.CLAIMS
    p_t, need = paper["threshold"], paper["episodes"]
    texts = {"nash_reach": f"NASh reaches F = {p_t:g} in {paper['nash_episodes']} episodes",
             "nash_over_dl": f"NASh needs {100 * paper['nash_over_dl']:.1f} % of DL's episodes to reach F = {p_t:g}",
             "nash_over_cosh": f"NASh needs {100 * paper['nash_over_cosh']:.1f} % of CoSh's episodes to reach F = {p_t:g}"}
    if not all(picks.values()) or fit is None:
        return [Claim(text, NOT_CHECKED, "needs trained DL, CoSh and NASh runs", key) for key, text in texts.items()]
    short = {f: c.episodes for f, c in picks.items() if c.episodes < need}
    if short:
        why = (f"too few episodes: the paper's times are read off {need}-episode learning curves, where F rises and "
               f"then falls (ours: {', '.join(f'{f} {e}' for f, e in short.items())})")
        return [Claim(text, NOT_CHECKED, why, key) for key, text in texts.items()]
    labels = {f: c.label for f, c in picks.items()}
    boot = resampled(list(picks.values()), settings)
    rule = settings.crossing
    n = min(c.runs for c in picks.values())
    how = (f"bootstrap CI over runs ({RESAMPLES} resamples: each resample's mean curves smoothed, t_max and "
           "the times taken again)")
    out = []
    for t in dict.fromkeys((p_t, *settings.thresholds)):
        at = {f: fit.crossing(labels[f], t, rule) for f in FAMILY_ORDER}
        times = {f: th.crossings(boot[labels[f]], t, rule) for f in FAMILY_ORDER}  # each resample's (+inf: never)
        ours = (f"mean curves reach F = {t:g} at " + ", ".join(f"{labels[f]} {episodes_text(at[f])}" for f in FAMILY_ORDER)
                + f" ({_rules_text(settings, fit.t_max)})")
        suffix = "" if t == p_t else f"_{t:g}"
        claim_list = []
        iv = st.Interval(_episode(at["NASh"]), *st._percentile(times["NASh"], st.LEVEL), n)
        p0 = paper["nash_episodes"]
        claim_list.append(_value_claim(f"nash_reach{suffix}", texts["nash_reach"] if t == p_t else
                                       f"NASh's time to F = {t:g} (the paper's claim is at F = {p_t:g})", iv, p0,
                                       p0 / RATIO_FACTOR, p0 * RATIO_FACTOR, RUNS,
                                       f"episode the mean F reaches {t:g}", 0, ours, how=how))
        for other, key in (("DL", "nash_over_dl"), ("CoSh", "nash_over_cosh")):
            with np.errstate(divide="ignore", invalid="ignore"):  # never = +inf: x / inf = 0, inf / x = inf
                est = float(np.float64(_episode(at["NASh"])) / _episode(at[other]))
                ratios = times["NASh"] / times[other]
            iv = st.Interval(est, *st._percentile(ratios, st.LEVEL), n)
            p0 = paper[key]
            claim_list.append(_value_claim(f"{key}{suffix}", texts[key] if t == p_t else
                                           f"NASh's time to F = {t:g} as a share of {other}'s (the paper's claim is at "
                                           f"F = {p_t:g})", iv, p0, p0 / RATIO_FACTOR, p0 * RATIO_FACTOR, RUNS,
                                           "ratio of the mean curves' times (%)", 1, ours, scale=100.0, how=how))
        if t != p_t:
            for c in claim_list:
                c.status, c.needed = INFORMATION, None
                c.test = "information: the paper states its times at F = " + f"{p_t:g} only"
        out += claim_list
    return out


def _episode(at: int | None) -> float:
    """A time to threshold as a number: +inf for never."""
    return float("inf") if at is None else float(at)


def _rules_text(settings: Settings, t_max: float) -> str:
    """The rules a time to threshold was read with, in words."""
    share = f"{100 * settings.span:g} %" if settings.span < 1 else f"{settings.span:g}"
    smoother = (f"rloess over {share} of the episodes" if settings.smoother == "rloess"
                else f"{settings.smooth}-episode moving average")
    crossing = "first episode at or after the highest F" if settings.crossing == "after_peak" else "first episode"
    t_rule = "the largest smoothed mean t_DP compared" if isinstance(settings.t_max, str) else "fixed"
    return f"{smoother}; t_max = {t_max:.2f} s, {t_rule}; {crossing} with F <= threshold"


def _best_init_claim(found: list[Configuration], family: str, text: str) -> Claim:
    key = f"best_init_{family.lower()}"
    inits = {c.q_init for c in found}
    if not set(Q_ORDER) <= inits:
        return Claim(text, NOT_CHECKED, f"needs {family} runs with the three initializations", key)
    found = [c for c in found if c.q_init in Q_ORDER]
    if th.curves_identical([c.train for c in found]):
        return Claim(text, BY_CONSTRUCTION, IDENTICAL_RUNS, key, found[0].runs, RUNS,
                     test="not tested: every run is the same for the three initializations")
    score = {c.q_init: run_level(c.train)["reward_sum"].to_numpy() for c in found}
    best = PAPER_BEST[family]
    return _ordering_claim(key, text, [Comparison(f"{best} > {q}: reward sum", score[best], score[q], "greater")
                                       for q in Q_ORDER if q != best], RUNS,
                           "final-window reward sum, mean over runs")


def _init_tradeoff_claim(found: list[Configuration], runs: dict[str, pd.DataFrame]) -> Claim:
    text = "DL: pessimistic favours ball control (lower %t_FS), optimistic favours speed (lower t_DP)"
    by_q = {c.q_init: c for c in found}
    if not set(Q_ORDER) <= set(by_q):
        return Claim(text, NOT_CHECKED, "needs DL runs with the three initializations", "dl_init_tradeoff")
    if th.curves_identical([by_q[q].train for q in Q_ORDER]):
        return Claim(text, BY_CONSTRUCTION, IDENTICAL_RUNS, "dl_init_tradeoff", by_q["zeros"].runs, RUNS,
                     test="not tested: every run is the same for the three initializations")
    pess, opt = runs[by_q["pessimistic"].label], runs[by_q["optimistic"].label]
    return _ordering_claim("dl_init_tradeoff", text, [
        Comparison("pessimistic < optimistic: %t_FS", pess["pct_t_fs"].to_numpy(), opt["pct_t_fs"].to_numpy(), "less"),
        Comparison("optimistic < pessimistic: t_DP", opt["t_dp"].to_numpy(), pess["t_dp"].to_numpy(), "less")],
        RUNS, "final-window values, mean over runs")


def _source_quality_claims(configs: dict[str, Configuration], runs: dict[str, pd.DataFrame]) -> list[Claim]:
    """Experiment iv, one claim per transfer: with some source other than the best one, the
    final-window t_DP or %t_FS over runs differs from the best source's (two-sided permutation
    tests of Welch's t, Bonferroni over the m comparisons). A difference can be shown, its absence
    cannot: the claim is reproduced or undecided, never contradicted."""
    out = []
    for family in ("CoSh", "NASh"):
        key = f"source_quality_{family.lower()}"
        text = f"{family}: the knowledge transfer result depends on the source's quality (experiment iv)"
        by_source: dict[str, Configuration] = {}
        for c in learned(configs, family, source=None):
            if c.q_init == PAPER_BEST[family]:
                by_source.setdefault(c.source, c)
        if "best" not in by_source or len(by_source) < 2 or any(c.runs < 2 for c in by_source.values()):
            out.append(Claim(text, NOT_CHECKED, f"needs {family} {PAPER_BEST[family]} runs with the best and "
                                                "another source", key))
            continue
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
        out.append(Claim(text, status, "final-window values over runs: " + ours, key,
                         min(c.runs for c in by_source.values()), RUNS, ci, test, needed))
    return out


def _reward_claims(configs: dict[str, Configuration], runs: dict[str, pd.DataFrame], smooth: int) -> list[Claim]:
    """Figure 5's mean-reward remarks (section 6), on every run's final-window mean reward."""
    picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
    if not all(picks.values()) or any(c.runs < 2 for c in picks.values()):
        return [Claim("Mean rewards of Figure 5 (NASh highest for Agent_x, DL highest for Agent_y and Agent_θ)",
                      NOT_CHECKED, "needs trained DL, CoSh and NASh runs (at least 2 each)", "rewards")]
    v = {f: runs[c.label] for f, c in picks.items()}

    def cmp(a, b, col):
        return Comparison(f"{a} > {b}: {col}", v[a][col].to_numpy(), v[b][col].to_numpy(), "greater")

    out = [_ordering_claim("reward_x", "NASh has the highest final mean reward of Agent_x and DL the lowest",
                           [cmp("NASh", "CoSh", "reward_x"), cmp("CoSh", "DL", "reward_x")], RUNS,
                           "final-window mean reward over runs")]
    for col, agent in (("reward_y", "Agent_y"), ("reward_theta", "Agent_θ")):
        out.append(_ordering_claim(col, f"DL has the highest final mean reward of {agent} and NASh the lowest",
                                   [cmp("DL", "CoSh", col), cmp("CoSh", "NASh", col)], RUNS,
                                   "final-window mean reward over runs"))
    early_n = max(1, smooth // 10)
    comparisons = []
    for f in ("CoSh", "NASh"):
        train = picks[f].train
        early = train[train["episode"] <= early_n].groupby("run")[["reward_y", "reward_theta"]].mean()
        for col in ("reward_y", "reward_theta"):
            late = v[f][col].reindex(early.index)
            comparisons.append(Comparison(f"{f} {col} final < first {early_n} episodes", late.to_numpy(),
                                          early[col].to_numpy(), "less", paired=True))
    out.append(_ordering_claim("transfer_rewards_fall", "With transfer, the early mean rewards of Agent_y and Agent_θ "
                               "are the highest and end lower than they started", comparisons, RUNS,
                               "per run: final-window mean against the mean of the first episodes"))
    return out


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
