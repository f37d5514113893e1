"""summary.md: training values, time to threshold and its ratios, and the claims checked."""
from __future__ import annotations

import pandas as pd

from .. import reference
from .. import stats as st
from .. import thresholds as th
from .configuration import FAMILY_ORDER, Configuration, best_of, compared, identical_families
from .formatting import episodes_text, mean_se_ci, number, percent
from .fitness import RESAMPLES as FITNESS_RESAMPLES
from .claim_tables import claims_markdown
from .claim_tolerances import ASYMPTOTE_SLACK, RATIO_FACTOR, SPEEDUP_POINTS
from .tables import BEST_OF, GROUPS
from .settings import Settings

STATISTICS_NOTE = (
    "Every mean over runs rests on run-level values (each run's mean over its final window) and is given as "
    "mean ± SE [95 % CI]: the percentile bootstrap over runs, {resamples} resamples, seed {seed}. With 5 runs "
    "such an interval is narrow (it covers the true mean about 88 % of the time for normal data).")


def invariance_markdown(configs: dict[str, Configuration]) -> list[str]:
    families = identical_families(configs)
    if not families:
        return []
    lines = ["## Q initialization", "",
             f"The Q initializations give identical runs for {', '.join(families)} "
             "(every t_DP, %t_FS and reward equal)."]
    if all(c.profile == "original" for c in configs.values()):
        lines.append("This is what the original profile implies: with discount 1 and bootstrapping at the terminal "
                     "state, delta = r + Q(s', a') - Q(s, a) is unchanged under Q -> Q + c (every value shifted by "
                     "the same c), and so are the greedy choices, so Qi = -5, 0, +5 cannot change a run. The paper "
                     "profile "
                     "(discount 0.995, no terminal bootstrap) breaks this invariance.")
    return lines + [""]


def threshold_markdown(configs, training: pd.DataFrame, settings: Settings, fit) -> list[str]:
    """The time to threshold: the rules, each mean curve's F and its times, each run's times, the ratios."""
    picks = compared(configs)
    over = (f"over the configurations Figure 5 compares ({', '.join(c.label for c in picks)})" if len(picks) >= 2
            else "over every trained configuration")
    t_rule = (f"t_max = {fit.t_max:.2f} s, the largest smoothed mean t_DP {over}" if isinstance(settings.t_max, str)
              else f"t_max = {fit.t_max:g} s (fitness.t_max)")
    smoother = (f"smoothed as the authors did (MATLAB's smooth(y, {settings.span:g}, 'rloess'): robust local quadratic "
                "regression)" if settings.smoother == "rloess"
                else f"smoothed by a trailing {settings.smooth}-episode moving average (full windows only)")
    crossing = ("the first episode at or after the curve's highest F at which F <= the threshold (as the authors timed "
                "Figure 5)" if settings.crossing == "after_peak" else "the first episode at which F <= the threshold")
    lines = ["## Time to threshold", "",
             f"F = 1/2 [(1 - t_DP/t_max) + %t_FS/100] (eq. 1) on each configuration's mean t_DP and %t_FS over runs, "
             f"{smoother}, with {t_rule}. F is a quantity to minimise; a configuration reaches a threshold at "
             f"{crossing}. The asymptote starts where the {settings.smooth}-episode moving average of the per-episode "
             "F column stays within 10 % of its range around its last value.", "",
             "| Method | F first | highest F (episode) | lowest F | F last | "
             + " | ".join(f"F <= {t:g}" for t in settings.thresholds) + " | asymptote |",
             "|---|---|---|---|---|" + "---|" * len(settings.thresholds) + "---|"]
    for _, r in training.iterrows():
        reach = " | ".join(episodes_text(None if pd.isna(r[f"reach_{t:g}"]) else int(r[f"reach_{t:g}"]))
                           for t in settings.thresholds)
        lines.append(f"| {r['method']} | {r['f_first']:.3f} | {r['f_highest']:.3f} ({r['f_peak']}) | "
                     f"{r['f_lowest']:.3f} | {r['f_last']:.3f} | {reach} | "
                     f"{episodes_text(None if pd.isna(r['asymptote']) else int(r['asymptote']))} |")
    lines += ["", "Per run: the same rules on each run's own smoothed curves, with the same t_max. A run that never "
              "reaches the threshold within its episodes counts as \"never\" (+inf): the median over runs and its "
              "percentile-bootstrap CI order it after every finite time. A run's curve is noisier than the mean "
              "curve, so the median of the runs' times is not the mean curve's time (the claims use the mean "
              "curve's, as the paper).", "",
              "| Method | N runs | " + " | ".join(f"F <= {t:g}: runs reaching, median [95 % CI]"
                                                 for t in settings.thresholds) + " |",
              "|---|---|" + "---|" * len(settings.thresholds)]
    for _, r in training.iterrows():
        cells = []
        for t in settings.thresholds:
            med, lo, hi = (r[f"reach_{k}_{t:g}"] for k in ("median", "lo", "hi"))
            cells.append(f"{r[f'reach_runs_{t:g}']}/{r['runs']}, {number(med, 0)} [{number(lo, 0)}, {number(hi, 0)}]")
        lines.append(f"| {r['method']} | {r['runs']} | " + " | ".join(cells) + " |")
    lines.append("")
    named = {f: best_of(configs, f) for f in FAMILY_ORDER}
    if named["NASh"] and (named["DL"] or named["CoSh"]):
        tr = training.set_index("method")
        paper = reference.CLAIMS
        lines += [f"Ratios of the mean curves' times (paper: NASh/DL {percent(paper['nash_over_dl'])}, "
                  f"NASh/CoSh {percent(paper['nash_over_cosh'])}, at F = {paper['threshold']:g}):", ""]
        for t in settings.thresholds:
            e = {f: (None if c is None or pd.isna(tr.loc[c.label, f"reach_{t:g}"])
                     else int(tr.loc[c.label, f"reach_{t:g}"])) for f, c in named.items()}
            lines.append(f"- F <= {t:g}: NASh/DL {percent(th.ratio(e['NASh'], e['DL']))}, "
                         f"NASh/CoSh {percent(th.ratio(e['NASh'], e['CoSh']))} "
                         f"({', '.join(f'{c.label} {episodes_text(e[f])}' for f, c in named.items() if c)})")
        lines.append("")
    return lines


def summary_markdown(configs, table, training, claim_list, settings: Settings, sweep_name: str, fit=None) -> str:
    lines = [f"# Summary of {sweep_name}", ""]
    trained = [c for c in configs.values() if c.trained]
    profiles = sorted({c.profile for c in configs.values()})
    lines.append(f"{len(configs)} configurations, profile {', '.join(profiles)}"
                 + (f"; {max(c.runs for c in trained)} runs of {max(c.episodes for c in trained)} episodes each"
                    if trained else "") + ".")
    lines.append("")
    if len(training):
        lines += ["## Training (each run's mean over its final window, episodes ceil(0.7 K)..K; over runs)", "",
                  STATISTICS_NOTE.format(resamples=st.RESAMPLES, seed=st.SEED), "",
                  "| Method | N runs | t_DP (s) | %t_FS | reward sum | F |", "|---|---|---|---|---|---|"]
        for _, r in training.iterrows():
            lines.append(f"| {r['method']} | {r['runs']} | {mean_se_ci(r, 't_dp', 2)} | {mean_se_ci(r, 'pct_t_fs', 2)} | "
                         f"{mean_se_ci(r, 'reward_sum', 3)} | {mean_se_ci(r, 'fitness', 3)} |")
        lines.append("")
        lines += threshold_markdown(configs, training, settings, fit)
    lines += invariance_markdown(configs)
    if len(table):
        lines += ["## Table 2", "", "See `table2.md`: each row as the paper's was made (`table2_per_row.csv`; the "
                  "claims below use it) and every row by the test protocol (test episodes "
                  f"{settings.window[0]}..{settings.window[1]}, `table2.csv`), each the best run's, and both over "
                  "runs (`table2_runs.csv`): every run's row value and the distribution of the paper's best-of-5 "
                  "procedure.", ""]
    if claim_list:
        lines += ["## Claims of the paper (section 6)", "",
                  "Each claim is a hypothesis with a declared statistic and test (also in `claims.csv`). "
                  f"Orderings: one-sided permutation tests of Welch's t at alpha = {st.ALPHA:g} ({st.RESAMPLES} "
                  "random relabellings, or all of them when fewer), every comparison of a claim significant in the "
                  "paper's direction to reproduce it, one significant the other way (at alpha / m) to contradict it. "
                  "Values and ratios: the percentile-bootstrap CI "
                  f"({st.RESAMPLES} resamples, seed {st.SEED}) against the paper's value: outside the CI contradicts; "
                  "inside, reproduces when the CI also lies within the declared tolerance (ratios and times within "
                  f"a factor {RATIO_FACTOR:g}, t_DP reductions within {SPEEDUP_POINTS:g} points, the DL asymptote "
                  f"within {reference.CLAIMS['dl_asymptote']} ± {ASYMPTOTE_SLACK} episodes), else the data do not decide it. "
                  "The time to threshold and its ratios are the mean curves' times, read as the authors read Figure 5 "
                  f"(see Time to threshold), with a bootstrap CI over runs of that whole procedure ({FITNESS_RESAMPLES} "
                  "resamples: each resample's mean curves smoothed, t_max and the times taken again); runs shorter "
                  f"than the paper's {reference.CLAIMS['episodes']} episodes leave them not checked, and times at "
                  f"thresholds other than the paper's {reference.CLAIMS['threshold']:g} are information, not verdicts. "
                  "*Undecided with N*: "
                  "neither; the runs that would decide it are n per group = 2 (z_0.95 + z_0.8)^2 / d^2 (one-sided "
                  "alpha 0.05, 80 % power, normal approximation) for the larger of the observed Cohen's d and the "
                  "paper's (from Table 2's means and SDs, where the claim is about Table 2); for a value, the n at "
                  "which the CI, shrinking as 1/sqrt(n), would exclude the paper's value or fit in the tolerance.", "",
                  "Units. Claims about the method use every run (each run's final-window mean; N = runs). The "
                  "claims the paper makes from Table 2 rows of learned methods (NASh's shorter t_DP, D-RL against "
                  f"RL-FLC) are judged against the paper's procedure run on our runs: for {GROUPS} draws, each "
                  f"method's row as the paper made it, from the best of a random group of {BEST_OF} of its runs by "
                  "the final-window reward sum (its test window, or for a `learning` row its final training "
                  "window), and the claim's statistic of those rows; the paper's value outside the central 95 % of "
                  f"that distribution contradicts the claim, inside it reproduces it. With N <= {BEST_OF} runs there "
                  "is only one group, the best run itself, and the claim uses the episodes of each Table 2 row, as "
                  "the paper's SDs do: a statement about the one tested policy of each method. The sources are "
                  "fixed controllers: their claims use their test episodes. \"NASh learns faster dribbling\" is "
                  "the ordering on all runs. Claims that fail by construction (the Q initializations in the "
                  "original profile) are not tested.", ""]
        lines += claims_markdown(claim_list)
    return "\n".join(lines)
