"""A sweep's collected table: every ok job's rows in one parquet file, written a configuration at a time.

The jobs' tables are read twice and never held together: first each one's size and replicates (its
``phase``, ``seed`` and ``run`` columns) to know the file's rows and types, then each configuration's
jobs, whose rows are put in the order one job of all its runs writes them
(:func:`dribble.replicates.pooled_order`) and appended to the file (:func:`dribble.results.table_writer`).
The collecting process holds one configuration's rows at most, whatever the sweep's size: as arrow
columns (:func:`arrow_part`, text as dictionaries, cast a row group at a time), or as frames for a text
copy (:func:`job_rows`); both write the same file, byte for byte.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from . import columns
from .replicates import pooled_order
from .results import load_arrow_table, load_table, table_writer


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
    (in the order of their first jobs); its rows.

    A configuration's rows go from its jobs' files to the table as arrow columns (:func:`arrow_part`), the
    same values, types and categories the frames of :func:`job_rows` give, without them; the frames are
    the way for a text copy, and for jobs whose columns differ."""
    jobs, pooled, rows = pooled_rows(tables, pools)
    prototype = concat_categories([job_rows(tables[j], pools[j], swept, head=True) for j in sorted(tables)])
    columns.check(prototype.columns, "sweep")
    with table_writer(path, prototype, rows, {"collected": True}, csv=csv, text=columns.CATEGORIES,
                      parts_differ=True) as write:
        for configuration, members in jobs.items():
            part = None if csv else arrow_part([tables[j] for j in members], configuration, swept, write.schema,
                                               pooled)
            if part is None:
                part = concat_categories([job_rows(tables[j], configuration, swept) for j in members])
                part = pooled_order(part, always=True) if pooled else part
            write(part)
            del part
    return rows


class ArrowRows:
    """A configuration's rows as arrow columns, each of the file's type or of one that casts to it without
    fail (text held as a dictionary), in ``order`` (row numbers; None: as they are): sliced and cast a
    row group at a time as the writer takes them, so a configuration's text is never held as strings
    whole (``results.table_writer``)."""

    def __init__(self, table, schema, order=None):
        self.table, self.schema, self.order = table, schema, order

    def __len__(self) -> int:
        return self.table.num_rows if self.order is None else len(self.order)

    def arrow_row_groups(self, rows: int):
        import numpy as np
        import pyarrow as pa
        import pyarrow.compute as pc

        for start in range(0, max(len(self), 1), rows):
            if self.order is None:
                group = self.table.slice(start, rows)
            else:  # the rows' runs of consecutive numbers, sliced (a job's rows stay together in pooled order)
                at = self.order[start:start + rows]
                cuts = np.flatnonzero(np.diff(at) != 1) + 1
                group = pa.concat_tables([self.table.slice(int(run[0]), len(run)) for run in np.split(at, cuts)])
            yield pa.Table.from_arrays([pc.cast(group.column(f.name), f.type) for f in self.schema], schema=self.schema)


def arrow_part(members: list[JobTable], configuration: int, swept: dict[str, dict[int, Any]], schema,
               pooled: bool) -> ArrowRows | None:
    """One configuration's rows in the collected file's ``schema`` (its columns and types), as :func:`job_rows`,
    :func:`concat_categories` and (``pooled``) :func:`pooled_order` make them; None when the jobs' columns
    are not the file's (a column one job lacks, a type arrow will not cast)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.compute as pc

    read = [load_arrow_table(t.path, categories=columns.TEXT) for t in members]  # (table, text read as dictionaries)
    own = [f.name for f in schema if f.name not in ("job", "configuration") and f.name not in swept]
    if any(name not in t.column_names for t, _ in read for name in own):
        return None
    try:
        cols, held = [], []
        for f in schema:
            parts = []
            for (t, _), member in zip(read, members):
                n = t.num_rows
                if f.name == "job":
                    parts.append(pa.array(np.full(n, member.job, dtype=np.int64)))
                elif f.name == "configuration":
                    parts.append(pa.array(np.full(n, configuration, dtype=np.int64)))
                elif f.name not in t.column_names:  # a swept value the job's rows do not hold: n indices of it
                    value = pa.array([swept[f.name].get(member.job)], type=f.type)
                    parts.append(pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, dtype=np.int32)), value))
                else:
                    parts.append(t.column(f.name))
            if pa.types.is_dictionary(f.type):
                col = _as_categories(parts, f.type, [f.name in asked for _, asked in read])
            elif pa.types.is_string(f.type) or pa.types.is_large_string(f.type):
                col = pa.chunked_array(_chunks(p if pa.types.is_dictionary(p.type) else pc.cast(p, f.type)
                                               for p in parts))  # text: cast to strings a row group at a time
            else:
                col = pa.chunked_array(_chunks(pc.cast(p, f.type) for p in parts), type=f.type)
            cols.append(col)
            held.append(pa.field(f.name, col.type))
        table = pa.Table.from_arrays(cols, schema=pa.schema(held))  # the jobs' buffers, not copied
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError, TypeError, ValueError):
        return None
    order = None
    if pooled:
        keys = pd.DataFrame({c: table.column(c).to_pandas() for c in ("job", "configuration", "phase", "seed", "run")})
        order = pooled_order(keys.assign(row=np.arange(len(keys))), always=True)["row"].to_numpy()
    return ArrowRows(table, schema, order)


def _chunks(columns) -> list:
    """The arrays of arrow columns and chunked columns, in order (``pa.chunked_array`` would read a
    chunked one as a sequence of Python values)."""
    import pyarrow as pa

    out = []
    for c in columns:
        out.extend(c.chunks if isinstance(c, pa.ChunkedArray) else [c])
    return out


def _as_categories(parts: list, type_, sort: list[bool]):
    """The jobs' columns of a text column as one dictionary column of ``type_``: each job's values as
    :func:`job_rows` makes them categories (sorted when ``sort``: a column the file holds as text; a column
    it holds as a dictionary keeps its order), their union in order of first appearance, as
    :func:`concat_categories` makes it. Only the dictionaries are compared; the indices are mapped."""
    import pyarrow as pa
    import pyarrow.compute as pc

    def categories(col, sort: bool) -> list:
        chunks = _chunks([col])
        if all(pa.types.is_dictionary(c.type) for c in chunks):  # the chunks' dictionaries in order
            values = list(dict.fromkeys(v for c in chunks for v in c.dictionary.to_pylist()))
        else:
            values = [v for v in pc.unique(col).to_pylist() if v is not None]
        return sorted(values) if sort else values

    union = list(dict.fromkeys(v for p, s in zip(parts, sort) for v in categories(p, s)))
    dictionary = pa.array(union, type=type_.value_type)
    chunks = []
    for c in _chunks(parts):
        if pa.types.is_dictionary(c.type):  # its dictionary's place in the union, taken for each index
            where = pc.index_in(c.dictionary.cast(type_.value_type), value_set=dictionary)
            indices = pc.take(where, c.indices)
        else:
            indices = pc.index_in(c, value_set=dictionary)
        chunks.append(pa.DictionaryArray.from_arrays(pc.cast(indices, type_.index_type), dictionary))
    return pa.chunked_array(chunks, type=type_)
