"""Result files written atomically: CSV, JSON and YAML (the checkpoint journal: :mod:`railopt.journal`).

Every writer puts the content in a temporary file of the same folder and then
``os.replace``-s it over the target, so a reader (or a run killed half-way)
never sees a half-written file.  Numbers in CSVs carry 12 significant digits;
an unmet criterion leaves empty cells and says why in its ``note`` column.
"""
from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import yaml

__all__ = ["atomic_write", "write_all", "write_text", "write_csv", "write_json", "write_yaml", "json_safe", "CHECKPOINT",
           "CheckpointError", "csv_bytes", "yaml_bytes"]

#: the run's checkpoint journal (:mod:`railopt.journal`)
CHECKPOINT = "checkpoint.journal"


class CheckpointError(Exception):
    """A checkpoint that cannot be used: one line saying why (the file is left as it is)."""


_TMP_NAMES = itertools.count()


def atomic_write(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file of the same folder (created exclusively,
    with the mode the umask gives a new file), ``fsync`` and ``os.replace``; on any failure the
    temporary file is removed and the error raised."""
    path = Path(path)
    made = False
    while True:
        tmp = path.parent / f".{path.name}.{os.getpid()}.{next(_TMP_NAMES)}.{os.urandom(4).hex()}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
            break
        except FileExistsError:
            continue
        except FileNotFoundError:           # the folder first (tried only when missing)
            if made:
                raise
            path.parent.mkdir(parents=True, exist_ok=True)
            made = True
    try:
        try:
            write_all(fd, data)
            os.fsync(fd)
        except BaseException:
            with contextlib.suppress(OSError):
                os.close(fd)
            raise
        os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def write_all(fd: int, data: bytes) -> None:
    """``os.write`` until all of ``data`` is written (a write may take only part of it)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, text.encode())


#: the CSVs' number format (pandas' ``float_format``)
FLOAT_FORMAT = "%.12g"
#: characters that make Python's csv writer quote a field (``QUOTE_MINIMAL``), and the control characters
_QUOTED = frozenset(',"\r\n') | frozenset(chr(c) for c in range(32))


def csv_bytes(df: pd.DataFrame) -> bytes:
    """The bytes :func:`write_csv` writes: 12 significant digits, no index column; pandas' ``to_csv``
    (:func:`_number_csv` where every column is a float, integer or boolean NumPy column)."""
    out = _number_csv(df)
    return out if out is not None else df.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n").encode()


def _number_csv(df: pd.DataFrame) -> bytes | None:
    """What ``df.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\\n")`` gives for a table of
    at least two float64, int64 or bool NumPy columns whose names need no quotes, without its per-value
    machinery: each float ``FLOAT_FORMAT % v`` and NaN empty (pandas' ``FloatArrayFormatter`` with its
    default ``na_rep``), each integer or boolean ``str(v)`` (its object values, as the csv writer writes
    them); ``None`` for any other table (``tests/test_results.py`` compares the two)."""
    names = list(df.columns)
    if len(names) < 2 or not all(type(c) is str and c and _QUOTED.isdisjoint(c) for c in names):
        return None
    arrays = []
    for _, col in df.items():
        if not (isinstance(col.dtype, np.dtype) and col.dtype in (np.float64, np.int64, np.bool_)):
            return None
        arrays.append(col.to_numpy())
    fmt = FLOAT_FORMAT
    columns = [[fmt % v if v == v else "" for v in a.tolist()] if a.dtype == np.float64 else [str(v) for v in a.tolist()]
               for a in arrays]
    lines = [",".join(names)]
    lines.extend(",".join(row) for row in zip(*columns))
    return ("\n".join(lines) + "\n").encode()


def write_csv(path: str | Path, df: pd.DataFrame) -> Path:
    """CSV with 12 significant digits, no index column."""
    return atomic_write(path, csv_bytes(df))


def json_safe(value: Any) -> Any:
    """JSON-safe copy: numpy scalars/arrays -> python, NaN/inf -> None, paths -> str."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str | Path, data: Mapping) -> Path:
    return write_text(path, json.dumps(json_safe(data), indent=2) + "\n")


#: PyYAML's safe dumper on libyaml where the installed PyYAML has it (a quarter of the pure-Python one's
#: time; the same text, ``tests/test_rundir.py``), the pure-Python one otherwise
SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def yaml_bytes(data: Mapping) -> bytes:
    """The bytes :func:`write_yaml` writes (``yaml.safe_dump`` of :func:`json_safe` data, keys in order)."""
    return yaml.dump(json_safe(data), Dumper=SAFE_DUMPER, sort_keys=False).encode()


def write_yaml(path: str | Path, data: Mapping) -> Path:
    return atomic_write(path, yaml_bytes(data))


