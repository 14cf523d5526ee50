"""LAPACK routines callable from numba-compiled code (``dgees``, ``dtrsyl``, ``dtrevc``).

SciPy exports its LAPACK (32-bit integers) through ``scipy.linalg.cython_lapack``.
The function addresses are registered with LLVM under private symbol names,
and declared as numba external functions, so compiled kernels that call them
can be cached on disk (the address is resolved by name at load time, never
baked into the cached code).

All matrices are handed to LAPACK in column-major (Fortran) order: a C-ordered
buffer ``buf`` holding ``M.T`` is ``M`` to LAPACK.
"""
from __future__ import annotations


import llvmlite.binding as llvm
import numpy as np
from numba import njit, types
from numba.core.extending import get_cython_function_address

__all__ = ["schur_f", "trsyl_f", "trevc_f", "to_f", "from_f"]


def _register(name: str) -> str:
    symbol = f"railopt_lapack_{name}"
    llvm.add_symbol(symbol, get_cython_function_address("scipy.linalg.cython_lapack", name))
    return symbol


_i = types.CPointer(types.int32)
_d = types.CPointer(types.float64)
_c = types.CPointer(types.int8)

# void dgees(jobvs, sort, select, n, a, lda, sdim, wr, wi, vs, ldvs, work, lwork, bwork, info)
_dgees = types.ExternalFunction(_register("dgees"), types.void(
    _c, _c, types.voidptr, _i, _d, _i, _i, _d, _d, _d, _i, _d, _i, _i, _i))
# void dtrsyl(trana, tranb, isgn, m, n, a, lda, b, ldb, c, ldc, scale, info)
_dtrsyl = types.ExternalFunction(_register("dtrsyl"), types.void(
    _c, _c, _i, _i, _i, _d, _i, _d, _i, _d, _i, _d, _i))

# void dtrevc(side, howmny, select, n, t, ldt, vl, ldvl, vr, ldvr, mm, m, work, info)
_dtrevc = types.ExternalFunction(_register("dtrevc"), types.void(
    _c, _c, _i, _i, _d, _i, _d, _i, _d, _i, _i, _i, _d, _i))

_N = ord("N")
_R = ord("R")
_A = ord("A")
_V = ord("V")
_T = ord("T")


@njit(cache=True, nogil=True)
def to_f(M):
    """Column-major copy of ``M`` as a C-ordered array (``buf[j, i] = M[i, j]``)."""
    return np.ascontiguousarray(M.T)


@njit(cache=True, nogil=True)
def from_f(buf):
    """Inverse of :func:`to_f`."""
    return np.ascontiguousarray(buf.T)


@njit(cache=True, nogil=True)
def schur_f(af, vsf, wr, wi, work):
    """Real Schur form in place: ``af`` (column-major ``A``) becomes ``T``, ``vsf`` receives ``U``.

    ``A = U T U^T``; ``wr + i wi`` are the eigenvalues.  ``work`` needs at least
    ``3 n`` entries (more is faster).  Returns LAPACK's ``info`` (0: success).
    """
    n = af.shape[0]
    ints = np.empty(6, dtype=np.int32)
    ints[0] = n          # n, lda
    ints[1] = 0          # sdim
    ints[2] = work.size  # lwork
    ints[3] = 0          # info
    bwork = np.zeros(max(n, 1), dtype=np.int32)
    flags = np.empty(2, dtype=np.int8)
    flags[0] = _V
    flags[1] = _N
    _dgees(flags[0:1].ctypes, flags[1:2].ctypes, 0, ints[0:1].ctypes, af.ctypes, ints[0:1].ctypes,
           ints[1:2].ctypes, wr.ctypes, wi.ctypes, vsf.ctypes, ints[0:1].ctypes, work.ctypes,
           ints[2:3].ctypes, bwork.ctypes, ints[3:4].ctypes)
    return ints[3]


@njit(cache=True, nogil=True)
def trsyl_f(trana, tranb, af, bf, cf):
    """Solve ``op(A) X + X op(B) = scale C`` for quasi-triangular ``A``, ``B`` (column-major), ``X`` over ``cf``.

    ``trana``/``tranb`` True: ``op(M) = M^T``.  Returns ``(scale, info)``.
    """
    m = af.shape[0]
    n = bf.shape[0]
    ints = np.empty(4, dtype=np.int32)
    ints[0] = 1          # isgn
    ints[1] = m
    ints[2] = n
    ints[3] = 0
    flags = np.empty(2, dtype=np.int8)
    flags[0] = _T if trana else _N
    flags[1] = _T if tranb else _N
    scale = np.zeros(1)
    lda = np.empty(3, dtype=np.int32)
    lda[0] = max(m, 1)
    lda[1] = max(n, 1)
    lda[2] = max(m, 1)
    _dtrsyl(flags[0:1].ctypes, flags[1:2].ctypes, ints[0:1].ctypes, ints[1:2].ctypes, ints[2:3].ctypes,
            af.ctypes, lda[0:1].ctypes, bf.ctypes, lda[1:2].ctypes, cf.ctypes, lda[2:3].ctypes,
            scale.ctypes, ints[3:4].ctypes)
    return scale[0], ints[3]


@njit(cache=True, nogil=True)
def trevc_f(tf, vrf):
    """Right eigenvectors of a quasi-triangular ``T`` in Schur canonical form (column-major), into ``vrf``.

    Column ``j`` of ``V`` is the eigenvector of the real eigenvalue ``T[j, j]``;
    for a complex pair in rows/columns ``j, j + 1`` the columns hold the real
    and imaginary parts of the eigenvector of the eigenvalue with positive
    imaginary part.  Each vector is scaled so that its largest component has
    magnitude 1.  Returns LAPACK's ``info`` (0: success).
    """
    n = tf.shape[0]
    ints = np.empty(4, dtype=np.int32)
    ints[0] = n          # n, ldt, ldvr, mm
    ints[1] = 1          # ldvl
    ints[2] = 0          # m (out)
    ints[3] = 0          # info
    flags = np.empty(2, dtype=np.int8)
    flags[0] = _R
    flags[1] = _A
    select = np.zeros(max(n, 1), dtype=np.int32)
    vl = np.zeros(1)
    work = np.empty(3 * max(n, 1))
    _dtrevc(flags[0:1].ctypes, flags[1:2].ctypes, select.ctypes, ints[0:1].ctypes, tf.ctypes, ints[0:1].ctypes,
            vl.ctypes, ints[1:2].ctypes, vrf.ctypes, ints[0:1].ctypes, ints[0:1].ctypes, ints[2:3].ctypes,
            work.ctypes, ints[3:4].ctypes)
    return ints[3]
