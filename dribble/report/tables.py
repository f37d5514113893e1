"""Tables of a sweep: Table 2 (each row as the paper's was made, and every row by the test
protocol), its markdown beside the paper's, and the training table (run-level values, time to
threshold)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from .. import reference
from .. import stats as st
from .. import thresholds as th
from .configuration import Configuration
from .fitness import Fitness, fitness
from .settings import Settings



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
    test = c.test[(c.test["episode"] >= lo) & (c.test["episode"] <= hi)]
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
    per_run = late.groupby("run")[["reward_x", "reward_y", "reward_theta"]].mean().sum(axis=1)
    best = late[late["run"] == per_run.idxmax()]  # the paper's best-run rule, ties to the lowest run
    sd = late.groupby("run")[["t_dp", "pct_t_fs"]].std(ddof=1).mean()
    return {"method": c.label, "t_dp_s": best["t_dp"].mean(), "t_dp_sd": sd["t_dp"],
            "pct_t_fs": best["pct_t_fs"].mean(), "pct_t_fs_sd": sd["pct_t_fs"],
            "protocol": f"learning {first}..{last}"}


def table2(configs: dict[str, Configuration], window: tuple[int, int], per_row: bool = False) -> pd.DataFrame:
    """Table 2 in the paper's row order, with the protocol of each row.

    Uniform (default): every tested configuration by the test protocol, mean and SD over test episodes
    window[0]..window[1] (inclusive) of its best run. ``per_row``: each row as its method declares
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
                    uniform: pd.DataFrame | None = None) -> str:
    """Ours beside the paper's, with the difference (ours - paper): the per-row table ``ours`` and,
    when given, the uniform one. ``paper`` holds the paper's row of each of ours under our method
    name (:func:`paper_table`)."""
    lines = [f"# Table 2: performance indices of each best run", ""]
    if uniform is None:
        return "\n".join(lines + _table2_lines(ours, paper)) + "\n"
    lines += ["## Each row as the paper's was made", "",
              "The protocol column says how: `test A..B`, the test protocol (100 greedy episodes at NOISE 0.15, mean "
              "and SD over test episodes A..B); `learning A..B`, the best run's mean over training episodes A..B, "
              "each SD the mean over runs of each run's SD there (the paper's CoSh row). Set per method by "
              "`evaluate.table2_row`.", ""]
    lines += _table2_lines(ours, paper)
    lines += ["", f"## Every row by the test protocol (test episodes {window[0]}..{window[1]})", ""]
    lines += _table2_lines(uniform, paper)
    return "\n".join(lines) + "\n"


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


def run_level(train: pd.DataFrame) -> pd.DataFrame:
    """One row per run: its final-window mean of each measure and of the reward sum (the run-level
    values every mean over runs, its SE and CI rest on)."""
    late = th._final_rows(train, th.FINAL_WINDOW_START)
    per_run = late.groupby("run")[["t_dp", "pct_t_fs", "reward_x", "reward_y", "reward_theta", "fitness"]].mean()
    return per_run.assign(reward_sum=per_run[["reward_x", "reward_y", "reward_theta"]].sum(axis=1))


def training_table(configs: dict[str, Configuration], settings: Settings, fit: Fitness | None = None) -> pd.DataFrame:
    """Per trained configuration: final-window values (mean over runs, with the number of runs, the
    SE and the 95 % bootstrap CI over runs); F of its smoothed mean curve (first, last, highest and
    lowest value; ``fit``, the F of the configurations compared, by default of every trained one), the
    episode it reaches each threshold, each run's time to threshold (how many runs reach it, their
    median and its CI) and where its asymptote begins (the moving-average F of the table's column)."""
    trained = [c for c in configs.values() if len(c.train)]
    if not trained:
        return pd.DataFrame()
    fit = fit if fit is not None else fitness(trained, settings)
    rows = []
    for c in trained:
        per_run = run_level(c.train)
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
        row["asymptote"] = th.settle_episode(th.mean_curve(c.train, "fitness", settings.smooth))
        rows.append(row)
    return pd.DataFrame(rows)


def table2_episodes(c: Configuration, window: tuple[int, int], per_row: bool = True) -> pd.DataFrame:
    """The episodes a Table 2 row is the mean of: the best run's test episodes in the window, or
    (a ``learning`` row of the per-row table) the best run's final training window."""
    if per_row and c.table2_row == "learning":
        if c.train.empty:
            return c.train
        late = c.train[c.train["episode"] >= th.final_window(c.episodes)[0]]
        per_run = late.groupby("run")[["reward_x", "reward_y", "reward_theta"]].mean().sum(axis=1)
        return late[late["run"] == per_run.idxmax()]
    lo, hi = window
    return c.test[(c.test["episode"] >= lo) & (c.test["episode"] <= hi)]
