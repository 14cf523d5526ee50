"""A run folder as a transaction: one lock, a staged commit, one run id on every result.

A run of ``railopt run`` owns its output folder while it runs:

* **Lock.** ``<out>/.railopt.lock`` is held with an exclusive ``flock`` for the
  whole run; a second run on the same folder is refused with one line.  The
  lock file stays (it also marks the folder as a railopt run folder).
* **Foreign folders.** A non-empty folder that is not a railopt run folder
  (no lock file, no railopt ``run.json``, no checkpoint) is refused unless
  ``force``; so is a path that is a file, and an empty path.
* **Interrupted runs.** A checkpoint that no committed result explains (its run
  id differs from ``run.json``'s, or there is no ``run.json``) belongs to an
  interrupted run: a fresh run is refused (continue it with ``--resume`` or
  replace it with ``--force``).
* **Staged commit.** The final files are written into ``<out>/.staging-<id>/``,
  then a journal (``COMMIT``) is written there and each file is renamed into
  the folder; the staging folder is removed last.  If the process dies after
  the journal, the next run (or :func:`recover`) finishes the renames; if it
  dies before, the staging folder is dropped.  So after recovery the folder
  holds either the previous run's files or the new ones, never a mix.
* **Run id.** ``run.json`` records the run id and the SHA-256 of every other
  result file, so :func:`verify` detects a mixed folder; the checkpoint's
  meta carries the run id too.
* Temporary files of interrupted atomic writes are removed on opening.

Nothing is created before :meth:`RunFolder.open` succeeds, and a folder this
run created is removed again if the run is refused before it writes.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from .results import CHECKPOINT, atomic_write, json_safe

__all__ = ["RunFolder", "RunFolderError", "recover", "verify", "oserror", "is_run_folder", "RESULT_FILES", "LOCK", "KILL_COMMIT_ENV",
           "new_run_id", "file_digest", "fsync_dir"]

LOCK = ".railopt.lock"
RUN_JSON = "run.json"
#: the files a committed run consists of (run.json is renamed last); the checkpoint carries the run id itself
RESULT_FILES = ("front.csv", "criteria.csv", "history.csv", "study.resolved.yaml", RUN_JSON)
_STAGING = ".staging-"
_JOURNAL = "COMMIT"
#: test hook: SIGKILL the process after this many renames of the commit (0: right after the journal;
#: "staged": with the files staged, before the journal)
KILL_COMMIT_ENV = "RAILOPT_KILL_DURING_COMMIT"


class RunFolderError(Exception):
    """A run folder that cannot be used: one line, with the folder and the way out."""


def new_run_id() -> str:
    return uuid.uuid4().hex[:16]


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def oserror(out: Path, exc: OSError, doing: str) -> RunFolderError:
    reason = exc.strerror or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device"
    return RunFolderError(f"{out}: cannot {doing} ({reason})")


def _read_run_json(out: Path) -> dict | None:
    """``run.json`` if it is a railopt one (a JSON mapping with the keys railopt writes), else None."""
    p = out / RUN_JSON
    try:
        if not p.is_file() or p.stat().st_size > (1 << 22):
            return None
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(data, dict) and {"study", "versions", "seed"} <= set(data):
        return data
    return None


def _checkpoint_run_id(out: Path) -> tuple[bool, str | None]:
    """(a checkpoint exists, its run id) — the id is read from the journal's meta record alone."""
    p = out / CHECKPOINT
    if not p.exists():
        return False, None
    from .journal import journal_meta
    meta = journal_meta(p)          # an unreadable checkpoint is reported when it is loaded
    rid = meta.get("run_id") if meta else None
    return True, rid if isinstance(rid, str) else None


def _beyond(journal: Path, generations) -> bool:
    """Whether the journal holds more generations than the committed result (a resume that went on past
    it, then stopped)."""
    from .journal import count_generations
    n = count_generations(journal)
    return n is not None and isinstance(generations, int) and n > generations


def is_run_folder(out: Path) -> bool:
    """True for a folder railopt wrote (lock file, railopt run.json or checkpoint)."""
    return (out / LOCK).exists() or _read_run_json(out) is not None or (out / CHECKPOINT).exists()


def recover(out: Path) -> list[str]:
    """Finish or drop an interrupted commit, remove stale temporaries; returns what was done.

    Call only while holding the folder's lock (:class:`RunFolder` does).
    """
    done = []
    for stage in sorted(out.glob(_STAGING + "*")):
        if not stage.is_dir():
            continue
        journal = stage / _JOURNAL
        names = None
        if journal.is_file():
            try:
                names = json.loads(journal.read_text())["files"]
            except (OSError, ValueError, KeyError, TypeError):
                names = None
        if isinstance(names, list):
            for name in names:
                src = stage / str(name)
                if src.is_file() and "/" not in str(name):
                    os.replace(src, out / str(name))
            done.append(f"completed the interrupted commit {stage.name}")
        else:
            done.append(f"dropped the unfinished staging folder {stage.name}")
        shutil.rmtree(stage, ignore_errors=True)
    for tmp in out.glob(".*.tmp"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)
            done.append(f"removed {tmp.name}")
    if done:
        fsync_dir(out)
    return done


def verify(out: Path) -> str | None:
    """None when the folder's results are one run's (per run.json's digests), else the reason."""
    if any(p.is_dir() for p in out.glob(_STAGING + "*")):
        return "an interrupted commit is pending (open the folder with a run to finish it)"
    info = _read_run_json(out)
    if info is None:
        return "no railopt run.json"
    files = info.get("files")
    if not isinstance(files, dict):
        return None          # written before run ids: nothing to check against
    for name, digest in files.items():
        p = out / str(name)
        if not p.is_file():
            return f"{name} is missing"
        if file_digest(p) != digest:
            return f"{name} is not the one run.json (run {info.get('run_id')}) was written with"
    return None


def _kill() -> None:
    import signal
    os.kill(os.getpid(), signal.SIGKILL)


def fsync_dir(path: Path) -> None:
    """fsync a folder (its entries: a rename into it made durable); errors ignored."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@dataclass
class RunFolder:
    """The output folder of one run, locked while open (see the module docstring).

    Use as ``with RunFolder(out, resume=..., force=...) as folder:``.
    """

    out: Path
    resume: bool = False
    force: bool = False
    run_id: str = field(default_factory=new_run_id)
    #: what :func:`recover` did on opening
    recovered: list[str] = field(default_factory=list)
    #: a checkpoint no committed result explains was found on opening
    interrupted: bool = False
    _fd: int | None = field(default=None, repr=False)
    _created: Path | bool = field(default=False, repr=False)
    _written: bool = field(default=False, repr=False)

    # ------------------------------------------------------------------ open / close
    def __post_init__(self):
        text = str(self.out)
        if not text.strip():
            raise RunFolderError("--out: expected a folder path, got an empty string")
        self.out = Path(self.out)

    def __enter__(self) -> "RunFolder":
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(discard=exc_type is not None)

    def open(self) -> None:
        out = self.out
        if out.exists() and not out.is_dir():
            raise RunFolderError(f"{out}: the output path is a file, not a folder; choose another --out")
        if out.is_dir():
            try:
                entries = [p.name for p in out.iterdir()]
            except OSError as exc:
                raise oserror(out, exc, "read the output folder") from None
            if entries and not is_run_folder(out) and not self.force:
                raise RunFolderError(f"{out}: the output folder is not empty and holds no railopt run; "
                                     "choose another --out, or pass --force to write into it")
        else:
            top = out.absolute()
            while not top.parent.exists() and top.parent != top:
                top = top.parent
            try:
                out.mkdir(parents=True)
            except FileExistsError:
                pass
            except OSError as exc:
                raise oserror(out, exc, "create the output folder") from None
            else:
                self._created = top
        if not os.access(out, os.W_OK | os.X_OK):
            self._undo()
            raise RunFolderError(f"{out}: the output folder is not writable; choose another --out")
        import fcntl
        try:
            fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            self._undo()
            raise oserror(out, exc, "create the lock file") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            holder = ""
            try:
                holder = (out / LOCK).read_text().strip()[:40]
            except OSError:
                pass
            raise RunFolderError(f"{out}: another railopt run is writing to this folder"
                                 f"{f' (pid {holder})' if holder.isdigit() else ''}; wait for it or choose "
                                 "another --out") from None
        self._fd = fd
        try:
            os.ftruncate(fd, 0)
            os.write(fd, str(os.getpid()).encode())
        except OSError:
            pass
        try:
            self.recovered = recover(out)
        except OSError as exc:
            self.close(discard=True)
            raise oserror(out, exc, "clean the output folder") from None
        if (out / CHECKPOINT).exists() and not (out / CHECKPOINT).is_file():
            self.close(discard=True)
            raise RunFolderError(f"{out / CHECKPOINT}: the checkpoint path is not a file; remove it or choose "
                                 "another --out")
        has_ckpt, ckpt_id = _checkpoint_run_id(out)
        info = _read_run_json(out)
        self.interrupted = has_ckpt and (info is None or info.get("run_id") != ckpt_id
                                         or _beyond(out / CHECKPOINT, info.get("generations")))
        if not self.resume and self.interrupted and not self.force:
            self.close(discard=True)
            raise RunFolderError(f"{out}: holds the checkpoint of an interrupted run; continue it with --resume, "
                                 "or pass --force to replace it")
        if not self.resume:
            reason = verify(out) if info is not None else None
            if reason and not self.force:
                self.close(discard=True)
                raise RunFolderError(f"{out}: the folder mixes files of different runs ({reason}); "
                                     "pass --force to replace them")

    def _undo(self) -> None:
        """Remove the folders :meth:`open` created (the topmost one that did not exist before)."""
        if self._created:
            shutil.rmtree(self._created, ignore_errors=True)
            self._created = False

    def close(self, discard: bool = False) -> None:
        """Release the lock; a refused run that wrote nothing removes the folder it created."""
        if self._fd is not None:
            import fcntl
            try:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            finally:
                os.close(self._fd)
                self._fd = None
        if discard and not self._written:
            self._undo()

    # ------------------------------------------------------------------ writing
    @property
    def checkpoint(self) -> Path:
        return self.out / CHECKPOINT

    def mark_written(self) -> None:
        """Record that this run has written into the folder (a later refusal keeps the folder)."""
        self._written = True

    def commit(self, files: Mapping[str, bytes], run_info: dict) -> dict:
        """Write ``files`` and ``run.json`` (``run_info`` plus the run id and digests) as one transaction;
        returns the run record as written."""
        self._written = True
        stage = self.out / f"{_STAGING}{self.run_id}"
        try:
            if stage.exists():
                shutil.rmtree(stage)
            stage.mkdir()
            names = [n for n in files if n != RUN_JSON]
            digests = {}
            for name in names:
                atomic_write(stage / name, files[name])
                digests[name] = hashlib.sha256(files[name]).hexdigest()
            info = {**run_info, "run_id": self.run_id, "files": digests}
            atomic_write(stage / RUN_JSON, (json.dumps(json_safe(info), indent=2) + "\n").encode())
            order = names + [RUN_JSON]
            if os.environ.get(KILL_COMMIT_ENV) == "staged":
                _kill()
            atomic_write(stage / _JOURNAL, json.dumps({"files": order}).encode())
            fsync_dir(stage)
        except OSError as exc:
            shutil.rmtree(stage, ignore_errors=True)
            raise oserror(self.out, exc, "write the results") from None
        kill = os.environ.get(KILL_COMMIT_ENV, "")
        kill_at = int(kill) if kill.isdigit() else None
        for i, name in enumerate(order):
            if kill_at is not None and i == kill_at:
                _kill()
            os.replace(stage / name, self.out / name)
        fsync_dir(self.out)
        shutil.rmtree(stage, ignore_errors=True)
        return info
