"""The JSON form of a solution (SOLUTION_SCHEMA.md): conversion, layout, reading checks, files.

- :func:`jsonable`: a deep copy made of JSON types only (numpy arrays and scalars to lists
  and floats, NaN to ``null``; infinity has no JSON form and is refused, naming its field).
- :func:`dumps`: the text layout of solution.json (nested objects indented, arrays of
  numbers on one line), which other tools read and the tests compare byte for byte.
- ``require``, ``as_mapping``, ``as_number``, ``as_str``, ``float_array``, ``force_array``:
  the reading checks; each error is a :class:`SolutionFormatError` naming the field
  (``samples.forces.board[17]``) and the rule it breaks.
- :func:`write_text_whole`, :func:`read_json`: a file is written whole or not at all
  (temporary file, fsync, rename), and read refusing ``NaN``/``Infinity`` tokens.
"""

from __future__ import annotations

import contextlib
import enum
import json
import logging
import math
import os
import pathlib
import tempfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from models.errors import SolutionFormatError
from optimizer.io.files import make_plain

logger = logging.getLogger(__name__)

SCHEMA = "mcsynth.solution/1"
SOLUTION_FILE = "solution.json"


def format_error(field_name: str, rule: str) -> SolutionFormatError:
    """A :class:`SolutionFormatError` "<field> <rule>" carrying ``field``."""
    return SolutionFormatError(field_name, rule)


# ---------------------------------------------------------------------------
# JSON conversion


def jsonable(obj: Any, where: str, strict: bool = True) -> Any:
    """A deep copy of ``obj`` made of dict/list/str/int/float/bool/None only.

    NaN becomes None. Infinity has no JSON form: with ``strict`` it raises
    :class:`SolutionFormatError` naming ``where``; without, it is kept (for
    comparisons in memory).
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, enum.Enum):
        return jsonable(obj.value, where, strict)
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v) and strict:
            raise format_error(where or "solution", f"is {v}; JSON has no infinity (use null or a bound)")
        return v
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "iub" or (obj.dtype.kind == "f" and np.isfinite(obj).all()):
            return obj.tolist()  # already plain ints, bools and finite floats: nothing to convert
        if obj.dtype.kind == "f" and obj.ndim == 1 and not np.isinf(obj).any():
            return [None if v != v else v for v in obj.tolist()]  # NaN (v != v) becomes None
        return [jsonable(v, f"{where}[{i}]", strict) for i, v in enumerate(obj.tolist())]
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise format_error(where or "solution", f"has a non-string key {key!r}")
            out[key] = jsonable(value, f"{where}.{key}" if where else key, strict)
        return out
    if isinstance(obj, (list, tuple)):
        return [jsonable(v, f"{where}[{i}]", strict) for i, v in enumerate(obj)]
    if isinstance(obj, (pathlib.PurePath,)):
        return str(obj)
    raise format_error(where or "solution", f"holds a {type(obj).__name__}, which has no JSON form")


def _flat(items: Any) -> bool:
    """True where none of ``items`` is a dict or a list (checked once per type, not per item)."""
    return not any(issubclass(kind, (dict, list)) for kind in set(map(type, items)))


def dumps(obj: Any, level: int = 0) -> str:
    """JSON text with nested objects indented and arrays of numbers on one line.

    One number per line would make a solution of a few thousand samples
    unreadable; one line for everything would too.
    """
    pad, inner = " " * level, " " * (level + 1)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        if _flat(obj.values()):
            flat = json.dumps(obj, allow_nan=False)
            if len(flat) <= 100:
                return flat
        items = [f"{inner}{json.dumps(k)}: {dumps(v, level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list):
        kinds = set(map(type, obj))
        if not any(issubclass(kind, dict) for kind in kinds) and (
                not any(issubclass(kind, list) for kind in kinds)
                or all(_flat(v) for v in obj if isinstance(v, list))):
            return json.dumps(obj, allow_nan=False)
        items = [f"{inner}{dumps(v, level + 1)}" for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(obj, allow_nan=False)


# ---------------------------------------------------------------------------
# reading checks (every error names its field)


def require(d: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in d:
        raise format_error(f"{where}.{key}" if where else key, "is missing")
    return d[key]


def as_mapping(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise format_error(where, f"must be an object, got {type(value).__name__}")
    return dict(value)


def as_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise format_error(where, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise format_error(where, f"must be finite, got {v}")
    return v


def as_str(value: Any, where: str, optional: bool = False) -> str | None:
    if value is None and optional:
        return None
    if not isinstance(value, str):
        raise format_error(where, f"must be a string, got {value!r}")
    return value


def float_array(value: Any, where: str) -> np.ndarray:
    """A list of numbers (null read as NaN) as a float array (N,)."""
    if isinstance(value, np.ndarray):
        return np.asarray(value, dtype=float).reshape(-1)
    if not isinstance(value, (list, tuple)):
        raise format_error(where, f"must be a list of numbers, got {type(value).__name__}")
    out = np.empty(len(value))
    for i, v in enumerate(value):
        if v is None:
            out[i] = np.nan
        elif isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise format_error(f"{where}[{i}]", f"must be a number or null, got {v!r}")
        else:
            out[i] = float(v)
    return out


def force_array(value: Any, where: str) -> np.ndarray:
    """A list of [fx, fz] pairs as a float array (N, 2)."""
    if isinstance(value, np.ndarray):
        return np.asarray(value, dtype=float)
    if not isinstance(value, (list, tuple)):
        raise format_error(where, f"must be a list of [fx, fz] pairs, got {type(value).__name__}")
    out = np.empty((len(value), 2))
    for i, pair in enumerate(value):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise format_error(f"{where}[{i}]", f"must be a pair [fx, fz], got {pair!r}")
        out[i] = float_array(list(pair), f"{where}[{i}]")
    return out

# ---------------------------------------------------------------------------
# files


def write_text_whole(target: pathlib.Path, text: str) -> pathlib.Path:
    """Write ``text`` to ``target`` whole or not at all; return ``target``.

    The text goes to a temporary file in the same folder, is fsynced and moved over the
    target with :func:`os.replace`; on any exception the temporary file is removed and the
    target is untouched (absent, or its previous content).
    """
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        make_plain(tmp_name)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise
    # Make the rename itself durable; not every platform can open a folder.
    with contextlib.suppress(OSError):
        dir_fd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    logger.info("wrote %s", target)
    return target


def read_json(source: pathlib.Path) -> Any:
    """The JSON value in ``source``; a file that cannot be read, is not JSON or holds
    NaN/Infinity tokens raises :class:`SolutionFormatError` naming the file."""

    def reject(token: str) -> Any:
        raise format_error(str(source), f"holds the token {token}, which is not JSON (write null)")

    try:
        text = source.read_text(encoding="utf-8")
    except OSError as err:
        raise format_error(str(source), f"cannot be read: {err.strerror or err}") from err
    try:
        return json.loads(text, parse_constant=reject)
    except json.JSONDecodeError as err:
        raise format_error(str(source), f"is not JSON: {err.msg} at line {err.lineno}") from err
