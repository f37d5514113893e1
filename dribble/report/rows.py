"""Where the report reads a sweep's rows from, a configuration at a time.

:class:`FrameRows` serves a table in memory (a job's, or one built by hand); :class:`FileRows` a
collected table on disk (``SWEEP_DIR/episodes.parquet``): it reads one configuration's row groups
when the report first asks for them (a collection writes its table a configuration at a time, so no
row group holds two) and keeps the most recently used ones up to :data:`CACHE_BYTES`, a phase
(training or test rows) at a time, so the report's memory does not grow with the sweep's rows. Both
give each configuration's first row (what it is: its identity, label, swept values) and its training
and test rows with their replicates numbered (:func:`dribble.replicates.number_replicates`).
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path

import pandas as pd

from .. import columns
from ..replicates import number_replicates, renumbered

# the training rows a FileRows keeps in memory (all of a 100-run paper sweep's), and half as much of test rows
CACHE_BYTES = 384 * 2**20
# what the report reads of training rows (their identity is the configuration's first row): the job, the
# configuration, noise and steps are left out, a quarter of the bytes of 3 million rows
NOT_IN_TRAINING_ROWS = ("job", "configuration", "noise", "steps")
READ_GROUPS = 8  # row groups read at once (16,384 rows each), filtered before the next are read
Part = tuple[pd.DataFrame, pd.DataFrame, list]  # training rows, test rows, the (seed, run) of each replicate


def _first_rows(df: pd.DataFrame, pool: str) -> pd.DataFrame:
    """Each configuration's first training row (its first row when it trains nothing), by job."""
    first = df.sort_values("phase", key=lambda p: p != "train", kind="stable").drop_duplicates(pool)
    return first.sort_values("job").reset_index(drop=True)


class FrameRows:
    """A sweep's rows held in memory; a table without ``configuration`` counts each job as one (and a
    table without ``job`` is one job, job 0)."""

    def __init__(self, episodes: pd.DataFrame):
        columns.check(episodes.columns, "sweep")
        df = episodes if "job" in episodes.columns else episodes.assign(job=0)
        self.pool = "configuration" if "configuration" in df.columns else "job"
        self.heads = _first_rows(df, self.pool)
        rows = df[[c for c in df.columns if c in columns.SWEEP_COLUMNS]]  # a configuration's: the declared columns
        self._parts = dict(tuple(rows.groupby([self.pool, "phase"], sort=False, observed=True)))
        self._empty = rows.iloc[:0]
        self._numbered: dict = {}
        self._lock = threading.Lock()  # the report reads from two threads (its figures, each run's F)

    def part(self, key) -> Part:
        with self._lock:
            if key not in self._numbered:
                train = self._parts.get((key, "train"), self._empty)
                self._numbered[key] = number_replicates(train.drop(columns=[c for c in NOT_IN_TRAINING_ROWS
                                                                            if c in train.columns]),
                                                        self._parts.get((key, "test"), self._empty))
            return self._numbered[key]

    def holds_training(self, keys) -> bool:
        """Whether the training rows of configurations ``keys`` are all in memory (here, always)."""
        return True

    def train(self, key) -> pd.DataFrame:
        return self.part(key)[0]

    def test(self, key) -> pd.DataFrame:
        return self.part(key)[1]

    def replicates(self, key) -> list:
        return self.part(key)[2]


class FileRows:
    """A collected table's rows, read a configuration at a time (its row groups), the recently used kept."""

    def __init__(self, path: Path, cache_bytes: int = CACHE_BYTES):
        import pyarrow.parquet as pq

        from ..results import table_meta

        self.path = Path(path)
        meta = table_meta(self.path)  # a dribble table, or one line saying why not
        names = meta.get("columns") or []
        columns.check(names, "sweep")
        if "configuration" not in names:
            raise ValueError(f"{self.path}: expected a collected table (with a configuration column)")
        self.pool = "configuration"
        text = [c for c in columns.CATEGORIES if c in names]  # text in the file, categories in memory
        self._file = pq.ParquetFile(self.path, read_dictionary=text, page_checksum_verification=True)
        self._columns = [c for c in names if c in columns.SWEEP_COLUMNS]
        self._groups = self._groups_by_configuration(names.index("configuration"))
        self._phases = self._phases_by_group(names.index("phase"))
        self.heads = pd.concat([self._head(k) for k in self._groups], ignore_index=True).sort_values(
            "job", kind="stable").reset_index(drop=True)
        # per phase, {configuration: (rows, bytes)}, least recently used first, and the bytes it may hold: the
        # test rows (a tenth of the training rows or less) have a cache of their own, so that the passes over
        # every configuration's training rows do not push them out
        self._cache: dict[str, OrderedDict] = {"train": OrderedDict(), "test": OrderedDict()}
        self._cache_bytes = {"train": cache_bytes, "test": cache_bytes // 2}
        self._pairs: dict = {}  # each configuration's (seed, run) replicates, kept once its rows are numbered
        self._lock = threading.RLock()  # the report reads from two threads (its figures, each run's F)

    def _groups_by_configuration(self, index: int) -> dict[int, list[int]]:
        """The row groups of each configuration, from their statistics (or their column, without any); the
        row groups of one configuration alone are :attr:`_own`."""
        out: dict[int, list[int]] = {}
        self._own: set[int] = set()
        for g in range(self._file.metadata.num_row_groups):
            stats = self._file.metadata.row_group(g).column(index).statistics
            if stats is not None and stats.has_min_max and stats.min == stats.max:
                values = [int(stats.min)]
                self._own.add(g)
            else:
                values = sorted(set(self._file.read_row_group(g, columns=["configuration"])
                                    .column(0).to_pylist()))
            for v in values:
                out.setdefault(v, []).append(g)
        return out

    def _phases_by_group(self, index: int) -> dict[int, str]:
        """The phase of each row group that holds one (its statistics say so: a job writes its training
        rows, then its test rows, so almost every row group holds one phase); the others hold both."""
        out = {}
        for g in range(self._file.metadata.num_row_groups):
            stats = self._file.metadata.row_group(g).column(index).statistics
            if stats is not None and stats.has_min_max and stats.min == stats.max:
                out[g] = str(stats.min)
        return out

    def _head(self, key: int) -> pd.DataFrame:
        groups = self._groups[key]
        for g in groups:  # its first training row, else its first row
            phase = self._file.read_row_group(g, columns=["phase", "configuration"]).to_pandas()
            at = phase.index[(phase["phase"].astype(str) == "train") & (phase["configuration"] == key)]
            if len(at):
                return self._file.read_row_group(g).slice(int(at[0]), 1).to_pandas()
        table = self._file.read_row_group(groups[0]).to_pandas()
        return table[table["configuration"] == key].head(1)

    def _read(self, key, phase: str, names: list[str]) -> pd.DataFrame:
        """One configuration's rows of one phase: its row groups read :data:`READ_GROUPS` at a time, the rows
        of other phases (and, in a row group that is not its alone, of other configurations) left out in
        arrow as they are read, then each column handed to pandas as it is converted (the arrow copy freed
        as it goes): the phase's rows and one batch of row groups in memory at once, never the whole."""
        import pyarrow as pa
        import pyarrow.compute as pc

        # the row groups that hold the phase (the others hold none of its rows)
        groups = [g for g in self._groups.get(key, []) if self._phases.get(g, phase) == phase]
        read = list(dict.fromkeys([*names, "phase", "configuration"]))
        parts = []
        for at in range(0, len(groups), READ_GROUPS):
            batch = groups[at:at + READ_GROUPS]
            table = self._file.read_row_groups(batch, columns=read)
            mask = pc.equal(pc.cast(table.column("phase"), "string"), phase)
            if not all(g in self._own for g in batch):
                mask = pc.and_(mask, pc.equal(table.column("configuration"), key))
            parts.append(table.filter(mask).select(names))
            del table, mask
        table = pa.concat_tables(parts) if parts else self._file.read_row_groups([], columns=read).select(names)
        del parts
        rows = table.to_pandas(split_blocks=True, self_destruct=True)
        del table
        pa.default_memory_pool().release_unused()  # arrow's allocator keeps what it freed otherwise
        return rows

    def _names(self, phase: str) -> list[str]:
        return [c for c in self._columns if phase == "test" or c not in NOT_IN_TRAINING_ROWS]

    def holds_training(self, keys) -> bool:
        """Whether the training rows of configurations ``keys`` are all in the cache."""
        with self._lock:
            return all(k in self._cache["train"] for k in keys)

    def _rows(self, key, phase: str) -> pd.DataFrame:
        with self._lock:
            return self._rows_unlocked(key, phase)

    def _rows_unlocked(self, key, phase: str) -> pd.DataFrame:
        """A configuration's rows of one phase, replicates numbered: from the cache, else read. Each phase
        is cached on its own: the test rows (a tenth of the training rows or less) stay while the report
        reads the training rows of other configurations."""
        cache = self._cache[phase]
        if key in cache:
            cache.move_to_end(key)
            return cache[key][0]
        if key not in self._pairs:  # its first read: both phases, its replicates numbered over both (as a job's)
            frames = {p: self._read(key, p, self._names(p)) for p in ("train", "test")}
            train, test, self._pairs[key] = number_replicates(frames["train"], frames["test"], inplace=True)
            self._keep("train", key, train)
            self._keep("test", key, test)
            return train if phase == "train" else test
        rows = renumbered(self._read(key, phase, self._names(phase)), self._pairs[key], inplace=True)
        self._keep(phase, key, rows)
        return rows

    def _keep(self, phase: str, key, rows: pd.DataFrame) -> None:
        """Into the phase's cache, the least recently used rows out while it holds more than its bytes (never
        the last). Rows of more than a third of its bytes are kept alone: the report asks what it needs of
        a configuration while it holds its rows, so a second large configuration kept would save no read."""
        cache, budget = self._cache[phase], self._cache_bytes[phase]
        size = int(rows.memory_usage(index=True, deep=False).sum())
        for other in [k for k, (_, s) in cache.items() if size > budget // 3 or s > budget // 3]:
            del cache[other]
        cache[key] = (rows, size)
        while len(cache) > 1 and sum(s for _, s in cache.values()) > budget:
            cache.popitem(last=False)

    def train(self, key) -> pd.DataFrame:
        return self._rows(key, "train")

    def test(self, key) -> pd.DataFrame:
        return self._rows(key, "test")

    def replicates(self, key) -> list:
        if key not in self._pairs:
            self._rows(key, "train")
        return self._pairs[key]

    def part(self, key) -> Part:
        return self.train(key), self.test(key), self.replicates(key)


def sweep_rows(episodes) -> FrameRows | FileRows:
    """The rows of ``episodes``: a frame, or the path of a collected table."""
    if isinstance(episodes, (FrameRows, FileRows)):
        return episodes
    if isinstance(episodes, (str, Path)):
        return FileRows(Path(episodes))
    return FrameRows(episodes)
