"""Replicates: a configuration's runs, whichever job ran them.

A configuration's runs are r = 0..runs-1, run r drawing every stream from ``SeedSequence([seed, r])``.
A job may hold a slice of them: ``shard=k shards=n`` runs the k-th of n contiguous slices, so a run is
the same numbers whichever job ran it. A sweep's jobs whose configs are equal but for
:data:`REPLICATE_KEYS` (and what never changes a number: ``store.NOT_IN_JOB_KEY``) are one
configuration: the collection numbers it in ``jobs.csv`` and the collected table (``configuration``),
orders its rows as one job of all its runs would, and the report pools its runs. A configuration
with more than one seed numbers its replicates over its (seed, run) pairs in order.
"""
from __future__ import annotations

import json
import logging

import numpy as np
import pandas as pd

from .config import ConfigError, flatten

log = logging.getLogger("dribble")
REPLICATE_KEYS = ("seed", "shard")  # jobs that differ only in these are replicates of one configuration


def run_range(runs: int, shard: int = 0, shards: int = 1) -> range:
    """The runs of shard ``shard`` of ``shards``: the shard-th of ``shards`` contiguous slices of 0..runs-1."""
    return range(shard * runs // shards, (shard + 1) * runs // shards)


def job_runs(cfg) -> range:
    """The runs a job runs (``runs``, ``shard``, ``shards`` of its config)."""
    return run_range(int(cfg.runs), int(cfg.get("shard", 0)), int(cfg.get("shards", 1)))


def check_shard(runs: int, shard: int, shards: int) -> None:
    """Refuse a shard that holds no run: 0 <= shard < shards <= runs."""
    if shards > runs:
        raise ConfigError("shards", shards, f"at most runs = {runs} (each shard runs at least one run)")
    if not 0 <= shard < shards:
        raise ConfigError("shard", shard, f"an integer 0..{shards - 1} (shards = {shards})")


def shard_argv(argv: list[str]) -> list[str]:
    """The command line with ``shard=range(0,N)`` added when it says ``shards=N`` (N > 1) and does not sweep
    ``shard`` itself: ``dribble experiment=paper runs=1000 shards=20`` is 20 jobs of every configuration.
    Done on the command line, before Hydra composes, as the basic sweeper takes its sweeps from there."""
    keys = {a.split("=", 1)[0].lstrip("+~"): a.split("=", 1)[1] for a in argv if "=" in a and not a.startswith("-")}
    shards = keys.get("shards")
    if shards is None or "shard" in keys:
        return list(argv)
    if any(s in shards for s in (",", "(")):
        raise ConfigError("shards", shards, "one number of shards for the whole sweep (a sweep over shards cannot "
                                            "be split)")
    if not shards.isdigit() or int(shards) <= 1:
        return list(argv)
    return [*argv, f"shard=range(0,{int(shards)})"]


NOT_POOLED = ("hydra", *REPLICATE_KEYS)  # with store.NOT_IN_JOB_KEY: what a configuration's identity leaves out


def configuration_of(config: dict) -> str:
    """A job's configuration as text: its flattened config but ``NOT_POOLED`` and ``store.NOT_IN_JOB_KEY``,
    equal for the jobs that are replicates of one configuration."""
    from .store import NOT_IN_JOB_KEY

    left_out = (*NOT_POOLED, *NOT_IN_JOB_KEY)
    flat = {k: v for k, v in flatten(config).items() if not any(k == n or k.startswith(n + ".") for n in left_out)}
    return json.dumps(flat, sort_keys=True, default=str)


def pool_ids(configs: dict[int, dict]) -> dict[int, int]:
    """The configuration each job belongs to, numbered from 0 in job order: jobs whose configs are equal
    but for ``NOT_POOLED`` and ``store.NOT_IN_JOB_KEY`` share one."""
    ids: dict[str, int] = {}
    return {job: ids.setdefault(configuration_of(configs[job]), len(ids)) for job in sorted(configs)}


PHASE_ORDER = ("train", "test")


def pooled_order(episodes: pd.DataFrame, always: bool = False) -> pd.DataFrame:
    """The collected rows with each configuration's as one job of all its runs writes them: training
    rows then test rows, each by (seed, run), in the order of the configuration's first job; a run
    that two jobs of one configuration both hold (a source's one test in every shard) is kept once.
    A sweep whose every configuration is one job is returned as it is, unless ``always`` (the rows of
    one configuration of a sweep whose others have several jobs)."""
    if "configuration" not in episodes or not len(episodes):
        return episodes
    if not always and episodes.groupby("configuration", observed=True)["job"].nunique().max() <= 1:
        return episodes
    replicate = ["configuration", "phase", "seed", "run"]
    first_job = episodes.groupby(replicate, observed=True, sort=False)["job"].transform("min")
    dropped = episodes["job"].to_numpy() != first_job.to_numpy()
    if dropped.any():
        twice = episodes.loc[dropped, ["job", "phase", "seed", "run"]].drop_duplicates()
        log.info("runs held by two jobs of one configuration kept once (same config, seed and run: the same "
                 "numbers): %s", ", ".join(f"job {j} {p} seed {s} run {r}" for j, p, s, r in twice.itertuples(False)))
        episodes = episodes.loc[~dropped]
    phase = episodes["phase"].astype(str).map({p: i for i, p in enumerate(PHASE_ORDER)}).fillna(len(PHASE_ORDER))
    order = np.lexsort((np.arange(len(episodes)), episodes["run"].to_numpy(), episodes["seed"].to_numpy(),
                        phase.to_numpy(), episodes["configuration"].to_numpy()))
    return episodes.iloc[order].reset_index(drop=True)


def number_replicates(train: pd.DataFrame, test: pd.DataFrame, inplace: bool = False
                      ) -> tuple[pd.DataFrame, pd.DataFrame, list]:
    """A configuration's rows with ``run`` numbering its replicates, and the (seed, run) of each. With one
    seed a replicate is its run (the rows are returned as they are); with several, replicates are
    numbered 0.. over the (seed, run) pairs in order, so every per-run measure pools the seeds' runs
    (``inplace``: in the frames given, which the caller owns, rather than in copies)."""
    pairs = replicate_pairs(pd.concat([train[["seed", "run"]], test[["seed", "run"]]], ignore_index=True))
    return renumbered(train, pairs, inplace), renumbered(test, pairs, inplace), pairs


def replicate_pairs(seed_run: pd.DataFrame) -> list[tuple[int, int]]:
    """The (seed, run) pairs of a configuration's rows (its ``seed`` and ``run`` columns), in order."""
    return sorted({(int(s), int(r)) for s, r in seed_run.drop_duplicates().itertuples(index=False)})


def renumbered(df: pd.DataFrame, pairs: list[tuple[int, int]], inplace: bool = False) -> pd.DataFrame:
    """Rows of a configuration whose replicates are ``pairs`` (:func:`replicate_pairs`), ``run`` numbering
    them when they hold several seeds; as they are with one."""
    if len({s for s, _ in pairs}) <= 1:
        return df
    index = pd.MultiIndex.from_tuples(pairs, names=["seed", "run"])
    number = index.get_indexer(pd.MultiIndex.from_frame(df[["seed", "run"]].astype("int64"))).astype("int64")
    if inplace:
        df["run"] = number
        return df
    return df.assign(run=number)
