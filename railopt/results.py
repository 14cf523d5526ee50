"""Result files written atomically: CSV, JSON, YAML and the per-generation checkpoint.

Every writer puts the content in a temporary file of the same folder and then
``os.replace``-s it over the target, so a reader (or a run killed half-way)
never sees a half-written file.  Numbers in CSVs carry 12 significant digits;
an unmet criterion leaves empty cells and says why in its ``note`` column.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd
import yaml

__all__ = ["atomic_write", "write_text", "write_csv", "write_json", "write_yaml", "save_checkpoint",
           "load_checkpoint", "json_safe", "CHECKPOINT"]

CHECKPOINT = "checkpoint.npz"


def atomic_write(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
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


def write_csv(path: str | Path, df: pd.DataFrame) -> Path:
    """CSV with 12 significant digits, no index column."""
    return write_text(path, df.to_csv(index=False, float_format="%.12g", lineterminator="\n"))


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


def write_yaml(path: str | Path, data: Mapping) -> Path:
    return write_text(path, yaml.safe_dump(json_safe(data), sort_keys=False))


def save_checkpoint(path: str | Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Path:
    """Compact checkpoint: named numeric arrays plus a JSON ``meta`` record, in one ``.npz``."""
    import io
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(json.dumps(json_safe(meta))), **{k: np.asarray(v) for k, v in arrays.items()})
    return atomic_write(path, buf.getvalue())


def load_checkpoint(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Inverse of :func:`save_checkpoint`."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "__meta__"}
        meta = json.loads(str(z["__meta__"]))
    return arrays, meta
