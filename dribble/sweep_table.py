"""A sweep's collected table: every ok job's rows in one parquet file, written a configuration at a time.

The jobs' tables are read twice and never held together: first each one's size and replicates (its
``phase``, ``seed`` and ``run`` columns) to know the file's rows and types, then each configuration's
jobs, whose rows are put in the order one job of all its runs writes them
(:func:`dribble.replicates.pooled_order`) and appended to the file (:func:`dribble.results.table_writer`).
The collecting process holds one configuration's rows at most, whatever the sweep's size.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from . import columns
from .replicates import pooled_order
from .results import load_table, table_writer


@dataclass
class JobTable:
    """An ok job's table, checked against its record, and what the collection needs of it before its rows."""

    job: int
    path: Path
    rows: int
    replicates: pd.DataFrame  # its rows by (phase, seed, run): columns phase, seed, run, rows


def job_table(job: int, path: Path, rows: int) -> JobTable:
    """The job's table at ``path`` (``rows`` rows), with how many rows each of its replicates has."""
    import pyarrow.parquet as pq

    keys = pq.read_table(path, columns=["phase", "seed", "run"]).to_pandas()
    counts = keys.groupby(["phase", "seed", "run"], sort=False, observed=True).size().rename("rows").reset_index()
    counts["phase"] = counts["phase"].astype(str)
    return JobTable(job, Path(path), rows, counts)


def as_categories(df: pd.DataFrame) -> pd.DataFrame:
    """A job's text columns (method, learner, phase, ...: a few values over many rows) as categoricals:
    a byte a row instead of the text (100 runs of the paper: 3 million rows, 0.7 GB as text)."""
    for c in df.columns:
        if pd.api.types.is_string_dtype(df[c]) or df[c].dtype == object:
            df[c] = df[c].astype("category")
    return df


def concat_categories(tables: list[pd.DataFrame]) -> pd.DataFrame:
    """The jobs' tables as one, each categorical column over the union of the jobs' values (in the
    order they first appear), so the rows stay categorical instead of turning back into text."""
    for c in dict.fromkeys(c for t in tables for c in t.columns):
        parts = [t[c] for t in tables if c in t.columns]
        if not all(isinstance(x.dtype, pd.CategoricalDtype) for x in parts):
            continue
        union = pd.unique(pd.Series([v for x in parts for v in x.cat.categories], dtype=object))
        for t in tables:
            if c in t.columns:
                t[c] = t[c].cat.set_categories(union)
    return pd.concat(tables, ignore_index=True)


def job_rows(table: JobTable, configuration: int, swept: dict[str, dict[int, Any]], head: bool = False) -> pd.DataFrame:
    """The job's rows as the collected table has them: its ``job`` and ``configuration`` first, its text
    as categories, then one column per swept value; ``head``: its first row only (the columns' types)."""
    import pyarrow.parquet as pq

    if head:
        df = pq.ParquetFile(table.path).read_row_group(0).slice(0, 1).to_pandas()
    else:
        df = load_table(table.path, categories=columns.TEXT)
    df.insert(0, "job", table.job)
    as_categories(df)
    for k, values in swept.items():
        if k not in df.columns:
            df[k] = values.get(table.job)
    df.insert(1, "configuration", configuration)
    return df


def pooled_rows(tables: dict[int, JobTable], pools: dict[int, int]) -> tuple[dict[int, list[int]], bool, int]:
    """Each configuration's jobs (in job order), whether rows are pooled (some configuration has more than
    one job: every configuration's rows are then put in pooled order), and the collected table's rows
    (a replicate two jobs of a configuration both hold is kept once, the first job's)."""
    jobs: dict[int, list[int]] = {}
    for job in sorted(tables):
        jobs.setdefault(pools[job], []).append(job)
    pooled = any(len(v) > 1 for v in jobs.values())
    if not pooled:
        return jobs, False, sum(t.rows for t in tables.values())
    keys = pd.concat([tables[j].replicates.assign(configuration=pools[j], job=j) for j in sorted(tables)],
                     ignore_index=True)
    first = keys.groupby(["configuration", "phase", "seed", "run"], sort=False)["job"].transform("min")
    return jobs, True, int(keys.loc[keys["job"] == first, "rows"].sum())


def write_sweep_table(path: Path, tables: dict[int, JobTable], pools: dict[int, int],
                      swept: dict[str, dict[int, Any]], csv: bool = False) -> int:
    """The collected table at ``path`` (and its text copy beside it with ``csv``), a configuration at a time
    (in the order of their first jobs); its rows."""
    jobs, pooled, rows = pooled_rows(tables, pools)
    prototype = concat_categories([job_rows(tables[j], pools[j], swept, head=True) for j in sorted(tables)])
    columns.check(prototype.columns, "sweep")
    with table_writer(path, prototype, rows, {"collected": True}, csv=csv, text=columns.CATEGORIES,
                      parts_differ=True) as write:
        for configuration, members in jobs.items():
            part = concat_categories([job_rows(tables[j], configuration, swept) for j in members])
            write(pooled_order(part, always=True) if pooled else part)
            del part
    return rows
