"""The checkpoint of a run as a journal of its evaluations, appended once a generation.

A seeded GA / NSGA-II run is a deterministic function of its seed and of the
objectives and constraints its evaluations return.  So the checkpoint keeps
those evaluations and nothing else: resuming replays the algorithm from the
seed and serves each evaluation from the journal (checking that the designs
asked for are the recorded ones, bit for bit), then continues live.  The
algorithm's state (population, survival data, random generator) is
recomputed, not stored; so a resume needs the same railopt, pymoo and NumPy
and a machine that evaluates to the same bits (otherwise it is refused in one
line, never continued from a different state).

File layout (little-endian)::

    MAGIC
    record "META": JSON (fingerprint, run id, seed, references, shape n_var / n_obj / n_constr)
    record "GENR": generation, evaluations so far, evaluation calls, elapsed s, bytes durable,
                   evaluation failures so far, the first failure's message (UTF-8),
                   then per call: rows, then X, F, G as float64, row-major
    record "GENR": ...

A record is a 12-byte head (tag, payload length, CRC-32 of the payload) and
its payload.  The first generation's record is written with the head through
a temporary file, fsync and rename (:func:`railopt.results.atomic_write`),
and the folder is synced; every later generation is one ``write`` appended to
the file, which survives the process being killed at any point.
``fdatasync`` follows within a second of every append (and at the end), so an
operating-system crash loses at most the last second of generations.  Each
record carries how many bytes of the file were durable when it was written:
a record that is short, fails its CRC or is not a record, from the end of the
durable part on, is what a crash leaves, so it and everything after it is
dropped on reading (``Journal.torn``) and those generations are computed
again.  A damaged record inside the durable part is a
:class:`~railopt.results.CheckpointError`.
"""
from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .results import CheckpointError, json_safe

__all__ = ["MAGIC", "Journal", "Generation", "header_bytes", "generation_bytes", "load_journal", "journal_meta",
           "count_generations", "MAX_JOURNAL_BYTES"]

MAGIC = b"railopt checkpoint journal 1\n"
#: a journal larger than this is not read
MAX_JOURNAL_BYTES = 1 << 32
_HEAD = struct.Struct("<4sII")              # tag, payload length, CRC-32 of the payload
#: generation, evaluations so far, evaluation calls, elapsed s, bytes durable, failures so far, message bytes
_GEN = struct.Struct("<IQIdQQI")
_ROWS = struct.Struct("<I")
META, GENR = b"META", b"GENR"


@dataclass
class Generation:
    """One generation's record: its evaluation calls as ``(X, F, G)`` arrays, in call order."""

    generation: int
    n_eval: int
    elapsed_s: float
    calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    #: evaluation failures so far and the first one's message (``StudyProblem.failures``)
    failures: int = 0
    failure_message: str = ""
    #: bytes of the file that were durable (synced) when this record was written
    durable: int = 0


@dataclass
class Journal:
    """A journal read back: the meta record, the complete generations, where their records end, and
    whether a partly written tail was dropped (``torn``)."""

    meta: dict[str, Any]
    generations: list[Generation]
    #: where the meta record ends, and where each generation's record ends
    head: int
    ends: list[int]
    torn: bool = False

    @property
    def size(self) -> int:
        """The bytes the meta record and the complete generations span."""
        return self.ends[-1] if self.ends else self.head


def _record(tag: bytes, payload: bytes) -> bytes:
    return _HEAD.pack(tag, len(payload), zlib.crc32(payload)) + payload


def header_bytes(meta: Mapping[str, Any]) -> bytes:
    """The magic line and the meta record (``meta`` must hold ``shape``: [n_var, n_obj, n_constr])."""
    return MAGIC + _record(META, json.dumps(json_safe(meta), sort_keys=True).encode())


def generation_bytes(generation: int, n_eval: int, elapsed_s: float,
                     calls: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], durable: int = 0,
                     failures: int = 0, failure_message: str = "") -> bytes:
    """One generation's record."""
    message = failure_message.encode("utf-8", "replace")
    parts = [_GEN.pack(generation, n_eval, len(calls), elapsed_s, durable, failures, len(message)), message]
    for X, F, G in calls:
        parts.append(_ROWS.pack(len(X)))
        parts += [np.ascontiguousarray(a, dtype="<f8").tobytes() for a in (X, F, G)]
    return _record(GENR, b"".join(parts))


def _bad(path: Path, msg: str):
    raise CheckpointError(f"{path}: {msg}")


def _read(path: Path) -> bytes:
    try:
        st = path.stat()
    except OSError as exc:
        _bad(path, f"cannot read the checkpoint ({exc.strerror})")
    if not path.is_file():
        _bad(path, "the checkpoint path is not a file")
    if st.st_size == 0:
        _bad(path, "the checkpoint is empty (0 bytes)")
    if st.st_size > MAX_JOURNAL_BYTES:
        _bad(path, f"the checkpoint is {st.st_size} bytes, more than a checkpoint can be")
    try:
        return path.read_bytes()
    except OSError as exc:
        _bad(path, f"cannot read the checkpoint ({exc.strerror})")


def _meta(path: Path, data: bytes) -> tuple[dict, int]:
    """The meta record of ``data`` and the offset after it."""
    if not data.startswith(MAGIC):
        _bad(path, "not a railopt checkpoint journal (no journal header)")
    at = len(MAGIC)
    if len(data) < at + _HEAD.size:
        _bad(path, "the checkpoint is truncated inside its meta record")
    tag, n, crc = _HEAD.unpack_from(data, at)
    body = data[at + _HEAD.size: at + _HEAD.size + n]
    if tag != META:
        _bad(path, "the checkpoint has no meta record")
    if len(body) < n or zlib.crc32(body) != crc:
        _bad(path, "the checkpoint's meta record is damaged or truncated")
    try:
        meta = json.loads(body)
    except (ValueError, RecursionError):
        _bad(path, "the checkpoint's meta record is not valid JSON")
    if not isinstance(meta, dict):
        _bad(path, "the checkpoint's meta record is not a mapping")
    shape = meta.get("shape")
    if not (isinstance(shape, list) and len(shape) == 3
            and all(isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in shape) and shape[0] >= 1):
        _bad(path, f"the checkpoint's meta record has no valid shape (got {shape!r})")
    return meta, at + _HEAD.size + n


def _generation(path: Path, body: bytes, shape: list[int], expect: int) -> Generation:
    try:
        g, n_eval, n_calls, elapsed, durable, failures, n_msg = _GEN.unpack_from(body, 0)
        at = _GEN.size + n_msg
        message = body[_GEN.size:at].decode("utf-8", "replace")
        calls = []
        for _ in range(n_calls):
            (rows,) = _ROWS.unpack_from(body, at)
            at += _ROWS.size
            arrays = []
            for cols in shape:
                k = rows * cols * 8
                if at + k > len(body):
                    raise ValueError("short")
                arrays.append(np.frombuffer(body, dtype="<f8", count=rows * cols, offset=at).reshape(rows, cols)
                              .astype(float))
                at += k
            calls.append(tuple(arrays))
        if at != len(body):
            raise ValueError("long")
    except (struct.error, ValueError):
        _bad(path, f"the record of generation {expect} does not match the journal's shape (damaged)")
    if g != expect:
        _bad(path, f"the journal holds generation {g} where generation {expect} belongs")
    return Generation(int(g), int(n_eval), float(elapsed), calls, int(failures), message, int(durable))


def _sound(data: bytes, at: int) -> tuple[bytes | None, int]:
    """The payload of the generation record at ``at`` if it is whole, of the right tag and passes its
    CRC (else None), and where its head says it ends."""
    if len(data) - at < _HEAD.size:
        return None, len(data) + 1
    tag, n, crc = _HEAD.unpack_from(data, at)
    end = at + _HEAD.size + n
    body = data[at + _HEAD.size:end]
    return (body if tag == GENR and end <= len(data) and zlib.crc32(body) == crc else None), end


def load_journal(path: str | Path) -> Journal:
    """The journal at ``path``, checked record by record; the file is not changed.

    The first record that is short, fails its CRC or is not a record ends the journal: if no later
    record says it was already durable (synced) when that later record was written, it is what a
    crash left, and it and the rest are dropped (``torn``); otherwise, and in the head and the first
    record (written and synced together), it is damage, a :class:`CheckpointError` (one line)."""
    path = Path(path)
    data = _read(path)
    meta, at = _meta(path, data)
    head, gens, ends = at, [], []
    torn = False
    while at < len(data):
        body, end = _sound(data, at)
        if body is not None:
            gens.append(_generation(path, body, meta["shape"], len(gens) + 1))
            at = end
            ends.append(at)
            continue
        if gens and not _durable_later(data, end, at):
            torn = True                     # what a crash leaves after the durable part
            break
        if end > len(data):
            _bad(path, f"the checkpoint is cut inside generation {len(gens) + 1}'s record, which was "
                 "already durable (damaged)")
        tag = _HEAD.unpack_from(data, at)[0]
        if tag != GENR:
            _bad(path, f"the checkpoint holds an unknown record {tag!r} after generation {len(gens)} (damaged)")
        _bad(path, f"the record of generation {len(gens) + 1} fails its CRC-32 (altered or damaged)")
    return Journal(meta, gens, head, ends, torn)


def _durable_later(data: bytes, at: int, bad: int) -> bool:
    """Whether a sound record from ``at`` on says that byte ``bad`` was durable when it was written."""
    while at < len(data):
        body, end = _sound(data, at)
        if body is None or len(body) < _GEN.size:
            return False
        if _GEN.unpack_from(body, 0)[4] > bad:
            return True
        at = end
    return False


def count_generations(path: str | Path) -> int | None:
    """How many complete generations the journal at ``path`` holds (:func:`load_journal`), or None where
    it cannot be read."""
    try:
        return len(load_journal(path).generations)
    except CheckpointError:
        return None


def journal_meta(path: str | Path) -> dict | None:
    """The meta record of the journal at ``path`` (read from its head only), or None where unreadable."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(MAGIC) + _HEAD.size)
            if len(head) < len(MAGIC) + _HEAD.size:
                return None
            n = _HEAD.unpack_from(head, len(MAGIC))[1]
            return _meta(Path(path), head + fh.read(min(n, 1 << 20)))[0]
    except (OSError, CheckpointError, struct.error):
        return None
