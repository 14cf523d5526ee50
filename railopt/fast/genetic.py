"""Compiled twins of pymoo 0.6.2's NSGA-II operators, their random draws included.

:class:`railopt.optimize.nsga2.ColumnNSGA2` runs pymoo's generation on
arrays.  At population 100, what was left of its cost was the many small
NumPy calls of the mating rounds (binary tournament, SBX (Deb & Agrawal
1995), polynomial mutation (Deb & Goyal 1996), the draws between them and
the duplicate test) and of the survival (non-dominated sorting, crowding,
the tie-breaking sort).  :func:`offspring` makes a generation's offspring in
one call, every round of it, and :func:`rank_and_crowding` its survival.
Their loops do the same IEEE operations, element by element, in the same
order, so their results are pymoo's to the bit:

* every random draw is made inside the kernels, from the algorithm's own
  generator, in pymoo's order and sizes.  The kernels call the bit
  generator through NumPy's documented ctypes interface
  (``BitGenerator.ctypes``: its state and its ``next_uint64``,
  ``next_uint32`` and ``next_double``, as in NumPy's "Extending via
  Numba").  They turn the bits into values as ``Generator`` does in NumPy's
  ``distributions.c``: ``random`` is ``next_double``, ``integers(0, n)`` is
  Lemire's bounded draw on 32 bits, and ``permutation(n)`` is the
  Fisher–Yates shuffle with ``random_interval``.  :func:`draws_match` checks
  this against ``Generator`` itself once per process and bit generator; where
  it does not hold, the glue draws from NumPy and runs pymoo's operators;
* every ``np.power`` and the survival's tie-breaking ``np.argsort`` are
  still NumPy's, taken from inside the kernel (``objmode``) on the gathered
  elements, as pymoo takes them.  NumPy may use a vectorised ``pow`` (SVML on
  AVX-512 machines) whose last bit can differ from the C library's, and its
  quicksort orders ties its own way; the pairs too close to ``eps`` for the
  duplicate test are SciPy's ``cdist``, as pymoo measures them.

``tests/test_nsga2.py`` runs pymoo's own class and the column class in
lockstep and compares every generation bit for bit.
"""
from __future__ import annotations

import ctypes
import functools

import numpy as np
from llvmlite import ir
from numba import njit, objmode, types
from numba.extending import intrinsic, register_jitable

__all__ = ["bit_generator", "draws_match", "draws_probe", "offspring", "sbx_offspring", "pm_offspring",
           "tournament", "duplicates", "crowding_distance", "rank_and_crowding"]


# -- NumPy's Generator draws inside the kernels ---------------------------------------------------------
def _call_next(rtype):
    """An intrinsic ``f(fn, state)`` calling the bit generator's C function at address ``fn`` on its state."""
    @intrinsic
    def call(typingctx, fn, state):
        def codegen(context, builder, signature, args):
            ptr = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(context.get_value_type(rtype), (ptr,))
            return builder.call(builder.inttoptr(args[0], fnty.as_pointer()), (builder.inttoptr(args[1], ptr),))
        return rtype(types.uint64, types.uint64), codegen
    return call


_next_uint64, _next_uint32, _next_double = (_call_next(t) for t in (types.uint64, types.uint32, types.float64))


def bit_generator(rng: np.random.Generator) -> np.ndarray:
    """The handle the kernels draw from: the state address of ``rng``'s bit generator and the addresses
    of its ``next_uint64``, ``next_uint32`` and ``next_double`` (``BitGenerator.ctypes``).  Valid while
    ``rng`` lives; the kernels draw without ``Generator``'s lock (one thread)."""
    c = rng.bit_generator.ctypes
    fn = [ctypes.cast(f, ctypes.c_void_p).value for f in (c.next_uint64, c.next_uint32, c.next_double)]
    return np.array([c.state_address, *fn], dtype=np.uint64)


@register_jitable
def _random(bg):
    """``Generator.random()``: ``next_double``."""
    return _next_double(bg[3], bg[0])


@register_jitable
def _uniform(bg, n):
    """``Generator.random(n)`` (any shape of ``n`` values: C order)."""
    out = np.empty(n)
    for i in range(n):
        out[i] = _next_double(bg[3], bg[0])
    return out


@register_jitable
def _below(bg, n):
    """``Generator.integers(0, n)`` for ``1 <= n < 2**32``: none drawn for ``n == 1``, else Lemire's
    bounded draw on ``next_uint32`` (NumPy's ``buffered_bounded_lemire_uint32``)."""
    rng = np.uint64(n - 1)
    if rng == 0:
        return 0
    excl = rng + np.uint64(1)
    m = np.uint64(_next_uint32(bg[2], bg[0])) * excl
    left = m & np.uint64(0xFFFFFFFF)
    if left < excl:
        threshold = (np.uint64(0xFFFFFFFF) - rng) % excl
        while left < threshold:
            m = np.uint64(_next_uint32(bg[2], bg[0])) * excl
            left = m & np.uint64(0xFFFFFFFF)
    return np.int64(m >> np.uint64(32))


@register_jitable
def _interval(bg, mx):
    """NumPy's ``random_interval``: a value in ``[0, mx]`` by masked rejection (``next_uint32`` while
    ``mx`` fits 32 bits)."""
    if mx == 0:
        return 0
    top = np.uint64(mx)
    mask = top
    for s in (1, 2, 4, 8, 16, 32):
        mask |= mask >> np.uint64(s)
    if top <= np.uint64(0xFFFFFFFF):
        while True:
            v = np.uint64(_next_uint32(bg[2], bg[0])) & mask
            if v <= top:
                return np.int64(v)
    while True:
        v = _next_uint64(bg[1], bg[0]) & mask
        if v <= top:
            return np.int64(v)


@register_jitable
def _permutation(bg, out):
    """``Generator.permutation(len(out))`` into ``out``: ``arange`` shuffled from the end (``_shuffle_raw``)."""
    n = out.shape[0]
    for i in range(n):
        out[i] = i
    for i in range(n - 1, 0, -1):
        j = _interval(bg, i)
        out[i], out[j] = out[j], out[i]


@njit(cache=True, nogil=True)
def draws_probe(bg, sizes):
    """For each ``n`` of ``sizes`` in turn: ``permutation(n)``, ``integers(0, n)`` and ``random()``, as
    integers (the permutations and draws, in order) and floats (:func:`draws_match`)."""
    ints = np.empty(int(np.sum(sizes)) + len(sizes), dtype=np.int64)
    floats = np.empty(len(sizes))
    q = 0
    for k in range(len(sizes)):
        n = sizes[k]
        _permutation(bg, ints[q:q + n])
        ints[q + n] = _below(bg, n)
        q += n + 1
        floats[k] = _random(bg)
    return ints, floats


#: the sizes :func:`draws_match` draws (rejections in both bounded draws; the uint32 half kept in between)
_PROBE = np.array([1, 2, 3, 5, 7, 24, 100, 257, 1000, 3, 65537, 2, 1], dtype=np.int64)


@functools.lru_cache(maxsize=None)
def draws_match(kind: type) -> bool:
    """Whether the kernels draw what ``Generator`` draws with a bit generator of class ``kind``: the
    same values and the same state after :func:`draws_probe`."""
    try:
        a, b = (np.random.Generator(kind(20261224)) for _ in range(2))
        ints, floats = draws_probe(bit_generator(a), _PROBE)
    except Exception:                                     # noqa: BLE001 - no ctypes interface: NumPy draws
        return False
    want_i, want_f = [], []
    for n in _PROBE:
        want_i.extend(b.permutation(int(n)))
        want_i.append(b.integers(0, int(n)))
        want_f.append(b.random())
    return (np.array_equal(ints, want_i) and floats.tobytes() == np.array(want_f).tobytes()
            and _same(a.bit_generator.state, b.bit_generator.state))


def _same(x, y) -> bool:
    """Equal bit generator states (dicts of ints and, for some bit generators, arrays)."""
    if isinstance(x, dict):
        return isinstance(y, dict) and x.keys() == y.keys() and all(_same(x[k], y[k]) for k in x)
    return bool(np.array_equal(x, y))


@register_jitable
def _power(a, b):
    """``np.power(a, b)`` by NumPy itself (1-d float arrays; the caller sets ``np.errstate``)."""
    if a.shape[0] == 0:
        return a.copy()
    return _numpy_power(a, b)


@register_jitable
def _numpy_power(a, b):
    with objmode(p="float64[:]"):
        p = np.power(a, b)
    return p


# -- the operators ----------------------------------------------------------------------------------------
@register_jitable
def _sbx_pairs(X, xl, xu, r_var, prob_var, eta, eps):
    """``cross_sbx`` up to its first power: the crossed variables and their SBX spreads.

    ``X`` (2, n_matings, n_var) parents; ``r_var`` the draws for the variable mask.  Returns the mask,
    ``y1 <= y2`` of each of the ``k`` crossed pairs, ``delta``, the spreads ``beta`` of both sides and
    the exponent ``-(eta + 1)`` (each ``2 k``: the lower side, then the upper), and ``eta``.
    """
    nm, nv = X.shape[1], X.shape[2]
    cross = np.zeros((nm, nv), dtype=np.bool_)
    k = 0
    for i in range(nm):
        for j in range(nv):
            c = r_var[i, j] < prob_var
            if np.abs(X[0, i, j] - X[1, i, j]) <= eps or xl[j] == xu[j]:
                c = False
            cross[i, j] = c
            k += c
    y1, y2, delta = np.empty(k), np.empty(k), np.empty(k)
    sm = np.empty(k, dtype=np.bool_)
    beta, expo = np.empty(2 * k), np.empty(2 * k)
    q = 0
    for i in range(nm):
        for j in range(nv):
            if cross[i, j]:
                p1, p2 = X[0, i, j], X[1, i, j]
                sm[q] = p1 < p2
                y1[q] = p1 if sm[q] else p2
                y2[q] = p2 if sm[q] else p1
                delta[q] = y2[q] - y1[q]
                beta[q] = 1.0 + (2.0 * (y1[q] - xl[j]) / delta[q])
                beta[k + q] = 1.0 + (2.0 * (xu[j] - y2[q]) / delta[q])
                expo[q] = expo[k + q] = -(eta + 1.0)
                q += 1
    return cross, sm, y1, y2, delta, beta, expo


@register_jitable
def _sbx_alpha(power, rand, eta):
    """``calc_betaq`` between its powers: ``alpha = 2 - beta^-(eta+1)``, the base of the second power
    (``rand alpha`` where ``rand <= 1/alpha``, else ``1 / (2 - rand alpha)``), the branch taken
    (1, 2, or 0 where neither comparison holds: NaN) and the exponent ``1 / (eta + 1)``; both sides."""
    k = rand.shape[0]
    base, expo = np.empty(2 * k), np.empty(2 * k)
    branch = np.zeros(2 * k, dtype=np.int8)
    for s in range(2):
        for q in range(k):
            alpha = 2.0 - power[s * k + q]
            ra = rand[q] * alpha
            if rand[q] <= (1.0 / alpha):
                branch[s * k + q] = 1
                base[s * k + q] = ra
            else:
                base[s * k + q] = 1.0 / (2.0 - ra)
                if rand[q] > (1.0 / alpha):
                    branch[s * k + q] = 2
            expo[s * k + q] = 1.0 / (eta + 1.0)
    return base, branch, expo


@register_jitable
def _sbx_children(X, xl, xu, cross, sm, y1, y2, delta, power, branch, r_bin, prob_bin):
    """The rest of ``cross_sbx``: children, the exchange (``prob_bin`` per mating), the clamp."""
    nm, nv = X.shape[1], X.shape[2]
    k = y1.shape[0]
    Q = X.copy()
    q = 0
    for i in range(nm):
        for j in range(nv):
            if not cross[i, j]:
                continue
            b1 = power[q] if branch[q] else 0.0
            b2 = power[k + q] if branch[k + q] else 0.0
            c1 = 0.5 * ((y1[q] + y2[q]) - b1 * delta[q])
            c2 = 0.5 * ((y1[q] + y2[q]) + b2 * delta[q])
            ch1 = c1 if sm[q] else c2
            ch2 = c2 if sm[q] else c1
            if (r_bin[q] < prob_bin[i]) != (X[0, i, j] > X[1, i, j]):
                ch1, ch2 = ch2, ch1
            Q[0, i, j], Q[1, i, j] = ch1, ch2
            q += 1
    for p in range(2):
        for i in range(nm):
            for j in range(nv):
                if Q[p, i, j] < xl[j]:
                    Q[p, i, j] = xl[j]
                if Q[p, i, j] > xu[j]:
                    Q[p, i, j] = xu[j]
    return Q


@register_jitable
def _sbx(bg, X, xl, xu, eta, prob_var, prob_exch, prob_bin, eps):
    """pymoo's ``SBX._do`` with two offspring and scalar parameters, its draws from ``bg``: the exchange
    draw per mating (``prob_bin`` 0 where it exceeds ``prob_exch``), then ``cross_sbx``."""
    nm, nv = X.shape[1], X.shape[2]
    pb = np.empty(nm)
    for i in range(nm):
        pb[i] = 0.0 if _random(bg) > prob_exch else prob_bin
    cross, sm, y1, y2, delta, beta, expo = _sbx_pairs(X, xl, xu, _uniform(bg, nm * nv).reshape(nm, nv),
                                                      prob_var, eta, eps)
    rand = _uniform(bg, y1.shape[0])
    base, branch, expo = _sbx_alpha(_power(beta, expo), rand, eta)
    power = _power(base, expo)
    return _sbx_children(X, xl, xu, cross, sm, y1, y2, delta, power, branch, _uniform(bg, y1.shape[0]), pb)


@register_jitable
def _pm(bg, X, xl, xu, eta, prob, at_least_once):
    """pymoo's ``PM._do`` with scalar ``eta`` and per-variable probability ``prob``, its draws from
    ``bg``.  ``at_least_once``: a row none of whose draws falls below ``prob`` gets one variable drawn to
    mutate (``mut_binomial``'s ``row_at_least_once_true``: one ``integers(n_var)`` draw per such row, in
    row order), before the fixed variables (``xl == xu``) are left out; ``prob`` not NaN or -inf then."""
    n, nv = X.shape
    r_mut = _uniform(bg, n * nv).reshape(n, nv)
    if at_least_once:
        for i in range(n):
            hit = False
            for j in range(nv):
                hit = hit or r_mut[i, j] < prob
            if not hit:
                r_mut[i, _below(bg, nv)] = -np.inf              # below any probability: mutated
    mut = np.zeros((n, nv), dtype=np.bool_)
    k = 0
    for i in range(n):
        for j in range(nv):
            mut[i, j] = r_mut[i, j] < prob and xl[j] != xu[j]
            k += mut[i, j]
    rand = _uniform(bg, k)
    # the base 1 - delta of the first power on the side ``rand`` picks, and its exponent eta + 1
    xy, ex = np.empty(k), np.full(k, eta + 1.0)
    q = 0
    for i in range(n):
        for j in range(nv):
            if mut[i, j]:
                if rand[q] <= 0.5:
                    xy[q] = 1.0 - (X[i, j] - xl[j]) / (xu[j] - xl[j])
                else:
                    xy[q] = 1.0 - (xu[j] - X[i, j]) / (xu[j] - xl[j])
                q += 1
    power = _power(xy, ex)
    val, ex = np.empty(k), np.full(k, 1.0 / (eta + 1.0))   # ``val`` on either side, exponent 1 / (eta + 1)
    for q in range(k):
        r = rand[q]
        if r <= 0.5:
            val[q] = 2.0 * r + (1.0 - 2.0 * r) * power[q]
        else:
            val[q] = 2.0 * (1.0 - r) + 2.0 * (r - 0.5) * power[q]
    power = _power(val, ex)
    Xp = X.copy()                                             # ``deltaq``, the mutated values, both clamps
    q = 0
    for i in range(n):
        for j in range(nv):
            if mut[i, j]:
                d = power[q] - 1.0 if rand[q] <= 0.5 else 1.0 - power[q]
                y = X[i, j] + d * (xu[j] - xl[j])
                if y < xl[j]:
                    y = xl[j]
                if y > xu[j]:
                    y = xu[j]
                Xp[i, j] = y
                q += 1
    for i in range(n):
        for j in range(nv):
            if Xp[i, j] < xl[j]:
                Xp[i, j] = xl[j]
            if Xp[i, j] > xu[j]:
                Xp[i, j] = xu[j]
    return Xp


@register_jitable
def _duel(P, F, CV, crowding):
    """pymoo's ``binary_tournament`` (``comp_by_dom_and_crowding``) without its tie draws: the winner of
    each pair ``P[t] = (a, b)``, and the ties (winner -1) that the caller breaks in tournament order.

    Deb's rules (Deb 2000; thesis section 6.2): the smaller violation wins when either design is
    infeasible; between feasible designs the dominating one, otherwise the larger crowding distance.
    """
    n_t, n_obj = P.shape[0], F.shape[1]
    S = np.empty(n_t, dtype=np.int64)
    for t in range(n_t):
        a, b = P[t, 0], P[t, 1]
        cva, cvb = CV[a, 0], CV[b, 0]
        S[t] = -1
        if cva > 0.0 or cvb > 0.0:
            if cva < cvb:
                S[t] = a
            elif cva > cvb:
                S[t] = b
            continue
        a_better = b_better = False
        for o in range(n_obj):
            if F[a, o] < F[b, o]:
                a_better = True
            if F[b, o] < F[a, o]:
                b_better = True
        if a_better and not b_better:
            S[t] = a
        elif b_better and not a_better:
            S[t] = b
        elif crowding[a] > crowding[b]:
            S[t] = a
        elif crowding[a] < crowding[b]:
            S[t] = b
    return S


@njit(cache=True, nogil=True)
def tournament(P, F, CV, crowding):
    """:func:`_duel` (the glue draws the ties from NumPy where :func:`draws_match` does not hold)."""
    return _duel(P, F, CV, crowding)


@njit(cache=True, nogil=True, error_model="numpy")
def sbx_offspring(bg, X, xl, xu, eta, prob_var, prob_exch, prob_bin, eps):
    """pymoo's ``SBX._do`` with two offspring and scalar parameters, drawn from ``bg``."""
    return _sbx(bg, X, xl, xu, eta, prob_var, prob_exch, prob_bin, eps)


@njit(cache=True, nogil=True, error_model="numpy")
def pm_offspring(bg, X, xl, xu, eta, prob, at_least_once):
    """pymoo's ``PM._do`` with scalar ``eta`` and ``prob`` (per variable), drawn from ``bg``."""
    return _pm(bg, X, xl, xu, eta, prob, at_least_once)


@register_jitable
def _mate_round(bg, Xpop, F, CV, crowding, xl, xu, n_matings, prob_cross, eta_c, prob_var_c, prob_exch,
                prob_bin, eps, prob_mut, eta_m, prob_var_m, at_least_once):
    """One of pymoo's mating rounds (``Mating._do``) with a binary tournament, SBX with two offspring and
    PM, scalar parameters, drawn from ``bg``: the ``2 n_matings`` offspring, before duplicates go.

    The tournament's pairs come from ``ceil(4 n_matings / N)`` permutations of the ``N`` designs, its ties
    from one ``integers(0, 2)`` draw each in tournament order; a mating is crossed where its draw is below
    ``prob_cross`` (the others keep their parents); a child is mutated where its draw is at most
    ``prob_mut`` (the PM of every child is drawn first).
    """
    N, nv = Xpop.shape
    n_random = 4 * n_matings
    P = np.empty(((n_random + N - 1) // N) * N, dtype=np.int64)
    for p in range(P.shape[0] // N):
        _permutation(bg, P[p * N:(p + 1) * N])
    P = P[:n_random].reshape(2 * n_matings, 2)
    S = _duel(P, F, CV, crowding)
    for t in range(S.shape[0]):
        if S[t] < 0:
            S[t] = P[t, _below(bg, 2)]                          # Generator.choice([a, b])
    X = np.empty((2, n_matings, nv))
    for i in range(n_matings):
        for p in range(2):
            X[p, i, :] = Xpop[S[2 * i + p], :]
    cross = _uniform(bg, n_matings) < prob_cross
    Xp = X.copy()
    if np.any(cross):
        Q = _sbx(bg, X, xl, xu, eta_c, prob_var_c, prob_exch, prob_bin, eps)
        for i in range(n_matings):
            if cross[i]:
                Xp[:, i, :] = Q[:, i, :]
    Xp = Xp.reshape(2 * n_matings, nv)
    Xm = _pm(bg, Xp, xl, xu, eta_m, prob_var_m, at_least_once)
    for r in range(2 * n_matings):
        if _random(bg) <= prob_mut:
            Xp[r, :] = Xm[r, :]
    return Xp


@register_jitable
def _near_rows(X, Y, lower, eps):
    """Rows of ``X`` within Euclidean distance ``eps`` of a row of ``Y`` (``lower``: of an earlier row of
    ``X`` itself, ``Y`` unused), decided on the sum of squares wherever it is clear of ``eps**2`` by a
    relative margin of 1e-6 (a zero sum is a duplicate at any ``eps >= 0``); the pairs too close to call
    are returned as ``(i, j)`` rows for the caller to decide with SciPy's ``cdist``, with ``False`` when
    there were more than ``len(X)`` of them (then decide every row), and NaN distances never count.

    The sum of squares starts with the first coordinate's square and never falls below a term it has
    added, so only the pairs whose first square is at most ``hi`` are summed: in the rows sorted on
    the first coordinate those are one run around ``X[i, 0]`` (the square of the rounded difference is
    monotone on either side), found by two binary searches on that same test.  They are taken in row
    order, so the rows found and the pairs returned are those of the test of every pair."""
    n, nv = X.shape
    Z = X if lower else Y
    m = Z.shape[0]
    near = np.zeros(n, dtype=np.bool_)
    doubt = np.full((n, 2), -1, dtype=np.int64)
    nd = 0
    hi, lo = (eps * (1.0 + 1e-6)) ** 2, (eps * (1.0 - 1e-6)) ** 2
    order = np.argsort(Z[:, 0], kind="mergesort")         # NaN first coordinates last
    key = Z[order, 0]
    cand = np.empty(m, dtype=np.int64)
    for i in range(n):
        x0 = X[i, 0]
        if x0 != x0:
            continue                                        # NaN: every distance NaN
        p = np.searchsorted(key, x0, side="left")          # keys below x0 before p
        ga, gb = 0, p                                       # first key below x0 that passes: in [0, p]
        while ga < gb:
            mid = (ga + gb) // 2
            d = x0 - key[mid]
            if d * d <= hi:                                 # the first term of the sum below
                gb = mid
            else:
                ga = mid + 1
        ha, hb = p, m                                       # first key from x0 up that fails: in [p, m]
        while ha < hb:
            mid = (ha + hb) // 2
            d = x0 - key[mid]
            if d * d <= hi:
                ha = mid + 1
            else:
                hb = mid
        nc = 0
        for q in range(ga, ha):
            j = order[q]
            if not lower or j < i:
                cand[nc] = j
                nc += 1
        if nc == 0:
            continue
        cs = np.sort(cand[:nc])
        for q in range(nc):
            j = cs[q]
            s = 0.0
            for v in range(nv):
                d = X[i, v] - Z[j, v]
                s += d * d
            if s != s or s > hi:
                continue
            if s <= 0.0 or s < lo:
                near[i] = True
                break
            if nd == n:
                return near, doubt, False
            doubt[nd, 0], doubt[nd, 1] = i, j
            nd += 1
    return near, doubt[:nd], True


def _cdist_near(X, Y, lower, eps):
    """pymoo's own duplicate test (``DefaultDuplicateElimination._do``): every distance by SciPy's ``cdist``."""
    from scipy.spatial.distance import cdist
    D = cdist(X, X if lower else Y)
    if lower:
        D[np.triu_indices(len(X))] = np.inf
    D[np.isnan(D)] = np.inf
    return np.any(D <= eps, axis=1)


def _cdist_pair(x, y):
    """SciPy's ``cdist`` of one pair of rows (``x``, ``y`` of one row each), as pymoo measures it."""
    from scipy.spatial.distance import cdist
    return float(cdist(x, y)[0, 0])


@register_jitable
def _duplicates(X, Y, lower, eps):
    """``DefaultDuplicateElimination._do`` on arrays: rows of ``X`` within ``eps`` of an earlier row of ``X``
    (``lower``; ``Y`` unused) or of a row of ``Y``.  :func:`_near_rows` decides the clear pairs; a pair too
    close to ``eps`` to call from the sums of squares is measured by SciPy's ``cdist`` (``objmode``), as
    pymoo measures every pair, and every pair is where there were too many of them."""
    near, doubt, complete = _near_rows(X, Y, lower, eps)
    if not complete:
        return _scipy_near(X, Y, lower, eps)
    for q in range(doubt.shape[0]):
        i, j = doubt[q, 0], doubt[q, 1]
        if not near[i]:
            d = _scipy_pair(X[i:i + 1], (X if lower else Y)[j:j + 1])
            near[i] = d == d and d <= eps
    return near


@register_jitable
def _scipy_near(X, Y, lower, eps):
    with objmode(near="boolean[:]"):
        near = _cdist_near(X, Y, lower, eps)
    return near


@register_jitable
def _scipy_pair(x, y):
    with objmode(d="float64"):
        d = _cdist_pair(x, y)
    return d


@njit(cache=True, nogil=True, error_model="numpy")
def duplicates(X, Y, lower, eps):
    """:func:`_duplicates`."""
    return _duplicates(X, Y, lower, eps)


@njit(cache=True, nogil=True, error_model="numpy")
def offspring(bg, Xpop, F, CV, crowding, xl, xu, n_off, max_rounds, eps_dup, prob_cross, eta_c, prob_var_c,
              prob_exch, prob_bin, eps, prob_mut, eta_m, prob_var_m, at_least_once):
    """pymoo's infill of one generation (``InfillCriterion.do``): :func:`_mate_round` for the ``n_off``
    offspring still wanted, then the offspring that duplicate (:func:`_duplicates` within ``eps_dup``) an
    earlier one of the round, a design of ``Xpop`` or one kept from an earlier round go; repeated until
    ``n_off`` are kept (the first ones of the last round) or after ``max_rounds`` rounds.  Returns them and
    the number of rounds."""
    nv = Xpop.shape[1]
    off = np.empty((n_off, nv))
    n = rounds = 0
    while n < n_off:
        X = _mate_round(bg, Xpop, F, CV, crowding, xl, xu, (n_off - n + 1) // 2, prob_cross, eta_c, prob_var_c,
                        prob_exch, prob_bin, eps, prob_mut, eta_m, prob_var_m, at_least_once)
        Y = np.empty((Xpop.shape[0] + n, nv))
        Y[:Xpop.shape[0]] = Xpop
        Y[Xpop.shape[0]:] = off[:n]
        near = _duplicates(X, X, True, eps_dup) | _duplicates(X, Y, False, eps_dup)
        for r in range(X.shape[0]):
            if not near[r] and n < n_off:
                off[n] = X[r]
                n += 1
        rounds += 1
        if rounds >= max_rounds:
            break
    return off[:n], rounds


@register_jitable
def _crowding(F):
    """pymoo's ``calc_crowding_distance`` (Deb et al. 2002) behind ``FunctionalDiversity`` without the
    duplicate filter (its ``"cd"``): infinite for two points or fewer; else, per objective, the stable
    (mergesort) order, the gaps to the previous and the next point over the objective's range (the end
    points' gaps infinite; a zero range makes every gap NaN, and NaN gaps count 0), and the mean over the
    objectives of the two gaps summed in objective order, as pymoo's ``np.sum(..., axis=1) / n_obj``
    sums fewer than 8 terms.  ``F`` finite (NaN is sorted differently); fewer than 8 objectives."""
    n, m = F.shape
    cd = np.empty(n)
    if n <= 2:
        cd[:] = np.inf
        return cd
    gaps = np.empty((n, m))
    for j in range(m):
        order = np.argsort(F[:, j], kind="mergesort")
        lo, hi = F[order[0], j], F[order[0], j]
        for i in range(1, n):
            v = F[order[i], j]
            lo, hi = min(lo, v), max(hi, v)
        norm = hi - lo
        if norm == 0.0:
            norm = np.nan
        for i in range(n):
            v = F[order[i], j]
            last = (v - F[order[i - 1], j] if i > 0 else v - (-np.inf)) / norm
            nxt = (F[order[i + 1], j] - v if i < n - 1 else np.inf - v) / norm
            if last != last:
                last = 0.0
            if nxt != nxt:
                nxt = 0.0
            gaps[order[i], j] = last + nxt
    for k in range(n):
        s = gaps[k, 0]
        for j in range(1, m):
            s += gaps[k, j]
        cd[k] = s / m
    return cd


@njit(cache=True, nogil=True)
def crowding_distance(F):
    """:func:`_crowding` (pymoo's ``"cd"`` crowding distance) of one front."""
    return _crowding(F)


@register_jitable
def _pareto_rank(F):
    """moocore's ``pareto_rank`` (non-dominated sorting, Deb et al. 2002), for finite ``F``: 0 where no
    row dominates (is nowhere worse and somewhere better), else one more than the largest rank of the
    rows that dominate it (the longest chain of them; a copy shares its twin's rank).

    A row's dominators come before it in the lexicographic order of the rows, so one pass in that
    order ranks every row after its dominators."""
    n, m = F.shape
    order = np.argsort(F[:, 0], kind="mergesort")
    a = 0
    while a < n:                                              # runs of equal first values: the rest in order
        b = a + 1
        while b < n and F[order[b], 0] == F[order[a], 0]:
            b += 1
        for i in range(a + 1, b):
            x, j = order[i], i - 1
            while j >= a:
                y, o = order[j], 1
                while o < m and F[y, o] == F[x, o]:
                    o += 1
                if o == m or F[y, o] < F[x, o]:
                    break
                order[j + 1] = y
                j -= 1
            order[j + 1] = x
        a = b
    S = np.empty((n, m))                                      # the rows in that order
    for i in range(n):
        S[i] = F[order[i]]
    rs = np.zeros(n, dtype=np.int64)                           # ranks in that order
    for i in range(n):
        r = 0
        for j in range(i):
            if rs[j] < r:
                continue
            dom, strict = True, False
            for o in range(m):
                if S[j, o] > S[i, o]:
                    dom = False
                    break
                if S[j, o] < S[i, o]:
                    strict = True
            if dom and strict:
                r = rs[j] + 1
        rs[i] = r
    rank = np.empty(n, dtype=np.int64)
    for i in range(n):
        rank[order[i]] = rs[i]
    return rank


@register_jitable
def _numpy_argsort(a):
    with objmode(i="int64[:]"):
        i = np.argsort(a, kind="quicksort")
    return i


@njit(cache=True, nogil=True, error_model="numpy")
def rank_and_crowding(bg, F, n_survive):
    """pymoo's ``RankAndCrowding._do`` with the ``"cd"`` crowding (finite ``F``, fewer than 8 objectives),
    its draws from ``bg``: the survivors (positions in ``F``), the rank and crowding of every row of the
    fronts sorted (-1 and NaN elsewhere), and those rows in front order.

    Fronts are taken in rank order (each in row order) until ``n_survive`` rows are ranked; the front that
    does not fit keeps its rows of the largest crowding, ties broken as ``randomized_argsort`` breaks them:
    a ``permutation`` of the front, NumPy's quicksort argsort of it, reversed."""
    n = F.shape[0]
    rank_all = _pareto_rank(F)
    rank, crowding = np.full(n, -1, dtype=np.int64), np.full(n, np.nan)
    survivors, ranked = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    ns = nr = 0
    k = 0
    while nr < n_survive and nr < n:
        front = np.flatnonzero(rank_all == k)
        nf = front.shape[0]
        cd = _crowding(F[front])
        if ns + nf > n_survive:
            keep = nf - (ns + nf - n_survive)
            P = np.empty(nf, dtype=np.int64)
            _permutation(bg, P)
            I = P[_numpy_argsort(cd[P])]
            for t in range(keep):
                survivors[ns + t] = front[I[nf - 1 - t]]
            ns += keep
        else:
            survivors[ns:ns + nf] = front
            ns += nf
        for t in range(nf):
            rank[front[t]], crowding[front[t]] = k, cd[t]
        ranked[nr:nr + nf] = front
        nr += nf
        k += 1
    return survivors[:ns], rank, crowding, ranked[:nr]
