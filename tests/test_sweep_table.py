"""The collected table written a configuration at a time is the table of all the jobs' rows at once,
and the report read from it a configuration at a time is the report of the rows in memory."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dribble import columns
from dribble.replicates import pooled_order
from dribble.report import FileRows, FrameRows, configurations, training_table, Settings, table2
from dribble.results import load_table, save_table
from dribble.sweep_table import as_categories, concat_categories, job_rows, job_table, write_sweep_table

METHODS = {0: ("DL zeros", "zeros", "none"), 1: ("DL zeros", "zeros", "none"), 2: ("NASh optimistic", "optimistic", "nash"),
           3: ("DL zeros", "zeros", "none")}
POOLS = {0: 0, 1: 0, 2: 1, 3: 2}  # jobs 0 and 1 are two seeds of one configuration; job 3 another (swept alpha)
SEEDS = {0: 0, 1: 1, 2: 0, 3: 0}
SWEPT = {"learner.alpha": {0: 0.5, 1: 0.5, 2: 0.5, 3: 0.3}, "transfer.note": {0: None, 1: None, 2: "b", 3: None}}


def _job(job: int, runs: int = 3, episodes: int = 30) -> pd.DataFrame:
    rng = np.random.default_rng(job)
    method, q_init, transfer = METHODS[job]
    rows = []
    for phase, k in (("train", episodes), ("test", 5)):
        for r in range(runs):
            for e in range(1, k + 1):
                rows.append({"method": method, "experiment": "mine", "profile": "original", "simulator": "kinematic",
                             "learner": "decentralized", "q_init": q_init, "transfer": transfer, "source": "best",
                             "seed": SEEDS[job], "table2_row": "test", "trained_on": "kinematic", "run": r,
                             "phase": phase, "noise": 0.05, "episode": e, "t_dp": float(rng.uniform(10, 90)),
                             "pct_t_fs": float(rng.uniform(0, 60)), "reward_x": float(rng.normal()),
                             "reward_y": float(rng.normal()), "reward_theta": float(rng.normal()),
                             "fitness": float(rng.uniform()), "steps": int(rng.integers(10, 500)),
                             "termination": ("goal", "ball_lost", "time_limit")[int(rng.integers(3))]})
    return pd.DataFrame(rows, columns=list(columns.EPISODE_COLUMNS))


@pytest.fixture
def tables(tmp_path):
    out = {}
    for job in METHODS:
        path = tmp_path / str(job) / "episodes.parquet"
        path.parent.mkdir()
        df = as_categories(_job(job))
        df["termination"] = df["termination"].astype("category")
        save_table(path, df, {"config": {}, "job": job}, text=columns.TEXT)
        out[job] = job_table(job, path, len(df))
    return out


def _all_at_once(tables, path) -> pd.DataFrame:
    """The collected table made of one frame of every job's rows (as a collection made it before), as read back."""
    episodes = pooled_order(concat_categories([job_rows(tables[j], POOLS[j], SWEPT) for j in sorted(tables)]))
    for c in columns.CATEGORIES:
        episodes[c] = episodes[c].astype(str)
    save_table(path, episodes, {"collected": True})
    return load_table(path)


def test_the_table_written_a_configuration_at_a_time_is_every_jobs_rows_at_once(tables, tmp_path):
    path = tmp_path / "episodes.parquet"
    rows = write_sweep_table(path, tables, POOLS, SWEPT)
    written = load_table(path)
    expected = _all_at_once(tables, tmp_path / "at_once.parquet")
    assert rows == len(expected) == len(written)
    pd.testing.assert_frame_equal(written, expected, check_exact=True)


def _text(df: pd.DataFrame) -> pd.DataFrame:
    return df.reset_index(drop=True).astype({c: str for c in df.columns if isinstance(df[c].dtype, pd.CategoricalDtype)})


def test_a_report_read_a_configuration_at_a_time_is_the_report_of_the_rows_in_memory(tables, tmp_path):
    path = tmp_path / "episodes.parquet"
    write_sweep_table(path, tables, POOLS, SWEPT)
    settings = Settings(smooth=3, smoother="moving", window=(1, 5))
    from_file = configurations(FileRows(path, cache_bytes=1))  # every configuration read again when asked
    in_memory = configurations(FrameRows(load_table(path)))
    assert list(from_file) == list(in_memory) == ["DL zeros (learner.alpha=0.5)", "NASh optimistic",
                                                  "DL zeros (learner.alpha=0.3)"]
    for label, c in in_memory.items():
        other = from_file[label]
        for a, b in ((c.train, other.train), (c.test, other.test)):  # the same rows (categories held per part)
            pd.testing.assert_frame_equal(_text(a), _text(b), check_exact=True)
        assert c.replicates == other.replicates and c.best_run == other.best_run
    assert from_file["DL zeros (learner.alpha=0.5)"].runs == 6  # two seeds of 3 runs pooled
    pd.testing.assert_frame_equal(training_table(from_file, settings), training_table(in_memory, settings))
    pd.testing.assert_frame_equal(table2(from_file, (1, 5)), table2(in_memory, (1, 5)))


def _small_row_groups(tables, tmp_path, monkeypatch):
    """The table written in row groups of 16 rows: most hold one configuration's rows of one phase."""
    import dribble.results

    monkeypatch.setattr(dribble.results, "ROW_GROUP_ROWS", 16)
    path = tmp_path / "episodes.parquet"
    write_sweep_table(path, tables, POOLS, SWEPT)
    return path


def test_a_phase_is_read_from_the_row_groups_that_hold_it_as_every_group_gives_it(tables, tmp_path, monkeypatch):
    path = _small_row_groups(tables, tmp_path, monkeypatch)
    rows, every = FileRows(path), FileRows(path)
    every._phases = {}  # as if no row group's statistics said its phase: every one of the configuration's is read
    assert len(rows._phases) > rows._file.metadata.num_row_groups / 2
    read: list[int] = []
    original = rows._file.read_row_groups

    def recording(groups, **kwargs):
        read.extend(groups)
        return original(groups, **kwargs)

    monkeypatch.setattr(rows._file, "read_row_groups", recording)
    for key in rows._groups:
        rows.replicates(key)  # its first read numbers its replicates over both phases; then a phase is read alone
        for phase in ("train", "test"):
            rows._cache = {"train": type(rows._cache["train"])(), "test": type(rows._cache["test"])()}
            read.clear()
            got, want = rows._rows(key, phase), every._rows(key, phase)
            pd.testing.assert_frame_equal(got, want, check_exact=True)
            for a, b in zip(got.dtypes, want.dtypes):
                assert a == b  # categories and their order included
            assert read and all(rows._phases.get(g, phase) == phase for g in read)  # no row group of the other phase
            other = [g for g in rows._groups[key] if rows._phases.get(g) not in (None, phase)]
            assert other and not set(other) & set(read)


def test_test_rows_stay_while_training_rows_come_and_go_and_large_ones_are_kept_alone(tables, tmp_path, monkeypatch):
    path = _small_row_groups(tables, tmp_path, monkeypatch)
    sizes = FileRows(path)
    train_bytes = {k: int(sizes.train(k).memory_usage(index=True).sum()) for k in sizes._groups}
    rows = FileRows(path, cache_bytes=max(train_bytes.values()) * 3 + 1)  # every training part a third or less
    for key in rows._groups:
        rows.train(key)
    assert set(rows._cache["train"]) == set(rows._groups)  # three parts of a third or less: all kept
    rows._cache["train"].clear()
    rows._cache_bytes["train"] = 1  # training rows read again, one configuration's kept at a time
    for key in rows._groups:
        rows.train(key)
    assert len(rows._cache["train"]) == 1
    assert set(rows._cache["test"]) == set(rows._groups)  # read with their training rows, never pushed out by them
    reads = []
    read = FileRows._read
    monkeypatch.setattr(rows, "_read", lambda key, phase, names: reads.append((key, phase)) or read(rows, key, phase, names))
    for key in rows._groups:
        rows.test(key)
    assert not reads  # Table 2 reads no training rows again
    small = FileRows(path, cache_bytes=max(train_bytes.values()) * 2)  # the largest training part is over a third
    big = max(train_bytes, key=train_bytes.get)
    for key in [k for k in small._groups if k != big] + [big]:
        small.train(key)
    assert list(small._cache["train"]) == [big]  # kept alone: no second large configuration beside it
