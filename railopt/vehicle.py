"""Side-view (bounce + pitch) railway vehicle, thesis Ch. 3.

Body (z_v, beta_v), two bogies (z_b1, beta_b1, z_b2, beta_b2) and four
wheelsets that follow the track, z_wj(t) = delta(t - tau_j) (Eq. 3.4–3.9).
Wheelset 1 leads; bogie 1 is under the leading end of the body (+l_v).

Coordinates relative to the track.  The suspension is statically determinate
(two primary deflections per bogie, two secondary deflections for the body), so
the six deflections

    e_pj = z_bi + s_j l_b beta_bi - z_wj          (primary, Eq. 3.24)
    z_Di = z_bi - (z_v + s_i l_v beta_v)           (secondary, Eq. 3.102)

together with the six absolute velocities form a complete state without the
track-displacement integrators that would make the covariance problem
singular (docs/MODEL.md, Section 1).  Inputs are the track *velocities* at the wheelsets.

The secondary at each bogie is one passive network (airspring in parallel
with the layout, see :mod:`railopt.networks`) split into k0/s + c0 + b0 s +
Y_r(s): k0, c0 enter the stiffness and damping matrices, b0 the mass matrix
(an ideal inerter handled exactly) and Y_r is a separate block whose force,
together with any actuator force, enters through the inputs F1, F2.  The force
convention is that of Eq. 3.38: a positive secondary force pushes the body up
and the bogie down, so a spring gives F = k z_D.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .linear import SSBatch, is_shared
from .vocabulary import key_table

__all__ = ["VEHICLE_KEYS", "AIRSPRINGS", "side_view", "MECH_STATES", "SIDE_VIEW_OUTPUTS", "COORDS", "delays"]

#: vehicle parameters, unit and meaning (values: configs/vehicle/reference.yaml)
VEHICLE_KEYS: dict[str, tuple[str, str]] = key_table("""
m_v | kg | vehicle body mass
I_vy | kg m^2 | body pitch inertia
m_b | kg | bogie mass
I_by | kg m^2 | bogie pitch inertia
l_v | m | semi-spacing of secondary suspensions
l_b | m | semi-spacing of wheelsets
k_a | N/m | airspring change-of-area stiffness
k_s | N/m | airspring bag stiffness
k_r | N/m | airspring reservoir stiffness
c_r | N s/m | airspring orifice damping
c_g | N s/m | pipework loss coefficient (inerter-based airspring)
b_g | kg | air inertance (inerter-based airspring)
k_p | N/m | primary stiffness per wheelset
c_p | N s/m | primary damping per wheelset
k_e | N/m | bush end-stiffness of an inerter device
c_b1 | N s/m | parasitic damping of the S1 inerter device
""")

#: airspring models as networks: Nishimura (Fig. 3.3a, Eq. 3.71) and the
#: inerter-based model (Fig. 3.4, Eq. 3.27–3.32: b_g in series with c_g across k_r)
AIRSPRINGS: dict[str, str] = {
    "nishimura": "k_a | (k_s - (k_r | c_r))",
    "inerter_based": "k_a | (k_s - (k_r | c_r | (c_g - b_g)))",
}

COORDS = ("z_v", "beta_v", "z_b1", "beta_b1", "z_b2", "beta_b2")
MECH_STATES = ("ep1", "ep2", "ep3", "ep4", "zD1", "zD2") + tuple(f"{c}_dot" for c in COORDS)
#: outputs of :func:`side_view`, in row order
SIDE_VIEW_OUTPUTS = (("acc_L", "acc_M", "acc_T", "zD1", "zD2", "zDdot1", "zDdot2", "zDddot1", "zDddot2")
                     + tuple(f"ep{j}" for j in range(1, 5)) + tuple(f"epdot{j}" for j in range(1, 5))
                     + ("vel_L", "vel_T") + tuple(f"{c}_dot" for c in COORDS) + ("Fk1", "Fk2"))
_ROW = {name: r for r, name in enumerate(SIDE_VIEW_OUTPUTS)}


def delays(l_v, l_b, V):
    """Wheelset time delays tau_j = d_j / V, d = (0, 2 l_b, 2 l_v, 2 (l_b + l_v)) (Eq. 3.4–3.9)."""
    return np.array([0.0, 2 * l_b, 2 * l_v, 2 * (l_b + l_v)]) / V


@njit(cache=True, nogil=True)
def _geometry(l_v, l_b):
    """T_p (4x6) and T_s (2x6): deflections from coordinates, per design."""
    P = l_v.shape[0]
    Tp = np.zeros((P, 4, 6))
    Ts = np.zeros((P, 2, 6))
    for p in range(P):
        for j, (col, s) in enumerate(((2, 1), (2, -1), (4, 1), (4, -1))):
            Tp[p, j, col] = 1.0
            Tp[p, j, col + 1] = s * l_b[p]
        for i, (col, s) in enumerate(((2, 1), (4, -1))):
            Ts[p, i, 0] = -1.0
            Ts[p, i, 1] = -s * l_v[p]
            Ts[p, i, col] = 1.0
    return Tp, Ts


#: the values the mass matrix and the primary terms of side_view depend on (with b0)
_MASS_KEYS = ("m_v", "I_vy", "m_b", "I_by", "l_v", "l_b", "k_p", "c_p")


#: the rows of SIDE_VIEW_OUTPUTS that :func:`_assemble` writes, in its order
_ASSEMBLY_ROWS = np.array([_ROW[n] for n in ("acc_L", "acc_M", "acc_T", "zD1", "zD2", "zDdot1", "zDdot2", "zDddot1",
                                             "zDddot2", "ep1", "ep2", "ep3", "ep4", "epdot1", "epdot2", "epdot3",
                                             "epdot4", "vel_L", "vel_T") + tuple(f"{c}_dot" for c in COORDS)
                          + ("Fk1", "Fk2")], dtype=np.int64)


@njit(cache=True, nogil=True)
def _assemble(Tp, Ts, Kp, Ks, Cq, Bp, nMTs, l_v, k0, c0, rows, n_out):
    """``A, B, C, D`` of :func:`side_view` from its blocks, design by design (a block of one row: shared).

    ``A = [[0, 0, T_p], [0, 0, T_s], [K_p, K_s, C_q]]`` on ``[e_p; z_D; q']``, ``B = [[-I_4, 0], [0, 0],
    [B_p, -M^-1 T_s^T]]``; the outputs by row (``rows``, :data:`_ASSEMBLY_ROWS`): body accelerations
    ``q''_0 + s l_v q''_1`` (Eq. 3.93), deflections and their rates, ``z_D''_i = T_s,i q''``, ``e_p``,
    ``e_p'``, the body velocities ``q'_0 + s l_v q'_1`` and ``q'``, and ``F_k,i = k0 z_D,i + c0 z_D,i'``.
    Compiled: the same IEEE operations, in the same order, as the NumPy assignments it replaced
    (``-I_4`` with its ``-0.0``, the sums of ``z_D''`` from zero, as ``einsum`` adds them).
    """
    P = Tp.shape[0]
    A = np.zeros((P, 12, 12))
    B = np.zeros((P, 12, 6))
    C = np.zeros((P, n_out, 12))
    D = np.zeros((P, n_out, 6))
    for p in range(P):
        rk, rb, rs = min(p, Kp.shape[0] - 1), min(p, Bp.shape[0] - 1), min(p, nMTs.shape[0] - 1)
        rc = min(p, Cq.shape[0] - 1)
        for c in range(6):
            for j in range(4):
                A[p, j, 6 + c] = Tp[p, j, c]
            for i in range(2):
                A[p, 4 + i, 6 + c] = Ts[p, i, c]
        for r in range(6):
            for c in range(4):
                A[p, 6 + r, c] = Kp[rk, r, c]
                B[p, 6 + r, c] = Bp[rb, r, c]
            for c in range(2):
                A[p, 6 + r, 4 + c] = Ks[p, r, c]
                B[p, 6 + r, 4 + c] = nMTs[rs, r, c]
            for c in range(6):
                A[p, 6 + r, 6 + c] = Cq[rc, r, c]
        for j in range(4):
            for c in range(4):
                B[p, j, c] = -1.0 if j == c else -0.0
        for k, s in enumerate((1.0, 0.0, -1.0)):                   # acc_L, acc_M, acc_T
            sl = s * l_v[p]
            for n in range(12):
                C[p, rows[k], n] = A[p, 6, n] + sl * A[p, 7, n]
            for m in range(6):
                D[p, rows[k], m] = B[p, 6, m] + sl * B[p, 7, m]
        for i in range(2):
            C[p, rows[3 + i], 4 + i] = 1.0
            for n in range(12):
                C[p, rows[5 + i], n] = A[p, 4 + i, n]
                acc = 0.0
                for k in range(6):
                    acc += Ts[p, i, k] * A[p, 6 + k, n]
                C[p, rows[7 + i], n] = acc
                C[p, rows[25 + i], n] = k0[p] * (1.0 if n == 4 + i else 0.0) + c0[p] * A[p, 4 + i, n]
            for m in range(6):
                acc = 0.0
                for k in range(6):
                    acc += Ts[p, i, k] * B[p, 6 + k, m]
                D[p, rows[7 + i], m] = acc
        for j in range(4):
            C[p, rows[9 + j], j] = 1.0
            for n in range(12):
                C[p, rows[13 + j], n] = A[p, j, n]
            for m in range(6):
                D[p, rows[13 + j], m] = B[p, j, m]
        for k, s in enumerate((1.0, -1.0)):                        # vel_L, vel_T
            C[p, rows[17 + k], 6] = 1.0
            C[p, rows[17 + k], 7] = s * l_v[p]
        for k in range(6):
            C[p, rows[19 + k], 6 + k] = 1.0
    return A, B, C, D


def _mass_terms(p: dict, b0, one=slice(None)):
    """The terms of :func:`side_view` that depend only on the vehicle values of :data:`_MASS_KEYS` and ``b0``:
    ``T_p, T_s`` (one row per design), and, from the rows ``one``, ``-M^-1``, ``-M^-1 T_s^T``, ``-M^-1 T_p^T k_p``
    (on e_p), ``M^-1 T_p^T c_p`` (in B), ``T_s^T T_s`` and ``c_p T_p^T T_p``, with
    ``M = diag(m_v, I_vy, m_b, I_by, m_b, I_by) + b0 T_s^T T_s`` (Eq. 3.39-3.53)."""
    l_v, l_b = np.ascontiguousarray(p["l_v"], float), np.ascontiguousarray(p["l_b"], float)
    Tp, Ts = _geometry(l_v, l_b)
    Tp1, Ts1 = Tp[one], Ts[one]
    M = np.zeros((Tp1.shape[0], 6, 6))
    for i, key in enumerate(("m_v", "I_vy", "m_b", "I_by", "m_b", "I_by")):
        M[:, i, i] = np.asarray(p[key])[one]
    TsT, TpT = np.swapaxes(Ts1, 1, 2), np.swapaxes(Tp1, 1, 2)
    TsTs = TsT @ Ts1
    M = M + np.asarray(b0)[one, None, None] * TsTs
    Minv = np.linalg.inv(M)
    nMinv = -Minv
    kp, cp = (np.asarray(p[k], float)[one, None, None] for k in ("k_p", "c_p"))
    nMTp, nMTs = nMinv @ TpT, nMinv @ TsT    # -M^-1 T_p^T, -M^-1 T_s^T (the latter also in B)
    return Tp, Ts, nMinv, nMTs, nMTp * kp, Minv @ TpT * cp, TsTs, cp * (TpT @ Tp1)


_KEPT: dict = {}


def _kept_mass_terms(p: dict, b0):
    """:func:`_mass_terms` of a population whose designs share those values (from its first design), kept
    per values and population size (a study's are the same every generation); only side_view reads them."""
    first = [np.asarray(x, dtype=float).reshape(-1)[:1] for x in (b0, *(p[k] for k in _MASS_KEYS))]
    key = (np.asarray(p["l_v"]).shape[0], np.concatenate(first).tobytes())    # bytes: 0.0 and -0.0 differ
    terms = _KEPT.get(key)
    if terms is None:
        terms = _mass_terms(p, b0, slice(0, 1))
        if len(_KEPT) >= 16:
            _KEPT.clear()
        _KEPT[key] = terms
    return terms


def side_view(p: dict, k0, c0, b0) -> SSBatch:
    """Mechanical side-view block (Eq. 3.39–3.53 in track-relative coordinates).

    Parameters
    ----------
    p : vehicle values, each an array ``(P,)`` (see :data:`VEHICLE_KEYS`).
    k0, c0, b0 : static stiffness, direct damping and direct inertance of the
        whole passive secondary network at each bogie, arrays ``(P,)``.

    Inputs ``vw1..vw4`` (track velocity at each wheelset), ``F1, F2`` (other
    secondary forces, same sign as k z_D).  Outputs: body accelerations
    ``acc_L, acc_M, acc_T`` (Eq. 3.93), deflections ``zD1, zD2`` and rates
    ``zDdot1, zDdot2``, secondary accelerations ``zDddot1, 2``, primary
    deflections ``ep1..4`` and rates ``epdot1..4``, body absolute velocities at
    the suspensions ``vel_L, vel_T``, ``z_v_dot``, ``beta_v_dot`` and the
    bogie velocities, and ``Fk1, Fk2`` (= k0 z_D + c0 z_D').
    """
    P = np.asarray(p["m_v"]).shape[0]
    l_v = np.ascontiguousarray(p["l_v"], float)
    shared = P > 1 and all(is_shared(x) for x in (b0, *(p[k] for k in _MASS_KEYS)))
    Tp, Ts, nMinv, nMTs, Kp, Bp, TsTs, CpTT = (_kept_mass_terms if shared else _mass_terms)(p, b0)
    Ks = nMTs * k0[:, None, None]            # on z_D
    Cq = nMinv @ (CpTT + c0[:, None, None] * TsTs)
    A, B, C, D = _assemble(Tp, Ts, Kp, Ks, Cq, Bp, nMTs, l_v, k0, c0, _ASSEMBLY_ROWS,
                           len(SIDE_VIEW_OUTPUTS))
    return SSBatch(A, B, C, D, MECH_STATES, ("vw1", "vw2", "vw3", "vw4", "F1", "F2"), SIDE_VIEW_OUTPUTS)
