"""The sweep's configurations, each with its identity (learner, transfer, q_init, source, profile)
and its rows (its jobs' pooled: one job, or its shards and seeds), and the picks the paper's
figures and claims compare (the best initialization of each method).

Everything here is keyed on a job's identity (the plugins' names, ``job.json``'s
``method_identity``), never on its label: a ``label=`` override or a plugin's own label renames a
row, it does not hide it from the figures and claims that compare it.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .. import columns, reference
from .. import thresholds as th
from ..identity import family_of
from ..measures import best_run, best_run_scores
from ..replicates import REPLICATE_KEYS
from .rows import sweep_rows

Q_ORDER = ("pessimistic", "zeros", "optimistic")
SOURCE_ORDER = ("best", "fast", "slow")
FAMILY_ORDER = ("DL", "CoSh", "NASh")
PAPER_BEST = reference.BEST_INIT
MEAN_CURVES = ("t_dp", "pct_t_fs")  # the mean curves F is made of (:mod:`.fitness`)


@dataclass
class Configuration:
    """One configuration of the sweep (its jobs: one, or its shards and seeds): its identity and its rows,
    whose ``run`` numbers its replicates (:func:`dribble.replicates.number_replicates`), read when first
    asked for (:mod:`.rows`: from the table in memory, or from the collected table on disk)."""

    label: str
    learner: str
    transfer: str
    q_init: str
    source: str
    profile: str
    table2_row: str = "test"  # evaluate.table2_row: how the per-row Table 2 computes this method's row
    family: str = ""  # what the learner says its method is compared within (job.json's method_identity)
    rows: Any = field(default=None, repr=False, compare=False)  # where its rows are (a FrameRows or FileRows)
    key: Any = None  # its number there (its ``configuration``, or its job in a table without one)
    trains: bool | None = None  # whether it has training rows, as its first row says (None: look at its rows)
    _means: dict = field(default_factory=dict, repr=False, compare=False)  # mean_over_runs, by column

    @property
    def train(self) -> pd.DataFrame:
        """Its training rows (every run's episodes)."""
        return self.rows.train(self.key)

    @property
    def test(self) -> pd.DataFrame:
        """Its test rows (every tested run's)."""
        return self.rows.test(self.key)

    @property
    def replicates(self) -> list:
        """The (seed, run) of each replicate, by number."""
        return self.rows.replicates(self.key)

    @property
    def identity(self) -> dict[str, str]:
        """The plugins that make the method (``reference.IDENTITY``): what the paper's rows are found by."""
        return {k: getattr(self, k) for k in reference.IDENTITY}

    def has(self, **identity: str) -> bool:
        """Whether this configuration's identity has these values (``learner="rl_flc"``)."""
        return all(getattr(self, k) == v for k, v in identity.items())

    @property
    def trained(self) -> bool:
        """Whether it has training rows (asked of every configuration by every figure and claim: answered
        from its first row, without reading its rows)."""
        return self.trains if self.trains is not None else bool(len(self.train))

    @functools.cached_property
    def runs(self) -> int:
        return int(self.train["run"].nunique()) if self.trained else 0

    @functools.cached_property
    def scores(self) -> pd.Series:
        """Each trained run's score by the paper's best-run rule (:func:`run_scores`), by run, ascending."""
        return run_scores(self.train, self.episodes)

    @functools.cached_property
    def best_run(self) -> int | None:
        """The best run by the paper's rule (:func:`best_run`); for a configuration that trains nothing (a
        source, a given policy), the run its test rows hold (run 0); None without rows."""
        if len(self.scores):
            return best_run(self.scores)
        return int(self.test["run"].min()) if len(self.test) else None

    @property
    def best_test(self) -> pd.DataFrame:
        """The best run's test rows: the rows of the paper's Table 2 (``test`` holds every tested run's)."""
        if self.best_run is None or self.test.empty:
            return self.test
        return self.test[self.test["run"] == self.best_run]

    @functools.cached_property
    def run_level(self) -> pd.DataFrame:
        """One row per trained run: its final-window values (:func:`dribble.thresholds.run_level`), once."""
        return th.run_level(self.train)

    def mean_over_runs(self, column: str) -> np.ndarray:
        """The measure's mean over runs at each episode (its runs x episodes curves' column means), once."""
        if column not in self._means:
            self._means[column] = th.run_curves(self.train, column).mean(axis=0).to_numpy()
        return self._means[column]

    def episode_mean(self, column: str) -> pd.Series:
        """The measure averaged over runs at each episode, by episode (as :func:`dribble.thresholds.mean_curve`),
        once."""
        if ("episode", column) not in self._means:
            self._means[("episode", column)] = self.train.groupby("episode")[column].mean().sort_index()
        return self._means[("episode", column)]

    def summarize(self) -> None:
        """What the report asks of a trained configuration's rows more than once, computed while they are
        at hand (a collected table's rows are read a configuration at a time and do not all stay in memory)."""
        if self.trained:
            for column in MEAN_CURVES:
                self.mean_over_runs(column)
            self.episode_mean("fitness")  # the training table's asymptote
            _ = self.runs, self.episodes, self.scores, self.best_run, self.runs_digest, self.run_level

    @functools.cached_property
    def runs_digest(self) -> bytes | None:
        """The digest of its per-run training numbers (:func:`dribble.thresholds.runs_digest`), once."""
        return th.runs_digest(self.train) if self.trained else None

    @functools.cached_property
    def episodes(self) -> int:
        return int(self.train["episode"].max()) if self.trained else 0


def run_scores(train: pd.DataFrame, episodes: int) -> pd.Series:
    """Each run's score by the paper's best-run rule, the sum of its three agents' mean rewards over its
    final window (:func:`dribble.measures.best_run_score`, what a job ranks its runs by), indexed by run
    in ascending order; empty without training rows."""
    if train.empty:
        return pd.Series(dtype=float)
    return best_run_scores(train, episodes)


DISTINGUISHING = ("simulator", "profile", "noise", "experiment")  # what else tells two configurations apart
SHOWN_WITH_NAME = ("noise",)  # shown as name=value in a label; swept config keys (dotted) are too


def swept_columns(df: pd.DataFrame) -> list[str]:
    """The columns a collection added for the config values its jobs differ in (``columns.is_swept``)."""
    return [c for c in df.columns if columns.is_swept(c)]


def configurations(episodes, families: dict[int, str] | None = None) -> dict[str, Configuration]:
    """The sweep's configurations in job order, keyed by a unique label: the method name, and
    where two share it, what differs between them ("NASh optimistic (physics)"), else the first job's
    number. A configuration is the collection's ``configuration`` column (jobs equal but for seed
    and shard: :mod:`dribble.replicates`), and each job its own in a table without one; its runs
    pool, numbered over their (seed, run) pairs when it has several seeds (``Configuration.replicates``).

    ``families`` (by job): each job's family as its record says (``job.json``'s ``method_identity``,
    what a collection passes); a job without one gets what its plugins say (``identity.family_of``).
    ``episodes``: a sweep's rows (a frame), or the path of a collected table, read a configuration at a time."""
    rows = sweep_rows(episodes)
    jobs, pool = rows.heads, rows.pool  # one row per configuration, its first job's
    labels = jobs["method"].astype(str).tolist()
    for method in jobs["method"][jobs["method"].duplicated()].unique():
        same = jobs.index[jobs["method"] == method]
        candidates = [c for c in (*swept_columns(jobs), *DISTINGUISHING) if c not in REPLICATE_KEYS]
        differing = [c for c in candidates if c in jobs and jobs.loc[same, c].astype(str).nunique() > 1]
        if any(columns.is_swept(c) for c in differing):  # a swept value says it; noise and the like follow from it
            differing = [c for c in differing if columns.is_swept(c)]
        for i in same:
            extra = ", ".join(f"{c}={jobs.at[i, c]}" if c in SHOWN_WITH_NAME or columns.is_swept(c)
                              else str(jobs.at[i, c])
                              for c in differing)
            labels[i] = f"{method} ({extra})"
        if len({labels[i] for i in same}) < len(same):
            for i in same:
                labels[i] = f"{method} (job {jobs.at[i, 'job']})"
    out: dict[str, Configuration] = {}
    for i, row in jobs.iterrows():
        names = [str(row[k]) for k in ("learner", "transfer", "q_init", "source")]
        family = (families or {}).get(int(row["job"])) or family_of(*names)
        out[labels[i]] = Configuration(labels[i], *names, str(row["profile"]), str(row.get("table2_row", "test")),
                                       family, rows, row[pool], str(row["phase"]) == "train")
    return out


def find(configs: dict[str, Configuration], among=None, **identity: str) -> Configuration | None:
    """The first configuration in job order with this identity (``learner="source_only", source="fast"``),
    of those whose labels are in ``among`` when given (the rows of Table 2)."""
    return next((c for c in configs.values() if c.has(**identity) and (among is None or c.label in among)), None)


def learned(configs: dict[str, Configuration], family: str, source: str | None = "best") -> list[Configuration]:
    """Configurations of one method (DL, CoSh, NASh) that trained, Q initializations in the paper's order."""
    found = [c for c in configs.values()
             if c.family == family and c.trained and (source is None or family == "DL" or c.source == source)]
    return sorted(found, key=lambda c: (Q_ORDER.index(c.q_init) if c.q_init in Q_ORDER else len(Q_ORDER), c.label))


def best_of(configs: dict[str, Configuration], family: str) -> Configuration | None:
    """Figure 5's pick for a method: the paper's best initialization when the sweep has it, else
    the configuration whose runs score highest on average by the paper's best-run rule."""
    candidates = learned(configs, family)
    for c in candidates:
        if c.q_init == PAPER_BEST[family]:
            return c
    return max(candidates, key=lambda c: float(c.scores.mean()), default=None)  # mean over runs of the run score


def compared(configs: dict[str, Configuration]) -> list[Configuration]:
    """Figure 5's comparison: the pick of each method (:func:`best_of`) the sweep has, in the paper's order."""
    return [c for c in (best_of(configs, f) for f in FAMILY_ORDER) if c is not None]


def identical_runs(configs) -> bool:
    """True when every configuration (at least two) produced exactly the same per-run numbers
    (:func:`dribble.thresholds.curves_identical`), each configuration's rows read once for every question."""
    return th.digests_identical(c.runs_digest for c in configs)


def identical_families(configs: dict[str, Configuration]) -> list[str]:
    """The methods whose runs are identical for every Q initialization the sweep holds."""
    out = []
    for family in FAMILY_ORDER:
        found = [c for c in learned(configs, family) if c.q_init in Q_ORDER]
        if identical_runs(found):
            out.append(family)
    return out
