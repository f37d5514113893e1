"""A job's episodes table (``episodes.parquet``): built from its runs' raw statistics, declared by
:mod:`dribble.columns`, and what the job's log, record and trackers read from it."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from . import columns
from .measures import episode_measures, final_window, learning_summary
from .objective import objective
from .replicates import job_runs
from .results import save_table

log = logging.getLogger("dribble")

LEARNING_COLUMNS = ["run", "episode", "t_dp", "pct_t_fs", "termination"]  # what learning_summary reads
CURVE_COLUMNS = ["method", "run", "phase", "episode", "t_dp", "pct_t_fs"]  # what the job's learning curve reads


def identity_columns(cfg: DictConfig, method: str, trained_on: str) -> dict[str, Any]:
    """The job's identity columns (``columns.IDENTITY_COLUMNS``): the same on every row of the job."""
    return {"method": method, "experiment": cfg.experiment_name, "profile": cfg.profile_name,
            "simulator": cfg.simulator.name, "learner": cfg.learner.name, "q_init": cfg.q_init.name,
            "transfer": cfg.transfer.name, "source": cfg.source.name, "seed": int(cfg.seed),
            "table2_row": cfg.evaluate.table2_row, "trained_on": trained_on}


class JobTable:
    """The rows of a job's runs, kept as raw statistics until the table is built once, at the end."""

    def __init__(self, identity: dict[str, Any], t_dp_max: float):
        self.identity, self.t_dp_max = identity, t_dp_max
        self.parts: list[tuple] = []

    def add(self, stats: np.ndarray, run: int, phase: str, sim) -> None:
        """One run's statistics of one phase, on the simulator that ran them (its name and NOISE)."""
        self.parts.append((stats, run, phase, sim))

    def rows(self, parts: list[tuple] | None = None) -> pd.DataFrame:
        """The rows of ``parts`` (all of them by default) as one frame: measures after the identity
        and run columns, text columns as categories (a byte a row), in the schema's order."""
        parts = self.parts if parts is None else parts
        if not parts:
            return pd.DataFrame()
        shared, measures = [], []
        for stats, run, phase, sim in parts:
            measures.append(episode_measures(stats, sim.dt, sim.report_speedup, self.t_dp_max))
            shared.append({**self.identity, "simulator": sim.plugin_name, "run": run, "phase": phase,
                           "noise": sim.noise})
        lengths = [len(m) for m in measures]
        df = pd.concat(measures, ignore_index=True) if len(measures) > 1 else measures[0]
        del measures
        for k in reversed(list(shared[0])):
            df.insert(0, k, _column([c[k] for c in shared], lengths))
        columns.check(df.columns, "episodes", complete=True)
        return df

    def save(self, path: Path, df: pd.DataFrame, cfg: DictConfig, key: str, job: int | None) -> None:
        save_table(path, df, {"config": OmegaConf.to_container(cfg, resolve=True), "key": key, "job": job},
                   text=text_columns(df))


def _column(values: list, lengths: list[int]):
    """One shared column over runs of ``lengths`` rows: a category for text, a scalar when it is one
    value, else each run's value repeated (as a scalar column of each run's frame, concatenated)."""
    if all(isinstance(v, str) for v in values):  # a byte a row, not a string (written as text: text_columns)
        categories = list(dict.fromkeys(values))
        codes = np.repeat(np.array([categories.index(v) for v in values], dtype=np.int32), lengths)
        return pd.Categorical.from_codes(codes, categories)
    if all(v == values[0] and type(v) is type(values[0]) for v in values):
        return values[0]
    return pd.concat([pd.Series(v, index=range(n)) for v, n in zip(values, lengths)], ignore_index=True)


def text_columns(df: pd.DataFrame) -> tuple[str, ...]:
    """The shared columns a job's table holds as categories, which its file has as text."""
    return tuple(c for c in df.columns if c in columns.TEXT and isinstance(df[c].dtype, pd.CategoricalDtype))


def test_result(episodes: pd.DataFrame, run: int, window) -> dict | None:
    """The test protocol's result of ``run`` (the best one, or a given policy's run 0): t_DP and %t_FS,
    mean and SD (ddof = 1) over test episodes window[0]..window[1], as a row of Table 2."""
    lo, hi = (int(w) for w in window)
    rows = episodes[(episodes["phase"] == "test") & (episodes["run"] == run) & episodes["episode"].between(lo, hi)]
    if rows.empty:
        return None
    sd = (lambda c: float(rows[c].std(ddof=1)) if len(rows) > 1 else 0.0)
    return {"run": int(run), "window": [lo, hi], "episodes": int(len(rows)),
            "t_dp": float(rows["t_dp"].mean()), "t_dp_sd": sd("t_dp"),
            "pct_t_fs": float(rows["pct_t_fs"].mean()), "pct_t_fs_sd": sd("pct_t_fs")}


def describe_test(t: dict) -> str:
    """"test of run 3: t_DP 47.21 ± 2.05 s, %t_FS 1.20 ± 3.01 (mean ± SD over test episodes 70..100, 31 episodes)"."""
    return (f"test of run {t['run']}: t_DP {t['t_dp']:.2f} ± {t['t_dp_sd']:.2f} s, %t_FS {t['pct_t_fs']:.2f} ± "
            f"{t['pct_t_fs_sd']:.2f} (mean ± SD over test episodes {t['window'][0]}..{t['window'][1]}, "
            f"{t['episodes']} episodes)")


def final_values(episodes: pd.DataFrame, episodes_per_run: int) -> dict[str, float]:
    """Final-window means of the training measures (a tracker's summary of the job)."""
    measures = ["t_dp", "pct_t_fs", "fitness"]
    if not len(episodes):
        return {}
    late = (episodes["phase"] == "train") & (episodes["episode"] >= final_window(int(episodes_per_run))[0])
    if not late.any():
        return {}
    rows = episodes.loc[late, measures]  # the rows' measures alone
    return {m: float(rows[m].mean()) for m in measures}


def summarize(episodes: pd.DataFrame, cfg: DictConfig, plugins, method: str, scores: dict, best: int) -> dict[str, Any]:
    """The job record's account of its table, logged: learning, the test result, the objective, rows and steps."""
    ev, lc = cfg.evaluate, plugins.learner.cfg
    learning = None
    if scores:  # from the training rows' few columns it reads
        learning = learning_summary(episodes.loc[episodes["phase"] == "train", LEARNING_COLUMNS], lc.episodes)
        log.info("%s learning over %d runs: %s", method, len(job_runs(cfg)), describe_learning(learning))
    test_row = test_result(episodes, best, ev.window) if ev.enabled else None
    if test_row is not None:
        log.info("%s %s", method, describe_test(test_row))
    return {"learning": learning, "rows": len(episodes), "steps": int(episodes["steps"].sum()) if len(episodes) else 0,
            "objective": objective(cfg, plugins, episodes, best), "test": test_row}


def draw_learning_curve(curve: pd.DataFrame | None, folder: Path, cfg: DictConfig, title: str) -> list[str]:
    """The job's learning curve (``learning_curve.png``), when it has training rows; the files drawn."""
    if curve is None:
        return []
    from .figures import Look, learning_curve

    r = cfg.report
    learning_curve(curve, folder / "learning_curve.png", title=title,
                   look=Look(smoother=r.smoother, span=r.span, window=cfg.fitness.smooth, band=r.band))
    return ["learning_curve.png"] if (folder / "learning_curve.png").exists() else []


def describe_learning(learning: dict) -> str:
    """One line: early against late episodes (t_DP, %t_FS, share of episodes reaching the goal)."""
    return "; ".join(
        f"episodes {w['first']}-{w['last']}: t_DP {w['t_dp']:.1f} s, %t_FS {w['pct_t_fs']:.1f}, "
        f"goal {100 * w['goal']:.0f} % (runs {100 * w['goal_runs_min']:.0f}-{100 * w['goal_runs_max']:.0f} %)"
        for w in learning.values())
