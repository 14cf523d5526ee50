"""Result files written atomically: CSV, JSON, YAML and the per-generation checkpoint.

Every writer puts the content in a temporary file of the same folder and then
``os.replace``-s it over the target, so a reader (or a run killed half-way)
never sees a half-written file.  Numbers in CSVs carry 12 significant digits;
an unmet criterion leaves empty cells and says why in its ``note`` column.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import yaml

__all__ = ["atomic_write", "write_text", "write_csv", "write_json", "write_yaml", "save_checkpoint", "checkpoint_bytes",
           "load_checkpoint", "json_safe", "CHECKPOINT", "CheckpointError", "csv_bytes", "checkpoint_digest", "yaml_bytes",
           "MAX_CHECKPOINT_BYTES"]

CHECKPOINT = "checkpoint.npz"
#: a checkpoint larger than this is not read (it holds a population, a few MB at most)
MAX_CHECKPOINT_BYTES = 1 << 30


class CheckpointError(Exception):
    """A checkpoint that cannot be used: one line saying why (the file is left as it is)."""


def _umask() -> int:
    """The process umask (read without changing it where /proc allows)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def atomic_write(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())       # mkstemp makes 0600; a result file follows the umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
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


def checkpoint_bytes(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> bytes:
    """The bytes :func:`save_checkpoint` writes: named numeric arrays, a JSON ``meta`` record and their
    SHA-256, in one ``.npz``."""
    import io
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    meta_json = json.dumps(json_safe(meta), sort_keys=True)
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(meta_json), __sha256__=np.array(checkpoint_digest(arrays, meta_json)), **arrays)
    return buf.getvalue()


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
