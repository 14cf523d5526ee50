"""Batched linear state-space systems with named signals.

A *batch* is a population of systems that share one wiring and differ only in
numbers: ``A`` has shape ``(P, n, n)``, ``B`` ``(P, n, m)``, ``C`` ``(P, p, n)``
and ``D`` ``(P, p, m)``.  Blocks are composed by signal name with
:func:`connect` (the batched analogue of python-control's ``interconnect``), so
that a vehicle, its passive networks, a controller and an actuator are wired by
naming what feeds what, never by editing matrices by hand.

    x' = A x + B u,    y = C x + D u
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import accumulate
from typing import Mapping, Sequence

import numpy as np
from numba import njit

__all__ = ["SSBatch", "append", "connect", "static_gain", "rename", "mix", "is_shared"]


def _names(prefix: str, n: int) -> tuple[str, ...]:
    return tuple(f"{prefix}{i}" for i in range(n))


@dataclass(frozen=True)
class SSBatch:
    """A population of continuous-time state-space systems with named signals."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def __post_init__(self):
        P, n, m, p = self.A.shape[0], self.A.shape[1], self.B.shape[2], self.C.shape[1]
        shapes = (self.A.shape, self.B.shape, self.C.shape, self.D.shape)
        expected = ((P, n, n), (P, n, m), (P, p, n), (P, p, m))
        if shapes != expected:
            for key, shape, want in zip("ABCD", shapes, expected):
                if shape != want:
                    raise ValueError(f"SSBatch: {key} has shape {shape}, expected {want}")
        for key, count in (("states", n), ("inputs", m), ("outputs", p)):
            names = getattr(self, key)
            if len(names) != count or len(set(names)) != count:
                raise ValueError(f"SSBatch: {key} must be {count} unique names, got {names}")

    # -- construction -------------------------------------------------------
    @classmethod
    def from_arrays(cls, A, B, C, D, states=None, inputs=None, outputs=None, prefix="x"):
        """Build a batch from arrays with or without a leading batch axis."""
        A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
        if A.ndim == 2:
            A, B, C, D = A[None], B[None], C[None], D[None]
        P = max(M.shape[0] for M in (A, B, C, D))
        A, B, C, D = (np.broadcast_to(M, (P,) + M.shape[1:]).copy() for M in (A, B, C, D))
        n, m, p = A.shape[1], B.shape[2], C.shape[1]
        return cls(A, B, C, D,
                   tuple(states) if states is not None else _names(prefix, n),
                   tuple(inputs) if inputs is not None else _names("u", m),
                   tuple(outputs) if outputs is not None else _names("y", p))

    # -- properties ---------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of systems in the batch (population size)."""
        return self.A.shape[0]

    @property
    def nstates(self) -> int:
        return self.A.shape[1]

    def finite(self) -> np.ndarray:
        """Systems whose matrices are all finite, ``(size,)`` (compiled: :func:`_finite_rows`)."""
        return _finite_rows(*(np.ascontiguousarray(M, dtype=float) for M in (self.A, self.B, self.C, self.D)))

    def input_index(self, names: Sequence[str]) -> list[int]:
        return [_index(self.inputs, nm, "input") for nm in names]

    def output_index(self, names: Sequence[str]) -> list[int]:
        return [_index(self.outputs, nm, "output") for nm in names]

    def state_index(self, names: Sequence[str]) -> list[int]:
        return [_index(self.states, nm, "state") for nm in names]

    def select(self, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None) -> "SSBatch":
        """Sub-system with the named inputs and outputs (in that order)."""
        iu = self.input_index(inputs) if inputs is not None else list(range(len(self.inputs)))
        iy = self.output_index(outputs) if outputs is not None else list(range(len(self.outputs)))
        return SSBatch(self.A, self.B[:, :, iu], self.C[:, iy, :], self.D[:, iy][:, :, iu],
                       self.states, tuple(self.inputs[i] for i in iu), tuple(self.outputs[i] for i in iy))

    def take(self, idx) -> "SSBatch":
        """Systems ``idx`` of the batch (fancy index or slice)."""
        idx = np.atleast_1d(np.arange(self.size)[idx])
        return SSBatch(self.A[idx], self.B[idx], self.C[idx], self.D[idx], self.states, self.inputs, self.outputs)

    def broadcast(self, P: int) -> "SSBatch":
        if self.size == P:
            return self
        if self.size != 1:
            raise ValueError(f"cannot broadcast a batch of {self.size} systems to {P}")
        return SSBatch(*(np.repeat(M, P, axis=0) for M in (self.A, self.B, self.C, self.D)),
                       self.states, self.inputs, self.outputs)

    def freqresp(self, omega: np.ndarray) -> np.ndarray:
        """Frequency response ``C (jw I - A)^-1 B + D``, shape ``(P, nw, p, m)``."""
        omega = np.asarray(omega, dtype=float)
        n = self.nstates
        eye = np.eye(n)
        out = np.empty((self.size, omega.size, len(self.outputs), len(self.inputs)), dtype=complex)
        for k in range(self.size):
            M = 1j * omega[:, None, None] * eye - self.A[k]
            X = np.linalg.solve(M, np.broadcast_to(self.B[k], (omega.size,) + self.B[k].shape))
            out[k] = self.C[k] @ X + self.D[k]
        return out


@njit(cache=True, nogil=True)
def _finite_rows(A, B, C, D):
    """Designs whose four matrices hold only finite numbers: ``np.isfinite(M).all()`` per design."""
    good = np.ones(A.shape[0], dtype=np.bool_)
    for M in (A, B, C, D):
        for d in range(M.shape[0]):
            if good[d]:
                for x in M[d].flat:
                    if not np.isfinite(x):
                        good[d] = False
                        break
    return good


def _index(names: Sequence[str], name: str, kind: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"no {kind} named {name!r}; have {list(names)}") from None


def static_gain(D: np.ndarray, inputs: Sequence[str], outputs: Sequence[str]) -> SSBatch:
    """A memoryless block ``y = D u`` (batch axis first)."""
    D = np.asarray(D, dtype=float)
    if D.ndim == 2:
        D = D[None]
    P = D.shape[0]
    return SSBatch(np.zeros((P, 0, 0)), np.zeros((P, 0, D.shape[2])), np.zeros((P, D.shape[1], 0)), D,
                   (), tuple(inputs), tuple(outputs))


def append(*blocks: SSBatch) -> SSBatch:
    """Block-diagonal union of blocks (no connections); names must not clash."""
    P = max(b.size for b in blocks)
    blocks = [b.broadcast(P) for b in blocks]
    n = [b.nstates for b in blocks]
    m = [len(b.inputs) for b in blocks]
    p = [len(b.outputs) for b in blocks]
    A = np.zeros((P, sum(n), sum(n)))
    B = np.zeros((P, sum(n), sum(m)))
    C = np.zeros((P, sum(p), sum(n)))
    D = np.zeros((P, sum(p), sum(m)))
    i = j = k = 0
    for b, ni, mi, pi in zip(blocks, n, m, p):
        A[:, i:i + ni, i:i + ni] = b.A
        B[:, i:i + ni, j:j + mi] = b.B
        C[:, k:k + pi, i:i + ni] = b.C
        D[:, k:k + pi, j:j + mi] = b.D
        i, j, k = i + ni, j + mi, k + pi
    return SSBatch(A, B, C, D,
                   sum((b.states for b in blocks), ()),
                   sum((b.inputs for b in blocks), ()),
                   sum((b.outputs for b in blocks), ()))


def mix(blocks: Sequence[SSBatch], D: np.ndarray, inputs: Sequence[str], outputs: Sequence[str]) -> SSBatch:
    """Blocks side by side whose outputs a static gain sums: ``y = D [y_1; y_2; ...]`` (``D`` of shape
    ``(P, len(outputs), all block outputs)``), the block inputs named in ``inputs`` exposed.

    The same numbers, bit for bit, as ``connect(blocks + [static_gain(D, ...)], ...)`` wiring each
    block output to the gain.  Where each state and each exposed input reaches each output through one
    block output (one product per entry), the result is assembled directly (:func:`_mix_direct`) with
    the arithmetic of the connect's tape: an entry zero in every design (``-0.0`` included) is
    ``+0.0``, any other the single product ``D[i, k] * C_k[k, j]`` (``A``, ``B``: the blocks' own);
    otherwise by :func:`connect`.
    """
    D = np.asarray(D, dtype=float)
    P = max([b.size for b in blocks] + [D.shape[0] if D.ndim == 3 else 1])
    app = append(*blocks).broadcast(P)                  # blocks of one design apply to all, as in connect
    shape = (P, len(outputs), len(app.outputs))
    D = np.ascontiguousarray(D if D.shape == shape else np.broadcast_to(D, shape))
    if all(name in app.inputs for name in inputs):
        ext = np.array([app.inputs.index(name) for name in inputs], dtype=np.int64)
        A, B = np.zeros(app.A.shape), np.zeros((P, app.nstates, ext.size))
        C, Dc = np.zeros((P, len(outputs), app.nstates)), np.zeros((P, len(outputs), ext.size))
        if _mix_direct(app.A, app.B, app.C, app.D, D, ext, A, B, C, Dc):
            return SSBatch(A, B, C, Dc, app.states, tuple(inputs), tuple(outputs))
    names = app.outputs
    gain = static_gain(D, tuple(f"mix_{n}" for n in names), tuple(outputs))
    return connect(list(blocks) + [gain], {f"mix_{n}": {n: 1.0} for n in names}, list(inputs), list(outputs))


@njit(cache=True, nogil=True)
def _structural(M):
    """Entries of a C-ordered ``M`` (P, r, c) non-zero in some design, (r, c): :func:`nonzero_column_mask`
    of its designs flattened (NaN non-zero, -0.0 zero)."""
    P, r, c = M.shape
    return nonzero_column_mask(M.reshape((P, r * c))).reshape((r, c))


@njit(cache=True, nogil=True)
def _single_terms(pl, pr):
    """For each entry ``(i, j)`` of a product of patterns ``pl @ pr``, its one term ``k`` (-1: none);
    None where an entry has more than one."""
    k_of = np.full((pl.shape[0], pr.shape[1]), -1, dtype=np.int64)
    for i in range(pl.shape[0]):
        for j in range(pr.shape[1]):
            for k in range(pl.shape[1]):
                if pl[i, k] and pr[k, j]:
                    if k_of[i, j] >= 0:
                        return None
                    k_of[i, j] = k
    return k_of


@njit(cache=True, nogil=True)
def _mix_direct(A0, B0, C0, D0, Dm, ext, A, B, C, D):
    """:func:`mix` assembled directly into ``A, B, C, D`` (zeros): False, with nothing written, where an
    entry of the result has more than one term.  The block-diagonal ``A0, B0, C0, D0`` of the blocks;
    ``Dm`` the gain; ``ext`` the columns of the exposed inputs."""
    Bx = np.empty((B0.shape[0], B0.shape[1], ext.size))
    Dx = np.empty((D0.shape[0], D0.shape[1], ext.size))
    for d in range(B0.shape[0]):
        for c in range(ext.size):
            Bx[d, :, c] = B0[d, :, ext[c]]
            Dx[d, :, c] = D0[d, :, ext[c]]
    pm = _structural(Dm)
    kc = _single_terms(pm, _structural(C0))
    kd = _single_terms(pm, _structural(Dx))
    if kc is None or kd is None:
        return False
    pa, pb = _structural(A0), _structural(Bx)
    for d in range(A0.shape[0]):
        for i in range(A0.shape[1]):
            for j in range(A0.shape[2]):
                if pa[i, j]:
                    A[d, i, j] = A0[d, i, j]
            for j in range(Bx.shape[2]):
                if pb[i, j]:
                    B[d, i, j] = Bx[d, i, j]
        for i in range(C.shape[1]):
            for j in range(C.shape[2]):
                k = kc[i, j]
                if k >= 0:
                    C[d, i, j] = Dm[d, i, k] * C0[d, k, j]
            for j in range(D.shape[2]):
                k = kd[i, j]
                if k >= 0:
                    D[d, i, j] = Dm[d, i, k] * Dx[d, k, j]
    return True


def _loop_inverse(M: np.ndarray) -> np.ndarray:
    """``(I - M)^-1`` for a batch; exact finite series when ``M`` is structurally nilpotent.

    Wiring without algebraic loops gives a nilpotent ``M = D K`` (a signal path
    through direct feedthroughs never returns to its start), so
    ``(I - M)^-1 = I + M + ... + M^(r-1)`` with no inversion at all.
    """
    ny = M.shape[1]
    eye = np.eye(ny)
    pattern = np.any(M != 0, axis=0)
    power, r = pattern.copy(), 1
    while power.any() and r <= ny:
        power = (power.astype(np.int64) @ pattern.astype(np.int64)) > 0
        r += 1
    if not power.any():
        L = eye + M if r > 1 else np.broadcast_to(eye, M.shape).copy()
        Mk = M
        for _ in range(r - 2):
            Mk = Mk @ M
            L = L + Mk
        return L
    try:
        return np.linalg.inv(eye - M)
    except np.linalg.LinAlgError:
        raise ValueError("connect: ill-posed algebraic loop (I - D K singular)") from None


def connect(blocks: Sequence[SSBatch],
            connections: Mapping[str, Mapping[str, float] | str],
            inputs: Mapping[str, Mapping[str, float] | str] | Sequence[str],
            outputs: Sequence[str]) -> SSBatch:
    """Interconnect blocks by signal name.

    Parameters
    ----------
    blocks : the blocks (their state, input and output names must be unique).
    connections : ``{block_input: {block_output: gain, ...}}`` or
        ``{block_input: block_output}``; a block input is the weighted sum of
        the named block outputs (plus any external inputs feeding it).
    inputs : external inputs: ``{external_name: {block_input: gain}}`` or a
        list of block input names exposed as they are.
    outputs : block output names exposed as outputs of the result.

    Returns the closed system; an algebraic loop is solved exactly and an
    ill-posed one (``I - D K`` singular) raises ``ValueError``.

    With block-diagonal ``(A, B, C, D)``, internal feedback ``u = K y + E w``:
    ``y = L (C x + D E w)``, ``L = (I - D K)^-1``, so
    ``A_cl = A + B K L C``, ``B_cl = B (E + K L D E)``, ``C_cl = S L C``,
    ``D_cl = S L D E`` with ``S`` selecting the exposed outputs.

    Notes
    -----
    A population shares its wiring, so the structure of every product above
    (which entries are non-zero, which pairs of entries multiply into which
    result) depends only on the names, the connections and the zero patterns
    of the blocks.  It is computed once per structure (index maps, cached) and
    each call only gathers, multiplies and sums the non-zero numbers of the
    whole population at once (:func:`_connect_sparse`); without algebraic
    loops ``L C`` follows from ``Z <- C + M Z`` repeated, exactly as the finite
    series of :func:`_loop_inverse`.  A true algebraic loop takes the dense
    route with an inversion.
    """
    fast = _connect_sparse(blocks, connections, inputs, outputs)
    if fast is not None:
        return fast
    sys = append(*blocks)
    nu, ny = len(sys.inputs), len(sys.outputs)
    K = np.zeros((nu, ny))
    for dest, srcs in connections.items():
        if isinstance(srcs, str):
            srcs = {srcs: 1.0}
        iu = _index(sys.inputs, dest, "block input")
        for src, gain in srcs.items():
            K[iu, _index(sys.outputs, src, "block output")] += gain
    if not isinstance(inputs, Mapping):
        inputs = {name: {name: 1.0} for name in inputs}
    ext = list(inputs)
    E = np.zeros((nu, len(ext)))
    for j, name in enumerate(ext):
        dests = inputs[name]
        if isinstance(dests, str):
            dests = {dests: 1.0}
        for dest, gain in dests.items():
            E[_index(sys.inputs, dest, "block input"), j] += gain
    S = np.zeros((len(outputs), ny))
    for i, name in enumerate(outputs):
        S[i, _index(sys.outputs, name, "block output")] = 1.0
    L = _loop_inverse(sys.D @ K)
    LC = L @ sys.C
    LDE = L @ (sys.D @ E)
    A = sys.A + sys.B @ (K @ LC)
    B = sys.B @ (E + K @ LDE)
    C = S @ LC
    D = S @ LDE
    return SSBatch(A, B, C, D, sys.states, tuple(ext), tuple(outputs))



# -- sparse connect: the wiring as index maps, computed once per structure ------------------------

class _Pattern:
    """Zero pattern of a batched matrix: ``shape`` and the flat indices of its structural non-zeros.

    Patterns are interned (:func:`_pattern`), so equal patterns are one object
    and the plans below can be cached by identity.
    """

    __slots__ = ("shape", "flat", "rows", "cols", "__weakref__")

    def __init__(self, shape, flat):
        self.shape = shape
        self.flat = flat
        self.rows, self.cols = np.divmod(flat, shape[1]) if shape[1] else (flat, flat)


_PATTERNS: dict = {}
_PLANS: dict = {}


def _pattern(shape, flat) -> _Pattern:
    flat = np.asarray(flat, dtype=np.int64)
    key = (shape, flat.tobytes())
    pat = _PATTERNS.get(key)
    if pat is None:
        if len(_PATTERNS) > 4096:
            _PATTERNS.clear()
            _PLANS.clear()
        pat = _PATTERNS[key] = _Pattern(shape, flat)
    return pat


_NO_ENTRIES = np.zeros(0, dtype=np.int64)


@njit(cache=True, nogil=True)
def nonzero_column_mask(flat):
    """Columns of a C-ordered ``flat`` (rows, k) non-zero in any row: ``flat.any(axis=0)`` (``x != 0``:
    NaN true, -0.0 false), compiled (also the zero coefficients of :func:`railopt.networks._trim`)."""
    keep = np.zeros(flat.shape[1], dtype=np.bool_)
    for r in range(flat.shape[0]):              # row by row along the contiguous axis
        for j in range(flat.shape[1]):
            keep[j] |= flat[r, j] != 0.0
    return keep


def is_shared(x) -> bool:
    """The same value for every design (NaN is never shared)."""
    return _all_equal(np.ascontiguousarray(x, dtype=float).reshape(-1))


@njit(cache=True, nogil=True)
def _all_equal(x):
    """``(x == x[0]).all()``: False for NaN."""
    for v in x:
        if not v == x[0]:
            return False
    return True


@njit(cache=True, nogil=True)
def maximum(a, b):
    """``np.maximum(a, b)`` of two numbers, compiled: NaN if either is NaN (the first one), ``a`` on a tie."""
    return a if (a >= b or a != a) else b


@njit(cache=True, nogil=True)
def _nonzero_columns(flat):
    """The columns of ``flat`` (rows, k) that are non-zero in any row (:func:`nonzero_column_mask`), gathered,
    and their indices (the leaves of a connect, :func:`_gather`)."""
    rows, k = flat.shape
    keep = nonzero_column_mask(flat)
    count = 0
    for j in range(k):
        count += keep[j]
    nz = np.empty(count, dtype=np.int64)
    values = np.empty((rows, count))
    c = 0
    for j in range(k):
        if keep[j]:
            nz[c] = j
            c += 1
    for r in range(rows):
        for c in range(count):
            values[r, c] = flat[r, nz[c]]
    return values, nz


def _const(M: np.ndarray):
    """A constant (population-wide) matrix as ``(values (1, nnz), pattern)``."""
    nz = np.flatnonzero(M.ravel())
    return M.ravel()[nz][None, :], _pattern(M.shape, nz)


def _plan(key, make):
    plan = _PLANS.get(key)
    if plan is None:
        plan = _PLANS[key] = make()
    return plan


def _sum_plan(targets: np.ndarray):
    """Order, segment starts and unique targets for summing contributions into their targets."""
    order = np.argsort(targets, kind="stable")
    t = targets[order]
    starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]]) if t.size else np.zeros(0, dtype=np.int64)
    return order, starts, t[starts]


def _matmul_plan(pa: _Pattern, pb: _Pattern):
    """Terms of a product of two sparse operands: ``(ia, ib, starts, pattern)`` (cached per pattern pair)."""
    def make():
        n = pa.shape[0]
        m = pb.shape[1]
        by_row: dict[int, list[int]] = {}
        for q, r in enumerate(pb.rows.tolist()):
            by_row.setdefault(r, []).append(q)
        ia, ib, tgt = [], [], []
        for q, (r, c) in enumerate(zip(pa.rows.tolist(), pa.cols.tolist())):
            for q2 in by_row.get(c, ()):
                ia.append(q)
                ib.append(q2)
                tgt.append(r * m + int(pb.cols[q2]))
        ia, ib, tgt = (np.asarray(x, dtype=np.int64) for x in (ia, ib, tgt))
        order, starts, flat = _sum_plan(tgt)
        return ia[order], ib[order], starts, _pattern((n, m), flat)
    return _plan(("mm", pa, pb), make)


def _add_plan(pa: _Pattern, pb: _Pattern):
    """Terms of a sum of two sparse operands of one shape: ``(order, starts, pattern)``."""
    def make():
        order, starts, flat = _sum_plan(np.concatenate([pa.flat, pb.flat]))
        return order, starts, _pattern(pa.shape, flat)
    return _plan(("add", pa, pb), make)


def _blockdiag_pattern(pats, offsets, shape) -> _Pattern:
    """Pattern of the block-diagonal union of block matrices at ``offsets`` (row, col)."""
    def make():
        flat = np.concatenate([(p.rows + r0) * shape[1] + (p.cols + c0) for p, (r0, c0) in zip(pats, offsets)]
                              + [np.zeros(0, dtype=np.int64)])
        return _pattern(shape, flat)
    return _plan(("diag", tuple(pats), tuple(offsets), shape), make)


def _nilpotent_order(M_pattern: _Pattern, ny: int) -> int | None:
    """Smallest ``r`` with ``M^r = 0`` structurally, or None (an algebraic loop)."""
    def make():
        pattern = np.zeros((ny, ny), dtype=bool)
        pattern.flat[M_pattern.flat] = True
        power, r = pattern.copy(), 1
        while power.any() and r <= ny:
            power = (power.astype(np.int64) @ pattern.astype(np.int64)) > 0
            r += 1
        return (r if not power.any() else -1,)
    r = _plan(("nil", M_pattern), make)[0]
    return None if r < 0 else r


def _wiring(blocks, connections, inputs, outputs):
    """Key and constant matrices ``K``, ``E``, ``S`` of :func:`connect` and the exposed input names (cached)."""
    def frozen(spec):
        items = []
        for dest, srcs in spec.items():
            srcs = {srcs: 1.0} if isinstance(srcs, str) else srcs
            items.append((dest, tuple((k, float(g)) for k, g in srcs.items())))
        return tuple(items)
    ins = inputs if isinstance(inputs, Mapping) else {name: {name: 1.0} for name in inputs}
    key = ("wiring", tuple((b.inputs, b.outputs) for b in blocks), frozen(connections), frozen(ins),
           tuple(outputs))

    def make():
        all_in = sum((b.inputs for b in blocks), ())
        all_out = sum((b.outputs for b in blocks), ())
        nu, ny = len(all_in), len(all_out)
        K = np.zeros((nu, ny))
        for dest, srcs in frozen(connections):
            iu = _index(all_in, dest, "block input")
            for src, gain in srcs:
                K[iu, _index(all_out, src, "block output")] += gain
        ext = [name for name, _ in frozen(ins)]
        E = np.zeros((nu, len(ext)))
        for j, (name, dests) in enumerate(frozen(ins)):
            for dest, gain in dests:
                E[_index(all_in, dest, "block input"), j] += gain
        S = np.zeros((len(outputs), ny))
        for i, name in enumerate(outputs):
            S[i, _index(all_out, name, "block output")] = 1.0
        return key, _const(K), _const(E), _const(S), tuple(ext)

    return _plan(key, make)


class _Tape:
    """The arithmetic of one sparse :func:`connect` structure as a list of sums of products.

    Every number of the computation has a slot in a work vector ``w`` (slot 0
    holds 1.0): the leaves (non-zeros of the blocks' matrices, in
    :func:`_connect_sparse` order), the constants ``K``, ``E``, ``S`` and each
    intermediate result.  A result slot is ``sum_q w[t1[q]] * w[t2[q]]`` over
    its terms ``q`` (a sum's terms multiply by slot 0), in the order of the
    reductions of the plans above, so the compiled run (:func:`_run_tape`)
    repeats exactly the operations of the plans, design by design.
    """

    def __init__(self):
        self.width = 1
        self.t1: list[np.ndarray] = []
        self.t2: list[np.ndarray] = []
        self.counts: list[np.ndarray] = []
        self.slots: list[np.ndarray] = []

    def alloc(self, nnz: int) -> int:
        off = self.width
        self.width += nnz
        return off

    def _emit(self, t1, t2, starts, nterms) -> int:
        off = self.alloc(starts.size)
        self.t1.append(np.asarray(t1, dtype=np.int64))
        self.t2.append(np.asarray(t2, dtype=np.int64))
        self.counts.append(np.diff(np.r_[starts, nterms]).astype(np.int64))
        self.slots.append(off + np.arange(starts.size, dtype=np.int64))
        return off

    def matmul(self, a, b):
        (oa, pa), (ob, pb) = a, b
        ia, ib, starts, pat = _matmul_plan(pa, pb)
        return self._emit(oa + ia, ob + ib, starts, ia.size), pat

    def add(self, a, b):
        (oa, pa), (ob, pb) = a, b
        order, starts, pat = _add_plan(pa, pb)
        na = pa.flat.size
        src = np.concatenate([oa + np.arange(na), ob + np.arange(pb.flat.size)])[order]
        return self._emit(src, np.zeros_like(src), starts, src.size), pat

    def arrays(self):
        cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0, dtype=np.int64)
        return cat(self.t1), cat(self.t2), np.r_[0, np.cumsum(cat(self.counts))].astype(np.int64), cat(self.slots)


def _tape_plan(key, leaf_pats, shapes, ny, K, E, S):
    """The tape of one structure: slots of the leaves and constants, the terms, and the output slots."""
    def make():
        tape = _Tape()
        leaf_off = [tape.alloc(p.flat.size) for p in leaf_pats]
        kslot = [(tape.alloc(c[1].flat.size), c[1]) for c in (K, E, S)]
        (ok_, pk), (oe, pe), (os_, ps) = kslot
        nb = len(shapes[0][0])
        mats = []
        for i in range(4):                           # A, B, C, D: the block-diagonal unions (consecutive slots)
            pats = leaf_pats[i * nb:(i + 1) * nb]
            offsets, shape = shapes[i]
            mats.append((leaf_off[i * nb] if nb else tape.alloc(0), _blockdiag_pattern(pats, offsets, shape)))
        A, B, C, D = mats
        M = tape.matmul(D, (ok_, pk))
        r = _nilpotent_order(M[1], ny)
        if r is None:
            return None
        DE = tape.matmul(D, (oe, pe))
        LC, LDE = C, DE                              # L X = X + M L X, exact after r - 1 steps
        for _ in range(r - 1):
            LC = tape.add(C, tape.matmul(M, LC))
            LDE = tape.add(DE, tape.matmul(M, LDE))
        BK = tape.matmul(B, (ok_, pk))
        outs = [tape.add(A, tape.matmul(BK, LC)), tape.add(tape.matmul(B, (oe, pe)), tape.matmul(BK, LDE)),
                tape.matmul((os_, ps), LC), tape.matmul((os_, ps), LDE)]
        t1, t2, seg, slots = tape.arrays()
        consts = np.zeros(tape.width)
        consts[0] = 1.0
        for (off, pat), (vals, _) in zip(kslot, (K, E, S)):
            consts[off:off + pat.flat.size] = vals[0]
        return (np.asarray(leaf_off, dtype=np.int64), consts, t1, t2, seg, slots,
                [(off + np.arange(p.flat.size, dtype=np.int64), p) for off, p in outs])
    return _plan(("tape", key, tuple(leaf_pats)), make)


def _gather(mats, rows: int):
    """The non-zero columns (in any design; NaN non-zero, -0.0 zero) of the matrices ``mats`` flattened
    and side by side, gathered in one compiled pass: ``(values (rows, nnz), their columns)``."""
    if not mats:
        return np.zeros((rows, 0)), _NO_ENTRIES
    flat = np.concatenate([M.reshape(M.shape[0], -1) for M in mats], axis=1, dtype=float)
    return _nonzero_columns(flat) if flat.shape[1] else (flat, _NO_ENTRIES)


def _leaf_plan(key, mats, P: int, shapes, NY: int, K, E, S):
    """``(leaf values of the population, leaf values shared by it, the cached plan)`` of a sparse connect.

    The leaves are the blocks' matrices (A, B, C, D of each block in turn): those of one row per design
    are gathered together, those of one row for all (a block of one design) apart.  Their zero
    patterns and the wiring ``key`` give, once, the patterns, the :class:`_Tape` and the positions of
    both kinds of leaf values in its work vector; None for an algebraic loop.
    """
    many = tuple(M.shape[0] == P and P > 1 for M in mats)
    leaf_p, nz_p = _gather([M for M, k in zip(mats, many) if k], P)
    leaf_1, nz_1 = _gather([M for M, k in zip(mats, many) if not k], 1)
    sizes = tuple(M.shape[1:] for M in mats)

    def make():
        nz, start = {True: nz_p, False: nz_1}, {True: 0, False: 0}
        pats, where = [], []
        for shape, k in zip(sizes, many):           # each matrix's columns of the flattened side-by-side
            lo = start[k]
            start[k] = hi = lo + shape[0] * shape[1]
            i0, i1 = np.searchsorted(nz[k], (lo, hi))
            pats.append(_pattern(shape, nz[k][i0:i1] - lo))
            where.append((k, i1 - i0))
        tape = _tape_plan(key, pats, shapes, NY, K, E, S)
        if tape is None:
            return None
        leaf_off, consts, *rest = tape
        pos = {True: [], False: []}
        for off, (k, count) in zip(leaf_off, where):
            pos[k].append(off + np.arange(count, dtype=np.int64))
        cat = lambda xs: np.concatenate(xs + [_NO_ENTRIES])
        return (consts, cat(pos[False]), cat(pos[True]), *rest)

    plan = _plan(("leaves", key, sizes, many, nz_p.tobytes(), nz_1.tobytes()), make)
    return None if plan is None else (np.ascontiguousarray(leaf_p), leaf_1, plan)


def _connect_sparse(blocks, connections, inputs, outputs) -> SSBatch | None:
    """:func:`connect` on the structural non-zeros of the whole population (None: algebraic loop).

    The structure (patterns of the blocks, wiring) gives a cached :class:`_Tape`;
    each call gathers the non-zeros of the blocks and runs the tape compiled,
    design by design (:func:`_run_tape`).
    """
    P = max(b.size for b in blocks)
    if any(b.size not in (1, P) for b in blocks):
        raise ValueError(f"cannot broadcast a batch of {[b.size for b in blocks]} systems to {P}")
    key, K, E, S, ext = _wiring(blocks, connections, inputs, outputs)
    on = tuple(accumulate((b.nstates for b in blocks), initial=0))      # block offsets (ints, not arrays)
    om = tuple(accumulate((len(b.inputs) for b in blocks), initial=0))
    op = tuple(accumulate((len(b.outputs) for b in blocks), initial=0))
    N, NU, NY = on[-1], om[-1], op[-1]
    nb = len(blocks)
    shapes = (([(on[i], on[i]) for i in range(nb)], (N, N)), ([(on[i], om[i]) for i in range(nb)], (N, NU)),
              ([(op[i], on[i]) for i in range(nb)], (NY, N)), ([(op[i], om[i]) for i in range(nb)], (NY, NU)))
    mats = [getattr(b, X) for X in "ABCD" for b in blocks]
    plan = _leaf_plan(key, mats, P, shapes, NY, K, E, S)
    if plan is None:
        return None
    leaf_p, cvals, (consts, cpos, pos_p, t1, t2, seg, slots, outs) = plan
    consts = consts.copy()
    consts[cpos] = cvals[0]
    dense = [np.empty((P, pat.shape[0] * pat.shape[1])) for _, pat in outs]     # every entry written by the tape
    _run_tape(leaf_p, pos_p, consts, t1, t2, seg, slots,
              dense[0], outs[0][1].flat, outs[0][0], dense[1], outs[1][1].flat, outs[1][0],
              dense[2], outs[2][1].flat, outs[2][0], dense[3], outs[3][1].flat, outs[3][0])
    names = (sum((b.states for b in blocks), ()), tuple(ext), tuple(outputs))
    return SSBatch(*(d.reshape((P,) + pat.shape) for d, (_, pat) in zip(dense, outs)), *names)


#: designs run together by :func:`_run_tape` (the inner, vectorised dimension of its work array)
TAPE_BLOCK = 64


@njit(cache=True, nogil=True)
def _run_tape(leaf_p, pos_p, consts, t1, t2, seg, slots, A, fa, sa, B, fb, sb, C, fc, sc, D, fd, sd):
    """Run a :class:`_Tape` for every design: ``w`` from the constants and the design's leaves, then each slot
    ``w[slots[v]] = sum_{q in seg v} w[t1[q]] w[t2[q]]``, then the outputs written whole: zeros, and the
    slots ``s*`` at their flat indices ``f*`` of the dense matrices.  Blocks of :data:`TAPE_BLOCK` designs
    share each operation (the design is the inner dimension of ``w``); each design's sums run in the order
    of its terms."""
    P = A.shape[0]
    nb = TAPE_BLOCK
    W = consts.shape[0]
    w = np.empty((W, nb))
    const = np.ones(W, dtype=np.bool_)         # the slots neither a design's leaf nor computed
    for j in range(pos_p.shape[0]):
        const[pos_p[j]] = False
    for v in range(slots.shape[0]):
        const[slots[v]] = False
    for k in range(W):
        if const[k]:
            for b in range(nb):
                w[k, b] = consts[k]
    for d0 in range(0, P, nb):
        m = min(nb, P - d0)
        for j in range(pos_p.shape[0]):
            r = pos_p[j]
            for b in range(m):
                w[r, b] = leaf_p[d0 + b, j]
        for v in range(slots.shape[0]):
            r = slots[v]
            q0, q1 = seg[v], seg[v + 1]
            if q1 == q0:
                for b in range(m):
                    w[r, b] = 0.0
                continue
            i1, i2 = t1[q0], t2[q0]
            for b in range(m):
                w[r, b] = w[i1, b] * w[i2, b]
            for q in range(q0 + 1, q1):
                i1, i2 = t1[q], t2[q]
                for b in range(m):
                    w[r, b] += w[i1, b] * w[i2, b]
        for X, f, sl in ((A, fa, sa), (B, fb, sb), (C, fc, sc), (D, fd, sd)):
            for b in range(m):                   # a design's row: the structural zeros, then the non-zeros
                row = d0 + b
                for c in range(X.shape[1]):
                    X[row, c] = 0.0
                for j in range(f.shape[0]):
                    X[row, f[j]] = w[sl[j], b]


def rename(sys: SSBatch, states=None, inputs=None, outputs=None) -> SSBatch:
    """Copy of ``sys`` with signals renamed: a mapping old -> new, or a prefix string for states."""
    def _apply(names, spec):
        if spec is None:
            return names
        if isinstance(spec, str):
            return tuple(f"{spec}{n}" for n in names)
        return tuple(spec.get(n, n) for n in names)
    return SSBatch(sys.A, sys.B, sys.C, sys.D, _apply(sys.states, states), _apply(sys.inputs, inputs),
                   _apply(sys.outputs, outputs))
