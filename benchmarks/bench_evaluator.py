"""``make bench``: railopt's batched evaluator against a naive per-design route.

For 1000 random designs of ``configs/modal_s4.yaml`` and ``configs/local_cf_s2.yaml``
(all indices: J1L/M/T, J2 with the gradient, J3, J4), measured side by side in
one run on the same machine:

1. the naive route, written plainly below: per design, build the closed loop,
   add the track low-pass, ``scipy.linalg.solve_continuous_lyapunov`` with the
   delay cross terms of Eq. 3.99 from ``scipy.linalg.expm`` (one per wheelset
   pair) and ``scipy.signal.lsim`` for the gradient (the track velocity is
   piecewise linear on the grid, so lsim's first-order hold is exact there);
   each design is balanced first (``scipy.linalg.matrix_balance``, an exact
   similarity) because the controller realisations mix state scales of 1 and
   1e7, which otherwise costs the unbalanced solvers up to 1e-3 relative;
2. railopt's evaluator, :func:`railopt.evaluator.evaluate` (what
   ``railopt run`` calls), best of three repetitions after a warm-up;

and prints designs/s, their ratio, the largest relative difference of every
index between the two routes, the fraction of the flop-count limit (34 n^3
per Bartels–Stewart solve at the full state count n, at the dgemm rate this
machine reaches in the same run), the wall time of a full ``railopt run
configs/modal_s4.yaml`` at its shipped settings (references present), without (five runs, each timed between
two population-1000 timings, so that the evaluator's throughput inside the run is given against the population-1000
throughput of the same minutes) and with the criterion refinement, with the share spent outside the evaluator, the
evaluator's throughput at population 100 against population 1000 (the two timed in turns, four population-100
calls after each population-1000 one and an untimed one, so that a host whose speed drifts within minutes slows
both alike), the first-run kernel compilation in a fresh numba cache
(a subprocess with ``NUMBA_CACHE_DIR`` in a temporary folder) and the time to
load the compiled cache, what to re-measure at quiet load, and last a
machine-readable line for modal_s4.
"""
from __future__ import annotations

import os

# One BLAS thread per caller: SciPy's threaded OpenBLAS makes a 28 x 28 expm about 100 times slower on a
# loaded 2-core machine (16 ms instead of 0.15 ms); the evaluator runs its own threads over the population.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import resource
import subprocess
import threading
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla
import scipy.signal as ssig

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from railopt import evaluator, population_size  # noqa: E402
from railopt.analysis import indices  # noqa: E402
from railopt.analysis.gradient import refine_peak  # noqa: E402
from railopt.study import load_study, random_designs  # noqa: E402
from railopt.system import build  # noqa: E402
from railopt.track import gradient_accel, noise_intensity  # noqa: E402
from railopt.vehicle import delays  # noqa: E402

STUDIES = [("modal_s4", "passive_s4"), ("local_cf_s2", "passive_s2")]
COLUMNS = [c for c in indices.INDEX_COLUMNS if c != "stable"]


# ---------------------------------------------------------------------------------------------
# naive route: one design at a time, plain SciPy
# ---------------------------------------------------------------------------------------------
def naive_one(values: dict, config, tau: np.ndarray, t: np.ndarray, vel: np.ndarray):
    """``(Y, peaks, ok)`` of one design: Lyapunov with expm delay terms, lsim for the gradient."""
    track = config.track
    cl = build(values, config)
    A, B, C, D = cl.sys.A[0], cl.sys.B[0], cl.sys.C[0], cl.sys.D[0]
    n = A.shape[0]
    stable = bool(cl.ok[0]) and np.all(np.isfinite(A)) and np.linalg.eigvals(A).real.max() < -1e-9
    if not stable:
        return None, None, False
    s_out = cl.sys.output_index(indices.STOCHASTIC_OUTPUTS)
    g_out = cl.sys.output_index(indices.GRADIENT_OUTPUTS)
    # track low-pass in cascade: vw_j' = a vw_j - a w_j, a = -1/eps
    a = -1.0 / track.eps
    Af = np.block([[A, B], [np.zeros((4, n)), a * np.eye(4)]])
    Bf = np.vstack([np.zeros((n, 4)), -a * np.eye(4)])
    Cf = np.hstack([C[s_out], D[s_out]])
    _, (sc, _) = sla.matrix_balance(Af, permute=False, separate=True)
    Ab, Bb, Cb = Af / sc[:, None] * sc[None, :], Bf / sc[:, None], Cf * sc[None, :]
    Q = Bb @ Bb.T
    for j in range(4):
        for i in range(j):
            cross = np.outer(sla.expm(Ab * (tau[j] - tau[i])) @ Bb[:, i], Bb[:, j])
            Q += cross + cross.T
    X = sla.solve_continuous_lyapunov(Ab, -noise_intensity(track) * Q)
    Y = Cb @ X @ Cb.T
    # gradient: the closed loop driven by the track velocities (balanced the same way)
    _, (sg, _) = sla.matrix_balance(A, permute=False, separate=True)
    _, y, _ = ssig.lsim((A / sg[:, None] * sg[None, :], B / sg[:, None], C[g_out] * sg[None, :], D[g_out]),
                        vel, t)
    return Y, refine_peak(y[None])[0], True


def naive_route(study, X: np.ndarray):
    values = study.design_values(X)
    P = X.shape[0]
    config = study.config
    tau = delays(float(np.ravel(values["l_v"])[0]), float(np.ravel(values["l_b"])[0]), config.track.V)
    dt, acc = gradient_accel(config.track, tau)
    t = np.arange(acc.shape[0]) * dt
    vel = np.vstack([np.zeros((1, 4)), np.cumsum(acc[:-1], axis=0) * dt])
    ps, pg = len(indices.STOCHASTIC_OUTPUTS), len(indices.GRADIENT_OUTPUTS)
    Y = np.full((P, ps, ps), np.inf)
    peaks = np.full((P, pg), np.nan)
    ok = np.zeros(P, dtype=bool)
    for k in range(P):
        one = {key: (v[k:k + 1] if np.ndim(v) >= 1 and np.shape(v)[0] == P else v) for key, v in values.items()}
        Yk, pk, ok[k] = naive_one(one, config, tau, t, vel)
        if ok[k]:
            Y[k], peaks[k] = Yk, pk
    c_p = np.broadcast_to(np.asarray(values["c_p"], dtype=float), (P,))
    return indices.indices_from_stats(Y, peaks, c_p, ok)


# ---------------------------------------------------------------------------------------------
def rel_diff(a, b) -> dict:
    """Largest relative difference per index column (rows stable in both); inf if stability differs."""
    out = {}
    same = a["stable"].to_numpy() == b["stable"].to_numpy()
    both = a["stable"].to_numpy() & b["stable"].to_numpy()
    for c in COLUMNS:
        x, y = a[c].to_numpy()[both], b[c].to_numpy()[both]
        den = np.maximum(np.maximum(np.abs(x), np.abs(y)), 1e-300)
        r = np.where((x == 0) & (y == 0), 0.0, np.abs(x - y) / den)
        out[c] = float(r.max()) if r.size else 0.0
    out["stable_mismatch"] = int((~same).sum())
    return out


def dgemm_rate(threads: int, size: int = 1200, reps: int = 3) -> float:
    """Flop rate of large matrix products, one per thread on ``threads`` threads (the machine's practical peak)."""
    a = np.random.default_rng(0).random((size, size))
    a @ a
    best = np.inf
    for _ in range(reps):
        workers = [threading.Thread(target=lambda: a @ a) for _ in range(threads)]
        t0 = time.perf_counter()
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        best = min(best, time.perf_counter() - t0)
    return threads * 2 * size ** 3 / best


def time_fast(study, X, reps: int, small: int, small_reps: int = 4):
    """The whole population and its first ``small`` designs timed in turns (each round: the population
    once, then ``small_reps`` small calls), so that both see the same machine on a host whose speed
    drifts within minutes.  Returns the last index table, the best and median whole-population times,
    the median small-call time and the median over the rounds of each round's small-population
    throughput (its median call) over its whole-population throughput: typical calls on both sides,
    where a best of 32 small calls against a best of 8 whole ones would favour the small.

    Each round's small calls follow one untimed small call: the first call after a whole-population
    call finds the caches full of that call's arrays and ran 12-15 % slower than the fifth to eighth (medians
    of ten rounds, both studies), and a run makes small calls only."""
    values, part = study.design_values(X), study.design_values(X[:small])
    times, small_times, ratios = [], [], []
    for _ in range(reps):
        t0 = time.perf_counter()
        df = evaluator.evaluate(values, study.config)
        times.append(time.perf_counter() - t0)
        evaluator.evaluate(part, study.config)
        round_times = []
        for _ in range(small_reps):
            t0 = time.perf_counter()
            evaluator.evaluate(part, study.config)
            round_times.append(time.perf_counter() - t0)
        small_times += round_times
        ratios.append((small / statistics.median(round_times)) / (len(X) / times[-1]))
    return df, min(times), statistics.median(times), statistics.median(small_times), statistics.median(ratios)


def bench_study(name: str, fallback: str, designs: int, reps: int, seed: int, peak: float) -> dict:
    path = ROOT / "configs" / f"{name}.yaml"
    if not path.exists():
        print(f"{name}: configs/{name}.yaml missing, using {fallback} instead")
        name, path = fallback, ROOT / "configs" / f"{fallback}.yaml"
    study = load_study(path)
    X = random_designs(study, designs, seed)
    t0 = time.perf_counter()
    evaluator.evaluate(study.design_values(X[:64]), study.config)           # warm-up (loads compiled kernels)
    warm = time.perf_counter() - t0
    from railopt.fast.evaluator import last_run
    t0 = time.perf_counter()
    naive = naive_route(study, X)
    t_naive = time.perf_counter() - t0
    small = min(100, designs)                                           # population 100, as in railopt run
    fast, t_fast, t_fast_med, t_small, small_ratio = time_fast(study, X, reps, small)
    diff = rel_diff(fast, naive)
    cl = build(study.design_values(X), study.config)
    n = cl.sys.nstates + 4                                                 # with the track low-pass
    from railopt.fast.evaluator import fast_stats
    fast_stats(cl.sys, study.config.track, evaluator._tau(cl), indices.STOCHASTIC_OUTPUTS, indices.GRADIENT_OUTPUTS)
    info = dict(last_run)
    fast_dps, naive_dps = designs / t_fast, designs / t_naive
    flop_fraction = fast_dps * 34 * n ** 3 / peak
    worst = max(v for k, v in diff.items() if k != "stable_mismatch")
    if diff["stable_mismatch"]:
        worst = float("inf")
    print(f"\n{name}: {designs} random designs, {int(fast['stable'].sum())} stable; n = {n} states with the track "
          f"filter; bounce/pitch halves of {info['halves'][0]} + {info['halves'][1]} states (+ filter) for "
          f"{info['decoupled']} designs, full model for {info['full']}; gradient recursion "
          f"{info['gradient_steps'] / max(info['gradient_steps_full'], 1):.0%} of the steps to t_end, "
          f"mode by mode for {info.get('modal_records', 0)} designs")
    print(f"  naive (per design, SciPy)  : {naive_dps:10.1f} designs/s  ({t_naive:.2f} s)")
    print(f"  railopt batched evaluator  : {fast_dps:10.1f} designs/s  (best of {reps}: {t_fast:.3f} s, "
          f"median {t_fast_med:.3f} s; warm-up {warm:.2f} s, compiling the kernels if the cache is cold)")
    print(f"  ratio fast/naive           : {fast_dps / naive_dps:10.1f}")
    print(f"  flop-count limit           : {peak / (34 * n ** 3):10.0f} designs/s at 34 n^3 per solve "
          f"and {peak / 1e9:.1f} GFlop/s dgemm -> fraction {flop_fraction:.4f}")
    print(f"  population {small:<16d}: {small / t_small:10.1f} designs/s  (median call) "
          f"= {small_ratio:.0%} of the population-{designs} throughput (median over the {reps} rounds of "
          f"the two timed in turn)")
    print("  max relative difference per index: " + ", ".join(f"{k} {v:.1e}" for k, v in diff.items()
                                                            if k != "stable_mismatch")
          + f"; stability mismatches {diff['stable_mismatch']}")
    return dict(name=name, ratio=fast_dps / naive_dps, fast=fast_dps, naive=naive_dps, diff=worst,
                flop_fraction=flop_fraction, small=small_ratio)


def _timed_run(app, path: Path, out: Path, root: Path, extra: list[str]) -> tuple[float, float, int, str]:
    """(wall s, evaluator s, designs, first output line) of one ``railopt run``; raises on failure."""
    from typer.testing import CliRunner
    before = dict(evaluator.EVAL_STATS)
    t0 = time.perf_counter()
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(out), "--results-root", str(root), "--no-progress",
                                   "--force", *extra])
    wall = time.perf_counter() - t0
    if res.exit_code != 0:
        raise RuntimeError(f"exit {res.exit_code}: {res.output.strip()[-300:]}")
    ev = evaluator.EVAL_STATS["seconds"] - before["seconds"]
    nd = evaluator.EVAL_STATS["designs"] - before["designs"]
    return wall, ev, nd, (res.output.strip().splitlines() or [""])[0]


def _population_rate(study, values, reps: int = 3) -> float:
    """Designs/s of the evaluator on ``values`` (its median call of ``reps``)."""
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        evaluator.evaluate(values, study.config)
        times.append(time.perf_counter() - t0)
    return population_size(values) / statistics.median(times)


def bench_run(name: str = "modal_s4", rounds: int = 5, designs: int = 1000, seed: int = 5) -> dict:
    """Wall time of ``railopt run`` at the shipped settings, without and with the criterion refinement, and
    the share spent outside the evaluator; its references (passive optimum, F&S0, S0) are computed first,
    untimed, into a temporary results root, as ``make run`` finds them in ``results/`` after its first run.

    The run without refinement is timed ``rounds`` times, each between two timings of the evaluator on
    ``designs`` random designs: the evaluator's throughput inside the run (population 100, the designs
    NSGA-II makes) is given against the population-1000 throughput of the same minutes (the mean of the
    timings before and after that run), so that a host whose speed drifts within minutes slows both alike.
    Medians over the rounds."""
    path = ROOT / "configs" / f"{name}.yaml"
    try:
        from railopt.cli import app
    except ImportError as exc:                                            # pragma: no cover
        print(f"\nrailopt run: not available ({exc})")
        return {}
    study = load_study(path)
    big = study.design_values(random_designs(study, designs, seed))
    plain, beside = [], []
    with tempfile.TemporaryDirectory(prefix="railopt-bench-") as tmp:
        root = Path(tmp)
        try:
            _timed_run(app, path, root / "warm" / name, root, ["--set", "optimizer.refine.gens=0"])  # references
            before = _population_rate(study, big)
            for k in range(rounds):
                plain.append(_timed_run(app, path, root / f"plain{k}" / name, root, ["--set", "optimizer.refine.gens=0"]))
                after = _population_rate(study, big)
                beside.append(0.5 * (before + after))
                before = after
            refined = _timed_run(app, path, root / "refined" / name, root, [])
        except RuntimeError as exc:
            print(f"\nrailopt run {path.name}: failed ({exc})")
            return {}
    share = [(wall - ev) / wall for wall, ev, _, _ in plain]
    inside = [nd / max(ev, 1e-9) for _, ev, nd, _ in plain]
    ratio = [a / b for a, b in zip(inside, beside)]
    k = int(np.argsort(share)[len(share) // 2])                           # the median run, printed in full
    print(f"\nrailopt run configs/{path.name} (shipped settings, references present):")
    for label, (wall, ev, nd, _), note in (
            ("without refinement", plain[k], f" (median of {rounds} runs; shares "
                                             + ", ".join(f"{100 * x:.0f}" for x in share) + " %)"),
            ("with refinement", refined, "")):
        print(f"  {label:<19s}: wall {wall:.2f} s, {nd} designs evaluated in {ev:.2f} s "
              f"({nd / max(ev, 1e-9):.0f} designs/s inside the evaluator); outside the evaluator (pymoo, criteria, "
              f"I/O): {wall - ev:.2f} s = {100 * (wall - ev) / wall:.0f} %{note}")
    print(f"  inside the run at population 100: {statistics.median(inside):.0f} designs/s = "
          f"{statistics.median(ratio):.0%} of the population-{designs} throughput timed beside each run "
          f"({statistics.median(beside):.0f} designs/s; per run " + ", ".join(f"{x:.0%}" for x in ratio) + ")")
    return {"share": statistics.median(share), "in_run": statistics.median(ratio)}


def bench_compile() -> dict:
    """First-run kernel compilation in a fresh numba cache, then the load of that cache (subprocesses)."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="railopt-numba-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for key in ("compile", "load"):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "railopt.fast.warmup"], env=env, cwd=ROOT,
                                 capture_output=True, text=True)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            if res.returncode != 0:
                print(f"\nkernel compilation: failed ({res.stderr.strip()[-300:]})")
                return {}
            out[key] = (wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    print(f"\nfirst-run kernel compilation (fresh NUMBA_CACHE_DIR, subprocess): {out['compile'][0]:.1f} s wall, "
          f"{out['compile'][1]:.1f} s CPU; loading that cache afterwards: {out['load'][0]:.1f} s wall "
          f"(what the first railopt run after make install pays; make install compiles into the package cache)")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=1000)
    ap.add_argument("--reps", type=int, default=8,
                    help="rounds of one whole-population call and four population-100 calls (best of each)")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--no-run", action="store_true", help="skip the railopt run timing")
    ap.add_argument("--no-compile", action="store_true", help="skip the fresh-cache compilation timing")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    load = os.getloadavg()
    from railopt.fast.evaluator import THREADS
    peak = dgemm_rate(THREADS)
    print(f"machine: {os.cpu_count()} CPUs, {THREADS} evaluator threads, load average {load[0]:.2f}; "
          f"dgemm {peak / 1e9:.1f} GFlop/s")
    results = [bench_study(name, fb, args.designs, args.reps, args.seed, peak) for name, fb in STUDIES]
    run = bench_run(seed=args.seed) if not args.no_run else {}
    if not args.no_compile:
        bench_compile()
    load = os.getloadavg()
    print(f"\nbench wall time {time.perf_counter() - t_start:.1f} s, load average now {load[0]:.2f}")
    print("targets (re-measure with `make bench` at quiet load, load average below 0.5 on this 2-CPU machine): "
          + "; ".join(f"{r['name']} >= 10000 designs/s ({r['fast']:.0f} now) and >= 60x naive ({r['ratio']:.1f}x now)"
                      for r in results)
          + f"; population 100 >= 80 % of population 1000 ({min(r['small'] for r in results):.0%} now"
          + (f", {run['in_run']:.0%} inside the run" if run else "") + "); "
          + (f"outside the evaluator <= 15 % of a run without refinement ({100 * run['share']:.0f} % now); " if run else "")
          + "index differences <= 1e-10; first-run compilation <= 10 s")
    r = results[0]
    print(f"bench: ratio={r['ratio']:.1f} fast_designs_per_s={r['fast']:.0f} naive_designs_per_s={r['naive']:.1f} "
          f"max_rel_diff={max(x['diff'] for x in results):.1e} flop_fraction={r['flop_fraction']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
