"""Fault injection on run folders and checkpoints: kills, concurrent runs, damaged or altered state."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from railopt import journal as jl
from railopt import results as rs
from railopt import rundir
from railopt.cli import app
from railopt.optimize.runner import KILL_AFTER_ENV, run_study
from railopt.study import load_study, with_overrides

ROOT = Path(__file__).resolve().parent.parent
#: a small constrained study: modal skyhook on S4 with the Section 6.1 penalty and a J2 bound, so the
#: population mixes feasible and infeasible designs from the first generations on
SETS = ["--set", "reference.passive_J1sup=3.05", "--set", "reference.s0_J1sup=3.596",
        "--set", "constraints.J2.max=3.4"]
ARGS = ["run", str(ROOT / "configs" / "modal_s4.yaml"), "--pop", "16", "--gens", "4", "--no-progress", *SETS]


def _sets():
    return [s for s in SETS if s != "--set"]


def study(tmp, name, seed=1, gens=4):
    return with_overrides(load_study(ROOT / "configs" / "modal_s4.yaml", _sets()), pop=16, gens=gens, seed=seed,
                          output=str(tmp / name))


def cli(args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "railopt.cli", *args], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, **(env or {})}, timeout=timeout)


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.name != rundir.LOCK}


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith("error: ")
    return lines[0]


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("full")
    res = run_study(study(tmp, "full"), progress=False)
    return res


def test_population_mixes_feasible_and_infeasible(full):
    journal = jl.load_journal(full.out / "checkpoint.journal")
    h = json.loads((full.out / "run.json").read_text())
    assert h["generations"] == 4 and [g.generation for g in journal.generations] == [1, 2, 3, 4]
    assert h["evaluations"] == journal.generations[-1].n_eval == sum(len(c[0]) for g in journal.generations
                                                                      for c in g.calls)
    # the case that crashed --resume: some designs ranked, some not
    hist = (full.out / "history.csv").read_text().splitlines()
    assert any(0 < int(r.split(",")[2]) < 16 for r in hist[1:]), hist
    G = np.vstack([c[2] for g in journal.generations for c in g.calls])
    assert (G.max(axis=1) > 0).any() and (G.max(axis=1) <= 0).any()


@pytest.mark.parametrize("gen", [1, 2, 3])
def test_sigkill_after_each_generation_then_resume_gives_the_same_front(tmp_path, full, gen):
    out = tmp_path / "k"
    r = cli(ARGS + ["--out", str(out)], env={KILL_AFTER_ENV: str(gen)})
    assert r.returncode == -9, r.stderr
    assert not (out / "front.csv").exists()
    assert len(jl.load_journal(out / "checkpoint.journal").generations) == gen
    # a fresh run would replace the interrupted one: refused, nothing changed
    before = snapshot(out)
    r = cli(ARGS + ["--out", str(out)])
    assert r.returncode == 2 and "interrupted run" in one_line(r.stderr)
    assert snapshot(out) == before
    r = cli(ARGS + ["--out", str(out), "--resume"])
    assert r.returncode == 0, r.stderr
    for name in ("front.csv", "criteria.csv"):
        assert (out / name).read_bytes() == (full.out / name).read_bytes(), name
    drop = lambda p: [",".join(c for i, c in enumerate(r.split(",")) if i != 3) for r in p.read_text().splitlines()]
    assert drop(out / "history.csv") == drop(full.out / "history.csv")
    assert rundir.verify(out) is None
    assert not list(out.glob(".*.tmp")) and not list(out.glob(".staging-*"))


def test_same_result_files_when_scipy_was_imported_before_railopt(tmp_path):
    """A session that loaded SciPy (and its OpenBLAS, on every core) before railopt gets the command line's
    front and criterion picks: the refinement runs on one BLAS thread either way (railopt.one_blas_thread)."""
    plain, first = tmp_path / "plain", tmp_path / "scipy_first"
    assert cli(ARGS + ["--out", str(plain)]).returncode == 0
    code = ("import scipy.optimize, scipy.linalg, sys; from railopt.cli import main; "
            f"sys.argv = ['railopt', *{ARGS + ['--out', str(first)]!r}]; main()")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                                             "OMP_NUM_THREADS")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("front.csv", "criteria.csv"):
        assert (first / name).read_bytes() == (plain / name).read_bytes(), name


def test_one_blas_thread_limits_every_blas_and_scans_again_after_an_import():
    """Inside ``one_blas_thread`` every loaded BLAS runs on one thread, and the session's setting comes back
    after it; the library scan is reused until a module is imported (the way a new BLAS arrives)."""
    import types
    from threadpoolctl import threadpool_info, threadpool_limits
    import railopt
    blas = lambda: [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    with threadpool_limits(limits=2, user_api="blas"):
        assert blas() and set(blas()) == {2}
        with railopt.one_blas_thread():
            assert set(blas()) == {1}
        assert set(blas()) == {2}
    for _ in range(2):
        with railopt.one_blas_thread():
            pass
    scan = railopt._BLAS_SCAN[0]
    with railopt.one_blas_thread():
        pass
    assert railopt._BLAS_SCAN[0] is scan
    sys.modules["_railopt_test_new_module"] = types.ModuleType("_railopt_test_new_module")
    try:
        with railopt.one_blas_thread():
            assert set(blas()) == {1}
        assert railopt._BLAS_SCAN[0] is not scan
    finally:
        del sys.modules["_railopt_test_new_module"]


@pytest.mark.parametrize("kill", ["staged", "0", "1", "2", "3", "4"])
def test_kill_during_the_final_writes_leaves_the_old_or_the_new_run(tmp_path, kill):
    out = tmp_path / "c"
    old = run_study(study(tmp_path, "c", seed=1, gens=2), progress=False)
    old_files = snapshot(old.out)
    new = run_study(study(tmp_path, "ref", seed=2, gens=2), progress=False)
    new_files = snapshot(new.out)
    r = cli(ARGS[:2] + ["--pop", "16", "--gens", "2", "--seed", "2", "--no-progress", *SETS, "--out", str(out)],
            env={rundir.KILL_COMMIT_ENV: kill})
    assert r.returncode == -9, r.stderr
    if kill != "staged" and kill != "0":
        assert rundir.verify(out) is not None          # a half-done commit is detected, never taken as a run
    with rundir.RunFolder(out, resume=True):           # the next opening finishes or drops it
        pass
    assert rundir.verify(out) is None                   # every file is the one run.json was written with
    now = snapshot(out)
    run_id = json.loads(now["run.json"])["run_id"]
    if kill == "staged":                                # died before the journal: the old run, untouched
        assert run_id == json.loads(old_files["run.json"])["run_id"]
        assert {n: now[n] for n in rundir.RESULT_FILES} == {n: old_files[n] for n in rundir.RESULT_FILES}
    else:                                               # died after it: the new run, complete
        assert run_id != json.loads(old_files["run.json"])["run_id"]
        assert now["front.csv"] == new_files["front.csv"] and now["criteria.csv"] == new_files["criteria.csv"]
    assert not list(out.glob(".staging-*")) and not list(out.glob(".*.tmp"))


def test_a_second_run_on_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "busy"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from railopt.rundir import RunFolder\n"
        f"f = RunFolder({str(out)!r}); f.open(); print('locked', flush=True); time.sleep(60)")],
        stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "locked"
        r = cli(ARGS + ["--out", str(out)])
        assert r.returncode == 2
        assert "another railopt run is writing to this folder" in one_line(r.stderr)
        assert not (out / "front.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    # the lock dies with its process: the folder is usable again
    with rundir.RunFolder(out):
        pass


def test_lock_is_exclusive_within_one_process(tmp_path):
    with rundir.RunFolder(tmp_path / "x"):
        with pytest.raises(rundir.RunFolderError, match="another railopt run"):
            rundir.RunFolder(tmp_path / "x").open()


# ----------------------------------------------------------------------------- damaged and altered checkpoints

def _interrupted(tmp_path, gen=3) -> Path:
    res = run_study(study(tmp_path, "i"), progress=False, stop_after=gen)
    assert not res.completed
    return res.out


def _rewrite(path: Path, change=lambda m, g: None) -> None:
    """Re-write a journal after ``change(meta, generations)`` with valid CRCs (a deliberate alteration), each
    record saying that the file up to it was durable (as if synced every generation)."""
    j = jl.load_journal(path)
    change(j.meta, j.generations)
    data = jl.header_bytes(j.meta)
    for g in j.generations:
        data += jl.generation_bytes(g.generation, g.n_eval, g.elapsed_s, g.calls, len(data), g.failures,
                                    g.failure_message)
    path.write_bytes(data)


def _record_end(path: Path, k: int) -> int:
    """Where generation ``k``'s record ends."""
    return jl.load_journal(path).ends[k - 1]


def _synced_then(f):
    """``f`` applied to a journal re-written as synced every generation (so damage before its last record
    is inside the durable part)."""
    def apply(p):
        _rewrite(p)
        f(p)
    return apply


def _edit(gen: int, call: int, which: int, f):
    """A change for :func:`_rewrite`: ``f`` applied to X (0), F (1) or G (2) of one call."""
    def change(meta, gens):
        c = list(gens[gen].calls[call])
        c[which] = f(c[which].copy())
        gens[gen].calls[call] = tuple(c)
    return change


def _set(a, where, value):
    a[where] = value
    return a


DAMAGE = {
    "zero_length": lambda p: p.write_bytes(b""),
    "text": lambda p: p.write_text("not a checkpoint\n"),
    "truncated_in_meta": lambda p: p.write_bytes(p.read_bytes()[:len(jl.MAGIC) + 20]),
    "meta_bytes_changed": lambda p: p.write_bytes(p.read_bytes()[:len(jl.MAGIC) + 14] + b"#"
                                                  + p.read_bytes()[len(jl.MAGIC) + 15:]),
    "first_record_bytes_changed": lambda p: p.write_bytes(p.read_bytes()[:_record_end(p, 1) - 40] + b"\xff" * 8
                                                          + p.read_bytes()[_record_end(p, 1) - 32:]),
    "second_record_bytes_changed": _synced_then(lambda p: p.write_bytes(
        p.read_bytes()[:_record_end(p, 2) - 40] + b"\xff" * 8 + p.read_bytes()[_record_end(p, 2) - 32:])),
    "unknown_record": _synced_then(lambda p: p.write_bytes(p.read_bytes()[:_record_end(p, 1)] + b"JUNK"
                                                           + p.read_bytes()[_record_end(p, 1) + 4:])),
    "generation_skipped": lambda p: _rewrite(p, lambda m, g: setattr(g[1], "generation", 3)),
    "n_eval_wrong": lambda p: _rewrite(p, lambda m, g: setattr(g[1], "n_eval", g[1].n_eval + 1)),
    "shape_wrong": lambda p: _rewrite(p, lambda m, g: m.update(shape=[m["shape"][0], m["shape"][1],
                                                                      m["shape"][2] + 1])),
    "penalty_negative": lambda p: _rewrite(p, lambda m, g: m.update(penalty_J1sup=-3.0)),
    "X_nan": lambda p: _rewrite(p, _edit(0, 0, 0, lambda a: _set(a, (0, 0), np.nan))),
    "X_out_of_bounds": lambda p: _rewrite(p, _edit(0, 0, 0, lambda a: _set(a, (0, 0), 99.0))),
    "X_altered": lambda p: _rewrite(p, _edit(0, 0, 0, lambda a: _set(a, (0, 0), np.nextafter(a[0, 0], 0)))),
    "F_altered_first": lambda p: _rewrite(p, _edit(0, 0, 1, lambda a: a * 0.5)),
    "F_altered_last": lambda p: _rewrite(p, _edit(-1, -1, 1, lambda a: a * 0.5)),
    "G_altered_last": lambda p: _rewrite(p, _edit(-1, -1, 2, lambda a: a + 1.0)),
    "directory": lambda p: (p.unlink(), p.mkdir()),
}


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_a_damaged_or_altered_checkpoint_is_one_line_and_nothing_changes(tmp_path, kind):
    out = _interrupted(tmp_path)
    DAMAGE[kind](out / "checkpoint.journal")
    before = snapshot(out)
    r = CliRunner().invoke(app, ARGS + ["--out", str(out), "--resume"])
    assert r.exit_code == 2, r.output
    line = one_line(r.stderr)
    assert ("--resume:" in line or "--out:" in line) and "checkpoint" in line, line
    assert snapshot(out) == before
    assert not (out / "front.csv").exists()


# ----------------------------------------------------------------------------- folders

def test_refused_resume_leaves_the_resolved_study_alone(tmp_path):
    out = _interrupted(tmp_path)
    run = tmp_path / "i"
    res = run_study(study(tmp_path, "i"), progress=False, resume=True)
    resolved = (run / "study.resolved.yaml").read_bytes()
    r = CliRunner().invoke(app, ARGS[:2] + ["--pop", "20", "--gens", "6", *SETS, "--out", str(out), "--resume"])
    assert r.exit_code == 2 and "different study" in one_line(r.stderr)
    assert (run / "study.resolved.yaml").read_bytes() == resolved
    assert res.completed


def test_a_foreign_folder_is_refused_unless_forced(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "front.csv").write_text("my own data\n")
    (out / "run.json").write_text('{"mine": 1}\n')
    r = CliRunner().invoke(app, ARGS + ["--out", str(out)])
    assert r.exit_code == 2 and "not empty and holds no railopt run" in one_line(r.stderr)
    assert (out / "front.csv").read_text() == "my own data\n" and sorted(os.listdir(out)) == ["front.csv",
                                                                                              "run.json"]
    r = CliRunner().invoke(app, ARGS[:2] + ["--pop", "8", "--gens", "1", *SETS, "--out", str(out), "--force"])
    assert r.exit_code == 0, r.output
    assert rundir.verify(out) is None


@pytest.mark.parametrize("case", ["file", "empty", "checkpoint_dir"])
def test_unusable_output_paths_are_one_line(tmp_path, case):
    if case == "file":
        target = tmp_path / "afile"
        target.write_text("x")
        arg, frag = str(target), "is a file"
    elif case == "empty":
        arg, frag = "", "empty"
    else:
        target = tmp_path / "cd"
        (target / "checkpoint.journal").mkdir(parents=True)
        arg, frag = str(target), "checkpoint path is not a file"
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        before = sorted(os.listdir(tmp_path))
        r = CliRunner().invoke(app, ARGS + ["--out", arg])
    finally:
        os.chdir(cwd)
    assert r.exit_code == 2 and frag in one_line(r.stderr)
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_one_line(tmp_path):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    r = CliRunner().invoke(app, ARGS + ["--out", str(out)])
    assert r.exit_code == 2 and "not writable" in one_line(r.stderr)


def test_a_full_disk_is_one_line_and_leaves_no_temporaries(tmp_path, monkeypatch):
    import errno
    real = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    out = tmp_path / "full"
    monkeypatch.setattr(os, "fsync", full)
    r = CliRunner().invoke(app, ARGS[:2] + ["--pop", "8", "--gens", "1", *SETS, "--out", str(out)])
    monkeypatch.setattr(os, "fsync", real)
    assert r.exit_code == 2 and "no space left" in one_line(r.stderr)
    assert not list(out.glob(".*.tmp")) and not list(out.glob(".staging-*"))


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_result_files_follow_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        p = rs.write_text(tmp_path / "x.txt", "x")
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == mode


def _generations(rng, shape=(3, 2, 4), n=3):
    special = np.array([-0.0, 5e-324, np.finfo(float).max, 1e9])
    gens = []
    for g in range(1, n + 1):
        calls = [tuple(rng.standard_normal((rows, k)) for k in shape) for rows in (7, 2)[:1 + (g % 2)]]
        calls[0][1][0, :2] = special[g % 3:g % 3 + 2]
        gens.append(jl.Generation(g, 9 * g, 0.25 * g, calls))
    return gens


def test_a_journal_reads_back_bit_for_bit_and_what_a_crash_leaves_is_dropped(tmp_path):
    """Every array bit for bit (signed zeros, subnormals), failures and their message; a file cut at any byte
    after its first record reads back as its complete generations; damage is an error inside the durable
    part (the head, the first record, a record a later one says was synced) and dropped after it."""
    rng = np.random.default_rng(4)
    meta = {"shape": [3, 2, 4], "fingerprint": "ab", "run_id": "r\u00e9", "penalty_J1sup": float("nan")}
    gens = _generations(rng, n=4)
    head = jl.header_bytes(meta)
    records, at = [], len(head)
    for k, g in enumerate(gens):                 # generation 3 says that generation 2 was synced
        records.append(jl.generation_bytes(g.generation, g.n_eval, g.elapsed_s, g.calls,
                                           at if k == 2 else 0, k, "LinAlgError: \u00e9" if k else ""))
        at += len(records[-1])
    data = head + b"".join(records)
    p = tmp_path / "checkpoint.journal"
    p.write_bytes(data)
    j = jl.load_journal(p)
    assert j.meta == rs.json_safe(meta) and jl.journal_meta(p) == j.meta and j.size == len(data) and not j.torn
    assert jl.count_generations(p) == 4 and [g.failures for g in j.generations] == [0, 1, 2, 3]
    assert j.generations[1].failure_message == "LinAlgError: \u00e9" and j.generations[2].durable == len(head) + \
        len(records[0]) + len(records[1])
    for a, b in zip(j.generations, gens):
        assert (a.generation, a.n_eval, a.elapsed_s) == (b.generation, b.n_eval, b.elapsed_s)
        assert len(a.calls) == len(b.calls)
        for ca, cb in zip(a.calls, b.calls):
            assert all(x.shape == y.shape and x.tobytes() == y.tobytes() for x, y in zip(ca, cb))
    ends = np.cumsum([len(head)] + [len(r) for r in records])
    assert list(ends[1:]) == j.ends and j.head == len(head)
    p.write_bytes(head)                           # the head alone: no generation, nothing torn
    j = jl.load_journal(p)
    assert j.generations == [] and j.head == j.size == len(head) and not j.torn
    for cut in range(ends[1], len(data) + 1):
        p.write_bytes(data[:cut])
        j = jl.load_journal(p)
        complete = int(np.searchsorted(ends, cut, side="right")) - 1
        assert len(j.generations) == complete and j.size == ends[complete] and j.torn == (cut != ends[complete])
    for cut in (0, len(jl.MAGIC) - 1, len(jl.MAGIC) + 5, len(head) + 5, ends[1] - 1):
        p.write_bytes(data[:cut])
        with pytest.raises(rs.CheckpointError):
            jl.load_journal(p)

    def flipped(at):
        d = bytearray(data)
        d[at] ^= 0x01
        p.write_bytes(bytes(d))
    flipped(ends[1] - 3)                          # inside generation 1 (written with the head, synced)
    with pytest.raises(rs.CheckpointError, match="generation 1 fails its CRC-32"):
        jl.load_journal(p)
    flipped(ends[2] - 3)                          # inside generation 2, which generation 3 says was synced
    with pytest.raises(rs.CheckpointError, match="generation 2 fails its CRC-32"):
        jl.load_journal(p)
    for at in (ends[3] - 3, ends[4] - 3):         # generations 3 and 4: after the durable part
        flipped(at)
        j = jl.load_journal(p)
        assert j.torn and len(j.generations) == (2 if at < ends[3] else 3)
    p.write_bytes(data[:ends[2]] + bytes(len(data) - ends[2]))       # written back as zeros
    assert jl.load_journal(p).torn and len(jl.load_journal(p).generations) == 2
    p.write_bytes(data + data)                    # two journals end to end: the second is not a record
    assert len(jl.load_journal(p).generations) == 4 and jl.load_journal(p).torn
    p.write_bytes(jl.MAGIC + jl._record(jl.META, b"[" * 100000 + b"]" * 100000))
    with pytest.raises(rs.CheckpointError, match="not valid JSON"):
        jl.load_journal(p)
    assert jl.journal_meta(p) is None


TORN = {
    "half_written": lambda p, j: p.write_bytes(p.read_bytes()[:j.size - 100]),
    "zero_tail": lambda p, j: p.write_bytes(p.read_bytes()[:j.ends[1]] + bytes(j.size - j.ends[1])),
    "last_crc": lambda p, j: p.write_bytes(p.read_bytes()[:j.size - 9] + b"\xff" + p.read_bytes()[j.size - 8:]),
    "zeros_after": lambda p, j: p.write_bytes(p.read_bytes()[:j.ends[1]] + bytes(40)),
}


@pytest.mark.parametrize("kind", sorted(TORN))
def test_a_torn_tail_is_computed_again_to_the_uninterrupted_front(tmp_path, full, kind):
    """What a crash leaves after the durable part (a record half written, zeros where generation 3 was
    being written back, a damaged last record): dropped, that generation computed again."""
    out = _interrupted(tmp_path, gen=3)
    p = out / "checkpoint.journal"
    TORN[kind](p, jl.load_journal(p))
    back = jl.load_journal(p)
    assert back.torn and len(back.generations) == 2
    logged = []
    res = run_study(study(tmp_path, "i"), progress=False, resume=True, log=logged.append)
    assert res.completed and res.info["resumed_from_generation"] == 2
    assert any("partly written" in m for m in logged), logged
    for name in ("front.csv", "criteria.csv"):
        assert (out / name).read_bytes() == (full.out / name).read_bytes(), name
    j = jl.load_journal(p)
    assert [g.generation for g in j.generations] == [1, 2, 3, 4] and not j.torn
    assert rundir.verify(out) is None


@pytest.mark.parametrize("gens", [2, 6])
def test_resume_with_other_generations_equals_a_run_of_that_many(tmp_path, gens):
    """``--gens`` may change on resume: fewer than the journal holds (the replay stops there) or more."""
    out = _interrupted(tmp_path, gen=3)
    res = run_study(study(tmp_path, "i", gens=gens), progress=False, resume=True)
    ref = run_study(study(tmp_path, "ref", gens=gens), progress=False)
    assert res.completed and res.info["generations"] == gens == ref.info["generations"]
    assert res.info["resumed_from_generation"] == min(gens, 3)
    assert res.info["evaluations"] == ref.info["evaluations"]
    for name in ("front.csv", "criteria.csv"):
        assert (out / name).read_bytes() == (ref.out / name).read_bytes(), name
    assert len(jl.load_journal(out / "checkpoint.journal").generations) == max(gens, 3)


def test_a_resume_killed_beyond_its_committed_result_counts_as_interrupted(tmp_path):
    """A committed run of 2 generations resumed to 4 and killed after 3 (same run id as run.json): the folder
    holds an interrupted run, so a plain run is refused."""
    out = tmp_path / "e"
    r = cli(ARGS[:2] + ["--pop", "16", "--gens", "2", "--no-progress", *SETS, "--out", str(out)])
    assert r.returncode == 0, r.stderr
    r = cli(ARGS[:2] + ["--pop", "16", "--gens", "4", "--no-progress", *SETS, "--out", str(out), "--resume"],
            env={KILL_AFTER_ENV: "3"})
    assert r.returncode == -9, r.stderr
    before = snapshot(out)
    r = cli(ARGS[:2] + ["--pop", "16", "--gens", "4", "--no-progress", *SETS, "--out", str(out)])
    assert r.returncode == 2 and "interrupted run" in one_line(r.stderr)
    assert snapshot(out) == before


def test_an_old_snapshot_checkpoint_is_refused_on_resume(tmp_path):
    out = _interrupted(tmp_path, gen=2)
    (out / "checkpoint.journal").rename(out / "checkpoint.npz")
    r = CliRunner().invoke(app, ARGS + ["--out", str(out), "--resume"])
    assert r.exit_code == 2 and "earlier railopt" in one_line(r.stderr)


def test_a_failed_journal_sync_is_one_line(tmp_path, monkeypatch):
    import errno
    from railopt.optimize import runner

    def full(fd):
        raise OSError(errno.EIO, "Input/output error")
    monkeypatch.setattr(runner, "_fdatasync", full)
    r = CliRunner().invoke(app, ARGS[:2] + ["--pop", "8", "--gens", "2", "--no-progress", *SETS, "--out",
                                        str(tmp_path / "s")])
    assert r.exit_code == 2 and "--out:" in one_line(r.stderr) and "checkpoint" in one_line(r.stderr)
    assert not (tmp_path / "s" / "front.csv").exists()


def test_atomic_write_makes_a_missing_folder_and_refuses_a_file_as_folder(tmp_path):
    p = rs.atomic_write(tmp_path / "a" / "b" / "front.csv", b"x\n")       # folders made on the first write only
    assert p.read_bytes() == b"x\n"
    rs.atomic_write(p, b"y\n")
    assert p.read_bytes() == b"y\n" and [q.name for q in p.parent.iterdir()] == ["front.csv"]
    (tmp_path / "plain").write_text("not a folder")
    with pytest.raises(OSError):
        rs.atomic_write(tmp_path / "plain" / "front.csv", b"x\n")
    assert (tmp_path / "plain").read_text() == "not a folder"


def test_study_name_cannot_leave_the_results_folder(tmp_path):
    from railopt.study import StudyError
    for bad in ("../../x", "a/b", "..", "/etc/x"):
        with pytest.raises(StudyError, match="name: expected a plain name"):
            load_study(ROOT / "configs" / "modal_s4.yaml", [f"name={bad}"])
    with pytest.raises(StudyError, match="output: a study file may not name a folder with '..'"):
        load_study(ROOT / "configs" / "modal_s4.yaml", ["output=results/../../x"])


def test_yaml_bytes_are_the_pure_python_safe_dump():
    """The resolved study of every shipped study file, and awkward strings and numbers, written by the libyaml
    dumper give the text of PyYAML's pure-Python ``safe_dump``."""
    import yaml
    from railopt.study import CONFIG_DIR
    data = [load_study(p).resolved for p in sorted(CONFIG_DIR.glob("*.yaml")) if not p.name.startswith("search")]
    data.append({"name": "S4 \u00e9\u2013\u00b0 'q' \"d\" #x: y", "long": "word " * 60, "multi": "a\nb\n",
                 "numbers": [1e-300, -0.0, 12345678901234567890, float("inf"), 0.1], "empty": {}, "none": None,
                 "yes": "yes", "date": "2026-12-23", "deep": {"a": [{"b": [1, {"c": "d"}]}]}})
    assert len(data) > 20
    for d in data:
        assert rs.yaml_bytes(d) == yaml.safe_dump(rs.json_safe(d), sort_keys=False).encode(), d.get("name")
