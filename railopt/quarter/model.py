"""Quarter-vehicle bounce model of thesis Ch. 4 (Fig. 4.1).

A sprung mass ``m_qv = m_v / 2`` rests on one secondary suspension, the
airspring ``Y_a(s)`` of the side-view model (per bogie, both sides lumped;
network string from :data:`railopt.vehicle.AIRSPRINGS`) in parallel with an
ideal inerter ``b`` (and with the study's passive layout, if it has one), on a
bogie mass ``m_b``; the primary is ``k_qp = 2 k_p`` in parallel with
``c_qp = 2 c_p`` (the two wheelsets of one bogie) on one wheel that follows the
track (thesis Section 4.1).

Coordinates are relative to the track, as in :mod:`railopt.vehicle`:

    e_p = z_b - z_w        (primary deflection)
    z_D = z_b - z_qv       (secondary deflection, Eq. 3.102)

with the absolute velocities ``z_qv', z_b'``.  The secondary network is split
by :func:`railopt.networks.decompose` into ``k0/s + c0 + b0 s + Y_r(s)``; the
direct inerter ``b0`` (the ideal inerter ``b`` of Ch. 4) enters the mass matrix
exactly,

    M = diag(m_qv, m_b) + b0 T_s^T T_s,   T_s = [-1, 1]                 (Eq. 3.45 form)
    M q'' = -T_s^T (k0 z_D + c0 z_D' + F_r + F_x) - T_p^T (k_qp e_p + c_qp e_p') + e_1 F_b

where ``F_r`` is the force of the realised residual ``Y_r`` (its own block),
``F_x`` an optional extra secondary force (positive pushes the body up and the
bogie down, Eq. 3.38) and ``F_b`` an external force on the sprung mass (the
deterministic force input of Section 4.3).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .. import population_size
from ..linear import SSBatch, connect, rename, static_gain
from ..networks import Element, Parallel, Series, decompose, parse_network
from ..vehicle import AIRSPRINGS

__all__ = ["QVParam", "QV_PARAMS", "MAP_AXES", "QuarterError", "resolve", "secondary_tree", "quarter_block",
           "build_quarter", "QUARTER_STATES", "TRACK_INPUTS"]

#: the ideal inerter's element name in the secondary network
INERTER = "b"
TRACK_INPUTS = ("vw1", "vw2", "vw3", "vw4")
QUARTER_STATES = ("ep", "zD", "z_qv_dot", "z_b_dot")


class QuarterError(ValueError):
    """A quarter-vehicle setting that cannot be used: ``key: message``."""

    def __init__(self, key: str, message: str):
        self.key, self.message = key, message
        super().__init__(f"{key}: {message}")


@dataclass(frozen=True)
class QVParam:
    """A quarter-vehicle parameter: unit, default map range and optimisation bounds."""

    name: str
    unit: str
    range: tuple[float, float]       # default map axis range
    doc: str
    positive: bool = True            # must be > 0 (else >= 0)


#: parameters of the quarter vehicle that maps, ``--set`` and ``optimise --free`` accept
QV_PARAMS: dict[str, QVParam] = {p.name: p for p in (
    QVParam("m_qv", "kg", (1.0e4, 3.0e4), "sprung (body) mass, default m_v/2"),
    QVParam("b", "kg", (0.0, 2.0e3), "ideal inerter in parallel with the airspring", positive=False),
    QVParam("beta_m", "-", (0.05, 0.5), "mass ratio m_b/m_qv (m_qv + m_b held constant unless m_qv is set)"),
    QVParam("k_s", "N/m", (2.0e5, 3.0e6), "airspring bag stiffness"),
    QVParam("c_r", "N s/m", (1.0e4, 4.0e5), "airspring orifice damping", positive=False),
    QVParam("k_a", "N/m", (0.0, 1.2e6), "airspring change-of-area stiffness", positive=False),
    QVParam("k_r", "N/m", (1.0e5, 2.0e6), "airspring reservoir stiffness"),
    QVParam("m_b", "kg", (1.0e3, 6.0e3), "bogie mass"),
    QVParam("k_p", "N/m", (1.0e6, 1.5e7), "primary stiffness per wheelset (k_qp = 2 k_p)"),
    QVParam("c_p", "N s/m", (5.0e3, 1.0e5), "primary damping per wheelset (c_qp = 2 c_p)", positive=False),
)}

#: the map axes of Fig. 4.2 a-e (others of QV_PARAMS are accepted too)
MAP_AXES = ("m_qv", "b", "beta_m", "k_s", "c_r", "k_a")


def resolve(base: Mapping[str, float], overrides: Mapping[str, float | np.ndarray] | None = None,
            P: int | None = None) -> dict[str, np.ndarray]:
    """Flat value dict ``(P,)`` of a quarter vehicle from study values and overrides.

    ``base`` holds the vehicle (and layout) values of a study; the quarter
    vehicle adds ``m_qv = m_v / 2`` (thesis Section 4.1) and ``b = 0``.
    ``beta_m = m_b / m_qv`` is applied with ``m_qv + m_b`` held at its value
    before the change (Section 4.2), unless ``m_qv`` itself is overridden, in
    which case ``m_b = beta_m m_qv``.  Unknown names raise :class:`QuarterError`.
    """
    overrides = dict(overrides or {})
    for key, val in overrides.items():
        if key not in QV_PARAMS:
            raise QuarterError(key, f"unknown quarter-vehicle parameter; allowed: {', '.join(QV_PARAMS)}")
        arr = np.asarray(val, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise QuarterError(key, "must be a finite number")
        spec = QV_PARAMS[key]
        if spec.positive and np.any(arr <= 0):
            raise QuarterError(key, f"must be > 0, got {float(np.min(arr)):g}")
        if np.any(arr < 0):
            raise QuarterError(key, f"must be >= 0, got {float(np.min(arr)):g}")
    if "beta_m" in overrides and "m_b" in overrides:
        raise QuarterError("beta_m", "set either beta_m or m_b, not both")
    sizes = [np.size(v) for v in overrides.values()] + [1]
    P = P or max(sizes)
    out = {k: np.full(P, float(v)) for k, v in base.items()}
    out.setdefault(INERTER, np.zeros(P))
    out["m_qv"] = np.full(P, float(base["m_v"]) / 2)
    for key, val in overrides.items():
        if key != "beta_m":
            out[key] = np.broadcast_to(np.asarray(val, dtype=float), (P,)).copy()
    if "beta_m" in overrides:
        beta = np.broadcast_to(np.asarray(overrides["beta_m"], dtype=float), (P,)).copy()
        if "m_qv" in overrides:
            out["m_b"] = beta * out["m_qv"]
        else:
            total = out["m_qv"] + out["m_b"]
            out["m_qv"] = total / (1 + beta)
            out["m_b"] = total - out["m_qv"]
    out["beta_m"] = out["m_b"] / out["m_qv"]
    return out


def secondary_tree(airspring: str = "nishimura", layout_network: str | None = None, inerter: str | None = None):
    """Network of the quarter vehicle's secondary: airspring ∥ [layout] ∥ ideal inerter ``b``.

    ``inerter`` replaces the ideal inerter branch by another network (e.g.
    ``"k_big - b"`` for the stiff-spring approximation used in the tests).
    """
    parts = [parse_network(AIRSPRINGS[airspring])]
    if layout_network:
        parts.append(parse_network(layout_network))
    parts.append(parse_network(inerter) if inerter else Element(INERTER))
    return Parallel(tuple(parts))


def quarter_block(m_qv, m_b, k_qp, c_qp, k0, c0, b0) -> SSBatch:
    """Mechanical quarter vehicle (Fig. 4.1) in track-relative coordinates, batched.

    States ``ep, zD, z_qv_dot, z_b_dot``.  Inputs ``vw`` (track velocity),
    ``F`` (secondary force from the residual network plus any extra, sign of
    ``k z_D``), ``Fb`` (external force on the sprung mass, upwards).
    Outputs ``acc`` (sprung-mass acceleration), ``zD, zDdot, zDddot, ep, epdot,
    z_qv_dot, z_b_dot, Fk`` (``k0 z_D + c0 z_D'``), ``Fp`` (primary force on
    the bogie, upwards, ``-(k_qp e_p + c_qp e_p')``) and ``vw`` (feed-through,
    for the power delivered by the track).
    """
    m_qv, m_b, k_qp, c_qp, k0, c0, b0 = (np.asarray(a, dtype=float) for a in (m_qv, m_b, k_qp, c_qp, k0, c0, b0))
    P = m_qv.shape[0]
    Ts = np.array([-1.0, 1.0])
    Tp = np.array([0.0, 1.0])
    M = np.zeros((P, 2, 2))
    M[:, 0, 0], M[:, 1, 1] = m_qv, m_b
    M += b0[:, None, None] * np.outer(Ts, Ts)
    Minv = np.linalg.inv(M)
    # generalised forces Q = K_x x + K_u u with x = (ep, zD, qdot), u = (vw, F, Fb)
    Qx = np.zeros((P, 2, 4))
    Qx[:, :, 0] = -k_qp[:, None] * Tp
    Qx[:, :, 1] = -k0[:, None] * Ts
    Qx[:, :, 2:] = -(c_qp[:, None, None] * np.outer(Tp, Tp) + c0[:, None, None] * np.outer(Ts, Ts))
    Qu = np.zeros((P, 2, 3))
    Qu[:, :, 0] = c_qp[:, None] * Tp
    Qu[:, :, 1] = -Ts
    Qu[:, 0, 2] = 1.0
    A = np.zeros((P, 4, 4))
    B = np.zeros((P, 4, 3))
    A[:, 0, 2:] = Tp
    A[:, 1, 2:] = Ts
    B[:, 0, 0] = -1.0
    A[:, 2:, :] = Minv @ Qx
    B[:, 2:, :] = Minv @ Qu
    rows: list[tuple[str, np.ndarray, np.ndarray]] = []

    def unit(i):
        c = np.zeros((P, 4))
        c[:, i] = 1.0
        return c

    zero = np.zeros((P, 3))
    qdd_A, qdd_B = A[:, 2:], B[:, 2:]
    rows.append(("acc", qdd_A[:, 0], qdd_B[:, 0]))
    rows.append(("zD", unit(1), zero))
    rows.append(("zDdot", A[:, 1], B[:, 1]))
    rows.append(("zDddot", qdd_A[:, 1] - qdd_A[:, 0], qdd_B[:, 1] - qdd_B[:, 0]))
    rows.append(("ep", unit(0), zero))
    rows.append(("epdot", A[:, 0], B[:, 0]))
    rows.append(("z_qv_dot", unit(2), zero))
    rows.append(("z_b_dot", unit(3), zero))
    rows.append(("Fk", k0[:, None] * unit(1) + c0[:, None] * A[:, 1], c0[:, None] * B[:, 1]))
    rows.append(("Fp", -(k_qp[:, None] * unit(0) + c_qp[:, None] * A[:, 0]), -c_qp[:, None] * B[:, 0]))
    vw = np.zeros((P, 3))
    vw[:, 0] = 1.0
    rows.append(("vw", np.zeros((P, 4)), vw))
    C = np.stack([r[1] for r in rows], axis=1)
    D = np.stack([r[2] for r in rows], axis=1)
    return SSBatch(A, B, C, D, QUARTER_STATES, ("vw", "F", "Fb"), tuple(r[0] for r in rows))


#: outputs of :func:`build_quarter`
OUTPUTS = ("acc", "zD", "zDdot", "zDddot", "ep", "epdot", "z_qv_dot", "z_b_dot", "Fk", "Fp", "vw", "Fs")


def build_quarter(values: Mapping[str, np.ndarray], tree=None) -> tuple[SSBatch, np.ndarray]:
    """Quarter vehicle with its passive secondary for a population of values.

    ``tree`` is the secondary network (default :func:`secondary_tree`).  Returns
    ``(sys, ok)``: ``sys`` has inputs ``vw1..vw4`` (only ``vw1`` acts, so that
    the track code of the side-view model applies with zero delays) and ``Fb``
    (force on the sprung mass), and the outputs :data:`OUTPUTS`, ``Fs`` being
    the secondary force less its direct inerter term (``k0 z_D + c0 z_D' + F_r``,
    for the dissipated power of Eq. 4.3); ``ok`` marks realisable designs.
    """
    tree = tree if tree is not None else secondary_tree()
    P = population_size(values)
    dec = decompose(tree, values, P, prefix="qsec")
    mech = quarter_block(values["m_qv"], values["m_b"], 2 * np.asarray(values["k_p"]), 2 * np.asarray(values["c_p"]),
                         dec.k0, dec.c0, dec.b0)
    net = rename(dec.residual, inputs={"v": "v_net"}, outputs={"F": "F_net"})
    fs = static_gain(np.ones((P, 1, 2)), ("sFk", "sFn"), ("Fs",))
    conn = {"v_net": {"zDdot": 1.0}, "F": {"F_net": 1.0}, "sFk": {"Fk": 1.0}, "sFn": {"F_net": 1.0}}
    sys = connect([mech, net, fs], conn, {"vw1": {"vw": 1.0}, "Fb": {"Fb": 1.0}}, list(OUTPUTS))
    # pad the unused wheelset inputs vw2..vw4 so the side-view track code applies unchanged
    B = np.concatenate([sys.B[:, :, :1], np.zeros((P, sys.nstates, 3)), sys.B[:, :, 1:]], axis=2)
    D = np.concatenate([sys.D[:, :, :1], np.zeros((P, sys.D.shape[1], 3)), sys.D[:, :, 1:]], axis=2)
    sys = SSBatch(sys.A, B, sys.C, D, sys.states, TRACK_INPUTS + ("Fb",), sys.outputs)
    return sys, dec.ok


def stiff_inerter(k_name: str = "k_big") -> str:
    """Network string of an inerter ``b`` in series with a spring ``k_name`` (stiff-spring approximation)."""
    return str(Series((Element(k_name), Element(INERTER))))
