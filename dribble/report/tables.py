"""Tables of a sweep: Table 2 (each row as the paper's was made, and every row by the test
protocol), its markdown beside the paper's, and the training table (run-level values, time to
threshold)."""
from __future__ import annotations

import numpy as np
import pandas as pd

import math

from .. import reference
from .. import stats as st
from .. import thresholds as th
from ..measures import group_best, run_means
from .configuration import Configuration
from .fitness import Fitness, fitness
from .settings import Settings

BEST_OF = 5        # the runs the paper picked each method's best run from (its Table 2 rows)
GROUPS = 2000      # random groups of BEST_OF runs for the distribution of the paper's procedure
MEASURES = ("t_dp", "pct_t_fs")


def paper_index(c: Configuration) -> int | None:
    """The position of this configuration's row in the paper's Table 2, found by its identity."""
    return reference.row_index(c.identity)


def paper_table(configs: dict[str, Configuration]) -> pd.DataFrame:
    """The paper's Table 2 row of each configuration that has one, under the configuration's label:
    what :func:`table2_markdown` puts beside ours, whatever the label says."""
    paper = reference.table2()
    rows = [paper.iloc[i].to_dict() | {"method": c.label}
            for c in configs.values() if (i := paper_index(c)) is not None]
    return pd.DataFrame(rows, columns=list(reference.TABLE2_COLUMNS))


def _test_row(c: Configuration, window: tuple[int, int]) -> dict | None:
    """The test protocol's row: mean and SD (ddof = 1) over test episodes window[0]..window[1]."""
    lo, hi = window
    test = c.best_test[(c.best_test["episode"] >= lo) & (c.best_test["episode"] <= hi)]
    if test.empty:
        return None
    return {"method": c.label, "t_dp_s": test["t_dp"].mean(), "t_dp_sd": test["t_dp"].std(ddof=1),
            "pct_t_fs": test["pct_t_fs"].mean(), "pct_t_fs_sd": test["pct_t_fs"].std(ddof=1),
            "protocol": f"test {lo}..{hi}"}


def _learning_row(c: Configuration) -> dict | None:
    """The row as the paper's CoSh row was made from its learning run: the best run's mean over its
    final training window, each SD the mean over runs of each run's SD (ddof = 1) in that window."""
    if c.train.empty:
        return None
    first, last = th.final_window(c.episodes)
    late = c.train[c.train["episode"] >= first]
    best = late[late["run"] == c.best_run]  # the paper's best-run rule (Configuration.best_run)
    sd = late.groupby("run")[["t_dp", "pct_t_fs"]].std(ddof=1).mean()
    return {"method": c.label, "t_dp_s": best["t_dp"].mean(), "t_dp_sd": sd["t_dp"],
            "pct_t_fs": best["pct_t_fs"].mean(), "pct_t_fs_sd": sd["pct_t_fs"],
            "protocol": f"learning {first}..{last}"}


def table2(configs: dict[str, Configuration], window: tuple[int, int], per_row: bool = False) -> pd.DataFrame:
    """Table 2 in the paper's row order, with the protocol of each row.

    Uniform (default): every tested configuration by the test protocol, mean and SD over test episodes
    window[0]..window[1] (inclusive) of its best run (:attr:`Configuration.best_run`, the paper's rule). ``per_row``: each row as its method declares
    (``evaluate.table2_row``): the test protocol, or the learning run's final window (:func:`_learning_row`).
    """
    rows, rank = [], []
    for c in configs.values():
        if not len(c.test):
            continue
        row = _learning_row(c) if per_row and c.table2_row == "learning" else _test_row(c, window)
        if row is not None:
            rows.append(row)
            index = paper_index(c)
            rank.append(len(reference.table2()) if index is None else index)  # the paper's rows first, in its order
    df = pd.DataFrame(rows, columns=[*reference.TABLE2_COLUMNS, "protocol"])
    order = sorted(range(len(df)), key=lambda i: (rank[i], i))
    return df.iloc[order].reset_index(drop=True)


def table2_markdown(ours: pd.DataFrame, paper: pd.DataFrame, window: tuple[int, int],
                    uniform: pd.DataFrame | None = None, runs: pd.DataFrame | None = None) -> str:
    """Ours beside the paper's, with the difference (ours - paper): the per-row table ``ours`` and,
    when given, the uniform one. ``paper`` holds the paper's row of each of ours under our method
    name (:func:`paper_table`). With ``runs`` (:func:`table2_runs`), each table is followed by its rows
    over runs: the paper's value, our best-of-N row, every run's, and the paper's best-of-5 procedure."""
    lines = ["# Table 2: performance indices of each best run", ""]
    if uniform is None:
        return "\n".join(lines + _table2_lines(ours, paper)) + "\n"
    lines += ["## Each row as the paper's was made", "",
              "The protocol column says how: `test A..B`, the test protocol (100 greedy episodes at NOISE 0.15, mean "
              "and SD over test episodes A..B); `learning A..B`, the best run's mean over training episodes A..B, "
              "each SD the mean over runs of each run's SD there (the paper's CoSh row). Set per method by "
              "`evaluate.table2_row`. The best run is the one with the highest sum of its three agents' mean rewards "
              "over its final training window (the paper's rule).", ""]
    lines += _table2_lines(ours, paper)
    if runs is not None:
        lines += _runs_section(runs[runs["table"] == "per_row"])
    lines += ["", f"## Every row by the test protocol (test episodes {window[0]}..{window[1]})", ""]
    lines += _table2_lines(uniform, paper)
    if runs is not None:
        lines += _runs_section(runs[runs["table"] == "test"], note=False)
    return "\n".join(lines) + "\n"


RUNS_NOTE = (
    "Over runs, each method's row three ways beside the paper's: *best of N*, the row above (the best of the N runs "
    "by the reward rule, mean ± SD over its episodes); *all runs*, each run's row value (its mean over the same "
    "episodes) averaged over the runs that have one: mean ± SE [95 % bootstrap CI, {resamples} resamples]; *best of "
    "5*, the value the paper's procedure yields: for {groups} random groups of 5 of the N runs (seed {seed}; the one "
    "group of every run when N <= 5), the value of the group's best run by the reward rule: its median [central "
    "95 %], and the percentile at which the paper's value falls in it. With more runs the best of N picks an "
    "outlier of the reward rule; the best of 5 is what the paper's own 5 runs could have given. n/a: the best of 5 "
    "needs every run tested (`evaluate.runs=all`) and a method that trains.")


def _runs_section(runs: pd.DataFrame, note: bool = True) -> list[str]:
    if runs.empty:
        return []
    lines = ["", RUNS_NOTE.format(resamples=st.RESAMPLES, groups=GROUPS, seed=st.SEED)] if note else []
    for m, title in (("t_dp", "t_DP (s)"), ("pct_t_fs", "%t_FS")):
        lines += ["", f"{title} over runs:", "",
                  "| Method | protocol | N runs (with a row) | paper | best of N | all runs: mean ± SE [95 % CI] | "
                  "best of 5: median [95 %] | paper's percentile in best of 5 |",
                  "|---|---|---|---|---|---|---|---|"]
        for _, r in runs[runs["measure"] == m].iterrows():
            paper = "—" if pd.isna(r["paper"]) else f"{r['paper']:.2f}"
            best = f"{r['best_of_n']:.2f} ± {r['best_of_n_sd']:.2f}" + (
                "" if pd.isna(r["paper"]) else f" ({r['best_of_n'] - r['paper']:+.2f})")
            se = "" if pd.isna(r["all_runs_se"]) else f" ± {r['all_runs_se']:.2f}"
            ci = "" if pd.isna(r["all_runs_lo"]) or r["tested"] < 2 else \
                f" [{r['all_runs_lo']:.2f}, {r['all_runs_hi']:.2f}]"
            if r["best_of_5_groups"]:
                five = f"{r['best_of_5_median']:.2f} [{r['best_of_5_lo']:.2f}, {r['best_of_5_hi']:.2f}]"
                where = "—" if pd.isna(r["paper_percentile"]) else f"{r['paper_percentile']:.1f}"
            else:
                five, where = "n/a", "n/a"
            n = f"{r['runs']} ({r['tested']})" if r["runs"] else f"— ({r['tested']})"  # — : trains nothing
            lines.append(f"| {r['method']} | {r['protocol']} | {n} | {paper} | {best} | "
                         f"{r['all_runs_mean']:.2f}{se}{ci} | {five} | {where} |")
    return lines


def _table2_lines(ours: pd.DataFrame, paper: pd.DataFrame) -> list[str]:
    ref = paper.set_index("method")
    lines = ["| Method | protocol | t_DP (s) ours | t_DP paper | Δ t_DP | %t_FS ours | %t_FS paper | Δ %t_FS |",
             "|---|---|---|---|---|---|---|---|"]
    for _, r in ours.iterrows():
        cells = [r["method"], str(r.get("protocol", "")), f"{r['t_dp_s']:.2f} ± {r['t_dp_sd']:.2f}"]
        p = ref.loc[r["method"]] if r["method"] in ref.index else None
        cells += ([f"{p['t_dp_s']:.2f} ± {p['t_dp_sd']:.2f}", f"{r['t_dp_s'] - p['t_dp_s']:+.2f}"] if p is not None
                  else ["—", "—"])
        cells.append(f"{r['pct_t_fs']:.2f} ± {r['pct_t_fs_sd']:.2f}")
        cells += ([f"{p['pct_t_fs']:.2f} ± {p['pct_t_fs_sd']:.2f}", f"{r['pct_t_fs'] - p['pct_t_fs']:+.2f}"]
                  if p is not None else ["—", "—"])
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Values are mean ± SD; Δ = ours - paper."]
    return lines


# -- learning curves: final values, time to threshold --------------------------------------------
RUN_MEASURES = ("t_dp", "pct_t_fs", "reward_sum", "fitness")


def training_table(configs: dict[str, Configuration], settings: Settings, fit: Fitness | None = None) -> pd.DataFrame:
    """Per trained configuration: final-window values (mean over runs, with the number of runs, the
    SE and the 95 % bootstrap CI over runs); F of its smoothed mean curve (first, last, highest and
    lowest value; ``fit``, the F of the configurations compared, by default of every trained one), the
    episode it reaches each threshold, each run's time to threshold (how many runs reach it, their
    median and its CI) and where its asymptote begins (the moving-average F of the table's column)."""
    trained = [c for c in configs.values() if c.trained]
    if not trained:
        return pd.DataFrame()
    fit = fit if fit is not None else fitness(trained, settings)
    rows = []
    for c in trained:
        per_run = c.run_level
        row = {"method": c.label, "runs": c.runs, "episodes": c.episodes}
        for m in RUN_MEASURES:
            v = per_run[m].to_numpy()
            iv = st.bootstrap(v)
            row[m] = iv.estimate
            row[f"{m}_se"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")
            row[f"{m}_lo"], row[f"{m}_hi"] = iv.lo, iv.hi
        f = fit.mean[c.label]
        shown = f[np.isfinite(f)]
        row.update({"f_first": float(shown[0]), "f_last": float(shown[-1]), "f_lowest": float(shown.min()),
                    "f_highest": float(shown.max()), "f_peak": int(np.nanargmax(f)) + 1, "t_max": fit.t_max})
        for t in settings.thresholds:
            row[f"reach_{t:g}"] = fit.crossing(c.label, t, settings.crossing)
            times = fit.run_crossings(c.label, t, settings.crossing)
            iv = st.bootstrap(times, "median")
            row[f"reach_runs_{t:g}"] = int(np.isfinite(times).sum())
            row[f"reach_median_{t:g}"], row[f"reach_lo_{t:g}"], row[f"reach_hi_{t:g}"] = iv.estimate, iv.lo, iv.hi
        row["asymptote"] = th.settle_episode(th.smoothed_curve(c.episode_mean("fitness"), settings.smooth))
        rows.append(row)
    return pd.DataFrame(rows)


def table2_episodes(c: Configuration, window: tuple[int, int], per_row: bool = True) -> pd.DataFrame:
    """The episodes a Table 2 row is the mean of: the best run's test episodes in the window, or
    (a ``learning`` row of the per-row table) the best run's final training window."""
    rows = _row_episodes(c, window, per_row)
    return rows if rows.empty else rows[rows["run"] == c.best_run]


def _row_episodes(c: Configuration, window: tuple[int, int], per_row: bool) -> pd.DataFrame:
    """Every run's episodes of the kind its Table 2 row is made of: the test window, or (a ``learning`` row
    of the per-row table) the final training window."""
    if per_row and c.table2_row == "learning":
        return c.train if c.train.empty else c.train[c.train["episode"] >= th.final_window(c.episodes)[0]]
    lo, hi = window
    return c.test[(c.test["episode"] >= lo) & (c.test["episode"] <= hi)]


# -- Table 2 over runs: every run's row, and the distribution of the paper's best-of-5 procedure -------
def run_values(c: Configuration, window: tuple[int, int], per_row: bool = True) -> pd.DataFrame:
    """One row per trained run (by run, ascending): its ``score`` by the paper's best-run rule and the value
    its Table 2 row would have, the mean of each measure over its episodes of :func:`table2_episodes`'s
    kind (its test window, or its final training window for a ``learning`` row); NaN for a run that was
    not tested (``evaluate.runs=best``). A configuration that trains nothing: its tested run, no score."""
    rows = _row_episodes(c, window, per_row)
    means = run_means(rows, MEASURES).rename_axis(None)  # each run's mean, as a Table 2 row computes it
    if len(c.scores):
        return means.reindex(c.scores.index).assign(score=c.scores)
    return means.sort_index().assign(score=float("nan"))


def best_of_groups(n: int, k: int = BEST_OF, groups: int = GROUPS, seed: int = st.SEED) -> np.ndarray:
    """Random groups of ``k`` of ``n`` runs (positions, each drawn without replacement, each row ascending):
    ``groups`` of them, seeded; with ``n <= k`` the one group of every run."""
    if n <= k:
        return np.arange(n)[None, :]
    rng = np.random.default_rng(seed)
    return np.sort(np.argsort(rng.random((groups, n)), axis=1)[:, :k], axis=1)


def best_of_k(values: pd.DataFrame, k: int = BEST_OF, groups: int = GROUPS, seed: int = st.SEED) -> pd.DataFrame:
    """The distribution of what the paper's procedure yields: for each group of :func:`best_of_groups`, the
    values (:func:`run_values`) of its best run by the paper's rule (:func:`group_best`), one row a group,
    with that run. Empty for a configuration without scores (nothing trained, nothing to pick from)."""
    if values.empty or values["score"].isna().all():
        return pd.DataFrame(columns=["run", *MEASURES])
    pos = group_best(values["score"].to_numpy(), best_of_groups(len(values), k, groups, seed))
    picked = values.iloc[pos]
    return pd.DataFrame({"run": picked.index.to_numpy(), **{m: picked[m].to_numpy() for m in MEASURES}})


def percentile_of(values: np.ndarray, x: float) -> float:
    """Where ``x`` falls in ``values``: the percentage of them below it, equal ones counted half."""
    values = np.asarray(values, dtype=float)
    if not len(values) or np.isnan(values).any() or math.isnan(x):
        return float("nan")
    return float(100.0 * (np.sum(values < x) + 0.5 * np.sum(values == x)) / len(values))


def central(values: np.ndarray, level: float = st.LEVEL) -> tuple[float, float]:
    """The central ``level`` interval of a distribution (its percentiles); NaN when any value is undefined."""
    values = np.asarray(values, dtype=float)
    if not len(values) or np.isnan(values).any():
        return float("nan"), float("nan")
    q = 100 * (1 - level) / 2
    lo, hi = np.percentile(values, [q, 100 - q])
    return float(lo), float(hi)


RUNS_COLUMNS = ("table", "method", "protocol", "measure", "paper", "best_of_n", "best_of_n_sd", "runs", "tested",
                "best_run", "all_runs_mean", "all_runs_se", "all_runs_lo", "all_runs_hi", "best_of_5_groups",
                "best_of_5_median", "best_of_5_lo", "best_of_5_hi", "paper_percentile")


def table2_runs(configs: dict[str, Configuration], window: tuple[int, int]) -> pd.DataFrame:
    """Table 2 over runs (``table2_runs.csv``), one row per table (``per_row``: each row as the paper's was
    made; ``test``: every row by the test protocol), method and measure: the paper's value; our best-of-N
    row (the best run by the paper's rule, as :func:`table2`); every run's row value (mean, SE and 95 %
    bootstrap CI over the runs that have one); and the distribution of the paper's best-of-5 procedure
    over :data:`GROUPS` random groups of 5 runs (:func:`best_of_k`: its median, central 95 % and the
    percentile at which the paper's value falls in it; one group when N <= 5; undefined, NaN, when a
    group's best run was not tested or the method trains nothing)."""
    paper = reference.table2()
    out = []
    for name, per_row in (("per_row", True), ("test", False)):
        for _, row in table2(configs, window, per_row=per_row).iterrows():
            c = configs[row["method"]]
            values = run_values(c, window, per_row)
            dist = best_of_k(values)
            i = paper_index(c)
            for m in MEASURES:
                mean = "t_dp_s" if m == "t_dp" else m
                p0 = float(paper[mean].iat[i]) if i is not None else float("nan")
                have = values[m].dropna().to_numpy()
                iv = st.bootstrap(have)
                d = dist[m].to_numpy()
                lo, hi = central(d)
                defined = len(d) > 0 and not np.isnan(d).any()
                out.append({"table": name, "method": c.label, "protocol": row["protocol"], "measure": m, "paper": p0,
                            "best_of_n": row[mean], "best_of_n_sd": row[f"{m}_sd"], "runs": c.runs,
                            "tested": len(have), "best_run": c.best_run, "all_runs_mean": iv.estimate,
                            "all_runs_se": float(have.std(ddof=1) / np.sqrt(len(have))) if len(have) > 1
                            else float("nan"), "all_runs_lo": iv.lo, "all_runs_hi": iv.hi,
                            "best_of_5_groups": len(d) if defined else 0,
                            "best_of_5_median": float(np.median(d)) if defined else float("nan"),
                            "best_of_5_lo": lo, "best_of_5_hi": hi, "paper_percentile": percentile_of(d, p0)})
    return pd.DataFrame(out, columns=list(RUNS_COLUMNS))
