"""Files a job writes: tables (parquet, csv), policies (npz), job records (json).

Every file is written to a temporary name and renamed into place, so a killed job never leaves a
file that reads as complete. Policies and tables carry a header: their kind, a schema version and
the config that made them, plus what the content must look like (array shapes, table columns and
rows). Loading a truncated, corrupted, foreign or newer file fails with :class:`ResultFileError`:
zip CRCs guard a policy's arrays, parquet page checksums a table's data, the header the rest.
Nothing is ever unpickled: a policy holding an object array is refused before it is read.
"""
from __future__ import annotations

import contextlib
import errno
import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

UMASK = os.umask(0)
os.umask(UMASK)  # read once: the process's umask for result files

SCHEMA_VERSION = 2  # 2: headers describe the content (array shapes, table columns and rows); 1 did not
POLICY_KIND = "dribble-policy"
TABLE_KIND = "dribble-episodes"
META = "__meta__"  # the policy header's member in the npz
MAX_POLICY_BYTES = 1 << 30  # uncompressed; the paper profile's largest policy is under 1 MB


class ResultFileError(ValueError):
    """A stored file that cannot be trusted: truncated, corrupted, foreign or from a newer version."""


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place.

    An OSError (disk full, a read-only folder) names ``path``, whichever call raised it.
    """
    with atomic_writer(path) as f:
        f.write(data)


@contextlib.contextmanager
def atomic_writer(path: Path):
    """A binary file to write ``path`` through: a temporary file beside it, renamed into place when
    the block ends without an error (and removed when it does not). For files too large to build
    in memory first; an OSError names ``path`` (one raised inside the block that names another
    file, written there too, keeps that file's name)."""
    path = Path(path)
    tmp = None
    inside = False
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.fchmod(fd, 0o666 & ~UMASK)  # mkstemp's 0600 would hide results from a cluster's other users
        with os.fdopen(fd, "wb") as f:
            inside = True
            yield f
            inside = False
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename != str(path) and not (inside and e.filename is not None):
            raise type(e)(e.errno, e.strerror or str(e), str(path)) from e
        raise


def file_digest(path: Path) -> dict[str, Any]:
    """``{"bytes": size, "sha256": hex}`` of a file, as job records keep them for the files they vouch for."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return {"bytes": size, "sha256": h.hexdigest()}


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def _why(e: BaseException) -> str:
    """A library's reason, as one short line."""
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text[:160]}{'...' if len(text) > 160 else ''}"


def _check_header(path: Path, meta: Any, kind: str) -> dict:
    if not isinstance(meta, dict) or meta.get("kind") != kind:
        found = meta.get("kind") if isinstance(meta, dict) else None
        raise ResultFileError(f"{path}: not a {kind} file (its header names kind={found!r})")
    version = meta.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ResultFileError(f"{path}: corrupted header (schema_version={version!r}, expected an integer >= 1)")
    if version > SCHEMA_VERSION:
        raise ResultFileError(f"{path}: schema version {version} is newer than this dribble's {SCHEMA_VERSION}; "
                              "upgrade dribble to read it")
    return meta


# -- policies (npz) -------------------------------------------------------------------------------

def save_policy(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Learned tables plus a header (kind, schema version, config, shapes) as one ``.npz``."""
    atomic_write_bytes(path, policy_bytes(arrays, meta))


def policy_bytes(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> bytes:
    """The ``.npz`` file :func:`save_policy` writes, as bytes (compressed once for several copies)."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    for k, v in arrays.items():
        if v.dtype.hasobject:  # numpy would pickle it, and loading refuses pickles
            raise TypeError(f"policy array {k!r} has dtype {v.dtype}; only plain numeric arrays are stored")
    if META in arrays:
        raise ValueError(f"{META!r} is reserved for the policy header")
    header = {"kind": POLICY_KIND, "schema_version": SCHEMA_VERSION, **meta,
              "arrays": {k: {"dtype": v.dtype.str, "shape": list(v.shape)} for k, v in arrays.items()}}
    buf = io.BytesIO()
    np.savez_compressed(buf, **{META: np.array(json.dumps(header, sort_keys=True, default=str))}, **arrays)
    return buf.getvalue()


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an npz; raises on anything that is not plain numeric ``.npy`` members."""
    if not Path(path).exists():  # zipfile would call a missing file "not a zip archive"
        raise FileNotFoundError(errno.ENOENT, "no such file", str(path))
    if not zipfile.is_zipfile(path):
        raise ResultFileError(f"{path}: not a readable policy file (not a zip archive; truncated or foreign?)")
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        if sum(i.file_size for i in infos) > MAX_POLICY_BYTES:
            raise ResultFileError(f"{path}: not a dribble policy (unpacks to more than {MAX_POLICY_BYTES} bytes)")
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise ResultFileError(f"{path}: not a dribble policy (member {info.filename!r} is not an array)")
            with zf.open(info) as f:
                version = np.lib.format.read_magic(f)
                read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
                    np.lib.format.read_array_header_2_0  # 3.0 differs from 2.0 only in the text encoding
                _, _, dtype = read_header(f)
            if dtype.hasobject:
                raise ResultFileError(f"{path}: refused: array {info.filename[:-4]!r} holds pickled Python objects "
                                      "(dribble never unpickles)")
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def load_policy(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the header of a policy written by :func:`save_policy`."""
    path = Path(path)
    try:
        arrays = _read_npz(path)
    except (FileNotFoundError, ResultFileError):
        raise
    except Exception as e:  # anything failing while parsing means the file cannot be trusted
        raise ResultFileError(f"{path}: not a readable policy file ({_why(e)})") from None
    if META not in arrays:
        raise ResultFileError(f"{path}: not a dribble policy (no header)")
    raw = arrays.pop(META)
    try:
        meta = json.loads(str(raw)) if raw.dtype.kind == "U" and raw.ndim == 0 else None
    except json.JSONDecodeError as e:
        raise ResultFileError(f"{path}: corrupted policy header ({_why(e)})") from None
    meta = _check_header(path, meta, POLICY_KIND)
    expected = meta.get("arrays")
    found = {k: {"dtype": v.dtype.str, "shape": list(v.shape)} for k, v in arrays.items()}
    if meta["schema_version"] >= 2 and expected != found:
        raise ResultFileError(f"{path}: corrupted policy (its arrays {found} differ from its header's {expected})")
    return arrays, meta


# -- tables (parquet) -----------------------------------------------------------------------------

# The writer encodes a row group in memory (its text decoded, a dictionary per column): 16k rows hold
# that to about 10 MB, where 64k rows cost 40 MB at the end of a 100-run job, and one group of a
# 100-run paper sweep's 2.8 million rows cost more than the table itself. Files are 2.5 % larger.
ROW_GROUP_ROWS = 16384
CSV_CHUNK_ROWS = 100_000


def save_table(path: Path, df: pd.DataFrame, meta: dict[str, Any] | None = None, csv: bool = False,
               text: tuple[str, ...] = ()) -> None:
    """A tidy table as parquet (header with schema version and config in its metadata), optionally also csv.

    ``text`` names categorical columns that are written as text: a job holds its shared columns as
    categories (a byte a row instead of a string), and its file has them as the strings they are.
    The table goes to the file one row group at a time, never whole and never through a buffer."""
    with table_writer(path, df, len(df), meta, csv, text) as write:
        write(df)


@contextlib.contextmanager
def table_writer(path: Path, prototype: pd.DataFrame, rows: int, meta: dict[str, Any] | None = None,
                 csv: bool = False, text: tuple[str, ...] = (), parts_differ: bool = False):
    """Write a table of ``rows`` rows in parts: yields ``write(part)``, which appends the part's rows one
    row group at a time (a collection writes its jobs' tables one after the other, never all of them
    in memory). The file's columns and types are ``prototype``'s (a frame of those columns whose dtypes
    cover every part's: a categorical where any part has one, a float where a part has NaN), and
    every part's are cast to them (``parts_differ``: parts may hold other categories than the prototype's,
    so a categorical's indices are made wide enough for any number); the file is in place, with ``rows``
    checked, when the block ends."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _arrow_schema(prototype, text, parts_differ)
    header = {"kind": TABLE_KIND, "schema_version": SCHEMA_VERSION, **(meta or {}),
              "columns": list(schema.names), "rows": int(rows), "schema_sha256": _schema_digest(schema)}
    schema = schema.with_metadata({**(schema.metadata or {}), b"dribble": json.dumps(header, default=str).encode()})
    written = 0
    with contextlib.ExitStack() as files:
        f = files.enter_context(atomic_writer(path))
        writer = files.enter_context(pq.ParquetWriter(f, schema, write_page_checksum=True,
                                                      memory_pool=pa.system_memory_pool()))
        text_file = files.enter_context(atomic_writer(Path(path).with_suffix(".csv"))) if csv else None

        def write(part) -> None:
            """Append ``part``: a frame, or arrow rows that cast themselves to the file's schema a row group
            at a time (``sweep_table.ArrowRows``; no text copy)."""
            nonlocal written
            if hasattr(part, "arrow_row_groups"):
                if text_file is not None:
                    raise ValueError(f"{path}: a text copy is written from frames, not arrow rows")
                groups = part.arrow_row_groups(ROW_GROUP_ROWS)
            else:
                groups = _row_groups(part, schema)
            for group in groups:
                if group.schema != write.schema:
                    raise ValueError(f"{path}: a row group's columns or types are not the file's")
                writer.write_table(group.replace_schema_metadata(schema.metadata))  # the writer's schema has the header
                pa.default_memory_pool().release_unused()  # its allocator keeps freed pages: a row group's, over and over
            if text_file is not None:  # streamed in chunks: 100 runs of the paper are 800 MB of text
                part.to_csv(text_file, index=False, header=written == 0, chunksize=CSV_CHUNK_ROWS)
            written += len(part)

        write.schema = schema.remove_metadata()  # the file's columns and types, for parts made as arrow
        yield write
        if written != rows:
            raise ValueError(f"{path}: {written} rows written of the {rows} the table was declared with")


def _arrow_schema(prototype: pd.DataFrame, text: tuple[str, ...], wide: bool = False):
    """The file's arrow schema for frames like ``prototype``: its columns typed as pandas types them, the
    ``text`` ones (categoricals) typed and described (pandas' metadata) as text columns, and (``wide``)
    a categorical's indices wide enough for any number of categories."""
    import pyarrow as pa

    whole = pa.Schema.from_pandas(prototype, preserve_index=False)
    metadata = whole.metadata
    if text:
        as_text = pa.Schema.from_pandas(prototype[list(text)].iloc[:1].astype({c: pd.Series([""]).dtype for c in text}),
                                        preserve_index=False)
        metadata = _described_as(metadata, as_text.metadata)
    fields = []
    for f in whole:
        if f.name in text:
            f = as_text.field(f.name)
        elif wide and pa.types.is_dictionary(f.type):
            f = f.with_type(pa.dictionary(pa.int32(), f.type.value_type))
        fields.append(f)
    return pa.schema(fields, metadata=metadata)


def _row_groups(df: pd.DataFrame, schema):
    """``df`` as arrow tables of :data:`ROW_GROUP_ROWS` rows (at least one table) of the file's ``schema``:
    each column cast to the file's type (text decoded from its categories by arrow, not through a
    Python string a row; a slice's column of None alone, typed null, to the file's type)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    pool = pa.system_memory_pool()  # malloc's: it returns a row group's strings once freed
    for start in range(0, max(len(df), 1), ROW_GROUP_ROWS):
        part = pa.Table.from_pandas(df.iloc[start:start + ROW_GROUP_ROWS], preserve_index=False)
        yield pa.Table.from_arrays([part.column(f.name) if part.schema.field(f.name).type == f.type
                                    else pc.cast(part.column(f.name), f.type, memory_pool=pool) for f in schema],
                                   schema=schema)
        del part


def _described_as(metadata: dict, other: dict) -> dict:
    """Schema metadata whose pandas description of each column ``other`` describes is ``other``'s."""
    pandas, columns = json.loads(metadata[b"pandas"]), json.loads(other[b"pandas"])["columns"]
    by_name = {c["name"]: c for c in columns}
    pandas["columns"] = [by_name.get(c["name"], c) for c in pandas["columns"]]
    return {**metadata, b"pandas": json.dumps(pandas).encode()}


def _schema_digest(table) -> str:  # a table, or a schema
    """Column types and pandas' own metadata (dtypes, categories): parquet's page checksums cover neither.

    Parquet reads a ``large_string`` back as ``string``; the digest does not tell them apart.
    """
    schema = getattr(table, "schema", table)
    types = ",".join(str(t).replace("large_", "") for t in schema.types)
    return hashlib.sha256(types.encode() + b"\0" + (schema.metadata or {}).get(b"pandas", b"")).hexdigest()


def _table_header(path: Path, metadata: dict | None) -> dict:
    raw = (metadata or {}).get(b"dribble")
    if raw is None:
        raise ResultFileError(f"{path}: not a dribble table (no header)")
    try:
        meta = json.loads(raw)
    except ValueError as e:  # also a header that is not UTF-8
        raise ResultFileError(f"{path}: corrupted table header ({_why(e)})") from None
    return _check_header(path, meta, TABLE_KIND)


def table_meta(path: Path) -> dict[str, Any]:
    """The header of a table (kind, schema version, config, columns, rows) without reading its data."""
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        schema = pq.read_schema(path)
    except FileNotFoundError:
        raise
    except Exception as e:
        raise ResultFileError(f"{path}: not a readable table ({_why(e)})") from None
    return _table_header(path, schema.metadata)


def load_table(path: Path, categories: tuple[str, ...] = ()) -> pd.DataFrame:
    """A table written by :func:`save_table`, its page checksums and header checked. ``categories``: text
    columns read as categoricals (their categories sorted, as ``astype("category")`` makes them) without
    a Python string a row."""
    table, wanted = load_arrow_table(path, categories)
    try:
        df = table.to_pandas()
    except Exception as e:  # pandas' own metadata damaged
        raise ResultFileError(f"{path}: corrupted table ({_why(e)})") from None
    for c in wanted:
        df[c] = df[c].cat.reorder_categories(sorted(df[c].cat.categories))
    return df


def load_arrow_table(path: Path, categories: tuple[str, ...] = ()):
    """A table written by :func:`save_table` as arrow holds it, its page checksums and header checked (what
    :func:`load_table` reads), and the names of the ``categories`` it read as dictionaries: those the file
    holds as text, whose categories :func:`load_table` then sorts."""
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        stored = pq.read_schema(path) if categories else None  # the types the header's digest is of
        wanted = [c for c in categories if c in stored.names and not pa_is_dictionary(stored.field(c).type)] \
            if categories else []
        table = pq.read_table(path, page_checksum_verification=True, read_dictionary=wanted or None)
        if not wanted:
            stored = table
    except FileNotFoundError:
        raise
    except Exception as e:  # anything failing while parsing means the file cannot be trusted
        raise ResultFileError(f"{path}: not a readable table ({_why(e)})") from None
    meta = _table_header(path, table.schema.metadata)
    if meta["schema_version"] >= 2 and (meta.get("columns") != table.column_names
                                        or meta.get("rows") != table.num_rows
                                        or meta.get("schema_sha256") != _schema_digest(stored)):
        raise ResultFileError(f"{path}: corrupted table (its {table.num_rows} rows of {table.column_names} "
                              f"or their types differ from its header's {meta.get('rows')} rows of {meta.get('columns')})")
    return table, wanted


def pa_is_dictionary(arrow_type) -> bool:
    import pyarrow as pa

    return pa.types.is_dictionary(arrow_type)


# -- job records (json) ---------------------------------------------------------------------------

# -- a policy file a job tests (evaluate.policy) ---------------------------------------------------

def load_evaluate_policy(cfg, learner) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and header of ``evaluate.policy``, refused (one :class:`ConfigError` line) unless
    it is a dribble policy of this job's learner with the same layout (features, action grids)."""
    from .config import ConfigError

    key, value = "evaluate.policy", cfg.evaluate.policy
    if not cfg.evaluate.enabled:
        raise ConfigError(key, value, "null unless evaluate.enabled=true (the test protocol is what it is for)")
    if not learner.trains():
        raise ConfigError(key, value, f"null with learner {learner.plugin_name}, which has no tables to load")
    if not Path(value).is_file():
        raise ConfigError(key, value, "a policy file (policies/run_R.npz of a job, or one written by "
                                      "dribble-import); there is no such file")
    try:
        arrays, meta = load_policy(Path(value))
    except (OSError, ResultFileError) as e:
        raise ConfigError(key, value, f"a readable dribble policy file ({e})") from None
    theirs = (meta.get("config") or {}).get("learner", {}).get("name") if isinstance(meta.get("config"), dict) else None
    if theirs != learner.plugin_name:
        raise ConfigError(key, value, f"a policy of this job's learner {learner.plugin_name} "
                                      f"(the file's is {theirs!r}; set learner= or method= to match)")
    for name, ours in learner.policy().items():
        ours = np.asarray(ours)
        got = arrays.get(name)
        if got is None or got.shape != ours.shape or (name != "W" and not np.array_equal(got, ours)):
            what = "missing" if got is None else f"shape {list(got.shape)}" if got.shape != ours.shape else "other values"
            raise ConfigError(key, value, f"tables laid out as this job's learner ({name!r}: {what} in the file, "
                                          f"this learner has shape {list(ours.shape)}; features and action grids "
                                          "must match)")
        # refused now, not after the test episodes: the values must be real, finite numbers of the learner's kind
        if got.dtype.kind not in "iuf" or (ours.dtype.kind == "f" and got.dtype.kind != "f"):
            raise ConfigError(key, value, f"tables of real numbers ({name!r} is {got.dtype} in the file, this learner's "
                                          f"is {ours.dtype})")
        if got.dtype.kind == "f" and not np.isfinite(got).all():
            raise ConfigError(key, value, f"finite tables ({name!r} holds {int((~np.isfinite(got)).sum())} NaN or "
                                          "infinite values)")
    return arrays, meta


def write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")


def read_json(path: Path) -> Any:
    with open(path) as f:
        return json.load(f)
