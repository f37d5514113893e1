"""Stored policies and tables: versioned, carrying their config, refused when they cannot be trusted.

Every way a file can go wrong (truncated, a flipped byte, foreign, newer, a pickle inside) must end
in :class:`ResultFileError`, never in a wrong table, another exception or unpickled code.
"""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from omegaconf import OmegaConf

from dribble import results
from dribble.identity import plugin_container
from dribble.job import Job
from dribble.results import (POLICY_KIND, SCHEMA_VERSION, TABLE_KIND, ResultFileError, atomic_write_bytes,
                             load_policy, load_table, save_policy, save_table, table_meta)

ARRAYS = {"W": np.random.default_rng(0).random((3, 20, 5)), "train_stats": np.random.default_rng(1).random((30, 7))}
TABLE = pd.DataFrame({"episode": np.arange(1, 41), "t_dp": np.random.default_rng(2).random(40),
                      "termination": pd.Categorical(["goal", "ball_lost"] * 20)})


@pytest.fixture
def policy(tmp_path) -> Path:
    path = tmp_path / "run_0.npz"
    save_policy(path, ARRAYS, {"config": {"learner": {"alpha": 0.5}}, "seed": 3})
    return path


@pytest.fixture
def table(tmp_path) -> Path:
    path = tmp_path / "episodes.parquet"
    save_table(path, TABLE, {"config": {"runs": 2}})
    return path


def npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # numpy's own writer, pickling allowed
    return buf.getvalue()


def header(**fields) -> np.ndarray:
    return np.array(json.dumps({"kind": POLICY_KIND, "schema_version": SCHEMA_VERSION, **fields}))


# -- what a file carries ------------------------------------------------------------------------------

def test_policy_round_trip_with_header(policy):
    arrays, meta = load_policy(policy)
    assert sorted(arrays) == sorted(ARRAYS)
    for k, v in ARRAYS.items():
        np.testing.assert_array_equal(arrays[k], v)
    assert meta["kind"] == POLICY_KIND and meta["schema_version"] == SCHEMA_VERSION
    assert meta["config"] == {"learner": {"alpha": 0.5}} and meta["seed"] == 3


def test_table_round_trip_with_header(table):
    pd.testing.assert_frame_equal(load_table(table), TABLE)
    meta = table_meta(table)
    assert (meta["kind"], meta["schema_version"], meta["config"]) == (TABLE_KIND, SCHEMA_VERSION, {"runs": 2})
    assert meta["rows"] == len(TABLE) and meta["columns"] == list(TABLE.columns)


def one_write(path: Path, df: pd.DataFrame, header: dict) -> bytes:
    """The table as one pyarrow write of the whole frame: what the row-group-wise writer must equal."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    header = {**header, "columns": list(table.column_names), "rows": table.num_rows,
              "schema_sha256": results._schema_digest(table)}
    table = table.replace_schema_metadata({**table.schema.metadata, b"dribble": json.dumps(header).encode()})
    pq.write_table(table, path, write_page_checksum=True, row_group_size=results.ROW_GROUP_ROWS)
    return path.read_bytes()


def test_a_table_written_row_group_by_row_group_is_one_write_of_it(tmp_path):
    """Three row groups; a column None in all of the first (a slice alone would type it null)."""
    n = 2 * results.ROW_GROUP_ROWS + 10
    rng = np.random.default_rng(4)
    df = pd.DataFrame({"method": "DL zeros", "run": np.repeat(np.arange(3), [n - 20, 10, 10]),
                       "late": pd.Series([None] * (n - 5) + ["x"] * 5, dtype=object), "t_dp": rng.random(n),
                       "termination": pd.Categorical(rng.choice(["goal", "ball_lost"], n))})
    header = {"kind": TABLE_KIND, "schema_version": SCHEMA_VERSION, "job": 1}
    save_table(tmp_path / "rows.parquet", df, {"job": 1})
    assert pq.ParquetFile(tmp_path / "rows.parquet").metadata.num_row_groups == 3
    assert (tmp_path / "rows.parquet").read_bytes() == one_write(tmp_path / "one.parquet", df, header)
    loaded = load_table(tmp_path / "rows.parquet")
    pd.testing.assert_frame_equal(loaded.drop(columns="late"), df.drop(columns="late"))
    assert loaded["late"].iloc[:n - 5].isna().all() and loaded["late"].iloc[n - 5:].tolist() == ["x"] * 5

    # held as categories, written as text: the same file as the text columns give
    held = df.astype({"method": "category"})
    save_table(tmp_path / "held.parquet", held, {"job": 1}, text=("method",))
    assert (tmp_path / "held.parquet").read_bytes() == (tmp_path / "one.parquet").read_bytes()


def test_a_job_writes_its_config_into_policies_and_tables(compose_config, tmp_path):
    cfg = compose_config("learner.episodes=2", "runs=1", "figures=false", f"store={tmp_path / 'store'}")
    Job(cfg, tmp_path / "job").run()
    expected = plugin_container(cfg)
    stored = list((tmp_path / "store").glob("*/run_0.npz"))
    assert len(stored) == 1
    for path in (tmp_path / "job" / "policies" / "run_0.npz", stored[0]):
        _, meta = load_policy(path)
        assert meta["schema_version"] == SCHEMA_VERSION
        assert meta["config"] == expected and meta["seed"] == cfg.seed and meta["run"] == 0
        assert OmegaConf.load(path.with_suffix(".yaml")).learner.episodes == 2  # the full config beside it
    meta = table_meta(tmp_path / "job" / "episodes.parquet")
    assert meta["schema_version"] == SCHEMA_VERSION
    assert meta["config"] == OmegaConf.to_container(cfg, resolve=True)


# -- files that cannot be trusted ------------------------------------------------------------------------

@pytest.mark.faults
@pytest.mark.parametrize("keep", [0, 10, 0.5, -1])
def test_truncated_files_are_refused(policy, table, keep):
    for path, load in ((policy, load_policy), (table, load_table)):
        data = path.read_bytes()
        n = int(len(data) * keep) if isinstance(keep, float) else keep % len(data)
        path.write_bytes(data[:n])
        with pytest.raises(ResultFileError, match=str(path)):
            load(path)


@pytest.mark.faults
@pytest.mark.parametrize("kind", ["policy", "table", "text_as_categories"])
def test_a_flipped_byte_is_refused_or_harmless(policy, tmp_path, kind):
    """No single corrupted byte gives different data: the loader refuses, or the byte did not matter
    (``text_as_categories``: a text column read straight into categories, as a collection reads a job's)."""
    path = policy if kind == "policy" else tmp_path / "episodes.parquet"
    if kind != "policy":
        save_table(path, TABLE, {"config": {"runs": 2}}, text=("termination",) if kind != "table" else ())
    data = path.read_bytes()
    refused = 0
    for i in range(0, len(data), 3):
        damaged = bytearray(data)
        damaged[i] ^= 0x5A
        path.write_bytes(bytes(damaged))
        try:
            loaded = load_policy(path) if kind == "policy" else load_table(
                path, categories=("termination",) if kind != "table" else ())
        except ResultFileError:
            refused += 1
            continue
        if kind == "policy":
            arrays, meta = loaded
            assert all(np.array_equal(arrays[k], v) for k, v in ARRAYS.items()) and meta["seed"] == 3
        else:
            pd.testing.assert_frame_equal(loaded, TABLE)
    assert refused > len(data) // 3 // 2  # most bytes matter


def test_foreign_npz_is_refused(tmp_path):
    cases = {
        "no_header": npz_bytes(x=np.arange(3)),
        "other_kind": npz_bytes(__meta__=np.array(json.dumps({"kind": "weights", "schema_version": 1}))),
        "header_not_json": npz_bytes(__meta__=np.array("hello")),
        "header_not_text": npz_bytes(__meta__=np.arange(3)),
        "version_not_int": npz_bytes(__meta__=header(schema_version="1")),
        "not_a_zip": b"PK but not really a zip archive",
    }
    for name, data in cases.items():
        path = tmp_path / f"{name}.npz"
        path.write_bytes(data)
        with pytest.raises(ResultFileError, match=str(path)):
            load_policy(path)


def test_arrays_that_differ_from_the_header_are_refused(tmp_path):
    path = tmp_path / "edited.npz"
    path.write_bytes(npz_bytes(__meta__=header(arrays={"W": {"dtype": "<f8", "shape": [3, 2]}}), W=np.zeros((3, 3))))
    with pytest.raises(ResultFileError, match="differ from its header"):
        load_policy(path)


def test_foreign_parquet_is_refused(tmp_path):
    plain = tmp_path / "plain.parquet"
    TABLE.to_parquet(plain)  # a valid parquet file, not ours
    with pytest.raises(ResultFileError, match="not a dribble table"):
        load_table(plain)
    other = tmp_path / "other.parquet"
    table = pa.Table.from_pandas(TABLE).replace_schema_metadata(
        {b"dribble": json.dumps({"kind": "dribble-weights", "schema_version": 1}).encode()})
    pq.write_table(table, other)
    with pytest.raises(ResultFileError, match="not a dribble-episodes file"):
        load_table(other)


def test_newer_files_are_refused(tmp_path, monkeypatch):
    policy, table = tmp_path / "p.npz", tmp_path / "t.parquet"
    monkeypatch.setattr(results, "SCHEMA_VERSION", SCHEMA_VERSION + 1)
    save_policy(policy, ARRAYS, {})
    save_table(table, TABLE)
    monkeypatch.undo()
    for path, load in ((policy, load_policy), (table, load_table)):
        with pytest.raises(ResultFileError, match=rf"schema version {SCHEMA_VERSION + 1} is newer than this dribble's"):
            load(path)


def test_version_1_files_still_load(tmp_path):
    path = tmp_path / "v1.npz"
    path.write_bytes(npz_bytes(__meta__=header(schema_version=1, config={}), W=np.ones((3, 2, 2))))
    arrays, meta = load_policy(path)
    assert meta["schema_version"] == 1 and arrays["W"].shape == (3, 2, 2)


# -- nothing is unpickled ---------------------------------------------------------------------------

class Witness:
    """Unpickling one of these creates a file: the proof that a pickle ran."""

    def __init__(self, path: Path):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


@pytest.mark.parametrize("member", ["W", "__meta__"])
def test_a_pickled_object_array_is_refused_unread(tmp_path, member):
    witness = tmp_path / "unpickled"
    arrays = {"__meta__": header(), "W": np.zeros((3, 2, 2))}
    arrays[member] = np.array([Witness(witness)], dtype=object)
    path = tmp_path / "pickled.npz"
    path.write_bytes(npz_bytes(**arrays))
    with pytest.raises(ResultFileError, match=rf"refused: array '{member}' holds pickled Python objects"):
        load_policy(path)
    assert not witness.exists()


def test_a_bare_pickle_is_refused_unread(tmp_path):
    import pickle

    witness = tmp_path / "unpickled"
    path = tmp_path / "policy.npz"
    path.write_bytes(pickle.dumps(Witness(witness)))
    with pytest.raises(ResultFileError, match="not a zip archive"):
        load_policy(path)
    assert not witness.exists()


def test_object_arrays_are_never_written(tmp_path):
    with pytest.raises(TypeError, match="only plain numeric arrays"):
        save_policy(tmp_path / "p.npz", {"W": np.array([{"a": 1}], dtype=object)}, {})
    assert not (tmp_path / "p.npz").exists()


# -- atomic writes --------------------------------------------------------------------------------------

@pytest.mark.faults
def test_a_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "job.json"
    path.write_text("old")
    with pytest.raises(TypeError):
        atomic_write_bytes(path, "not bytes")  # fails inside the write
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["job.json"]  # no temporary file left behind
