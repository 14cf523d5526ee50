"""Compiled twins of the array arithmetic of pymoo 0.6.2's NSGA-II operators.

:class:`railopt.optimize.nsga2.ColumnNSGA2` runs pymoo's generation on
arrays; at population 100 what is left of its cost is the many small NumPy
calls inside SBX (Deb & Agrawal 1995), polynomial mutation (Deb & Goyal
1996), the binary tournament and the duplicate test.  The loops below do the
same IEEE operations element by element in the same order, so their
results are pymoo's to the bit.  Three things stay outside the loops:

* every random draw, made from the same generator in the same order and
  with the same sizes as pymoo draws it (:func:`cross_sbx` and
  :func:`mut_pm` run the loops between the draws);
* every ``np.power``: NumPy may use a vectorised ``pow`` (SVML on AVX-512
  machines) whose last bit can differ from the C library's, so the powers
  are taken by NumPy on the gathered elements, as pymoo takes them;
* the tie-breaking draws of the tournament, made one by one in tournament
  order by the caller.

``tests/test_nsga2.py`` runs pymoo's own class and the column class in
lockstep and compares every generation bit for bit.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cross_sbx", "mut_pm", "sbx_pairs", "sbx_alpha", "sbx_children", "pm_select", "pm_val", "pm_base",
           "pm_apply", "tournament", "near_rows", "crowding_distance"]


def _vector(v) -> np.ndarray:
    """A per-mating (or per-row) parameter as a contiguous float vector."""
    return np.ascontiguousarray(np.asarray(v, dtype=float).reshape(-1))


def cross_sbx(X, xl, xu, eta, prob_var, prob_bin, random_state, eps=1.0e-14):
    """pymoo's ``cross_sbx`` (two offspring): the kernels below between its draws and powers.

    ``X`` (2, n_matings, n_var) parents; ``eta``, ``prob_var``, ``prob_bin`` one per mating.
    """
    rs, (_, n_matings, n_var) = random_state, X.shape
    X, xl, xu = (np.ascontiguousarray(a, dtype=float) for a in (X, xl, xu))
    cross, sm, y1, y2, delta, beta, expo, e = sbx_pairs(X, xl, xu, rs.random((n_matings, n_var)),
                                                        _vector(prob_var), _vector(eta), eps)
    rand = rs.random(len(y1))
    with np.errstate(all="ignore"):
        base, branch, expo = sbx_alpha(np.power(beta, expo), rand, e)
        power = np.power(base, expo)
    return sbx_children(X, xl, xu, cross, sm, y1, y2, delta, power, branch, rs.random(len(y1)), _vector(prob_bin))


def mut_pm(X, xl, xu, eta, prob, random_state, at_least_once=False):
    """pymoo's ``mut_pm``: the kernels below between its draws and powers.

    ``X`` (n, n_var); ``eta`` and ``prob`` (the per-variable probability) one per row.  ``at_least_once``:
    a row none of whose draws falls below ``prob`` gets one variable drawn to mutate (``mut_binomial``'s
    ``row_at_least_once_true``: one ``integers(n_var)`` draw per such row, in row order), before the fixed
    variables are left out; ``prob`` must then be neither NaN nor -inf.
    """
    rs, (n, n_var) = random_state, X.shape
    X, xl, xu = (np.ascontiguousarray(a, dtype=float) for a in (X, xl, xu))
    eta, prob = _vector(eta), _vector(prob)
    r_mut = rs.random((n, n_var))
    if at_least_once:
        for i in np.flatnonzero(~np.any(r_mut < prob[:, None], axis=1)):
            r_mut[i, rs.integers(n_var)] = -np.inf          # below any probability: mutated
    mask, k = pm_select(xl, xu, r_mut, prob)
    rand = rs.random(k)
    with np.errstate(all="ignore"):
        base, expo, e = pm_val(X, xl, xu, mask, rand, eta)
        val, expo = pm_base(rand, np.power(base, expo), e)
        power = np.power(val, expo)
    return pm_apply(X, xl, xu, mask, rand, power)


@njit(cache=True, nogil=True)
def sbx_pairs(X, xl, xu, r_var, prob_var, eta, eps):
    """``cross_sbx`` up to its first power: the crossed variables and their SBX spreads.

    ``X`` (2, n_matings, n_var) parents; ``r_var`` the draws for the variable mask, ``prob_var`` and
    ``eta`` one per mating.  Returns the mask, ``y1 <= y2`` of each crossed pair, its bounds, ``delta``,
    the spreads ``beta`` of both sides (2, k) and the exponent ``-(eta + 1)`` (2, k).
    """
    nm, nv = X.shape[1], X.shape[2]
    cross = np.zeros((nm, nv), dtype=np.bool_)
    k = 0
    for i in range(nm):
        for j in range(nv):
            c = r_var[i, j] < prob_var[i]
            if np.abs(X[0, i, j] - X[1, i, j]) <= eps or xl[j] == xu[j]:
                c = False
            cross[i, j] = c
            k += c
    y1, y2 = np.empty(k), np.empty(k)
    lo, hi, e = np.empty(k), np.empty(k), np.empty(k)
    sm = np.empty(k, dtype=np.bool_)
    q = 0
    for i in range(nm):
        for j in range(nv):
            if cross[i, j]:
                p1, p2 = X[0, i, j], X[1, i, j]
                sm[q] = p1 < p2
                y1[q] = p1 if sm[q] else p2
                y2[q] = p2 if sm[q] else p1
                lo[q], hi[q], e[q] = xl[j], xu[j], eta[i]
                q += 1
    delta = y2 - y1
    beta = np.empty((2, k))
    expo = np.empty((2, k))
    for q in range(k):
        beta[0, q] = 1.0 + (2.0 * (y1[q] - lo[q]) / delta[q])
        beta[1, q] = 1.0 + (2.0 * (hi[q] - y2[q]) / delta[q])
        expo[0, q] = expo[1, q] = -(e[q] + 1.0)
    return cross, sm, y1, y2, delta, beta, expo, e


@njit(cache=True, nogil=True)
def sbx_alpha(power, rand, e):
    """``calc_betaq`` between its powers: ``alpha = 2 - beta^-(eta+1)``, the base of the second power
    (``rand alpha`` where ``rand <= 1/alpha``, else ``1 / (2 - rand alpha)``), the branch taken
    (1, 2, or 0 where neither comparison holds: NaN) and the exponent ``1 / (eta + 1)``."""
    k = rand.shape[0]
    base = np.empty((2, k))
    branch = np.zeros((2, k), dtype=np.int8)
    expo = np.empty((2, k))
    for s in range(2):
        for q in range(k):
            alpha = 2.0 - power[s, q]
            ra = rand[q] * alpha
            if rand[q] <= (1.0 / alpha):
                branch[s, q] = 1
                base[s, q] = ra
            else:
                base[s, q] = 1.0 / (2.0 - ra)
                if rand[q] > (1.0 / alpha):
                    branch[s, q] = 2
            expo[s, q] = 1.0 / (e[q] + 1.0)
    return base, branch, expo


@njit(cache=True, nogil=True)
def sbx_children(X, xl, xu, cross, sm, y1, y2, delta, power, branch, r_bin, prob_bin):
    """The rest of ``cross_sbx``: children, the exchange (``prob_bin`` per mating), the clamp."""
    nm, nv = X.shape[1], X.shape[2]
    Q = X.copy()
    q = 0
    for i in range(nm):
        for j in range(nv):
            if not cross[i, j]:
                continue
            b1 = power[0, q] if branch[0, q] else 0.0
            b2 = power[1, q] if branch[1, q] else 0.0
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


@njit(cache=True, nogil=True)
def pm_select(xl, xu, r_mut, prob):
    """``mut_binomial`` and the fixed-variable rule of ``mut_pm``: the variables mutated (draws ``r_mut``
    (n, n_var) against ``prob`` per row, never where ``xl == xu``) and their number."""
    n, nv = r_mut.shape
    mut = np.zeros((n, nv), dtype=np.bool_)
    k = 0
    for i in range(n):
        for j in range(nv):
            mut[i, j] = r_mut[i, j] < prob[i] and xl[j] != xu[j]
            k += mut[i, j]
    return mut, k


@njit(cache=True, nogil=True)
def pm_val(X, xl, xu, mut, rand, eta):
    """The base ``1 - delta`` of ``mut_pm``'s first power on the side ``rand`` picks for each mutated
    variable, its exponent ``eta + 1``, and the ``eta`` of its row."""
    k = rand.shape[0]
    xy, ex, e = np.empty(k), np.empty(k), np.empty(k)
    q = 0
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            if mut[i, j]:
                if rand[q] <= 0.5:
                    xy[q] = 1.0 - (X[i, j] - xl[j]) / (xu[j] - xl[j])
                else:
                    xy[q] = 1.0 - (xu[j] - X[i, j]) / (xu[j] - xl[j])
                e[q] = eta[i]
                ex[q] = e[q] + 1.0
                q += 1
    return xy, ex, e


@njit(cache=True, nogil=True)
def pm_base(rand, power, e):
    """``val`` of ``mut_pm`` on either side, and the exponent ``1 / (eta + 1)``."""
    k = rand.shape[0]
    val, ex = np.empty(k), np.empty(k)
    for q in range(k):
        r = rand[q]
        if r <= 0.5:
            val[q] = 2.0 * r + (1.0 - 2.0 * r) * power[q]
        else:
            val[q] = 2.0 * (1.0 - r) + 2.0 * (r - 0.5) * power[q]
        ex[q] = 1.0 / (e[q] + 1.0)
    return val, ex


@njit(cache=True, nogil=True)
def pm_apply(X, xl, xu, mut, rand, power):
    """The rest of ``mut_pm``: ``deltaq``, the mutated values and both clamps."""
    Xp = X.copy()
    q = 0
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            if mut[i, j]:
                d = power[q] - 1.0 if rand[q] <= 0.5 else 1.0 - power[q]
                y = X[i, j] + d * (xu[j] - xl[j])
                if y < xl[j]:
                    y = xl[j]
                if y > xu[j]:
                    y = xu[j]
                Xp[i, j] = y
                q += 1
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            if Xp[i, j] < xl[j]:
                Xp[i, j] = xl[j]
            if Xp[i, j] > xu[j]:
                Xp[i, j] = xu[j]
    return Xp


@njit(cache=True, nogil=True)
def tournament(P, F, CV, crowding):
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
def near_rows(X, Y, lower, eps):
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


@njit(cache=True, nogil=True)
def crowding_distance(F):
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
