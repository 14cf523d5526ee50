"""Passive mechanical networks of springs, dampers and inerters.

A network is written the way a dynamicist draws it: ``k1 - c1 - b1`` is a
spring, a damper and an inerter in series; ``|`` (or ``∥``) is parallel and
binds tighter than ``-`` (or ``–``); parentheses group.  The first letter of a
name gives the element: ``k`` spring (N/m), ``c`` damper (N s/m), ``b`` inerter
(kg).  The admittance (force / relative velocity) follows from the element
admittances k/s, c and b s (thesis Section 2.3, Smith's force-current analogy):
parallel admittances add, series impedances add.

Every network of such elements with non-negative values is positive real, so a
network written here is passive by construction; :func:`is_positive_real`
checks any rational admittance numerically.

For simulation a network's admittance ``Y(s)`` is split (:func:`decompose`) as

    Y(s) = k0 / s + c0 + b0 s + Y_r(s)                                   (*)

with ``Y_r`` strictly proper and free of a pole at s = 0: k0 is the static
stiffness, c0 a direct damper, b0 a direct inerter (added to the mass matrix
exactly) and ``Y_r`` a small state-space block driven by the relative velocity.
This is how the airspring (Fig. 3.3a, 3.4) and the layouts S0–S6 (Fig. 5.12,
Table 5.2) enter the vehicle model.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
from numba import njit

from .linear import SSBatch, maximum, nonzero_column_mask

__all__ = [
    "Element", "Series", "Parallel", "parse_network", "admittance_poly", "admittance",
    "decompose", "Decomposed", "LayoutSpec", "ParamSpec", "LAYOUTS", "is_positive_real",
    "NetworkError",
]


class NetworkError(ValueError):
    """A network expression that cannot be parsed or realised."""


# ---------------------------------------------------------------------------
# network tree and parser
# ---------------------------------------------------------------------------
_KIND = {"k": "spring", "c": "damper", "b": "inerter"}


@dataclass(frozen=True)
class Element:
    name: str

    @property
    def kind(self) -> str:
        return _KIND[self.name[0]]

    def names(self) -> list[str]:
        return [self.name]

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class _Combination:
    """Elements or sub-networks joined by one operator (:class:`Series`, :class:`Parallel`)."""

    parts: tuple
    joiner = ""

    def names(self) -> list[str]:
        return [n for p in self.parts for n in p.names()]

    def __str__(self) -> str:
        return self.joiner.join(_wrap(p) for p in self.parts)


@dataclass(frozen=True)
class Series(_Combination):
    joiner = " - "


@dataclass(frozen=True)
class Parallel(_Combination):
    joiner = " | "


def _wrap(p) -> str:
    return f"({p})" if isinstance(p, (Series, Parallel)) else str(p)


_TOKEN = re.compile(r"\s*(?:([A-Za-z][A-Za-z0-9_]*)|(\()|(\))|([-–|∥]))")


#: deepest nesting of parentheses and most elements a network may have
MAX_DEPTH = 50
MAX_ELEMENTS = 200
MAX_TEXT = 4000


def parse_network(text: str):
    """Parse ``"k1 - (c1 | k2) - b1"`` into a tree (see module docstring).

    At most :data:`MAX_ELEMENTS` elements nested at most :data:`MAX_DEPTH`
    parentheses deep (checked before the recursive descent).
    """
    tokens, pos = [], 0
    if not isinstance(text, str):
        raise NetworkError("a network is a text such as \"k1 - (c1 | b1)\"")
    if len(text) > MAX_TEXT:
        raise NetworkError(f"a network may have at most {MAX_TEXT} characters")
    full = text.strip()
    text = full if len(full) <= 60 else full[:57] + "..."
    full_text = full
    while pos < len(full_text):
        m = _TOKEN.match(full_text, pos)
        if not m or m.end() == pos:
            raise NetworkError(f"cannot read network {text!r} at position {pos}: {full_text[pos:pos + 10]!r}")
        name, lp, rp, op = m.groups()
        if name:
            if name[0] not in _KIND:
                raise NetworkError(f"element {name!r} in {text!r}: names start with k (spring), c (damper) or b (inerter)")
            tokens.append(("name", name))
        elif lp:
            tokens.append(("(", lp))
        elif rp:
            tokens.append((")", rp))
        else:
            tokens.append(("op", "-" if op in "-–" else "|"))
        pos = m.end()
        while pos < len(full_text) and full_text[pos].isspace():
            pos += 1
    if not tokens:
        raise NetworkError("empty network expression")
    depth = deepest = 0
    for kind, _ in tokens:
        depth += (kind == "(") - (kind == ")")
        deepest = max(deepest, depth)
    if deepest > MAX_DEPTH:
        raise NetworkError(f"network {text!r} nests parentheses {deepest} deep; at most {MAX_DEPTH}")
    n_elem = sum(kind == "name" for kind, _ in tokens)
    if n_elem > MAX_ELEMENTS:
        raise NetworkError(f"network {text!r} has {n_elem} elements; at most {MAX_ELEMENTS}")
    i = 0

    def chain(op, operand, node):
        """``operand (op operand)*`` as one ``node`` (or the operand alone)."""
        nonlocal i
        parts = [operand()]
        while i < len(tokens) and tokens[i] == ("op", op):
            i += 1
            parts.append(operand())
        return parts[0] if len(parts) == 1 else node(tuple(parts))

    def expr():
        return chain("-", term, Series)

    def term():
        return chain("|", factor, Parallel)

    def factor():
        nonlocal i
        if i >= len(tokens):
            raise NetworkError(f"network {text!r} ends too early")
        kind, val = tokens[i]
        if kind == "name":
            i += 1
            return Element(val)
        if kind == "(":
            i += 1
            node = expr()
            if i >= len(tokens) or tokens[i][0] != ")":
                raise NetworkError(f"missing ')' in network {text!r}")
            i += 1
            return node
        raise NetworkError(f"unexpected {val!r} in network {text!r}")

    tree = expr()
    if i != len(tokens):
        raise NetworkError(f"unexpected {tokens[i][1]!r} in network {text!r}")
    names = tree.names()
    if len(set(names)) != len(names):
        raise NetworkError(f"network {text!r} names an element twice")
    return tree


# ---------------------------------------------------------------------------
# batched polynomial arithmetic (ascending coefficients, batch axis first)
# ---------------------------------------------------------------------------
# Compiled, as a network's admittance takes some twenty of each per build and NumPy's fixed cost per
# call dominates at these sizes; each runs the same IEEE operations in the same order as the NumPy
# expressions in its docstring (a batch of one row broadcasts).  Compiled on first use, not at import
# (a command that builds no system does not load numba's compiler), for C-ordered arrays only (one
# specialisation each for the float arrays of a build, which make install's warm-up puts in the cache).
@njit(cache=True, nogil=True)
def _pmul_c(a, b):
    """Product of two polynomials: ``out[:, i:i + nb] += a[:, i:i + 1] * b`` for ascending ``i``, from zero."""
    na, nb = a.shape[1], b.shape[1]
    P = max(a.shape[0], b.shape[0])
    out = np.zeros((P, na + nb - 1))
    for p in range(P):
        pa, pb = min(p, a.shape[0] - 1), min(p, b.shape[0] - 1)
        for i in range(na):
            for j in range(nb):
                out[p, i + j] += a[pa, i] * b[pb, j]
    return out


@njit(cache=True, nogil=True)
def _padd_c(a, b):
    """Sum of two polynomials: ``out[:, :na] += a`` then ``out[:, :nb] += b``, from zero."""
    P = max(a.shape[0], b.shape[0])
    out = np.zeros((P, max(a.shape[1], b.shape[1])))
    for p in range(P):
        pa, pb = min(p, a.shape[0] - 1), min(p, b.shape[0] - 1)
        for i in range(a.shape[1]):
            out[p, i] += a[pa, i]
        for i in range(b.shape[1]):
            out[p, i] += b[pb, i]
    return out


@njit(cache=True, nogil=True)
def _abs_max_c(a):
    """``np.abs(a).max(initial=0.0)``: the largest magnitude, NaN if any coefficient is NaN."""
    big = 0.0
    for p in range(a.shape[0]):
        for i in range(a.shape[1]):
            x = abs(a[p, i])
            if x != x:
                return x
            if x > big:
                big = x
    return big


@njit(cache=True, nogil=True)
def _trim(num, den):
    """Cancel common factors s (both constant terms zero for every design), then drop leading
    coefficients that are zero for every design (:func:`railopt.linear.nonzero_column_mask`)."""
    nn, nd = nonzero_column_mask(num), nonzero_column_mask(den)
    lo, n_hi, d_hi = 0, num.shape[1], den.shape[1]
    while n_hi - lo > 1 and d_hi - lo > 1 and not nn[lo] and not nd[lo]:
        lo += 1
    while n_hi - lo > 1 and not nn[n_hi - 1]:
        n_hi -= 1
    while d_hi - lo > 1 and not nd[d_hi - 1]:
        d_hi -= 1
    return num[:, lo:n_hi].copy(), den[:, lo:d_hi].copy()


@njit(cache=True, nogil=True, error_model="numpy")
def _rescale(num, den):
    """Divide numerator and denominator by the same power of two once their coefficients grow large
    (the admittance is unchanged; long networks stay within floating range)::

        e = floor(log2(maximum(|num|.max(axis=1), |den|.max(axis=1))))   (0 where not finite)
        num, den = num * 2**-e, den * 2**-e
    """
    a, b = _abs_max_c(num), _abs_max_c(den)
    big = b if b > a else a                         # Python's max(a, b)
    if not (big > 1e100 or (0 < big < 1e-100)):
        return num, den
    R = max(num.shape[0], den.shape[0])
    sn, sd = np.empty((R, num.shape[1])), np.empty((R, den.shape[1]))
    for p in range(R):
        i, j = min(p, num.shape[0] - 1), min(p, den.shape[0] - 1)
        e = np.floor(np.log2(maximum(_abs_max_c(num[i:i + 1]), _abs_max_c(den[j:j + 1]))))
        scale = np.exp2(-(e if np.isfinite(e) else 0.0))
        for k in range(num.shape[1]):
            sn[p, k] = num[i, k] * scale
        for k in range(den.shape[1]):
            sd[p, k] = den[j, k] * scale
    return sn, sd


#: instructions of an admittance program (:func:`_program`, :func:`_run_program`)
_ELEM, _MERGE, _NODE = 0, 1, 2
_KINDS = ("spring", "damper", "inerter")


def _program(tree):
    """``(code, names, n_slots)``: the network as a postfix program for :func:`_run_program`, built once
    per tree (:data:`_PROGRAMS`).

    ``names``: the element of each of the first value slots.  Each series or parallel node first merges
    its same-kind elements into one equivalent element, where its first one was (parallel admittances
    add, k/s, c, b s: values add; in series the impedances add, reciprocals add), so merging is exact and
    keeps the polynomial degree at the network's true order: ``_MERGE parallel out count slots...``;
    then ``_ELEM kind slot`` for each element and the parts' own programs, in order, and
    ``_NODE parallel count``.
    """
    prog = _PROGRAMS.get(tree)
    if prog is not None:
        return prog
    code: list[int] = []
    names: list[str] = []
    merged = [0]

    def slot(name: str) -> int:
        if name not in names:
            names.append(name)
        return names.index(name)

    def visit(node) -> None:
        if isinstance(node, Element):
            code.extend((_ELEM, _KINDS.index(node.kind), slot(node.name)))
            return
        par = int(isinstance(node, Parallel))
        groups: dict[str, list[str]] = {}
        for p in node.parts:
            if isinstance(p, Element):
                groups.setdefault(p.kind, []).append(p.name)
        parts = []                    # sub-networks, and each kind's group where its first element was
        for p in node.parts:
            if not isinstance(p, Element):
                parts.append(p)
            elif groups[p.kind][0] == p.name:
                parts.append((p.kind, groups[p.kind]))
        for part in parts:
            if not isinstance(part, tuple):
                visit(part)
                continue
            kind, group = part
            if len(group) > 1:
                merged[0] += 1
                code.extend((_MERGE, par, -merged[0], len(group), *(slot(n) for n in group)))
            code.extend((_ELEM, _KINDS.index(kind), -merged[0] if len(group) > 1 else slot(group[0])))
        code.extend((_NODE, par, len(parts)))

    visit(tree)
    n = len(names)           # merged slots after the elements' own
    code = np.array([c if c >= 0 else n - 1 - c for c in code], dtype=np.int64)
    if len(_PROGRAMS) > 1024:
        _PROGRAMS.clear()
    prog = _PROGRAMS[tree] = (code, tuple(names), n + merged[0])
    return prog


_PROGRAMS: dict = {}


def admittance_poly(tree, values: Mapping[str, np.ndarray]):
    """Admittance ``Y(s) = num(s) / den(s)`` as ascending coefficient arrays ``(P, deg+1)``.

    Same-kind elements of one series or parallel group are merged first, and
    the coefficients are rescaled by powers of two when they grow beyond
    1e100, so a network of many elements is neither over-ordered nor overflows
    (:func:`_program`, run compiled by :func:`_run_program`).  A value is a
    scalar or an array ``(P,)``; a population of one row is returned where every
    value is a scalar.
    """
    code, names, n_slots = _program(tree)
    vals = []
    for name in names:
        try:
            vals.append(np.atleast_1d(np.asarray(values[name], dtype=float)))
        except KeyError:
            raise NetworkError(f"no value for network element {name!r}") from None
    rows = np.array([v.shape[0] for v in vals], dtype=np.int64)
    P = int(rows.max())
    if any(v.ndim != 1 or v.shape[0] not in (1, P) for v in vals):
        raise NetworkError(f"network {tree}: element values must be scalars or arrays of one length, got "
                           + ", ".join(f"{n} {np.shape(values[n])}" for n in names))
    V = np.empty((len(vals), P))
    for i, v in enumerate(vals):
        V[i] = v
    return _run_program(code, V, rows, n_slots)


@njit(cache=True, nogil=True, error_model="numpy")
def _run_program(code, V, rows, n_slots):
    """Run an admittance program (:func:`_program`) on the element values ``V`` (element, design) whose
    first ``rows[e]`` columns are element ``e``'s values (1: a scalar, broadcast).

    A node merges equal part admittances exactly (``m`` equal ``Y`` in parallel give ``m Y``, in series
    ``Y / m``: identical blocks add no uncontrollable, undamped internal modes), then folds its parts::

        parallel: num, den = num d2 + n2 den, den d2;   series: num, den = num n2, num d2 + n2 den

    each step followed by :func:`_trim` and :func:`_rescale`.
    """
    P = V.shape[1]
    vals = np.zeros((n_slots, P))
    vrows = np.ones(n_slots, dtype=np.int64)
    vals[:V.shape[0]] = V
    vrows[:rows.shape[0]] = rows
    nums = [np.zeros((1, 1))]
    dens = [np.zeros((1, 1))]
    nums.pop()
    dens.pop()
    pc = 0
    while pc < code.shape[0]:
        op = code[pc]
        if op == _ELEM:
            kind, sl = code[pc + 1], code[pc + 2]
            pc += 3
            r = vrows[sl]
            v = np.empty((r, 1))
            v[:, 0] = vals[sl, :r]
            if kind == 0:                              # k / s
                den = np.zeros((r, 2))
                den[:, 1] = 1.0
                nums.append(v)
                dens.append(den)
            elif kind == 1:                            # c
                nums.append(v)
                dens.append(np.ones((r, 1)))
            else:                                      # b s
                num = np.zeros((r, 2))
                num[:, 1] = v[:, 0]
                nums.append(num)
                dens.append(np.ones((r, 1)))
        elif op == _MERGE:
            par, out, count = code[pc + 1], code[pc + 2], code[pc + 3]
            members = code[pc + 4:pc + 4 + count]
            pc += 4 + count
            r = 1
            for m in members:
                r = max(r, vrows[m])
            for p in range(r):
                x = vals[members[0], min(p, vrows[members[0]] - 1)]
                if par:                                # v0 + v1 + ...
                    for m in members[1:]:
                        x = x + vals[m, min(p, vrows[m] - 1)]
                else:                                  # 1 / (1/v0 + 1/v1 + ...), 0 unless finite and positive
                    inv = 1.0 / x
                    for m in members[1:]:
                        inv = inv + 1.0 / vals[m, min(p, vrows[m] - 1)]
                    x = 1.0 / inv if (np.isfinite(inv) and inv > 0) else 0.0
                vals[out, p] = x
            vrows[out] = r
        else:
            par, count = code[pc + 1], code[pc + 2]
            pc += 3
            base = len(nums) - count
            un, ud, mult = [nums[base]], [dens[base]], [1]
            un.pop()
            ud.pop()
            mult.pop()
            for i in range(base, base + count):
                n_i, d_i = nums[i], dens[i]
                found = False
                for j in range(len(un)):
                    if _equal(un[j], n_i) and _equal(ud[j], d_i):
                        mult[j] += 1
                        found = True
                        break
                if not found:
                    un.append(n_i)
                    ud.append(d_i)
                    mult.append(1)
            if max(mult) > 1:
                for j in range(len(un)):
                    if par:
                        un[j] = un[j] * float(mult[j])
                    else:
                        ud[j] = ud[j] * float(mult[j])
            else:
                un, ud = nums[base:], dens[base:]
            num, den = un[0], ud[0]
            for j in range(1, len(un)):
                n2, d2 = un[j], ud[j]
                if par:
                    num, den = _padd_c(_pmul_c(num, d2), _pmul_c(n2, den)), _pmul_c(den, d2)
                else:
                    num, den = _pmul_c(num, n2), _padd_c(_pmul_c(num, d2), _pmul_c(n2, den))
                num, den = _trim(num, den)
                num, den = _rescale(num, den)
            for _ in range(count):
                nums.pop()
                dens.pop()
            nums.append(num)
            dens.append(den)
    return nums[0], dens[0]


@njit(cache=True, nogil=True)
def _equal(a, b):
    """``np.array_equal(a, b)``: same shape and every entry ``==`` (NaN is not equal to itself)."""
    if a.shape[0] != b.shape[0] or a.shape[1] != b.shape[1]:
        return False
    for p in range(a.shape[0]):
        for i in range(a.shape[1]):
            if not a[p, i] == b[p, i]:
                return False
    return True


def polyval_asc(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Evaluate ascending-coefficient polynomials ``(P, d+1)`` at ``s`` -> ``(P, ns)``."""
    out = np.zeros((c.shape[0], np.size(s)), dtype=complex)
    for k in range(c.shape[1] - 1, -1, -1):
        out = out * np.asarray(s)[None, :] + c[:, k:k + 1]
    return out


def admittance(tree, values: Mapping[str, np.ndarray], s: np.ndarray) -> np.ndarray:
    """Complex admittance at the points ``s``, shape ``(P, ns)``."""
    num, den = admittance_poly(tree, values)
    return polyval_asc(num, s) / polyval_asc(den, s)


def is_positive_real(num: np.ndarray, den: np.ndarray, f=None, tol: float = 1e-9) -> np.ndarray:
    """Numerical positive-real check: Re Y(j w) >= 0 on a frequency grid and no RHP pole."""
    f = np.logspace(-3, 4, 700) if f is None else f
    Y = polyval_asc(num, 2j * np.pi * f) / polyval_asc(den, 2j * np.pi * f)
    ok = np.all(Y.real >= -tol * np.abs(Y).max(axis=1, keepdims=True), axis=1)
    for i in range(den.shape[0]):
        roots = np.roots(den[i, ::-1]) if den.shape[1] > 1 else np.array([])
        ok[i] &= bool(np.all(roots.real <= 1e-9 * (1 + np.abs(roots))))
    return ok


# ---------------------------------------------------------------------------
# decomposition (*) and realisation
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Decomposed:
    """``Y(s) = k0/s + c0 + b0 s + Y_r(s)`` for a population; ``Y_r`` as a block."""

    k0: np.ndarray
    c0: np.ndarray
    b0: np.ndarray
    residual: SSBatch          # input 'v' (relative velocity), output 'F'
    ok: np.ndarray             # False where the design could not be realised


def decompose(tree, values: Mapping[str, np.ndarray], P: int | None = None, prefix: str = "net") -> Decomposed:
    """Split a network's admittance as in (*) and realise ``Y_r`` (controllable form, frequency-scaled)."""
    num, den = admittance_poly(tree, values)
    if P is None:
        P = max(num.shape[0], den.shape[0])
    status, k0, c0, b0, A, B, C, ok = _split_realise(np.ascontiguousarray(num, dtype=float),
                                                     np.ascontiguousarray(den, dtype=float), P)
    if status == _DOUBLE_POLE:
        raise NetworkError(f"network {tree}: admittance has a double pole at s = 0 (not a mechanical network)")
    if status == _GROWS:
        raise NetworkError(f"network {tree}: admittance grows faster than b s (not a mechanical network)")
    N = A.shape[1]
    res = SSBatch(A, B, C, np.zeros((P, 1, 1)), tuple(f"{prefix}_x{i}" for i in range(N)), ("v",), ("F",))
    return Decomposed(k0, c0, b0, res, ok & res.finite())      # a realisation with a non-finite entry is not one


_DOUBLE_POLE, _GROWS = 1, 2


@njit(cache=True, nogil=True, error_model="numpy")
def _split_realise(num_in, den_in, P):
    """``(status, k0, c0, b0, A, B, C, ok)`` of ``Y = num / den`` for ``P`` designs (a batch of one row
    broadcasts): the split (*) and ``Y_r`` in controllable canonical form in ``sigma = s / w0``, rescaled
    (better conditioned); ``status`` :data:`_DOUBLE_POLE` or :data:`_GROWS` where ``Y`` is not a
    mechanical admittance; ``ok`` False where the leading coefficient vanishes (:func:`decompose` also
    marks a realisation that is not finite).  The same IEEE operations, in the same order, as the NumPy
    steps::

        k0 = num[:, 0] / d1[:, 0]; rem = padd(num, -k0 * d1)        (den[:, 0] zero for every design)
        den, num = den / lead, num / lead                            (lead = den[:, -1], 1 where tiny)
        b0 = num[:, -1]; num = padd(num, -pmul(b0, s den))[:, :-1]   (degree N + 1)
        c0 = num[:, -1]; num = padd(num, -c0 * den)[:, :N]           (degree N)
        w0 = |den[:, 0]| ** (1 / N); A[-1] = -w0 * den * w0 ** (k - N); C = w0 * r * w0 ** (k - N)
    """
    kn, kd = num_in.shape[1], den_in.shape[1]
    num = np.empty((P, kn))
    den = np.empty((P, kd))
    for p in range(P):
        pn, pd = min(p, num_in.shape[0] - 1), min(p, den_in.shape[0] - 1)
        num[p] = num_in[pn]
        den[p] = den_in[pd]
    k0, c0, b0 = np.zeros(P), np.zeros(P), np.zeros(P)
    ok = np.ones(P, dtype=np.bool_)
    none = np.zeros((P, 0, 0)), np.zeros((P, 0, 1)), np.zeros((P, 1, 0))
    pole = kd > 1                                   # a pole at s = 0 (static stiffness) in every design
    for p in range(P):
        if den[p, 0] != 0.0:
            pole = False
    if pole:
        for p in range(P):
            if not den[p, 1] != 0.0:
                return _DOUBLE_POLE, k0, c0, b0, none[0], none[1], none[2], ok
        d1 = den[:, 1:].copy()
        for p in range(P):
            k0[p] = num[p, 0] / d1[p, 0]
        rem = _padd_c(num, -k0.reshape(P, 1) * d1)
        num = rem[:, 1:].copy() if rem.shape[1] > 1 else np.zeros((P, 1))
        den = d1
    N = den.shape[1] - 1
    for p in range(P):                              # monic denominator
        lead = den[p, N]
        ok[p] = abs(lead) > 1e-300
        safe = lead if ok[p] else 1.0
        for i in range(N + 1):
            den[p, i] = den[p, i] / safe
        for i in range(num.shape[1]):
            num[p, i] = num[p, i] / safe
    if num.shape[1] - 1 > N + 1:
        return _GROWS, k0, c0, b0, none[0], none[1], none[2], ok
    if num.shape[1] - 1 == N + 1:                   # direct inerter
        b0 = num[:, N + 1].copy()
        sden = np.zeros((P, N + 2))
        sden[:, 1:] = den
        num = _padd_c(num, -_pmul_c(b0.reshape(P, 1), sden))[:, :N + 1].copy()
    if num.shape[1] - 1 == N:                       # direct damper
        c0 = num[:, N].copy()
        num = _padd_c(num, -c0.reshape(P, 1) * den)[:, :N].copy() if N > 0 else np.zeros((P, 1))
    if N == 0:
        return 0, k0, c0, b0, none[0], none[1], none[2], ok
    A = np.zeros((P, N, N))
    B = np.zeros((P, N, 1))
    C = np.zeros((P, 1, N))
    m = min(N, num.shape[1])
    for p in range(P):
        d0 = abs(den[p, 0])
        w0 = _root(d0, N) if d0 > 0 else 1.0
        if not (np.isfinite(w0) and w0 > 0):
            w0 = 1.0
        for i in range(N - 1):
            A[p, i, i + 1] = w0                     # 1.0 * w0
        for i in range(N):
            pw = _power(w0, i - N)
            A[p, N - 1, i] = -(den[p, i] * pw) * w0
            C[p, 0, i] = ((num[p, i] if i < m else 0.0) * pw) * w0
        B[p, N - 1, 0] = 1.0
    return 0, k0, c0, b0, A, B, C, ok


@njit(cache=True, nogil=True, error_model="numpy")
def _power(x, e):
    """``x ** e`` for an integer ``e`` as NumPy's ``float ** int`` array power takes it (``pow``)."""
    return x ** float(e)


@njit(cache=True, nogil=True, error_model="numpy")
def _root(x, N):
    """``x ** (1.0 / N)`` as NumPy takes an array to a scalar power (the exponents 1 and 1/2 exactly)."""
    if N == 1:
        return x
    if N == 2:
        return np.sqrt(x)
    return x ** (1.0 / N)


# ---------------------------------------------------------------------------
# layouts S0–S6 (Fig. 5.12, Table 5.2)
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ParamSpec:
    """A design parameter: unit, default (number or name of a vehicle value), bounds, scale."""

    name: str
    unit: str
    default: float | str
    bounds: tuple[float, float]
    log: bool = True
    fixed: bool = False          # fixed by default (e.g. k1 = k_e); still settable
    doc: str = ""


@dataclass(frozen=True)
class LayoutSpec:
    name: str
    network: str | None          # None: airspring only (S0)
    params: tuple[ParamSpec, ...] = field(default_factory=tuple)
    doc: str = ""

    @property
    def tree(self):
        return parse_network(self.network) if self.network else None

    def param(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


def _k(name, fixed=True, default="k_e", bounds=(1e5, 1e8)):
    return ParamSpec(name, "N/m", default, bounds, True, fixed, "series (bush end) stiffness")


_B = dict(unit="kg", bounds=(10.0, 1e5))
_C = dict(unit="N s/m", bounds=(1e2, 1e6))

LAYOUTS: dict[str, LayoutSpec] = {
    "S0": LayoutSpec("S0", None, (), "airspring only"),
    "S1": LayoutSpec("S1", "k_b1 - c_b1 - b1", (
        _k("k_b1"),
        ParamSpec("c_b1", "N s/m", "c_b1", (1e2, 1e6), True, True, "parasitic damping of the inerter device"),
        ParamSpec("b1", default=2000.0, doc="inertance", **_B)),
        "inerter device with parasitic damping and end stiffness"),
    "S2": LayoutSpec("S2", "k1 - c1 - b1", (
        _k("k1"), ParamSpec("c1", default=3e4, **_C), ParamSpec("b1", default=2000.0, **_B)),
        "spring, damper and inerter in series"),
    "S3": LayoutSpec("S3", "k1 - b1 - (c1 | k2)", (
        _k("k1"), ParamSpec("b1", default=2000.0, **_B), ParamSpec("c1", default=3e4, **_C),
        _k("k2", fixed=False, default=2e5, bounds=(1e3, 1e7))),
        "hydraulic device equivalent: inerter in series with a spring-damper"),
    "S4": LayoutSpec("S4", "k1 - (b2 | (b1 - c1))", (
        _k("k1"), ParamSpec("b1", default=2000.0, **_B), ParamSpec("c1", default=3e4, **_C),
        ParamSpec("b2", default=500.0, **_B)),
        "hydraulic device equivalent: inerter in parallel with inerter-damper"),
    "S5": LayoutSpec("S5", "k1 - (c2 | (c1 - (k2 | b1)))", (
        _k("k1"), ParamSpec("c1", default=3e4, **_C), ParamSpec("c2", default=5e3, **_C),
        _k("k2", fixed=False, default=2e5, bounds=(1e3, 1e7)), ParamSpec("b1", default=2000.0, **_B))),
    "S6": LayoutSpec("S6", "(k1 - c1 - b1) | (k2 - c2 - b2)", (
        _k("k1"), ParamSpec("c1", default=3e4, **_C), ParamSpec("b1", default=2000.0, **_B),
        _k("k2"), ParamSpec("c2", default=1e4, **_C), ParamSpec("b2", default=500.0, **_B)),
        "two spring-damper-inerter branches in parallel"),
}
