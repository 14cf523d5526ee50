"""Active secondary control strategies (thesis Ch. 5.3) as state-space blocks.

A strategy is a registry entry: its parameters (name, unit, default, bounds)
and a ``build(params, plant, track)`` function that returns a controller block
whose outputs are the commanded forces ``Fc1, Fc2`` and whose inputs are named
outputs of the plant (``vel_L``, ``zD1``, ``acc_L``, …).  The plant is the
vehicle with its passive secondary (inputs ``vw1..4`` and ``Fu1, Fu2``), so any
strategy combines with any layout.  ``passive`` has no controller.

Sign convention (Eq. 3.38, :mod:`railopt.vehicle`): a positive force pushes the
body up and the bogie down, and ``z_D,i = z_b,i - (z_v ± l_v beta_v)``, so a
relative damper is ``F = c z'_D`` and a skyhook damper ``F = -c z'_v``.  The
thesis writes its laws with the opposite sign of F in places; the sign here is
always the one for which the force opposes the absolute body motion.

Strategies
----------
``skyhook``          pure local skyhook, Fig. 5.4(b) (no filter): reference for
                     the steady deflection offset of Eq. 5.3 on a gradient.
``local_skyhook``    local HPF skyhook, Eq. 5.4–5.5, Fig. 5.6.
``local_skyhook_cf`` local HPF skyhook with complementary low-pass deflection
                     feedback, Eq. 5.4–5.5 + 5.16–5.17, Fig. 5.10.
``modal_skyhook``    modal HPF skyhook, Eq. 5.6–5.7, Fig. 5.7–5.8.
``local_skyhook_as`` local HPF skyhook with the nonlinear adaptive stiffness
                     kappa |z'_v,i| z_D,i, Eq. 5.18–5.25, Fig. 5.11
                     (time-domain route of :mod:`railopt.evaluator`).
``lqg``              LQG HPF output-feedback regulator, Eq. 5.8–5.15, Fig. 5.9.

Actuators (:mod:`railopt.actuators`): ``ideal`` (F_act = F_c) and
``electromechanical`` (Eq. 3.77–3.81 with the PI force loop).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg as sla

from . import population_size
from .linear import SSBatch, append, mix, static_gain
from .networks import ParamSpec
from .track import velocity_psd

__all__ = ["StrategySpec", "STRATEGIES", "ActuatorSpec", "ACTUATORS", "butterworth_hpf", "complementary_lpf",
           "second_order_block", "skyhook_block", "local_skyhook_block", "local_cf_block", "modal_skyhook_block",
           "lqg_design", "lqg_block", "adaptive_block"]

SQRT2 = np.sqrt(2.0)


@dataclass(frozen=True)
class StrategySpec:
    name: str
    params: tuple[ParamSpec, ...] = field(default_factory=tuple)
    build: Callable[..., SSBatch | None] | None = None
    linear: bool = True
    doc: str = ""
    #: controller inputs a static nonlinearity feeds (left open by :func:`railopt.system.build`; the
    #: time-domain route of :mod:`railopt.evaluator` closes them); empty for a linear strategy
    open_inputs: tuple[str, ...] = ()
    #: ``build`` reads the plant's matrices (an LQG design): :func:`railopt.system.build` connects the plant
    #: first and hands it over; otherwise ``build`` gets ``plant=None``
    needs_plant: bool = False

    def param(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


@dataclass(frozen=True)
class ActuatorSpec:
    name: str
    params: tuple[ParamSpec, ...] = field(default_factory=tuple)
    build: Callable[..., SSBatch | None] | None = None   # None: ideal, F_act = F_c
    doc: str = ""

    def param(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)


# -- filters ------------------------------------------------------------------------------

def second_order_block(a1, a0, nums, inputs, output: str, prefix: str) -> SSBatch:
    """MISO block ``y = sum_i (n2_i s^2 + n1_i s + n0_i) / (s^2 + a1 s + a0) u_i`` (observable canonical form).

    ``a1, a0`` arrays ``(P,)``; ``nums`` a list (one per input) of ``(n2, n1, n0)``
    arrays ``(P,)``.  With ``beta1 = n1 - a1 n2``, ``beta0 = n0 - a0 n2``:
    ``A = [[-a1, 1], [-a0, 0]]``, ``B = [beta1; beta0]``, ``C = [1, 0]``, ``D = n2``.
    """
    a1, a0 = np.asarray(a1, float), np.asarray(a0, float)
    P = a1.shape[0]
    A = np.zeros((P, 2, 2))
    A[:, 0, 0], A[:, 0, 1], A[:, 1, 0] = -a1, 1.0, -a0
    B = np.zeros((P, 2, len(nums)))
    D = np.zeros((P, 1, len(nums)))
    for j, (n2, n1, n0) in enumerate(nums):
        n2, n1, n0 = (_vector(x, P) for x in (n2, n1, n0))
        B[:, 0, j] = n1 - a1 * n2
        B[:, 1, j] = n0 - a0 * n2
        D[:, 0, j] = n2
    C = np.zeros((P, 1, 2))
    C[:, 0, 0] = 1.0
    return SSBatch(A, B, C, D, (f"{prefix}1", f"{prefix}2"), tuple(inputs), (output,))


def butterworth_hpf(f_c) -> tuple[np.ndarray, np.ndarray, tuple]:
    """2nd-order Butterworth high-pass ``G_HPF = s^2 / (s^2 + sqrt2 w s + w^2)``, w = 2 pi f_c (thesis 5.3.1).

    Returns ``(a1, a0, (n2, n1, n0))`` for :func:`second_order_block`.
    """
    w = 2 * np.pi * np.asarray(f_c, float)
    return SQRT2 * w, w ** 2, (np.ones(w.shape), np.zeros(w.shape), np.zeros(w.shape))


def complementary_lpf(f_c) -> tuple[np.ndarray, np.ndarray, tuple]:
    """``G_LPF = 1 - G_HPF = (sqrt2 w s + w^2) / (s^2 + sqrt2 w s + w^2)`` (Section 5.3.2, G_HPF + G_LPF = 1)."""
    w = 2 * np.pi * np.asarray(f_c, float)
    return SQRT2 * w, w ** 2, (np.zeros_like(w), SQRT2 * w, w ** 2)


def s_times_lpf(f_c) -> tuple[np.ndarray, np.ndarray, tuple]:
    """``s G_LPF(s) = (sqrt2 w s^2 + w^2 s) / (s^2 + sqrt2 w s + w^2)``: the LPF deflection path of Eq. 5.16 with its s."""
    w = 2 * np.pi * np.asarray(f_c, float)
    return SQRT2 * w, w ** 2, (SQRT2 * w, w ** 2, np.zeros_like(w))


def _vector(x, P) -> np.ndarray:
    """``x`` as a float array ``(P,)``: itself where it is one already, else broadcast (read-only)."""
    if isinstance(x, np.ndarray) and x.shape == (P,) and x.dtype == np.float64:
        return x
    return np.broadcast_to(np.asarray(x, float), (P,))


def _arr(values, key, P) -> np.ndarray:
    return _vector(values[key], P).copy()


def _wire(blocks, gains: dict, inputs, P) -> SSBatch:
    """Sum filter outputs into ``Fc1, Fc2``: ``gains = {"Fc1": {signal: gain (P,)}, ...}``."""
    names = [nm for b in blocks for nm in b.outputs]
    D = np.zeros((P, 2, len(names)))
    for i, fc in enumerate(("Fc1", "Fc2")):
        for sig, g in gains[fc].items():
            D[:, i, names.index(sig)] += g
    return mix(blocks, D, inputs, ("Fc1", "Fc2"))


# -- skyhook family -----------------------------------------------------------------------

def skyhook_block(values, plant=None, track=None) -> SSBatch:
    """Pure local skyhook, Fig. 5.4(b): ``F_c,i = -K_l z'_v,i`` (no filter).

    On a track of constant velocity it leaves the steady deflection offset of
    Eq. 5.3, ``z_D,i = K_l V_track / k_static``, the reason for the high-pass.
    """
    P = population_size(values)
    K = _arr(values, "K_l", P)
    D = np.zeros((P, 2, 2))
    D[:, 0, 0] = D[:, 1, 1] = -K
    return static_gain(D, ("vel_L", "vel_T"), ("Fc1", "Fc2"))


def local_skyhook_block(values, plant=None, track=None, extra_inputs: bool = False) -> SSBatch:
    """Local HPF skyhook, Eq. 5.4–5.5 (Fig. 5.6): ``F_c,i = -K_l G_HPF(s) z'_v,i`` at each suspension.

    ``z'_v,L = z'_v + l_v beta'_v`` and ``z'_v,T = z'_v - l_v beta'_v`` are the plant
    outputs ``vel_L, vel_T``.  With ``extra_inputs`` the block also takes
    ``Fnl1, Fnl2`` added to the commanded forces (the adaptive-stiffness term).
    """
    P = population_size(values)
    a1, a0, num = butterworth_hpf(_arr(values, "f_c", P))
    K = _arr(values, "K_l", P)
    h1 = second_order_block(a1, a0, [num], ["vel_L"], "hpL", "ctl_hpL")
    h2 = second_order_block(a1, a0, [num], ["vel_T"], "hpT", "ctl_hpT")
    gains = {"Fc1": {"hpL": -K}, "Fc2": {"hpT": -K}}
    blocks = [h1, h2]
    inputs = ["vel_L", "vel_T"]
    if extra_inputs:
        blocks.append(static_gain(np.tile(np.eye(2), (P, 1, 1)), ("Fnl1", "Fnl2"), ("nl1", "nl2")))
        gains["Fc1"]["nl1"] = np.ones(P)
        gains["Fc2"]["nl2"] = np.ones(P)
        inputs += ["Fnl1", "Fnl2"]
    return _wire(blocks, gains, inputs, P)


def local_cf_block(values, plant=None, track=None) -> SSBatch:
    """Local HPF skyhook with complementary filtering, Eq. 5.4–5.5 + 5.16–5.17 (Fig. 5.10).

        F_c,i = K_l [ -G_HPF(s) s z_v,i  +  G_LPF(s) s z_D,i ],   G_HPF + G_LPF = 1.

    Eq. 5.16 as printed, ``K_l G_LPF z_D``, multiplies a deflection (m) by a
    damping gain (N s/m); the dimensionally right form has the factor s: the
    low-pass path feeds back the deflection *rate*, so below f_c the actuator
    is a relative damper of rate K_l (``F -> K_l z'_D``) and above f_c a skyhook
    damper (``F -> -K_l z'_v``).  Written with the bogie velocity
    ``z'_b,i = z'_v,i + z'_D,i`` it is ``F = K_l (G_LPF z'_b,i - z'_v,i)``: on a
    track of constant velocity V every velocity tends to V, so F -> 0 and the
    passive static stiffness brings the deflection back to zero (no offset).
    The deflection path ``s G_LPF(s)`` is proper (a measured deflection, no
    differentiator) and shares the filter states with the velocity path.
    """
    P = population_size(values)
    f_c = _arr(values, "f_c", P)
    K = _arr(values, "K_l", P)
    a1, a0, hp = butterworth_hpf(f_c)
    _, _, slp = s_times_lpf(f_c)
    neg_hp = tuple(-K * x for x in hp)
    pos_lp = tuple(K * x for x in slp)
    b1 = second_order_block(a1, a0, [neg_hp, pos_lp], ["vel_L", "zD1"], "Fc1", "ctl_cf1_")
    b2 = second_order_block(a1, a0, [neg_hp, pos_lp], ["vel_T", "zD2"], "Fc2", "ctl_cf2_")
    return append(b1, b2)


def modal_skyhook_block(values, plant=None, track=None) -> SSBatch:
    """Modal HPF skyhook, Eq. 5.6–5.7 (Fig. 5.8).

        (F_c)_b   = -K_b   G_HPF^{f_cb}(s)   s z_v
        (F_c)_rho = -K_rho G_HPF^{f_crho}(s) s beta_v
        F_c1 = (F_c)_b + l_v (F_c)_rho,   F_c2 = (F_c)_b - l_v (F_c)_rho

    Pitch scaling: K_rho is in N s/m like K_b, so (F_c)_rho = K_rho beta'_v is a
    force per metre of lever and the pitch gain enters "per l_v": the pitch
    torque is ``l_v (F_c1 - F_c2) = -2 K_rho l_v^2 G beta'_v``, i.e. each half
    vehicle (I_vy/2) sees the torsional skyhook K_rho l_v^2 of Fig. 5.7 (its
    label "l_v^2 K_rho").  With K_b = K_rho = K_l and equal filters the law
    is exactly the local HPF skyhook of Eq. 5.4–5.5 (tested).
    """
    P = population_size(values)
    l_v = _arr(values, "l_v", P)
    Kb, Kr = _arr(values, "K_b", P), _arr(values, "K_rho", P)
    a1, a0, num = butterworth_hpf(_arr(values, "f_cb", P))
    hb = second_order_block(a1, a0, [num], ["z_v_dot"], "hp_b", "ctl_hpb")
    a1, a0, num = butterworth_hpf(_arr(values, "f_crho", P))
    hr = second_order_block(a1, a0, [num], ["beta_v_dot"], "hp_rho", "ctl_hpr")
    gains = {"Fc1": {"hp_b": -Kb, "hp_rho": -l_v * Kr}, "Fc2": {"hp_b": -Kb, "hp_rho": l_v * Kr}}
    return _wire([hb, hr], gains, ["z_v_dot", "beta_v_dot"], P)


def adaptive_block(values, plant=None, track=None) -> SSBatch:
    """Linear part of the adaptive-stiffness law: the local HPF skyhook with the inputs ``Fnl1, Fnl2``.

    ``F_c,i = -K_l G_HPF(s) z'_v,i + F_nl,i`` with ``F_nl,i = kappa |z'_v,i| z_D,i``
    (Eq. 5.18-5.25) fed in from outside: the closed loop of
    :func:`railopt.system.build` keeps ``Fnl1, Fnl2`` as inputs (open, i.e.
    kappa = 0, for modes and spectra of the linear part).
    """
    return local_skyhook_block(values, plant, track, extra_inputs=True)


# -- LQG HPF output-feedback regulator ------------------------------------------------------

LQG_MEASUREMENTS = ("acc_L", "acc_M", "acc_T")      # Eq. 5.15
LQG_ASSESSMENT = ("acc_L", "acc_T")                 # Eq. 5.10 (with the two deflection integrals)


def bryson_weights(acc_max: float, xid_max: float, sigma_Fc_max: float, rho: float):
    """Bryson's rule weights of Eq. 5.9 (Eq. 6.3–6.4): ``Q = diag(1/chi_max^2)``, ``R = rho I / sigma_Fc_max^2``.

    ``chi = [z''_vL, z''_vT, x_id1, x_id2]`` (Eq. 5.10).
    """
    Q = np.diag([acc_max ** -2, acc_max ** -2, xid_max ** -2, xid_max ** -2])
    R = rho * np.eye(2) / sigma_Fc_max ** 2
    return Q, R


def lqg_design(plant: SSBatch, k: int, rho: float, acc_max: float, xid_max: float, sigma_Fc_max: float,
               p_noise: float, meas_noise: float):
    """Regulator and estimator gains of design ``k`` (Eq. 5.8–5.15).

    Regulator (Eq. 5.9–5.12): plant states x extended with ``x_id = int z_D``,
    ``J = E[chi^T Q chi + F_c^T R F_c]`` with ``chi = C_chi x + D_chi F_c``, solved
    with ``control.lqr`` including the cross term ``N = C_chi^T Q D_chi``.
    Estimator (Eq. 5.13–5.15): the dual Riccati equation (``scipy.linalg.solve_continuous_are``,
    as ``control.lqe`` but with the cross-covariance term) with the four track velocities as
    process noise of intensity ``W = p I4`` and the three body accelerations
    measured with noise ``V = meas_noise I3`` (plus any direct feedthrough of
    the track into the measurements, with its cross-covariance).
    Returns ``(K, L)``: ``F_c = -K [x; x_id]`` and the estimator gain L.
    """
    import control

    A = plant.A[k]
    n = A.shape[0]
    iw = plant.input_index([f"vw{j}" for j in range(1, 5)])
    iu = plant.input_index(["Fu1", "Fu2"])
    Bw, Bu = plant.B[k][:, iw], plant.B[k][:, iu]
    rows = lambda names: plant.output_index(list(names))
    CzD = plant.C[k][rows(("zD1", "zD2"))]
    Aa = np.zeros((n + 2, n + 2))
    Aa[:n, :n] = A
    Aa[n:, :n] = CzD
    Ba = np.vstack([Bu, np.zeros((2, 2))])
    ia = rows(LQG_ASSESSMENT)
    Cchi = np.zeros((4, n + 2))
    Cchi[:2, :n] = plant.C[k][ia]
    Cchi[2:, n:] = np.eye(2)
    Dchi = np.zeros((4, 2))
    Dchi[:2] = plant.D[k][ia][:, iu]
    Q, R = bryson_weights(acc_max, xid_max, sigma_Fc_max, rho)
    sym = lambda M: 0.5 * (M + M.T)
    K, _, _ = control.lqr(Aa, Ba, sym(Cchi.T @ Q @ Cchi), sym(Dchi.T @ Q @ Dchi + R), Cchi.T @ Q @ Dchi)
    im = rows(LQG_MEASUREMENTS)
    Cm = plant.C[k][im]
    Dmw = plant.D[k][im][:, iw]
    W = p_noise * np.eye(4)
    V = sym(meas_noise * np.eye(3) + Dmw @ W @ Dmw.T)
    S = Bw @ W @ Dmw.T                                   # E[(Bw w)(Dmw w)^T]: process/measurement cross-covariance
    X = sla.solve_continuous_are(A.T, Cm.T, sym(Bw @ W @ Bw.T), V, s=S if np.any(S) else None)
    L = (X @ Cm.T + S) @ np.linalg.inv(V)
    return np.asarray(K), L


def lqg_block(values, plant: SSBatch, track) -> SSBatch:
    """LQG HPF output-feedback regulator, Fig. 5.9.

    Controller states: the estimate x̂ (Kalman estimator from the three body
    accelerations and the commanded forces), the high-pass filter of the fed
    back estimate and the integrals ``x_id`` of the *measured* deflections:

        F_c = -G_HPF(s) K_cz x̂ - K_cid x_id

    The thesis high-passes every estimated state and then applies K_cz; one
    scalar filter per channel applied after K_cz is the same transfer (the
    filter commutes with a constant gain) with 4 filter states instead of 2n.
    The integral feedback is not filtered (Fig. 5.9).  The gains are designed
    for ideal actuators (F_act = F_c, as in the thesis) even when the study
    adds the electromechanical one.  Inputs: ``acc_L, acc_M, acc_T, zD1, zD2``;
    outputs ``Fc1, Fc2``.  A design whose Riccati equations cannot be solved gets NaN
    matrices, which :func:`railopt.system.build` marks not realisable (an infeasible point).
    """
    P = plant.size
    rho = _arr(values, "rho", P)
    f_c = _arr(values, "f_c", P)
    acc_max, xid_max, sFc = (_arr(values, k, P) for k in ("acc_max", "xid_max", "sigma_Fc_max"))
    meas = _arr(values, "meas_noise", P)
    p_noise = float(velocity_psd(track))                         # W = p I4, p = (2 pi)^2 Omega V (thesis 6.6)
    n = plant.nstates
    iu = plant.input_index(["Fu1", "Fu2"])
    im = plant.output_index(list(LQG_MEASUREMENTS))
    nz = n + 4 + 2
    A = np.zeros((P, nz, nz))
    B = np.zeros((P, nz, 5))
    C = np.zeros((P, 2, nz))
    a1, a0, _ = butterworth_hpf(f_c)
    for k in range(P):
        try:
            K, L = lqg_design(plant, k, rho[k], acc_max[k], xid_max[k], sFc[k], p_noise, meas[k])
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            # no stabilising Riccati solution for this design (e.g. an ill-conditioned Hamiltonian pencil
            # that SciPy's ordqz cannot reorder): no regulator, so the design is marked not realisable
            A[k], B[k], C[k] = np.nan, np.nan, np.nan
            continue
        Kz, Kid = K[:, :n], K[:, n:]
        Ap, Bu = plant.A[k], plant.B[k][:, iu]
        Cm, Dmu = plant.C[k][im], plant.D[k][im][:, iu]
        # HPF of s = Kz x̂ per channel (observable canonical, D = 1): f' = Af f + Bf s, hp = Cf f + s
        Af = np.array([[-a1[k], 1.0], [-a0[k], 0.0]])
        Bf = np.array([[-a1[k]], [-a0[k]]])
        Cu = np.zeros((2, nz))                       # F_c = Cu z
        Cu[:, :n] = -Kz
        for i in range(2):
            Cu[i, n + 2 * i] = -1.0
        Cu[:, n + 4:] = -Kid
        Ak = np.zeros((nz, nz))
        Ak[:n, :n] = Ap - L @ Cm
        Ak[:n] += (Bu - L @ Dmu) @ Cu
        for i in range(2):
            s = slice(n + 2 * i, n + 2 * i + 2)
            Ak[s, s] = Af
            Ak[s, :n] = Bf @ Kz[i:i + 1]
        A[k] = Ak
        B[k, :n, :3] = L
        B[k, n + 4:, 3:] = np.eye(2)
        C[k] = Cu
    states = tuple(f"ctl_xhat{i}" for i in range(n)) + ("ctl_hp1a", "ctl_hp1b", "ctl_hp2a", "ctl_hp2b",
                                                          "ctl_xid1", "ctl_xid2")
    return SSBatch(A, B, C, np.zeros((P, 2, 5)), states, LQG_MEASUREMENTS + ("zD1", "zD2"), ("Fc1", "Fc2"))


# -- registries ---------------------------------------------------------------------------

def _gain(name, default, lo=1e3, hi=3e5, doc=""):
    return ParamSpec(name, "N s/m", default, (lo, hi), True, False, doc)


def _corner(name, default, lo=0.02, hi=2.0, doc=""):
    return ParamSpec(name, "Hz", default, (lo, hi), True, True, doc)


STRATEGIES: dict[str, StrategySpec] = {
    "passive": StrategySpec("passive", (), None, True, "no active control"),
    "skyhook": StrategySpec(
        "skyhook", (_gain("K_l", 3e4, doc="skyhook damping per suspension"),), skyhook_block, True,
        "pure local skyhook (Fig. 5.4b): steady deflection offset on a gradient (Eq. 5.3)"),
    "local_skyhook": StrategySpec(
        "local_skyhook", (_gain("K_l", 3e4, doc="skyhook damping per suspension"),
                          _corner("f_c", 0.23, doc="HPF corner")),
        local_skyhook_block, True, "local HPF skyhook (Eq. 5.4-5.5, Fig. 5.6)"),
    "local_skyhook_cf": StrategySpec(
        "local_skyhook_cf", (_gain("K_l", 4e4, doc="skyhook damping per suspension"),
                             ParamSpec("f_c", "Hz", 0.3, (0.02, 3.0), True, False, "HPF/LPF corner")),
        local_cf_block, True, "local HPF skyhook with complementary LPF deflection feedback (Eq. 5.16-5.17)"),
    "modal_skyhook": StrategySpec(
        "modal_skyhook", (_gain("K_b", 4e4, doc="bounce skyhook gain"), _gain("K_rho", 4e4, doc="pitch skyhook gain"),
                          _corner("f_cb", 0.225, doc="bounce HPF corner (thesis 6.3)"),
                          _corner("f_crho", 0.179, doc="pitch HPF corner (thesis 6.3)")),
        modal_skyhook_block, True, "modal HPF skyhook (Eq. 5.6-5.7, Fig. 5.8)"),
    "local_skyhook_as": StrategySpec(
        "local_skyhook_as", (_gain("K_l", 3e4, doc="skyhook damping per suspension"),
                             _corner("f_c", 0.23, doc="HPF corner (thesis 6.5)"),
                             ParamSpec("kappa", "N s/m^2", 1e6, (1e4, 1e8), True, False, "adaptive stiffness gain"),
                             ParamSpec("T_sim", "s", 120.0, (30.0, 3600.0), True, True,
                                       "record length of the stochastic simulation (after the warm-up)"),
                             ParamSpec("sim_seed", "-", 1.0, (0.0, 1e9), False, True,
                                       "seed of the simulated track (common random numbers for a population)")),
        adaptive_block, False,
        "local HPF skyhook + adaptive stiffness kappa |z'_v,i| z_D,i (Eq. 5.18-5.25, Fig. 5.11); time-domain indices",
        ("Fnl1", "Fnl2")),
    "lqg": StrategySpec(
        "lqg", (ParamSpec("rho", "-", 10.0, (0.25, 1e4), True, False, "control weight (cheap control for small rho)"),
                ParamSpec("f_c", "Hz", 0.05, (0.005, 1.0), True, True, "HPF corner on the estimated states"),
                ParamSpec("sigma_Fc_max", "N", 4e3, (1e2, 1e5), True, True, "Bryson maximum force (thesis 6.6)"),
                ParamSpec("acc_max", "m/s^2", 0.35, (1e-3, 10.0), True, True,
                          "Bryson maximum acceleration (about J1sup of passive S0)"),
                ParamSpec("xid_max", "m s", 0.01, (1e-5, 1.0), True, True,
                          "Bryson maximum deflection integral"),
                ParamSpec("meas_noise", "(m/s^2)^2 s", 1e-8, (1e-14, 1.0), True, True,
                          "accelerometer noise intensity ('tiny', thesis 6.6)")),
        lqg_block, True, "LQG HPF output-feedback regulator (Eq. 5.8-5.15, Fig. 5.9)", needs_plant=True),
}


def _actuators() -> dict[str, ActuatorSpec]:
    from .actuators import ELECTROMECHANICAL_PARAMS, electromechanical_block
    return {
        "ideal": ActuatorSpec("ideal", (), None, "F_act = F_c"),
        "electromechanical": ActuatorSpec(
            "electromechanical", ELECTROMECHANICAL_PARAMS, electromechanical_block,
            "motor + coupling + lead screw (Eq. 3.77-3.80) with PI force loop (Eq. 3.81)"),
    }


ACTUATORS: dict[str, ActuatorSpec] = _actuators()
