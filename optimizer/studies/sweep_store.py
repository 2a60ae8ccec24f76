"""The cells of a sweep: columnar batches, the SQLite store, the exported tables.

A *cell* is one evaluation of a sweep (docs/physics.md §8): a combination of swept
problem fields (a *group*, identified by :attr:`CellBatch`-independent key, the
hash of the problem, its parameters, the evaluation settings and the code) and
one tension value. Its columns:

=================  ======  ===============================================================
column             unit    meaning
=================  ======  ===============================================================
<parameter>        field's a swept problem field, named as on the command line
tension            N (-)   the tension (with a profile: its scale factor)
feasible           -       true where every margin is >= -1e-6 M g and the reach holds
margin_N           N       the smallest cone or bound margin over the motion (< 0: infeasible)
binding            -       the constraint that sets the margin, "contact:row@t" (LP: "@s=")
status             -       feasible, infeasible, error or the LP's status
key                -       the group's hash: (key, tension) identifies a cell in the store
reach_margin_m     m       the smallest reach margin over the motion (+inf without reach limits)
=================  ======  ===============================================================

Cells never live as one Python object each: they travel as :class:`CellBatch`
(numpy columns, the two text columns dictionary-encoded) from the workers to the
store and from the store to the exports, a batch at a time, so memory does not
grow with the number of cells.

The store (``cells.sqlite``) holds one row per batch (its columns as little-endian
blobs), committed in one transaction: a killed driver or worker loses nothing
committed, and a rerun asks the store which tension values of each group are
there and computes only the others (:meth:`CellStore.stored_tensions`).

Exports (:func:`write_tables`): ``cells.parquet`` (Apache Parquet: pandas, polars,
DuckDB and pyarrow read it directly; the text columns are dictionary-encoded),
``cells.csv`` and ``cells.json``. :func:`read_cells` and :func:`iter_cells` read a
sweep folder's table back, whichever format it was written in.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import pathlib
import sqlite3
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import SolverError
from optimizer.io.files import make_plain

DB_FILE = "cells.sqlite"
MANIFEST = "sweep.json"
#: Columns after the swept parameters, in table order.
CELL_COLUMNS = ("tension", "feasible", "margin_N", "binding", "status", "key", "reach_margin_m")
#: Export formats by file name.
FORMAT_FILES = {"parquet": "cells.parquet", "csv": "cells.csv", "json": "cells.json"}


# ---------------------------------------------------------------------------
# batches


def _encode(labels: Sequence[str] | np.ndarray) -> tuple[np.ndarray, list[str]]:
    uniq, codes = np.unique(np.asarray(labels, dtype=object).astype(str), return_inverse=True)
    return codes.astype(np.int32), [str(u) for u in uniq]


@dataclass
class CellBatch:
    """Cells of one group in columns (n cells).

    Attributes
    ----------
    tension: [N] (or the profile's scale), (n,) float64, ascending.
    feasible: (n,) bool.
    margin: [N], (n,) float64 (NaN where the cell could not be evaluated).
    binding: (n,) int32 codes into ``binding_labels``.
    status: (n,) int32 codes into ``status_labels``.
    reach: [m], (n,) float64.
    """

    tension: np.ndarray
    feasible: np.ndarray
    margin: np.ndarray
    binding: np.ndarray
    binding_labels: list[str]
    status: np.ndarray
    status_labels: list[str]
    reach: np.ndarray

    def __len__(self) -> int:
        return int(self.tension.size)

    @classmethod
    def from_labels(cls, tension, feasible, margin, binding: Sequence[str], status: Sequence[str], reach) -> CellBatch:
        """A batch from per-cell text labels (encoded here)."""
        b_codes, b_labels = _encode(binding)
        s_codes, s_labels = _encode(status)
        n = len(b_codes)
        return cls(np.asarray(tension, float).reshape(n), np.asarray(feasible, bool).reshape(n),
                   np.asarray(margin, float).reshape(n), b_codes, b_labels, s_codes, s_labels,
                   np.broadcast_to(np.asarray(reach, float), (n,)).copy())

    def take(self, idx: np.ndarray) -> CellBatch:
        return CellBatch(self.tension[idx], self.feasible[idx], self.margin[idx], self.binding[idx],
                         self.binding_labels, self.status[idx], self.status_labels, self.reach[idx])

    @staticmethod
    def concat(batches: Sequence[CellBatch]) -> CellBatch:
        """One batch of several (their label dictionaries merged)."""
        if len(batches) == 1:
            return batches[0]

        def merge(codes_of, labels_of):
            labels = sorted({lab for b in batches for lab in labels_of(b)})
            where = {lab: i for i, lab in enumerate(labels)}
            parts = [np.array([where[lab] for lab in labels_of(b)], np.int32)[codes_of(b)] if len(b) else
                     np.zeros(0, np.int32) for b in batches]
            return np.concatenate(parts), labels

        binding, b_labels = merge(lambda b: b.binding, lambda b: b.binding_labels)
        status, s_labels = merge(lambda b: b.status, lambda b: b.status_labels)
        cat = lambda name: np.concatenate([getattr(b, name) for b in batches])  # noqa: E731
        return CellBatch(cat("tension"), cat("feasible"), cat("margin"), binding, b_labels, status, s_labels,
                         cat("reach"))

    def binding_text(self) -> np.ndarray:
        return np.asarray(self.binding_labels, dtype=object)[self.binding] if len(self) else np.zeros(0, object)

    def status_text(self) -> np.ndarray:
        return np.asarray(self.status_labels, dtype=object)[self.status] if len(self) else np.zeros(0, object)


# ---------------------------------------------------------------------------
# the store


def _blob(a: np.ndarray, dtype: str) -> bytes:
    return np.ascontiguousarray(a, dtype=dtype).tobytes()


# Codes are stored as 1, 2 or 4 bytes each and a reach margin shared by every cell of a
# batch (a prescribed motion's) once: the blob's length tells which.
_CODE_TYPES = {1: "u1", 2: "<u2", 4: "<i4"}


def _codes(codes: np.ndarray) -> bytes:
    top = int(codes.max()) if codes.size else 0
    return _blob(codes, "u1" if top < 256 else "<u2" if top < 65536 else "<i4")


def _uncodes(blob: bytes, n: int) -> np.ndarray:
    return np.frombuffer(blob, _CODE_TYPES[len(blob) // n]).astype(np.int32)


def _reach(reach: np.ndarray) -> bytes:
    same = reach.size > 0 and (np.all(reach == reach[0]) or np.all(np.isnan(reach)))
    return _blob(reach[:1] if same else reach, "<f8")


def _unreach(blob: bytes, n: int) -> np.ndarray:
    values = np.frombuffer(blob, "<f8")
    return np.full(n, values[0]) if values.size == 1 else values


class CellStore:
    """One SQLite file holding every batch of cells ever computed in a sweep folder.

    A batch is one row (its columns as blobs, about 20 bytes a cell), written in one
    transaction, so its cells are there whole or not at all. WAL with
    ``synchronous=NORMAL``: a commit survives a killed process (only a power cut may
    lose the last commits), and a commit costs no fsync, which would otherwise
    dominate closed-form sweeps.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.conn = sqlite3.connect(self.path)
        with self.conn:
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            # checkpoints (the only fsyncs) every 64 MB of log rather than every 4 MB
            self.conn.execute("PRAGMA wal_autocheckpoint=16384")
            self.conn.execute(
                "CREATE TABLE IF NOT EXISTS batches (id INTEGER PRIMARY KEY, grp TEXT NOT NULL, params TEXT, "
                "t_lo REAL, t_hi REAL, n INTEGER, tension BLOB, feasible BLOB, margin BLOB, binding BLOB, "
                "binding_labels TEXT, status BLOB, status_labels TEXT, reach BLOB, computed_at REAL)"
            )
            self.conn.execute("CREATE INDEX IF NOT EXISTS batches_grp ON batches (grp, t_lo)")

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> CellStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def put(self, items: Iterable[tuple[str, dict[str, float], CellBatch]]) -> None:
        """Commit batches (group key, its parameters, cells) in one transaction."""
        now = time.time()
        rows = [
            (key, json.dumps(params, sort_keys=True), float(b.tension.min()), float(b.tension.max()), len(b),
             _blob(b.tension, "<f8"), _blob(b.feasible, "u1"), _blob(b.margin, "<f8"), _codes(b.binding),
             json.dumps(b.binding_labels), _codes(b.status), json.dumps(b.status_labels), _reach(b.reach), now)
            for key, params, b in items if len(b)
        ]
        with self.conn:
            self.conn.executemany(
                "INSERT INTO batches (grp, params, t_lo, t_hi, n, tension, feasible, margin, binding, "
                "binding_labels, status, status_labels, reach, computed_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)

    def has_group(self, key: str) -> bool:
        return self.conn.execute("SELECT 1 FROM batches WHERE grp = ? LIMIT 1", (key,)).fetchone() is not None

    def stored_tensions(self, key: str, lo: float, hi: float) -> np.ndarray:
        """Tension values of group ``key`` in the store within [lo, hi] (unsorted, maybe beyond)."""
        parts = [np.frombuffer(r[0], "<f8") for r in self.conn.execute(
            "SELECT tension FROM batches WHERE grp = ? AND t_lo <= ? AND t_hi >= ?", (key, hi, lo))]
        return np.concatenate(parts) if parts else np.zeros(0)

    def cells(self, key: str, tensions: np.ndarray) -> CellBatch:
        """The stored cells of group ``key`` at ``tensions`` (ascending), in that order.

        Raises
        ------
        SolverError: when some are not in the store.
        """
        lo, hi = float(tensions[0]), float(tensions[-1])
        batches = [
            CellBatch(np.frombuffer(r[0], "<f8"), np.frombuffer(r[1], "u1").astype(bool), np.frombuffer(r[2], "<f8"),
                      _uncodes(r[3], r[8]), json.loads(r[4]), _uncodes(r[5], r[8]), json.loads(r[6]),
                      _unreach(r[7], r[8]))
            for r in self.conn.execute(
                "SELECT tension, feasible, margin, binding, binding_labels, status, status_labels, reach, n "
                "FROM batches WHERE grp = ? AND t_lo <= ? AND t_hi >= ? ORDER BY t_lo", (key, hi, lo))
        ]
        missing = tensions.size
        if batches:
            every = CellBatch.concat(batches)
            order = np.argsort(every.tension, kind="stable")
            sorted_t = every.tension[order]
            pos = np.minimum(np.searchsorted(sorted_t, tensions), max(sorted_t.size - 1, 0))
            found = sorted_t[pos] == tensions
            missing = int(tensions.size - np.count_nonzero(found))
        if missing:
            raise SolverError(f"{missing} cells are missing from the store after the sweep; rerun to resume")
        return every.take(order[pos])


# ---------------------------------------------------------------------------
# exported tables


def _arrow():
    try:  # pyarrow (0.2 s) is loaded by the tables, not by the store
        import pyarrow as pa
    except ImportError:  # a core dependency; say so rather than print a traceback
        raise SolverError("the sweep tables need pyarrow: pip install pyarrow") from None
    return pa


def record_batch(names: Sequence[str], params: Sequence[float], key: str, cells: CellBatch):
    """One pyarrow RecordBatch in table order (parameters, then :data:`CELL_COLUMNS`)."""
    pa = _arrow()
    n = len(cells)
    cols = {name: pa.array(np.full(n, float(v))) for name, v in zip(names, params, strict=True)}
    cols["tension"] = pa.array(cells.tension)
    cols["feasible"] = pa.array(cells.feasible)
    cols["margin_N"] = pa.array(cells.margin)
    cols["binding"] = pa.DictionaryArray.from_arrays(pa.array(cells.binding, pa.int32()),
                                                     pa.array(cells.binding_labels, pa.string()))
    cols["status"] = pa.DictionaryArray.from_arrays(pa.array(cells.status, pa.int32()),
                                                    pa.array(cells.status_labels, pa.string()))
    cols["key"] = pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32)), pa.array([key], pa.string()))
    cols["reach_margin_m"] = pa.array(cells.reach)
    return pa.record_batch(cols)


def schema(names: Sequence[str]):
    pa = _arrow()
    text = pa.dictionary(pa.int32(), pa.string())
    return pa.schema([*((n, pa.float64()) for n in names), ("tension", pa.float64()), ("feasible", pa.bool_()),
                      ("margin_N", pa.float64()), ("binding", text), ("status", text), ("key", text),
                      ("reach_margin_m", pa.float64())])


class _Staged:
    """A file written under a temporary name in its folder, renamed into place by :meth:`commit`."""

    def __init__(self, path: pathlib.Path) -> None:
        self.path = path
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        make_plain(tmp)
        self.tmp = pathlib.Path(tmp)

    def commit(self) -> None:
        os.replace(self.tmp, self.path)

    def discard(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.tmp)


class _ParquetSink:
    ROW_GROUP = 1 << 18

    def __init__(self, path: pathlib.Path, names: Sequence[str]) -> None:
        import pyarrow.parquet as pq  # loaded by the tables, not by the store

        self.staged = _Staged(path)
        self.schema = schema(names)
        # dictionary pages where values repeat (a parameter, the text, a motion's reach);
        # tension and margin are mostly distinct: trying a dictionary on them costs time for nothing
        self.writer = pq.ParquetWriter(self.staged.tmp, self.schema, compression="zstd",
                                       use_dictionary=[*names, "binding", "status", "key", "reach_margin_m"])
        self.pending: list = []
        self.rows = 0

    def add(self, batch) -> None:
        self.pending.append(batch)
        self.rows += batch.num_rows
        if self.rows >= self.ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if self.pending:
            pa = _arrow()
            self.writer.write_table(pa.Table.from_batches(self.pending, self.schema), row_group_size=self.ROW_GROUP)
        self.pending, self.rows = [], 0

    def close(self) -> None:
        self._flush()
        self.writer.close()


class _CsvSink:
    def __init__(self, path: pathlib.Path, names: Sequence[str]) -> None:
        import pyarrow.csv as pc  # loaded by the tables, not by the store

        self.staged = _Staged(path)
        self.writer = pc.CSVWriter(self.staged.tmp, schema(names), write_options=pc.WriteOptions(
            quoting_style="needed", batch_size=1 << 16))

    def add(self, batch) -> None:
        self.writer.write_batch(batch)

    def close(self) -> None:
        self.writer.close()


class _JsonSink:
    """``{"problem", "spec", "tension_unit", "columns", "cells": [one object per line]}``."""

    def __init__(self, path: pathlib.Path, names: Sequence[str], head: dict[str, Any]) -> None:
        self.staged = _Staged(path)
        self.fh = open(self.staged.tmp, "w", encoding="utf-8", newline="")  # noqa: SIM115 (closed in close())
        self.fh.write(json.dumps(head, allow_nan=False)[:-1] + ', "cells": [')
        self.first = True

    def add(self, batch) -> None:
        names = batch.schema.names
        cols = []
        for name in names:
            col = batch.column(name)
            if hasattr(col, "dictionary_decode"):
                col = col.dictionary_decode()
            values = col.to_pylist()
            if col.type.id == _arrow().float64().id:
                values = [v if math.isfinite(v) else None for v in values]
            cols.append(values)
        encode = json.JSONEncoder(allow_nan=False).encode
        lines = [encode(dict(zip(names, row, strict=True))) for row in zip(*cols, strict=True)]
        if lines:
            self.fh.write(("\n" if self.first else ",\n") + ",\n".join(lines))
            self.first = False

    def close(self) -> None:
        self.fh.write("\n]}\n")
        self.fh.close()


def open_sinks(out: pathlib.Path, formats: Sequence[str], names: Sequence[str], head: dict[str, Any]) -> list:
    """Writers of the exported tables, each into a staged file (see :func:`commit_sinks`)."""
    sinks: list = []
    try:
        for fmt in formats:
            path = out / FORMAT_FILES[fmt]
            sinks.append(_ParquetSink(path, names) if fmt == "parquet" else _CsvSink(path, names) if fmt == "csv"
                         else _JsonSink(path, names, head))
    except BaseException:
        discard_sinks(sinks)
        raise
    return sinks


def commit_sinks(sinks: Sequence) -> list[pathlib.Path]:
    for s in sinks:
        s.close()
    for s in sinks:
        s.staged.commit()
    return [s.staged.path for s in sinks]


def discard_sinks(sinks: Sequence) -> None:
    for s in sinks:
        with contextlib.suppress(Exception):
            s.close()
        s.staged.discard()


# ---------------------------------------------------------------------------
# reading a sweep folder back


def read_manifest(folder: str | os.PathLike) -> dict[str, Any]:
    """The folder's ``sweep.json``: problem, spec, columns and units, counts, files."""
    path = pathlib.Path(folder) / MANIFEST
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SolverError(f"{path} cannot be read as a sweep manifest: {exc}") from None


def iter_cells(folder: str | os.PathLike, batch_rows: int = 1 << 16, columns: Sequence[str] | None = None,
               where: dict[str, np.ndarray] | None = None) -> Iterator[dict[str, np.ndarray]]:
    """The cells of a sweep folder in sweep order, ``batch_rows`` at a time.

    Reads the table the sweep exported (``cells.parquet``, else ``cells.csv``, else
    ``cells.json``). Each batch maps a column name (swept parameters, then
    :data:`CELL_COLUMNS`) to a numpy array: floats as float64, ``feasible`` as bool,
    text columns as object arrays of str. ``where``: column name -> values; only the rows
    whose value in each such column is one of them (filtered before any text is decoded).
    """
    folder = pathlib.Path(folder)
    pa = _arrow()
    if (folder / FORMAT_FILES["parquet"]).is_file():
        import pyarrow.parquet as pq  # pyarrow's readers: loaded by the tables, not by the store

        reader = pq.ParquetFile(folder / FORMAT_FILES["parquet"])
        batches = reader.iter_batches(batch_size=batch_rows, columns=list(columns) if columns else None)
    elif (folder / FORMAT_FILES["csv"]).is_file():
        import pyarrow.csv as pc

        convert = pc.ConvertOptions(column_types={"feasible": pa.bool_(), "binding": pa.string(),
                                                  "status": pa.string(), "key": pa.string()},
                                    include_columns=list(columns) if columns else None)
        batches = pc.open_csv(folder / FORMAT_FILES["csv"], read_options=pc.ReadOptions(block_size=1 << 22),
                              convert_options=convert)
    elif (folder / FORMAT_FILES["json"]).is_file():
        doc = json.loads((folder / FORMAT_FILES["json"]).read_text())
        names = list(columns) if columns else doc["columns"]
        rows = doc["cells"]
        sets = {name: set(np.asarray(values, float).tolist()) for name, values in (where or {}).items()}
        for i in range(0, len(rows), batch_rows):
            part = rows[i : i + batch_rows]
            for name, values in sets.items():
                part = [r for r in part if r[name] in values]
            out = {}
            for name in names:
                values = [r[name] for r in part]
                if name in ("binding", "status", "key"):
                    out[name] = np.array(values, dtype=object)
                elif name == "feasible":
                    out[name] = np.array(values, dtype=bool)
                else:
                    out[name] = np.array([math.nan if v is None else v for v in values], dtype=float)
            yield out
        return
    else:
        raise SolverError(f"{folder} holds no sweep table (cells.parquet, cells.csv or cells.json)")
    import pyarrow.compute as pc

    tests = {name: pa.array(np.asarray(values, float)) for name, values in (where or {}).items()}
    for batch in batches:
        for name, value_set in tests.items():
            batch = batch.filter(pc.is_in(batch.column(name), value_set=value_set))
        out = {}
        for name in batch.schema.names:
            col = batch.column(name)
            if pa.types.is_dictionary(col.type):
                col = col.dictionary_decode()
            if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
                out[name] = np.array(col.to_pylist(), dtype=object)
            else:
                out[name] = col.to_numpy(zero_copy_only=False)
        yield out


def read_cells(folder: str | os.PathLike, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """Every cell of a sweep folder as one numpy array per column (see :func:`iter_cells`)."""
    parts = list(iter_cells(folder, columns=columns))
    if not parts:
        return {}
    return {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}
