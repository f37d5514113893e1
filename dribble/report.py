"""The paper's figures, Table 2 and a summary from a collected sweep table.

The report is driven by the data: each figure is drawn when the sweep holds the configurations
it shows (Figure 2 needs DL runs, Figure 4 transfers from more than one source, Table 2 test
rows, ...), so one function serves ``experiment=exp1_dl`` as well as ``experiment=paper``.
Files written into the sweep folder:

- ``fig2_dl``, ``fig3_transfer``, ``fig4_sources``, ``fig5_best`` (PNG and PDF), and
  ``learning_curve.png`` with every training curve when some configuration is in none of them
  (another learner, another simulator);
- ``table2.csv`` (method, t_dp_s, t_dp_sd, pct_t_fs, pct_t_fs_sd, protocol: every row by the test
  protocol), ``table2_per_row.csv`` (each row as the paper's was made, ``evaluate.table2_row``) and
  ``table2.md`` (both, ours beside the paper's, with the difference);
- ``summary.md``: final training values, time to threshold and its ratios, and the claims of
  the paper's section 6 checked against our numbers.
"""
from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from . import reference
from . import stats as st
from . import thresholds as th

log = logging.getLogger("dribble")

Q_ORDER = ("pessimistic", "zeros", "optimistic")
SOURCE_ORDER = ("best", "fast", "slow")
FAMILY_ORDER = ("DL", "CoSh", "NASh")
PAPER_BEST = {"DL": "zeros", "CoSh": "pessimistic", "NASh": "optimistic"}  # section 6, Figure 5
TRANSFER_FAMILY = {"none": "DL", "cosh": "CoSh", "nash": "NASh"}
Q_COLORS = {"pessimistic": "tab:red", "zeros": "tab:blue", "optimistic": "tab:green"}
SOURCE_COLORS = {"best": "tab:blue", "fast": "tab:orange", "slow": "tab:purple"}
FAMILY_COLORS = {"DL": "tab:blue", "CoSh": "tab:orange", "NASh": "tab:green"}
TABLE2_ORDER = ("RL-FLC", "DL zeros", "NASh optimistic", "CoSh pessimistic", "Best source", "Slow source",
                "Fast source")

# Claim checks: how close counts as "reproduced" (declared here so that the summary can say it).
RATIO_FACTOR = 1.5        # time-to-threshold ratios within a factor 1.5 of the paper's
ASYMPTOTE_SLACK = 300     # DL's asymptote within 1500 +- 300 episodes ("about 1500")
SPEEDUP_POINTS = 10.0     # a t_DP reduction within 10 percentage points of the paper's
ASYMPTOTE_RESAMPLES = 2000  # resamples of whole mean curves (runs x episodes) for the asymptote's CI
IDENTICAL_RUNS = ("the three initializations give identical runs (see Q initialization): the claim cannot hold "
                  "in this profile")


@dataclass
class Settings:
    """What the report reads from the sweep's config (``fitness`` and ``evaluate.window``)."""

    smooth: int = 50
    thresholds: tuple[float, ...] = (0.12, 0.20)
    window: tuple[int, int] = (70, 100)
    band: str = "ci"  # the figures' band: the 95 % bootstrap CI of the mean over runs ("ci") or one SD ("sd")
    experiment: str = ""  # the experiment that ran, named in the figures' titles

    @classmethod
    def from_config(cls, cfg) -> "Settings":
        d = cls()
        fit, ev, rep = cfg.get("fitness") or {}, cfg.get("evaluate") or {}, cfg.get("report") or {}
        return cls(smooth=int(fit.get("smooth", d.smooth)),
                   thresholds=tuple(float(t) for t in fit.get("thresholds", d.thresholds)),
                   window=tuple(int(w) for w in ev.get("window", d.window)),
                   band=str(rep.get("band", d.band)), experiment=str(cfg.get("experiment_name") or ""))

    @classmethod
    def for_sweep(cls, sweep_dir: Path) -> "Settings":
        """The settings of the sweep's ``multirun.yaml`` (Hydra's basic sweeper writes it), else of its first
        job's config (other sweepers, e.g. Optuna's, write none), else the defaults."""
        from omegaconf import OmegaConf

        sweep_dir = Path(sweep_dir)
        jobs = sorted((p for p in sweep_dir.glob("*/.hydra/config.yaml") if p.parent.parent.name.isdigit()),
                      key=lambda p: int(p.parent.parent.name))
        for path in [sweep_dir / "multirun.yaml", *jobs[:1]]:
            if path.exists():
                return cls.from_config(OmegaConf.load(path))
        return cls()


@dataclass
class Configuration:
    """One configuration of the sweep (one job): its identity and its rows."""

    label: str
    learner: str
    transfer: str
    q_init: str
    source: str
    profile: str
    train: pd.DataFrame = field(repr=False)
    test: pd.DataFrame = field(repr=False)
    table2_row: str = "test"  # evaluate.table2_row: how the per-row Table 2 computes this method's row

    @property
    def family(self) -> str:
        if self.learner == "source_only":
            return "source"
        if self.learner == "rl_flc":
            return "RL-FLC"
        if self.learner == "decentralized":
            return TRANSFER_FAMILY.get(self.transfer, self.transfer)
        return self.learner

    @property
    def runs(self) -> int:
        return int(self.train["run"].nunique()) if len(self.train) else 0

    @property
    def episodes(self) -> int:
        return int(self.train["episode"].max()) if len(self.train) else 0


DISTINGUISHING = ("simulator", "profile", "noise", "seed", "experiment")  # what else tells two jobs apart
SHOWN_WITH_NAME = ("noise", "seed")  # shown as name=value in a label; swept config keys (dotted) are too


def swept_columns(df: pd.DataFrame) -> list[str]:
    """The columns a collection added for the config values its jobs differ in (dotted keys)."""
    return [c for c in df.columns if "." in str(c)]


def configurations(episodes: pd.DataFrame) -> dict[str, Configuration]:
    """The sweep's configurations in job order, keyed by a unique label: the method name, and
    where two jobs share it, what differs between them ("NASh optimistic (physics)"), else the
    job number."""
    df = episodes if "job" in episodes.columns else episodes.assign(job=0)
    first = df.sort_values("phase", key=lambda p: p != "train", kind="stable").drop_duplicates("job")
    jobs = first.sort_values("job").reset_index(drop=True)  # one row per job, its training noise when it trained
    labels = jobs["method"].astype(str).tolist()
    for method in jobs["method"][jobs["method"].duplicated()].unique():
        same = jobs.index[jobs["method"] == method]
        candidates = [*swept_columns(jobs), *DISTINGUISHING]
        differing = [c for c in candidates if c in jobs and jobs.loc[same, c].astype(str).nunique() > 1]
        if any("." in c for c in differing):  # a swept value says it; noise and the like follow from it
            differing = [c for c in differing if "." in c]
        for i in same:
            extra = ", ".join(f"{c}={jobs.at[i, c]}" if c in SHOWN_WITH_NAME or "." in c else str(jobs.at[i, c])
                              for c in differing)
            labels[i] = f"{method} ({extra})"
        if len({labels[i] for i in same}) < len(same):
            for i in same:
                labels[i] = f"{method} (job {jobs.at[i, 'job']})"
    out: dict[str, Configuration] = {}
    parts = dict(tuple(df.groupby(["job", "phase"], sort=False, observed=True)))  # one pass over the table
    empty = df.iloc[:0]
    for i, row in jobs.iterrows():
        out[labels[i]] = Configuration(labels[i], str(row["learner"]), str(row["transfer"]), str(row["q_init"]),
                                       str(row["source"]), str(row["profile"]),
                                       parts.get((row["job"], "train"), empty), parts.get((row["job"], "test"), empty),
                                       str(row.get("table2_row", "test")))
    return out


def learned(configs: dict[str, Configuration], family: str, source: str | None = "best") -> list[Configuration]:
    """Configurations of one method (DL, CoSh, NASh) that trained, Q initializations in the paper's order."""
    found = [c for c in configs.values()
             if c.family == family and len(c.train) and (source is None or family == "DL" or c.source == source)]
    return sorted(found, key=lambda c: (Q_ORDER.index(c.q_init) if c.q_init in Q_ORDER else len(Q_ORDER), c.label))


def best_of(configs: dict[str, Configuration], family: str) -> Configuration | None:
    """Figure 5's pick for a method: the paper's best initialization when the sweep has it, else
    the configuration with the highest final-window reward sum (the paper's best-run rule)."""
    candidates = learned(configs, family)
    for c in candidates:
        if c.q_init == PAPER_BEST[family]:
            return c
    return max(candidates, key=lambda c: th.reward_score(c.train), default=None)


# -- Table 2 -----------------------------------------------------------------------------------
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
    rows = []
    for c in configs.values():
        if not len(c.test):
            continue
        row = _learning_row(c) if per_row and c.table2_row == "learning" else _test_row(c, window)
        if row is not None:
            rows.append(row)
    df = pd.DataFrame(rows, columns=[*reference.TABLE2_COLUMNS, "protocol"])
    rank = {m: i for i, m in enumerate(TABLE2_ORDER)}
    order = sorted(range(len(df)), key=lambda i: (rank.get(df["method"].iat[i], len(rank)), i))
    return df.iloc[order].reset_index(drop=True)


def table2_markdown(ours: pd.DataFrame, paper: pd.DataFrame, window: tuple[int, int],
                    uniform: pd.DataFrame | None = None) -> str:
    """Ours beside the paper's, with the difference (ours - paper): the per-row table ``ours`` and,
    when given, the uniform one."""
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


def training_table(configs: dict[str, Configuration], smooth: int, thresholds: tuple[float, ...],
                   direction: str) -> pd.DataFrame:
    """Per trained configuration: final-window values (mean over runs, with the number of runs, the
    SE and the 95 % bootstrap CI over runs), the smoothed F's range, the episode its mean curve
    reaches each threshold, each run's time to threshold (how many runs reach it, their median and
    its CI) and where its asymptote begins."""
    rows = []
    for c in configs.values():
        if c.train.empty:
            continue
        f = th.mean_curve(c.train, "fitness", smooth)
        per_run = run_level(c.train)
        row = {"method": c.label, "runs": c.runs, "episodes": c.episodes}
        for m in RUN_MEASURES:
            v = per_run[m].to_numpy()
            iv = st.bootstrap(v)
            row[m] = iv.estimate
            row[f"{m}_se"] = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")
            row[f"{m}_lo"], row[f"{m}_hi"] = iv.lo, iv.hi
        row.update({"f_first": float(f.iloc[0]), "f_last": float(f.iloc[-1]), "f_lowest": float(f.min())})
        for t in thresholds:
            row[f"reach_{t:g}"] = th.time_to_threshold(f, t, direction)
            times = th.run_times_to_threshold(c.train, t, direction, smooth).to_numpy()
            iv = st.bootstrap(times, "median")
            row[f"reach_runs_{t:g}"] = int(np.isfinite(times).sum())
            row[f"reach_median_{t:g}"], row[f"reach_lo_{t:g}"], row[f"reach_hi_{t:g}"] = iv.estimate, iv.lo, iv.hi
        row["asymptote"] = th.settle_episode(f)
        rows.append(row)
    return pd.DataFrame(rows)


def fitness_direction(configs: dict[str, Configuration], smooth: int) -> str | None:
    """How the smoothed F moves as learning proceeds in this sweep ("down", "up"; None: too few episodes)."""
    curves = [th.mean_curve(c.train, "fitness", smooth) for c in configs.values() if len(c.train)]
    return th.crossing_direction(curves)


# -- claims of section 6, as hypotheses ---------------------------------------------------------
REPRODUCED, CONTRADICTED, UNDECIDED = "reproduced", "contradicted", "undecided"
BY_CONSTRUCTION, NOT_CHECKED = "fails by construction", "not checked"
RUNS = "runs"                 # the statistical unit: each run's final-window mean (all runs of the method)
EPISODES = "test episodes"    # the episodes of a Table 2 row: one best run's policy


@dataclass
class Claim:
    """A claim of the paper as a hypothesis: what it says, the verdict, what we measured, and the
    statistic, CI and test the verdict rests on."""

    text: str
    status: str  # reproduced | contradicted | undecided | fails by construction | not checked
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
                return "The CI is undefined (too few runs reach the threshold): more runs of this length cannot decide it"
            return "More samples cannot be sized: no effect observed (equal, or constant, values)"
        return f"About {self.needed} {unit} per group would decide it (80 % power)"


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
    ours = "; ".join(f"{c.name}: {_num(np.mean(c.a))} vs {_num(np.mean(c.b))}" for c in comparisons)
    ci = "; ".join(f"{c.name.split(':')[0]} diff {_num(r['diff'].estimate)} {_interval(r['diff'])}"
                   for c, r in zip(comparisons, results))
    test = (f"one-sided {kind} per comparison, p = " + ", ".join(_p(r["p"]) for r in results)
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
    ci = f"{name} {_num(scale * iv.estimate, digits)} {_interval(iv, digits, scale)} (paper {_num(scale * paper, digits)})"
    test = (f"{how}: the paper's value outside it contradicts; inside it, with "
            f"the CI within [{_num(scale * low, digits)}, {_num(scale * high, digits)}], reproduces")
    return Claim(text, status, ours or ci, key, iv.n, unit, ci, test, needed)


def _p(p: float) -> str:
    return "n/a" if p is None or math.isnan(p) else (f"{p:.3f}" if p >= 0.001 else "< 0.001")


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


def _paper_d(a: str, b: str, column: str) -> float | None:
    ref = reference.table2().set_index("method")
    if a not in ref.index or b not in ref.index:
        return None
    col = "t_dp" if column == "t_dp" else "pct_t_fs"
    return st.paper_d(ref.loc[a, f"{col}_s" if col == "t_dp" else col], ref.loc[a, f"{col}_sd"],
                      ref.loc[b, f"{col}_s" if col == "t_dp" else col], ref.loc[b, f"{col}_sd"])


def claims(configs: dict[str, Configuration], table: pd.DataFrame, training: pd.DataFrame, settings: Settings,
           direction: str) -> list[Claim]:
    """Every claim of the paper's section 6 as a hypothesis on run-level values (or, for Table 2's
    claims, on the test episodes of each best run), with its verdict."""
    out: list[Claim] = []
    paper = reference.CLAIMS
    tested = set(table["method"]) if len(table) else set()
    runs = {c.label: run_level(c.train) for c in configs.values() if len(c.train)}

    # DL: asymptote after about 1500 episodes.
    text = "DL reaches its asymptote after about 1500 episodes"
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
                                f"{dl.label}: smoothed F settles (within 10 % of its range) from episode {_fmt(at)}",
                                how=f"bootstrap CI over runs ({ASYMPTOTE_RESAMPLES} resamples of the mean curve)"))
    else:
        out.append(Claim(text, NOT_CHECKED, "needs DL runs of at least 1500 episodes", "dl_asymptote"))

    # Initializations: DL zeros best; pessimistic -> control, optimistic -> speed; CoSh pess., NASh opt.
    for family, text in (("DL", "DL: zeros is the best of the three initializations"),
                         ("CoSh", "CoSh: pessimistic is the best initialization"),
                         ("NASh", "NASh: optimistic is the best initialization")):
        out.append(_best_init_claim(learned(configs, family), family, text))
    out.append(_init_tradeoff_claim(learned(configs, "DL"), runs))

    # Time to threshold, per run, and its ratios (Figure 5).
    picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
    sign = "<=" if direction == "down" else ">="
    if all(picks.values()):
        times = {f: {t: th.run_times_to_threshold(c.train, t, direction, settings.smooth).to_numpy()
                     for t in settings.thresholds} for f, c in picks.items()}

        def reached(t):
            return ", ".join(f"{f} {int(np.isfinite(times[f][t]).sum())}/{len(times[f][t])} runs, median "
                             f"{_fmt(float(np.median(times[f][t])))}" for f in FAMILY_ORDER)

        for t in settings.thresholds:
            if t == paper["threshold"]:
                iv = st.bootstrap(times["NASh"][t], "median")
                p0 = paper["nash_episodes"]
                out.append(_value_claim(f"nash_reach_{t:g}", f"NASh reaches F = {t:g} in {p0} episodes", iv, p0,
                                        p0 / RATIO_FACTOR, p0 * RATIO_FACTOR, RUNS,
                                        "median over runs of each run's first episode with smoothed F "
                                        f"{sign} {t:g}", 0, f"per run: {reached(t)}"))
            for other, key in (("DL", "nash_over_dl"), ("CoSh", "nash_over_cosh")):
                iv = st.ratio(times["NASh"][t], times[other][t], "median")
                p0 = paper[key]
                out.append(_value_claim(f"{key}_{t:g}", f"Threshold F = {t:g}: NASh needs {100 * p0:.1f} % of "
                                 f"{other}'s episodes to reach it (paper: at F = {paper['threshold']:g})", iv, p0,
                                 p0 / RATIO_FACTOR, p0 * RATIO_FACTOR, RUNS,
                                 "ratio of median times (%)", 1, f"per run: {reached(t)}", scale=100.0))
    else:
        out.append(Claim("NASh reaches the fitness threshold in 331 episodes, 26.6 % of DL's and 39.5 % of CoSh's",
                         NOT_CHECKED, "needs trained DL, CoSh and NASh runs", "nash_over_dl"))

    # Table 2: NASh's t_DP against DL's and CoSh's: the test episodes of each best run.
    labels = {f: (c.label if c is not None else None) for f, c in picks.items()}
    t2_unit_note = "unit: the test episodes of each best run (Table 2), a statement about the tested policies"
    for other, key in (("DL", "nash_shorter_than_dl"), ("CoSh", "nash_shorter_than_cosh")):
        text = f"NASh's t_DP (Table 2) is {paper[key]:g} % shorter than {other}'s"
        if labels["NASh"] in tested and labels[other] in tested:
            a = table2_episodes(configs[labels["NASh"]], settings.window)["t_dp"].to_numpy()
            b = table2_episodes(configs[labels[other]], settings.window)["t_dp"].to_numpy()
            r = st.ratio(a, b)
            iv = st.Interval(1 - r.estimate, 1 - r.hi, 1 - r.lo, r.n)
            p0 = paper[key] / 100
            out.append(_value_claim(key, text, iv, p0, p0 - SPEEDUP_POINTS / 100, p0 + SPEEDUP_POINTS / 100,
                                    EPISODES, "% shorter, 100 (1 - mean NASh / mean " + other + ")", 1,
                                    f"{labels['NASh']} {_num(a.mean())} s ({len(a)} episodes), {labels[other]} "
                                    f"{_num(b.mean())} s ({len(b)} episodes); {t2_unit_note}", scale=100.0))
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

    # D-RL against RL-FLC (Table 2 rows: the best runs' test episodes).
    text = "D-RL is faster and commits fewer faults than RL-FLC (paper: 9 % faster, 10.5 points fewer)"
    if labels["DL"] in tested and "RL-FLC" in tested:
        d = table2_episodes(configs[labels["DL"]], settings.window)
        f = table2_episodes(configs["RL-FLC"], settings.window)
        out.append(_ordering_claim("drl_vs_rlflc", text, [
            Comparison(f"{labels['DL']} < RL-FLC: {col}", d[col].to_numpy(), f[col].to_numpy(), "less",
                       _paper_d(labels["DL"], "RL-FLC", col)) for col in ("t_dp", "pct_t_fs")],
            EPISODES, t2_unit_note))
    else:
        out.append(Claim(text, NOT_CHECKED, "needs Table 2 rows of DL zeros and RL-FLC", "drl_vs_rlflc"))

    # Sources (fixed controllers: their test episodes are samples of the controller itself).
    src = {s: f"{s.capitalize()} source" for s in SOURCE_ORDER}
    if all(v in tested for v in src.values()):
        ep = {s: table2_episodes(configs[v], settings.window) for s, v in src.items()}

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



def identical_families(configs: dict[str, Configuration]) -> list[str]:
    """The methods whose runs are identical for every Q initialization the sweep holds."""
    out = []
    for family in FAMILY_ORDER:
        found = [c for c in learned(configs, family) if c.q_init in Q_ORDER]
        if len(found) > 1 and th.curves_identical([c.train for c in found]):
            out.append(family)
    return out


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
        ours = "; ".join(f"{s} source {col} {_num(float(runs[by_source[s].label][col].mean()))} vs best "
                         f"{_num(float(ref[col].mean()))}" for s, col, *_ in results)
        ci = "; ".join(f"{s} - best {col} {_num(iv.estimate)} {_interval(iv)}" for s, col, _, iv, _ in results)
        test = (f"two-sided permutation tests of Welch's t, p = {', '.join(_p(p) for *_, p, _, _ in results)} "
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


# -- figures -------------------------------------------------------------------------------------
def _colors(found: list[Configuration], key: str, palette: dict[str, str]) -> dict[str, str]:
    """A fixed colour per initialization (or source, or method) when each occurs once, so that
    figures read alike; with repeats, the default palette tells the configurations apart."""
    keys = [getattr(c, key) for c in found]
    if len(set(keys)) < len(keys):
        return {}
    return {c.label: palette[k] for c, k in zip(found, keys) if k in palette}


def draw_figures(configs: dict[str, Configuration], out_dir: Path, settings: Settings) -> tuple[list[Path], set]:
    """The paper's figures the sweep supports; returns them and the labels of the configurations drawn."""
    from . import figures

    out, drawn, w = [], set(), settings.smooth
    identical = "identical runs for every Q initialization"
    ran = settings.experiment + ": " if settings.experiment else ""  # the figures name the experiment that ran

    dl = learned(configs, "DL")
    if dl:
        name = "Decentralized learners (DL)"
        note = identical if th.curves_identical([c.train for c in dl]) else None
        out.append(figures.curves([(name, {c.label: c.train for c in dl})], ["t_dp", "pct_t_fs"],
                                  out_dir / "fig2_dl.png", f"{ran}Figure 2: learning evolution of the decentralized learners",
                                  w, _colors(dl, "q_init", Q_COLORS), notes={name: note}, band=settings.band))
        drawn |= {c.label for c in dl}

    panels, colors, notes, shown = [], {}, {}, []
    for family, name in (("CoSh", "Control Sharing (CoSh)"), ("NASh", "Nearby Action Sharing (NASh)")):
        found = learned(configs, family)
        if found:
            shown.append(family)
            panels.append((name, {c.label: c.train for c in found}))
            colors.update(_colors(found, "q_init", Q_COLORS))
            if th.curves_identical([c.train for c in found]):
                notes[name] = identical
            drawn |= {c.label for c in found}
    if panels:
        out.append(figures.curves(panels, ["t_dp", "pct_t_fs"], out_dir / "fig3_transfer.png",
                                  f"{ran}Figure 3: learning evolution of {' and '.join(shown)} (best source)", w, colors,
                                  notes=notes, band=settings.band))

    panels, colors = [], {}
    for family in ("CoSh", "NASh"):
        by_q: dict[str, list[Configuration]] = {}
        for c in learned(configs, family, source=None):
            by_q.setdefault(c.q_init, []).append(c)
        for q, group in by_q.items():
            sources = [c.source for c in group]
            if len(set(sources)) < 2:
                continue
            group.sort(key=lambda c: SOURCE_ORDER.index(c.source) if c.source in SOURCE_ORDER else 9)
            unique = len(set(sources)) == len(sources)
            names = {c.label: f"{c.source} source" if unique else c.label for c in group}
            panels.append((f"{family} {q}", {names[c.label]: c.train for c in group}))
            if unique:
                colors.update({names[c.label]: SOURCE_COLORS[c.source] for c in group if c.source in SOURCE_COLORS})
            drawn |= {c.label for c in group}
    if panels:
        families = " and ".join(dict.fromkeys(p[0].split()[0] for p in panels))
        out.append(figures.curves(panels, ["t_dp", "pct_t_fs"], out_dir / "fig4_sources.png",
                                  f"{ran}Figure 4: {families} transferring from sources of different quality", w, colors,
                                  band=settings.band))

    picks = [c for c in (best_of(configs, f) for f in FAMILY_ORDER) if c is not None]
    if len(picks) >= 2:  # a comparison of methods
        hlines = {"fitness": [(t, f"threshold F = {t:g}") for t in settings.thresholds]}
        out.append(figures.grid({c.label: c.train for c in picks}, ["reward_x", "reward_y", "reward_theta", "fitness"],
                                out_dir / "fig5_best.png",
                                f"{ran}Figure 5: the best setting of each method (mean reward per agent, global fitness)",
                                w, _colors(picks, "family", FAMILY_COLORS), hlines, band=settings.band))
        drawn |= {c.label for c in picks}
    return out, drawn


def draw(configs: dict[str, Configuration], out_dir: Path, settings: Settings) -> dict[str, Path]:
    """The paper's figures, plus one learning curve of everything when some configuration is in none."""
    from .figures import learning_curve

    paths, drawn = draw_figures(configs, out_dir, settings)
    written = {path.stem: path for path in paths}
    rest = [c.train.assign(method=c.label) for c in configs.values() if len(c.train) and c.label not in drawn]
    if rest:
        # Configurations none of the paper's figures shows (other learners, simulators), and only those:
        # a figure of every curve of a 17-job sweep cannot be read.
        title = f"{settings.experiment or out_dir.name}: configurations outside figures 2-5"
        learning_curve(pd.concat(rest), out_dir / "learning_curve.png", title=title, window=settings.smooth,
                       band=settings.band)
        written["learning_curve"] = out_dir / "learning_curve.png"
    return written


# -- the report ----------------------------------------------------------------------------------
def _pct(r: float) -> str:
    return "n/a" if math.isnan(r) else f"{100 * r:.1f} %"


def _cell(r, m: str, digits: int) -> str:
    """mean ± SE [95 % CI] of a run-level measure."""
    se = "" if pd.isna(r[f"{m}_se"]) else f" ± {r[f'{m}_se']:.{digits}f}"
    ci = "" if pd.isna(r[f"{m}_lo"]) else f" [{r[f'{m}_lo']:.{digits}f}, {r[f'{m}_hi']:.{digits}f}]"
    return f"{r[m]:.{digits}f}{se}{ci}"


STATISTICS_NOTE = (
    "Every mean over runs rests on run-level values (each run's mean over its final window) and is given as "
    "mean ± SE [95 % CI]: the percentile bootstrap over runs, {resamples} resamples, seed {seed}. With 5 runs "
    "such an interval is narrow (it covers the true mean about 88 % of the time for normal data).")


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


def summary_markdown(configs, table, training, claim_list, settings: Settings, direction: str,
                     sweep_name: str) -> str:
    lines = [f"# Summary of {sweep_name}", ""]
    trained = [c for c in configs.values() if len(c.train)]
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
            lines.append(f"| {r['method']} | {r['runs']} | {_cell(r, 't_dp', 2)} | {_cell(r, 'pct_t_fs', 2)} | "
                         f"{_cell(r, 'reward_sum', 3)} | {_cell(r, 'fitness', 3)} |")
        lines.append("")
        sign = "<=" if direction in ("down", None) else ">="
        first, last = training["f_first"].mean(), training["f_last"].mean()
        if direction is None:
            moves = ("cannot be seen to fall or rise in this sweep (fewer episodes than the smoothing window); "
                     "it is taken to fall as learning proceeds (MODEL.md, Measures)")
        else:
            moves = (f"{'falls' if direction == 'down' else 'rises'} as learning proceeds in this sweep (smoothed F "
                     f"averaged over methods: {first:.3f} at the first full {settings.smooth}-episode window, "
                     f"{last:.3f} at the last episode)")
        lines += ["## Time to threshold", "",
                  f"F = 1/2 [(1 - t_DP/t_DP,max) + %t_FS/100] (eq. 1) {moves}, so a method reaches a threshold at "
                  f"the first episode where its smoothed F (mean over runs, {settings.smooth}-episode trailing "
                  f"moving average) is {sign} the threshold. The asymptote starts where the smoothed F stays within "
                  "10 % of its range around its last value.", "",
                  "| Method | F first | F last | lowest F | "
                  + " | ".join(f"F {sign} {t:g}" for t in settings.thresholds)
                  + " | asymptote |",
                  "|---|---|---|---|" + "---|" * len(settings.thresholds) + "---|"]
        for _, r in training.iterrows():
            reach = " | ".join(_fmt(None if pd.isna(r[f"reach_{t:g}"]) else int(r[f"reach_{t:g}"]))
                               for t in settings.thresholds)
            lines.append(f"| {r['method']} | {r['f_first']:.3f} | {r['f_last']:.3f} | {r['f_lowest']:.3f} | {reach} | "
                         f"{_fmt(None if pd.isna(r['asymptote']) else int(r['asymptote']))} |")
        lines += ["", f"Per run: each run's own first episode with smoothed F {sign} the threshold (same window). "
                  "A run that never reaches it within its episodes is counted as \"never\" (+inf): the median "
                  "over runs and its percentile-bootstrap CI order it after every finite time, and are \"never\" "
                  "when half the runs (or the resampled half) never reach it.", "",
                  "| Method | N runs | " + " | ".join(f"F {sign} {t:g}: runs reaching, median [95 % CI]"
                                                     for t in settings.thresholds) + " |",
                  "|---|---|" + "---|" * len(settings.thresholds)]
        for _, r in training.iterrows():
            cells = []
            for t in settings.thresholds:
                med, lo, hi = (r[f"reach_{k}_{t:g}"] for k in ("median", "lo", "hi"))
                cells.append(f"{r[f'reach_runs_{t:g}']}/{r['runs']}, {_num(med, 0)} [{_num(lo, 0)}, {_num(hi, 0)}]")
            lines.append(f"| {r['method']} | {r['runs']} | " + " | ".join(cells) + " |")
        lines.append("")
        picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
        if picks["NASh"] and (picks["DL"] or picks["CoSh"]):
            tr = training.set_index("method")
            lines += ["Ratios of the mean curves' time to threshold (paper: NASh/DL 26.6 %, NASh/CoSh 39.5 %, at "
                      "F = 0.12; the claims below use the per-run times):", ""]
            for t in settings.thresholds:
                e = {f: (None if c is None or pd.isna(tr.loc[c.label, f"reach_{t:g}"])
                         else int(tr.loc[c.label, f"reach_{t:g}"])) for f, c in picks.items()}
                lines.append(f"- F {sign} {t:g}: NASh/DL {_pct(th.ratio(e['NASh'], e['DL']))}, "
                             f"NASh/CoSh {_pct(th.ratio(e['NASh'], e['CoSh']))} "
                             f"({', '.join(f'{c.label} {_fmt(e[f])}' for f, c in picks.items() if c)})")
            lines.append("")
    lines += invariance_markdown(configs)
    if len(table):
        lines += ["## Table 2", "", "See `table2.md`: each row as the paper's was made (`table2_per_row.csv`; the "
                  "claims below use it) and every row by the test protocol (test episodes "
                  f"{settings.window[0]}..{settings.window[1]}, `table2.csv`).", ""]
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
                  f"within 1500 ± {ASYMPTOTE_SLACK} episodes), else the data do not decide it. *Undecided with N*: "
                  "neither; the runs that would decide it are n per group = 2 (z_0.95 + z_0.8)^2 / d^2 (one-sided "
                  "alpha 0.05, 80 % power, normal approximation) for the larger of the observed Cohen's d and the "
                  "paper's (from Table 2's means and SDs, where the claim is about Table 2); for a value, the n at "
                  "which the CI, shrinking as 1/sqrt(n), would exclude the paper's value or fit in the tolerance.", "",
                  "Units. Claims about the method use every run (each run's final-window mean; N = runs). Claims "
                  "the paper makes from Table 2 (NASh's shorter t_DP, D-RL against RL-FLC, the sources) use the "
                  "episodes of each Table 2 row (the best run's test episodes in the window, or for a `learning` "
                  "row its final training window), as the paper's SDs do: they speak about the one tested policy "
                  "of each method, not about the method; \"NASh learns faster dribbling\" is the same ordering "
                  "on all runs. Claims that fail by construction (the Q initializations in the original profile) "
                  "are not tested.", ""]
        lines += claims_markdown(claim_list)
    return "\n".join(lines)


def report(episodes: pd.DataFrame, out_dir: Path, settings: Settings | None = None,
           figures: bool = True) -> dict[str, Path]:
    """Write every figure (unless ``figures`` is false) and table the sweep's data supports into
    ``out_dir``; returns them by name."""
    from .results import atomic_write_text
    from .sim2sim import sim2sim_figure, sim2sim_markdown, sim2sim_table

    out_dir = Path(out_dir)
    settings = settings or Settings.for_sweep(out_dir)
    ran = sorted(set(episodes["experiment"].astype(str))) if "experiment" in episodes else []
    if not settings.experiment and len(ran) == 1:
        settings = dataclasses.replace(settings, experiment=ran[0])
    if settings.experiment == "default":  # no experiment: a sweep of the user's own
        settings = dataclasses.replace(settings, experiment="")
    configs = configurations(episodes)
    written: dict[str, Path] = draw(configs, out_dir, settings) if figures else {}

    uniform = table2(configs, settings.window)
    table = table2(configs, settings.window, per_row=True)  # the paper's table, each row as it was made
    if len(table):
        atomic_write_text(out_dir / "table2.csv", uniform.to_csv(index=False, float_format="%.4f"))
        atomic_write_text(out_dir / "table2_per_row.csv", table.to_csv(index=False, float_format="%.4f"))
        atomic_write_text(out_dir / "table2.md", table2_markdown(table, reference.table2(), settings.window, uniform))
        written.update(table2=out_dir / "table2.csv", table2_per_row=out_dir / "table2_per_row.csv",
                       table2_md=out_dir / "table2.md")
    elif any(len(c.test) for c in configs.values()):
        log.warning("report: no test episodes inside evaluate.window=%s; Table 2 not written", list(settings.window))

    cross = sim2sim_table(episodes, settings.window)
    if len(cross):
        atomic_write_text(out_dir / "sim2sim.csv", cross.to_csv(index=False, float_format="%.4f"))
        atomic_write_text(out_dir / "sim2sim.md", sim2sim_markdown(cross, settings.window))
        written.update(sim2sim=out_dir / "sim2sim.csv")
        if figures:
            sim2sim_figure(cross, out_dir / "sim2sim.png")

    measured = fitness_direction(configs, settings.smooth)
    direction = measured or "down"  # too few episodes to tell: MODEL.md's "F decreases as learning proceeds"
    training = training_table(configs, settings.smooth, settings.thresholds, direction)
    claim_list = claims(configs, table, training, settings, direction)
    text = summary_markdown(configs, table, training, claim_list, settings, measured, out_dir.name)
    if claim_list:
        atomic_write_text(out_dir / "claims.csv", claims_frame(claim_list).to_csv(index=False))
        written["claims"] = out_dir / "claims.csv"
    atomic_write_text(out_dir / "summary.md", text)
    written["summary"] = out_dir / "summary.md"
    return written
