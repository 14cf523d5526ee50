"""Result files written atomically: CSV, JSON, YAML and the per-generation checkpoint.

Every writer puts the content in a temporary file of the same folder and then
``os.replace``-s it over the target, so a reader (or a run killed half-way)
never sees a half-written file.  Numbers in CSVs carry 12 significant digits;
an unmet criterion leaves empty cells and says why in its ``note`` column.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import json
import math
import os
import struct
import zlib
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import yaml

__all__ = ["atomic_write", "write_text", "write_csv", "write_json", "write_yaml", "save_checkpoint", "checkpoint_bytes",
           "load_checkpoint", "json_safe", "CHECKPOINT", "CheckpointError", "csv_bytes", "checkpoint_digest", "yaml_bytes",
           "MAX_CHECKPOINT_BYTES", "npz_bytes", "npy_bytes", "merged_json"]

CHECKPOINT = "checkpoint.npz"
#: a checkpoint larger than this is not read (it holds a population, a few MB at most)
MAX_CHECKPOINT_BYTES = 1 << 30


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
        except FileNotFoundError:           # the folder first (tried only when missing: a checkpoint a generation)
            if made:
                raise
            path.parent.mkdir(parents=True, exist_ok=True)
            made = True
    try:
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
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


def write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, text.encode())


def csv_bytes(df: pd.DataFrame) -> bytes:
    """The bytes :func:`write_csv` writes: 12 significant digits, no index column."""
    return df.to_csv(index=False, float_format="%.12g", lineterminator="\n").encode()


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


def yaml_bytes(data: Mapping) -> bytes:
    """The bytes :func:`write_yaml` writes."""
    return yaml.safe_dump(json_safe(data), sort_keys=False).encode()


def write_yaml(path: str | Path, data: Mapping) -> Path:
    return atomic_write(path, yaml_bytes(data))


def checkpoint_digest(arrays: Mapping[str, np.ndarray], meta_json: str) -> str:
    """SHA-256 of a checkpoint's content: every array's name, dtype, shape and bytes, then the meta record."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(meta_json.encode())
    return h.hexdigest()


def merged_json(head: str, more: Mapping[str, Any]) -> str:
    """The JSON object ``head`` (a ``json.dumps`` of a mapping) with the entries of ``more`` after its own
    (sorted; read back, an entry of ``more`` wins over one of ``head`` with the same key, as in
    ``{**head, **more}``), without encoding ``head`` again: a checkpoint's record each generation."""
    tail = json.dumps(json_safe(more), sort_keys=True)
    if tail == "{}":
        return head
    return "{" + tail[1:] if head == "{}" else head[:-1] + ", " + tail[1:]


def checkpoint_bytes(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any] | str) -> bytes:
    """The bytes :func:`save_checkpoint` writes: named numeric arrays, a JSON ``meta`` record and their
    SHA-256, in one ``.npz`` (``meta``: the record, or its JSON text)."""
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    meta_json = meta if isinstance(meta, str) else json.dumps(json_safe(meta), sort_keys=True)
    return npz_bytes({"__meta__": np.array(meta_json), "__sha256__": np.array(checkpoint_digest(arrays, meta_json)),
                      **arrays})


def npy_bytes(a: np.ndarray) -> bytes:
    """One array in the NPY format, version 1.0 (NumPy's ``numpy.lib.format``, NEP 1): the magic
    string, the header dict padded with spaces to a multiple of 64 bytes and ending in a newline, then
    the C-order data.  Numeric and fixed-width string dtypes only (no pickled objects)."""
    if a.dtype.hasobject:
        raise TypeError(f"an array of dtype {a.dtype} cannot be written without pickling")
    if not a.flags.c_contiguous:
        a = a.copy(order="C")
    return _npy_header(a.dtype, a.shape) + a.tobytes()


@functools.lru_cache(maxsize=256)
def _npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    head = "{'descr': %r, 'fortran_order': False, 'shape': %r, }" % (np.lib.format.dtype_to_descr(dtype), shape)
    pad = -(10 + len(head) + 1) % 64
    head = (head + " " * pad + "\n").encode("latin1")
    if len(head) > 0xFFFF:
        raise ValueError("an NPY 1.0 header holds at most 65535 bytes")
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head


#: ZIP records (PKWARE APPNOTE 6.3, sections 4.3.7, 4.3.12, 4.3.16): stored members, version 2.0,
#: a fixed date (1980-01-01 00:00, DOS date 33) so that the same content gives the same bytes
_LOCAL, _CENTRAL, _END = struct.Struct("<4s5H3I2H"), struct.Struct("<4s6H3I5H2I"), struct.Struct("<4s4H2IH")
_DOS_DATE = (1 << 5) | 1


def npz_bytes(members: Mapping[str, np.ndarray]) -> bytes:
    """An ``.npz`` archive, as ``np.load`` reads it: a ZIP of stored (uncompressed) ``name.npy``
    members (:func:`npy_bytes`), in the order given.  What ``np.savez`` writes, without its per-member
    cost of ``zipfile`` (a checkpoint is written every generation)."""
    parts, central, offset = [], [], 0
    for name, a in members.items():
        fname, data = f"{name}.npy".encode("utf-8"), npy_bytes(np.asarray(a))
        crc, size = zlib.crc32(data), len(data)
        flags = 0x800 if not fname.isascii() else 0     # bit 11: the name is UTF-8
        parts += [_LOCAL.pack(b"PK\x03\x04", 20, flags, 0, 0, _DOS_DATE, crc, size, size, len(fname), 0), fname, data]
        central += [_CENTRAL.pack(b"PK\x01\x02", 20, 20, flags, 0, 0, _DOS_DATE, crc, size, size, len(fname), 0, 0, 0,
                                  0, 0o644 << 16, offset), fname]
        offset += _LOCAL.size + len(fname) + size
    cd = b"".join(central)
    if offset + len(cd) >= 0xFFFFFFFF or len(members) > 0xFFFF:
        raise ValueError("an archive this large needs ZIP64 (np.savez)")
    return b"".join(parts) + cd + _END.pack(b"PK\x05\x06", 0, 0, len(members), len(members), len(cd), offset, 0)


def save_checkpoint(path: str | Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Path:
    """Compact checkpoint (:func:`checkpoint_bytes`), written atomically."""
    return atomic_write(path, checkpoint_bytes(arrays, meta))


def load_checkpoint(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Inverse of :func:`save_checkpoint`, checked: any unreadable, truncated or altered file is a
    :class:`CheckpointError` (one line), and the file is not changed."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise CheckpointError(f"{path}: cannot read the checkpoint ({exc.strerror})") from None
    if not path.is_file():
        raise CheckpointError(f"{path}: the checkpoint path is not a file")
    if st.st_size == 0:
        raise CheckpointError(f"{path}: the checkpoint is empty (0 bytes)")
    if st.st_size > MAX_CHECKPOINT_BYTES:
        raise CheckpointError(f"{path}: the checkpoint is {st.st_size} bytes, more than a checkpoint can be")
    try:
        with np.load(path, allow_pickle=False) as z:
            if not hasattr(z, "files"):
                raise CheckpointError(f"{path}: not a railopt checkpoint (not an .npz archive)")
            names = list(z.files)
            for member in ("__meta__", "__sha256__"):
                if member not in names:
                    raise CheckpointError(f"{path}: not a railopt checkpoint (no {member.strip('_')} record)")
            arrays = {k: z[k] for k in names if k not in ("__meta__", "__sha256__")}
            meta_json = str(z["__meta__"])
            digest = str(z["__sha256__"])
    except CheckpointError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure to read the archive (zip, zlib, npy header) is damage
        raise CheckpointError(f"{path}: the checkpoint is damaged or truncated ({type(exc).__name__})") from None
    if checkpoint_digest(arrays, meta_json) != digest:
        raise CheckpointError(f"{path}: the checkpoint's content does not match its SHA-256 (altered or damaged)")
    try:
        meta = json.loads(meta_json)
    except ValueError:
        raise CheckpointError(f"{path}: the checkpoint's meta record is not valid JSON") from None
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path}: the checkpoint's meta record is not a mapping")
    return arrays, meta
