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
    arrays, _ = rs.load_checkpoint(full.out / "checkpoint.npz")
    feas = arrays["CV"][:, 0] <= 0
    h = json.loads((full.out / "run.json").read_text())
    assert h["generations"] == 4
    # the case that crashed --resume: some designs ranked, some not
    hist = (full.out / "history.csv").read_text().splitlines()
    assert any(0 < int(r.split(",")[2]) < 16 for r in hist[1:]), hist
    assert np.isnan(arrays["data_rank"]).any() == (~feas).any()


@pytest.mark.parametrize("gen", [1, 2, 3])
def test_sigkill_after_each_generation_then_resume_gives_the_same_front(tmp_path, full, gen):
    out = tmp_path / "k"
    r = cli(ARGS + ["--out", str(out)], env={KILL_AFTER_ENV: str(gen)})
    assert r.returncode == -9, r.stderr
    assert not (out / "front.csv").exists()
    _, meta = rs.load_checkpoint(out / "checkpoint.npz")
    assert meta["n_gen"] == gen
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

def _interrupted(tmp_path, gen=2) -> Path:
    res = run_study(study(tmp_path, "i"), progress=False, stop_after=gen)
    assert not res.completed
    return res.out


def _rewrite(path: Path, change) -> None:
    """Re-save a checkpoint after ``change(arrays, meta)`` with a valid hash (a deliberate alteration)."""
    arrays, meta = rs.load_checkpoint(path)
    change(arrays, meta)
    rs.save_checkpoint(path, arrays, meta)


def _raw_npz(path: Path, drop: str) -> None:
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files if k != drop}
    with open(path, "wb") as fh:
        np.savez(fh, **members)


DAMAGE = {
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),
    "zero_length": lambda p: p.write_bytes(b""),
    "wrong_bytes": lambda p: p.write_bytes(p.read_bytes()[:200] + bytes(64) + p.read_bytes()[264:]),
    "text": lambda p: p.write_text("not a checkpoint\n"),
    "missing_X": lambda p: _raw_npz(p, "X"),
    "missing_hash": lambda p: _raw_npz(p, "__sha256__"),
    "hash_mismatch_F": lambda p: _raw_npz_edit(p, "F", lambda a: a * 0.5),
    "n_gen_beyond_history": lambda p: _rewrite(p, lambda a, m: m.update(n_gen=m["n_gen"] + 5)),
    "F_overwritten": lambda p: _rewrite(p, lambda a, m: a.update(F=np.zeros_like(a["F"]))),
    "X_nan": lambda p: _rewrite(p, lambda a, m: a["X"].__setitem__((0, 0), np.nan)),
    "X_out_of_bounds": lambda p: _rewrite(p, lambda a, m: a["X"].__setitem__((0, 0), 99.0)),
    "X_wrong_shape": lambda p: _rewrite(p, lambda a, m: a.update(X=a["X"][:, :2])),
    "history_short": lambda p: _rewrite(p, lambda a, m: a.update(hist_generation=a["hist_generation"][:1])),
    "rng_garbage": lambda p: _rewrite(p, lambda a, m: m.update(rng={"bit_generator": "nope"})),
    "penalty_negative": lambda p: _rewrite(p, lambda a, m: m.update(penalty_J1sup=-3.0)),
    "CV_inconsistent": lambda p: _rewrite(p, lambda a, m: a.update(CV=a["CV"] + 1.0)),
    "directory": lambda p: (p.unlink(), p.mkdir()),
}


def _raw_npz_edit(path: Path, key: str, f) -> None:
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    members[key] = f(members[key])
    with open(path, "wb") as fh:
        np.savez(fh, **members)


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_a_damaged_or_altered_checkpoint_is_one_line_and_nothing_changes(tmp_path, kind):
    out = _interrupted(tmp_path)
    DAMAGE[kind](out / "checkpoint.npz")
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
        (target / "checkpoint.npz").mkdir(parents=True)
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


def _members():
    rng = np.random.default_rng(3)
    return {"__meta__": np.array('{"rng": "pcg64", "name": "S4 \u00e9"}'), "X": rng.random((7, 3)),
            "n": np.arange(5), "feasible": rng.random(4) > 0.5, "empty": np.empty((0, 5)),
            "strided": rng.random((2, 3, 4)).transpose(2, 0, 1), "scalar": np.float64(3.5),
            "f32_\u00e9": np.ones(2, dtype=np.float32), "long": np.array(["x" * 70000]), "be": np.arange(3, dtype=">i4")}


def test_npz_bytes_reads_back_as_np_savez_writes(tmp_path):
    """The checkpoint's archive writer against NumPy's: every member, dtype, shape and value as np.load
    reads np.savez's archive of the same arrays, a ZIP whose CRCs check, and the same bytes for the same
    content."""
    import io
    import zipfile
    members = _members()
    data = rs.npz_bytes(members)
    ref = io.BytesIO()
    np.savez(ref, **members)
    assert zipfile.ZipFile(io.BytesIO(data)).testzip() is None
    with np.load(io.BytesIO(data), allow_pickle=False) as ours, np.load(io.BytesIO(ref.getvalue())) as theirs:
        assert ours.files == theirs.files == list(members)
        for k in members:
            assert ours[k].dtype == theirs[k].dtype and ours[k].shape == theirs[k].shape, k
            assert np.array_equal(ours[k], theirs[k]) and ours[k].tobytes() == theirs[k].tobytes(), k
    assert rs.npz_bytes(_members()) == data
    with pytest.raises(TypeError, match="pickling"):
        rs.npz_bytes({"o": np.array([None, 1], dtype=object)})
    damaged = bytearray(data)
    damaged[len(data) // 2] ^= 0xFF
    assert zipfile.ZipFile(io.BytesIO(bytes(damaged))).testzip() == "long.npy"      # its CRC catches the flip


def test_a_checkpoint_round_trips_and_a_failed_write_leaves_the_old_one(tmp_path, monkeypatch):
    arrays = {k: v for k, v in _members().items() if k != "__meta__"}
    meta = {"n_gen": 3, "rng": {"state": 2 ** 100}}
    p = rs.save_checkpoint(tmp_path / "checkpoint.npz", arrays, meta)
    back, meta_back = rs.load_checkpoint(p)
    assert meta_back == meta and list(back) == list(arrays)
    assert all(np.array_equal(back[k], arrays[k]) for k in arrays)
    before = p.read_bytes()

    def full(fd):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError):
        rs.save_checkpoint(p, {**arrays, "X": arrays["X"] + 1}, meta)
    assert p.read_bytes() == before and [q.name for q in tmp_path.iterdir()] == ["checkpoint.npz"]


def test_merged_json_reads_back_as_the_merged_record():
    head = {"fingerprint": "ab", "hv_ref": {"J2_cm": 10.0}, "penalty_J1sup": float("nan"), "seed": 1}
    more = {"n_gen": 3, "rng": {"state": {"state": 2 ** 100, "inc": 7}}, "elapsed_s": 1.5, "seed": 2}
    for a, b in ((head, more), ({}, more), (head, {}), ({}, {})):
        text = rs.merged_json(json.dumps(rs.json_safe(a), sort_keys=True), b)
        assert json.loads(text) == rs.json_safe({**a, **b})        # a repeated key: the later value, as {**a, **b}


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
