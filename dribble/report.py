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

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from . import reference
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
IDENTICAL_RUNS = "the three initializations give identical runs (see Q initialization)"


@dataclass
class Settings:
    """What the report reads from the sweep's config (``fitness`` and ``evaluate.window``)."""

    smooth: int = 50
    thresholds: tuple[float, ...] = (0.12, 0.20)
    window: tuple[int, int] = (70, 100)

    @classmethod
    def from_config(cls, cfg) -> "Settings":
        d = cls()
        fit, ev = cfg.get("fitness") or {}, cfg.get("evaluate") or {}
        return cls(smooth=int(fit.get("smooth", d.smooth)),
                   thresholds=tuple(float(t) for t in fit.get("thresholds", d.thresholds)),
                   window=tuple(int(w) for w in ev.get("window", d.window)))

    @classmethod
    def for_sweep(cls, sweep_dir: Path) -> "Settings":
        """The settings of the sweep's ``multirun.yaml`` (Hydra writes it), else the defaults."""
        path = Path(sweep_dir) / "multirun.yaml"
        if not path.exists():
            return cls()
        from omegaconf import OmegaConf

        return cls.from_config(OmegaConf.load(path))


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
        differing = [c for c in DISTINGUISHING if c in jobs and jobs.loc[same, c].nunique() > 1]
        for i in same:
            extra = ", ".join(f"{c}={jobs.at[i, c]}" if c in ("noise", "seed") else str(jobs.at[i, c])
                              for c in differing)
            labels[i] = f"{method} ({extra})"
        if len({labels[i] for i in same}) < len(same):
            for i in same:
                labels[i] = f"{method} (job {jobs.at[i, 'job']})"
    out: dict[str, Configuration] = {}
    for i, row in jobs.iterrows():
        rows = df[df["job"] == row["job"]]
        out[labels[i]] = Configuration(labels[i], str(row["learner"]), str(row["transfer"]), str(row["q_init"]),
                                       str(row["source"]), str(row["profile"]), rows[rows["phase"] == "train"],
                                       rows[rows["phase"] == "test"], str(row.get("table2_row", "test")))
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
def training_table(configs: dict[str, Configuration], smooth: int, thresholds: tuple[float, ...],
                   direction: str) -> pd.DataFrame:
    """Per trained configuration: final-window values, the smoothed F's range, the episode it
    reaches each threshold and where its asymptote begins."""
    rows = []
    for c in configs.values():
        if c.train.empty:
            continue
        f = th.mean_curve(c.train, "fitness", smooth)
        row = {"method": c.label, "runs": c.runs, "episodes": c.episodes,
               "t_dp": th.final_value(c.train, "t_dp"), "pct_t_fs": th.final_value(c.train, "pct_t_fs"),
               "reward_sum": th.reward_score(c.train), "fitness": th.final_value(c.train, "fitness"),
               "f_first": float(f.iloc[0]), "f_last": float(f.iloc[-1]), "f_lowest": float(f.min())}
        for t in thresholds:
            row[f"reach_{t:g}"] = th.time_to_threshold(f, t, direction)
        row["asymptote"] = th.settle_episode(f)
        rows.append(row)
    return pd.DataFrame(rows)


def fitness_direction(configs: dict[str, Configuration], smooth: int) -> str | None:
    """How the smoothed F moves as learning proceeds in this sweep ("down", "up"; None: too few episodes)."""
    curves = [th.mean_curve(c.train, "fitness", smooth) for c in configs.values() if len(c.train)]
    return th.crossing_direction(curves)


# -- claims of section 6 -------------------------------------------------------------------------
@dataclass
class Claim:
    text: str
    status: str  # reproduced | not reproduced | not checked
    ours: str


def _fmt(v) -> str:
    return "never" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:g}"


def claims(configs: dict[str, Configuration], table: pd.DataFrame, training: pd.DataFrame, settings: Settings,
           direction: str) -> list[Claim]:
    out: list[Claim] = []
    t2 = table.set_index("method") if len(table) else pd.DataFrame()
    tr = training.set_index("method") if len(training) else pd.DataFrame()

    def tested(label: str) -> bool:
        return label in t2.index

    paper = reference.CLAIMS
    # DL: asymptote after about 1500 episodes.
    dl = best_of(configs, "DL")
    if dl is not None and dl.episodes >= paper["dl_asymptote"]:
        at = tr.loc[dl.label, "asymptote"]
        ok = at is not None and not pd.isna(at) and abs(at - paper["dl_asymptote"]) <= ASYMPTOTE_SLACK
        out.append(Claim("DL reaches its asymptote after about 1500 episodes", _ok(ok),
                         f"{dl.label}: smoothed F settles (within 10 % of its range) from episode {_fmt(at)}"))
    else:
        out.append(Claim("DL reaches its asymptote after about 1500 episodes", "not checked",
                         "needs DL runs of at least 1500 episodes"))

    # Initializations: DL zeros best; pessimistic -> control, optimistic -> speed; CoSh pess., NASh opt.
    for family, text in (("DL", "DL: zeros is the best of the three initializations"),
                         ("CoSh", "CoSh: pessimistic is the best initialization"),
                         ("NASh", "NASh: optimistic is the best initialization")):
        out.append(_best_init_claim(learned(configs, family), family, text))
    out.append(_init_tradeoff_claim(learned(configs, "DL"), tr))

    # Time to threshold and its ratios (Figure 5).
    picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
    if all(picks.values()):
        for t in settings.thresholds:
            key = f"reach_{t:g}"
            e = {f: tr.loc[c.label, key] for f, c in picks.items()}
            e = {f: (None if v is None or pd.isna(v) else int(v)) for f, v in e.items()}
            r_dl, r_cosh = th.ratio(e["NASh"], e["DL"]), th.ratio(e["NASh"], e["CoSh"])
            ok = (e["NASh"] is not None and _within_factor(r_dl, paper["nash_over_dl"])
                  and _within_factor(r_cosh, paper["nash_over_cosh"]))
            lowest = ", ".join(f"{f} {tr.loc[c.label, 'f_lowest']:.3f}" for f, c in picks.items())
            ours = (f"F {'<=' if direction == 'down' else '>='} {t:g} at episode NASh {_fmt(e['NASh'])}, "
                    f"DL {_fmt(e['DL'])}, CoSh {_fmt(e['CoSh'])}; NASh/DL {_pct(r_dl)}, NASh/CoSh {_pct(r_cosh)} "
                    f"(lowest smoothed F: {lowest})")
            out.append(Claim(f"Threshold F = {t:g}: NASh needs 26.6 % of DL's and 39.5 % of CoSh's episodes to reach "
                             "it (paper: 331 episodes at F = 0.12)", _ok(ok), ours))
    else:
        out.append(Claim("NASh reaches the fitness threshold in 331 episodes, 26.6 % of DL's and 39.5 % of CoSh's",
                         "not checked", "needs trained DL, CoSh and NASh runs"))

    # Table 2: NASh's t_DP against DL's and CoSh's.
    labels = {f: (c.label if c is not None else None) for f, c in picks.items()}
    if all(labels.values()) and all(tested(v) for v in labels.values()):
        n, d, c = (t2.loc[labels[f], "t_dp_s"] for f in ("NASh", "DL", "CoSh"))
        s_dl, s_cosh = 100 * (1 - n / d), 100 * (1 - n / c)
        ok = (abs(s_dl - paper["nash_shorter_than_dl"]) <= SPEEDUP_POINTS
              and abs(s_cosh - paper["nash_shorter_than_cosh"]) <= SPEEDUP_POINTS)
        out.append(Claim("NASh's t_DP is about 18 % shorter than DL's and 15.9 % shorter than CoSh's", _ok(ok),
                         f"{s_dl:.1f} % shorter than DL's, {s_cosh:.1f} % shorter than CoSh's"))
    else:
        out.append(Claim("NASh's t_DP is about 18 % shorter than DL's and 15.9 % shorter than CoSh's", "not checked",
                         "needs Table 2 rows of DL, CoSh and NASh"))

    # D-RL against RL-FLC.
    text = "D-RL is 9 % faster and commits 10.5 points fewer faults than RL-FLC"
    if labels["DL"] and tested(labels["DL"]) and tested("RL-FLC"):
        d, f = t2.loc[labels["DL"]], t2.loc["RL-FLC"]
        faster, fewer = 100 * (1 - d["t_dp_s"] / f["t_dp_s"]), f["pct_t_fs"] - d["pct_t_fs"]
        out.append(Claim(text, _ok(faster > 0 and fewer > 0),
                         f"{labels['DL']} {d['t_dp_s']:.2f} s, {d['pct_t_fs']:.2f} %; RL-FLC {f['t_dp_s']:.2f} s, "
                         f"{f['pct_t_fs']:.2f} %: {labels['DL']} is {abs(faster):.1f} % "
                         f"{'faster' if faster > 0 else 'slower'} and commits {abs(fewer):.1f} points "
                         f"{'fewer' if fewer > 0 else 'more'} faults"))
    else:
        out.append(Claim(text, "not checked", "needs Table 2 rows of DL zeros and RL-FLC"))

    # Sources.
    src = {s: f"{s.capitalize()} source" for s in SOURCE_ORDER}
    if all(tested(v) for v in src.values()):
        rows = t2.loc[list(src.values())]
        fast, slow = rows.loc[src["fast"]], rows.loc[src["slow"]]
        ok = (fast["t_dp_s"] == rows["t_dp_s"].min() and fast["pct_t_fs"] == rows["pct_t_fs"].max()
              and slow["t_dp_s"] == rows["t_dp_s"].max() and slow["pct_t_fs"] == rows["pct_t_fs"].min())
        ours = "; ".join(f"{m}: {r['t_dp_s']:.1f} s, {r['pct_t_fs']:.1f} %" for m, r in rows.iterrows())
        out.append(Claim("Sources: the fast source is the quickest and loses the ball most; the slow source "
                         "loses it least but is the slowest", _ok(ok), ours))
    else:
        out.append(Claim("Sources: fast is the quickest and loses the ball most, slow is the slowest and loses it "
                         "least", "not checked", "needs Table 2 rows of the three sources"))
    out += _source_quality_claims(configs)
    out += _reward_claims(configs, settings.smooth)
    return out


def _ok(flag: bool) -> str:
    return "reproduced" if flag else "not reproduced"


def _pct(r: float) -> str:
    return "n/a" if math.isnan(r) else f"{100 * r:.1f} %"


def _within_factor(value: float, target: float) -> bool:
    return not math.isnan(value) and target / RATIO_FACTOR <= value <= target * RATIO_FACTOR


def _best_init_claim(found: list[Configuration], family: str, text: str) -> Claim:
    inits = {c.q_init for c in found}
    if not set(Q_ORDER) <= inits:
        return Claim(text, "not checked", f"needs {family} runs with the three initializations")
    found = [c for c in found if c.q_init in Q_ORDER]
    if th.curves_identical([c.train for c in found]):
        return Claim(text, "not reproduced", IDENTICAL_RUNS)
    scores = {c.q_init: th.reward_score(c.train) for c in found}
    best = max(scores, key=scores.get)
    ours = ", ".join(f"{q} {scores[q]:.3f}" for q in Q_ORDER)
    return Claim(text, _ok(best == PAPER_BEST[family]), f"final-window reward sum: {ours} (best: {best})")


def _init_tradeoff_claim(found: list[Configuration], tr: pd.DataFrame) -> Claim:
    text = "DL: pessimistic favours ball control (lower %t_FS), optimistic favours speed (lower t_DP)"
    by_q = {c.q_init: c for c in found}
    if not set(Q_ORDER) <= set(by_q):
        return Claim(text, "not checked", "needs DL runs with the three initializations")
    if th.curves_identical([by_q[q].train for q in Q_ORDER]):
        return Claim(text, "not reproduced", IDENTICAL_RUNS)
    v = {q: tr.loc[by_q[q].label] for q in Q_ORDER}
    pess, opt = v["pessimistic"], v["optimistic"]
    ok = pess["pct_t_fs"] < opt["pct_t_fs"] and opt["t_dp"] < pess["t_dp"]
    ours = "; ".join(f"{q}: {v[q]['t_dp']:.1f} s, {v[q]['pct_t_fs']:.1f} %" for q in Q_ORDER)
    return Claim(text, _ok(ok), f"final-window training values: {ours}")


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


def _source_quality_claims(configs: dict[str, Configuration]) -> list[Claim]:
    """Experiment iv, one claim per transfer: with some source other than the best one, the
    per-run final t_DP or %t_FS differs from the best source's by more than twice the standard
    error of the difference (so it is not run-to-run noise)."""
    out = []
    for family in ("CoSh", "NASh"):
        text = f"{family}: the knowledge transfer result depends on the source's quality (experiment iv)"
        by_source: dict[str, Configuration] = {}
        for c in learned(configs, family, source=None):
            if c.q_init == PAPER_BEST[family]:
                by_source.setdefault(c.source, c)
        if "best" not in by_source or len(by_source) < 2 or by_source["best"].runs < 2:
            out.append(Claim(text, "not checked", f"needs {family} {PAPER_BEST[family]} runs with the best and "
                                                  "another source"))
            continue
        parts, differs = [], False
        ref = by_source["best"].train
        for s in sorted(by_source, key=lambda s: SOURCE_ORDER.index(s) if s in SOURCE_ORDER else 9):
            c = by_source[s]
            vals = [f"{s} {th.final_value(c.train, 't_dp'):.1f} s, {th.final_value(c.train, 'pct_t_fs'):.1f} %"]
            if s != "best":
                for col in ("t_dp", "pct_t_fs"):
                    z = th.difference_in_se(c.train, ref, col)
                    differs |= abs(z) > 2
                    vals.append(f"{col} {z:+.1f} SE")
            parts.append(" ".join(vals[:1]) + (f" ({', '.join(vals[1:])} from best)" if len(vals) > 1 else ""))
        out.append(Claim(text, _ok(differs), "final-window training values: " + "; ".join(parts)))
    return out


def _reward_claims(configs: dict[str, Configuration], smooth: int) -> list[Claim]:
    """Figure 5's mean-reward remarks (section 6)."""
    picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
    if not all(picks.values()):
        return [Claim("Mean rewards of Figure 5 (NASh highest for Agent_x, DL highest for Agent_y and Agent_θ)",
                      "not checked", "needs trained DL, CoSh and NASh runs")]
    final = {f: {col: th.final_value(c.train, col) for col in ("reward_x", "reward_y", "reward_theta")}
             for f, c in picks.items()}

    def ranking(col: str) -> str:
        return ", ".join(f"{f} {final[f][col]:.2f}" for f in FAMILY_ORDER)

    out = []
    x = {f: final[f]["reward_x"] for f in FAMILY_ORDER}
    out.append(Claim("NASh has the highest final mean reward of Agent_x and DL the lowest",
                     _ok(max(x, key=x.get) == "NASh" and min(x, key=x.get) == "DL"), ranking("reward_x")))
    for col, agent in (("reward_y", "Agent_y"), ("reward_theta", "Agent_θ")):
        v = {f: final[f][col] for f in FAMILY_ORDER}
        out.append(Claim(f"DL has the highest final mean reward of {agent} and NASh the lowest",
                         _ok(max(v, key=v.get) == "DL" and min(v, key=v.get) == "NASh"), ranking(col)))
    early, late = [], []
    for f in ("CoSh", "NASh"):
        for col in ("reward_y", "reward_theta"):
            curve = th.mean_curve(picks[f].train, col, 1)
            first = float(curve.iloc[: max(1, smooth // 10)].mean())
            early.append(f"{f} {col} {first:.2f} -> {final[f][col]:.2f}")
            late.append(final[f][col] < first)
    out.append(Claim("With transfer, the early mean rewards of Agent_y and Agent_θ are the highest and end lower "
                     "than they started", _ok(all(late)), "first episodes -> final window: " + "; ".join(early)))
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

    dl = learned(configs, "DL")
    if dl:
        name = "Decentralized learners (DL)"
        note = identical if th.curves_identical([c.train for c in dl]) else None
        out.append(figures.curves([(name, {c.label: c.train for c in dl})], ["t_dp", "pct_t_fs"],
                                  out_dir / "fig2_dl.png", "Figure 2: learning evolution of the decentralized learners",
                                  w, _colors(dl, "q_init", Q_COLORS), notes={name: note}))
        drawn |= {c.label for c in dl}

    panels, colors, notes = [], {}, {}
    for family, name in (("CoSh", "Control Sharing (CoSh)"), ("NASh", "Nearby Action Sharing (NASh)")):
        found = learned(configs, family)
        if found:
            panels.append((name, {c.label: c.train for c in found}))
            colors.update(_colors(found, "q_init", Q_COLORS))
            if th.curves_identical([c.train for c in found]):
                notes[name] = identical
            drawn |= {c.label for c in found}
    if panels:
        out.append(figures.curves(panels, ["t_dp", "pct_t_fs"], out_dir / "fig3_transfer.png",
                                  "Figure 3: learning evolution of CoSh and NASh (best source)", w, colors,
                                  notes=notes))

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
        out.append(figures.curves(panels, ["t_dp", "pct_t_fs"], out_dir / "fig4_sources.png",
                                  "Figure 4: CoSh and NASh transferring from sources of different quality", w, colors))

    picks = [c for c in (best_of(configs, f) for f in FAMILY_ORDER) if c is not None]
    if len(picks) >= 2:  # a comparison of methods
        hlines = {"fitness": [(t, f"threshold F = {t:g}") for t in settings.thresholds]}
        out.append(figures.grid({c.label: c.train for c in picks}, ["reward_x", "reward_y", "reward_theta", "fitness"],
                                out_dir / "fig5_best.png",
                                "Figure 5: the best setting of each method (mean reward per agent, global fitness)",
                                w, _colors(picks, "family", FAMILY_COLORS), hlines))
        drawn |= {c.label for c in picks}
    return out, drawn


def draw(configs: dict[str, Configuration], out_dir: Path, settings: Settings) -> dict[str, Path]:
    """The paper's figures, plus one learning curve of everything when some configuration is in none."""
    from .figures import learning_curve

    paths, drawn = draw_figures(configs, out_dir, settings)
    written = {path.stem: path for path in paths}
    trained = [c.train.assign(method=c.label) for c in configs.values() if len(c.train)]
    if any(c.label not in drawn for c in configs.values() if len(c.train)):
        # Configurations none of the paper's figures shows (other learners, simulators): every curve in one.
        learning_curve(pd.concat(trained), out_dir / "learning_curve.png", title=out_dir.name, window=settings.smooth)
        written["learning_curve"] = out_dir / "learning_curve.png"
    return written


# -- the report ----------------------------------------------------------------------------------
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
        lines += ["## Training (mean over runs of each run's mean over its final window, episodes ceil(0.7 K)..K)", "",
                  "| Method | t_DP (s) | %t_FS | reward sum | F |", "|---|---|---|---|---|"]
        for _, r in training.iterrows():
            lines.append(f"| {r['method']} | {r['t_dp']:.2f} | {r['pct_t_fs']:.2f} | {r['reward_sum']:.3f} | "
                         f"{r['fitness']:.3f} |")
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
        lines.append("")
        picks = {f: best_of(configs, f) for f in FAMILY_ORDER}
        if picks["NASh"] and (picks["DL"] or picks["CoSh"]):
            tr = training.set_index("method")
            lines += ["Ratios of the time to threshold (paper: NASh/DL 26.6 %, NASh/CoSh 39.5 %, at F = 0.12):", ""]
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
                  f"Declared tolerances: ratios within a factor {RATIO_FACTOR:g} of the paper's; the DL asymptote "
                  f"within 1500 ± {ASYMPTOTE_SLACK} episodes; t_DP reductions within {SPEEDUP_POINTS:g} points of "
                  "the paper's; a source changes a transfer's result when the final t_DP or %t_FS moves by more "
                  "than 2 standard errors; orderings must hold exactly.", ""]
        for c in claim_list:
            lines.append(f"- **{c.status}**: {c.text}. Ours: {c.ours}.")
        lines.append("")
    return "\n".join(lines)


def report(episodes: pd.DataFrame, out_dir: Path, settings: Settings | None = None,
           figures: bool = True) -> dict[str, Path]:
    """Write every figure (unless ``figures`` is false) and table the sweep's data supports into
    ``out_dir``; returns them by name."""
    from .results import atomic_write_text
    from .sim2sim import sim2sim_figure, sim2sim_markdown, sim2sim_table

    out_dir = Path(out_dir)
    settings = settings or Settings.for_sweep(out_dir)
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
    atomic_write_text(out_dir / "summary.md", text)
    written["summary"] = out_dir / "summary.md"
    return written
