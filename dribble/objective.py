"""What a job returns to a sweeper (``objective.name``, e.g. Optuna's): checked before any episode,
computed from the job's table."""
from __future__ import annotations

import math

import pandas as pd
from omegaconf import DictConfig

from .config import ConfigError
from .measures import final_window

OBJECTIVES = ("table2_row", "fitness")  # objective.name: what a job returns to a sweeper


def returned(cfg: DictConfig, record: dict):
    """What the sweeper gets of a job: its record, or with ``objective.name`` set its score (Optuna's
    sweeper minimizes a float; a failed job scores +inf)."""
    if (cfg.get("objective") or {}).get("name") is None:
        return record
    value = record.get("objective")
    return math.inf if value is None else float(value)


def check_objective(cfg: DictConfig, plugins) -> None:
    """``objective``: what a job returns to a sweeper (Optuna), checked before any episode."""
    obj = cfg.get("objective") or {}
    name = obj.get("name")
    if name is None:
        return
    if name not in OBJECTIVES:
        raise ConfigError("objective.name", name, f"null or one of {', '.join(OBJECTIVES)}")
    if name == "table2_row":
        from . import reference

        rows = list(reference.table2()["method"])
        if obj.get("row") not in rows:
            raise ConfigError("objective.row", obj.get("row"), f"a row of Table 2 (one of {', '.join(rows)})")
        if not cfg.evaluate.enabled:
            raise ConfigError("evaluate.enabled", False, "true: objective=table2_row scores the test protocol")
    elif not plugins.learner.trains():
        raise ConfigError("objective.name", name, "table2_row for a learner that does not train")


def objective(cfg: DictConfig, plugins, episodes: pd.DataFrame, best: int = 0) -> float | None:
    """The job's score for a sweeper, lower is better (MODEL.md, Measures).

    table2_row: the distance of the best run's test row (episodes evaluate.window) from a row of Table 2,
    |t_DP - t_DP*| / t_DP* + |%t_FS - %t_FS*| / 100 (1 % of time weighs as 1 point of faults);
    fitness: the mean over runs of each run's final-window F."""
    obj = cfg.get("objective") or {}
    if obj.get("name") is None:
        return None
    if obj["name"] == "table2_row":
        from . import reference

        lo, hi = cfg.evaluate.window
        test = episodes[(episodes["phase"] == "test") & (episodes["run"] == best)
                        & episodes["episode"].between(lo, hi)]
        paper = reference.table2().set_index("method").loc[obj["row"]]
        return float(abs(test["t_dp"].mean() - paper["t_dp_s"]) / paper["t_dp_s"]
                     + abs(test["pct_t_fs"].mean() - paper["pct_t_fs"]) / 100.0)
    train = episodes[episodes["phase"] == "train"]
    first = final_window(int(plugins.learner.cfg.episodes))[0]
    return float(train[train["episode"] >= first].groupby("run")["fitness"].mean().mean())
