"""Frequency weightings of ride comfort as state-space blocks, and the comfort indices.

Each weighting of ISO 2631-1:1997 Annex A / ISO 8041 (and EN 12299:2009
Annex A, which uses the same form for W_b, W_c, W_d) is the product of

* a band limit: 2nd-order Butterworth high-pass at f1 and low-pass at f2,
  ``H_h = s^2 / (s^2 + sqrt(2) w1 s + w1^2)``, ``H_l = w2^2 / (s^2 + sqrt(2) w2 s + w2^2)``;
* an acceleration-velocity transition
  ``H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)``;
* an upward step (W_b, W_k only)
  ``H_s = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2``;

times a gain K, with w = 2 pi f.  The parameters (Hz) are those of ISO 8041:2005
Table 3 "Parameters and transfer functions of the frequency weightings"
(identical to ISO 2631-1:1997 Table A.2 for W_d, W_k and to ISO 2631-4:2001
Table A.1 / EN 12299:2009 Table A.1 for W_b, where the latter two round
Q1 = 1/sqrt(2) to 0.71):

    ===  ====  ===  ====  ====  ====  ====  ====  ====  ====  =====
         f1    f2   f3    f4    Q4    f5    Q5    f6    Q6    K
    ===  ====  ===  ====  ====  ====  ====  ====  ====  ====  =====
    Wb   0.4   100  16    16    0.55  2.5   0.9   4     0.95  1.024
    Wd   0.4   100  2     2     0.63  -     -     -     -     1
    Wk   0.4   100  12.5  12.5  0.63  2.37  0.91  3.35  0.91  1
    ===  ====  ===  ====  ====  ====  ====  ====  ====  ====  =====

Every weighting is strictly proper (relative degree 3), so a weighted
acceleration driven by white noise through a proper vehicle model has a finite
variance and the Lyapunov solution of the augmented loop is exact.

Indices of a weighted acceleration with one-sided PSD S_w(f):

* the weighted RMS a_w = (int S_w df)^(1/2) (ISO 2631-1 Eq. 1);
* EN 12299:2009 (Eq. 2, simplified method) mean comfort N_MV = 6 sqrt(
  (a_XP95^Wd)^2 + (a_YP95^Wd)^2 + (a_ZP95^Wb)^2 ); the vertical term here is
  N_MV,z = 6 a_ZP95, a_ZP95 the 95th percentile of the 5-s RMS values of the
  W_b-weighted floor acceleration (:func:`p95_rms`);
* Sperling's ride index W_z from the spectrum (:func:`sperling`).

References
----------
ISO 2631-1:1997, Mechanical vibration and shock — Evaluation of human exposure
to whole-body vibration, Annex A (weighting definitions, Table 3 values).
ISO 2631-4:2001, Annex A (W_b).  ISO 8041:2005, Table 3.
EN 12299:2009, Railway applications — Ride comfort for passengers, 6.2 and Annex A.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear import SSBatch

__all__ = ["Weighting", "WEIGHTINGS", "sections", "freqresp", "block", "h2_norm_sq", "p95_rms",
           "rms_dof", "sperling", "sperling_weight", "COMFORT_WINDOW_S"]

#: EN 12299 5-s evaluation window of the RMS values (6.2.2)
COMFORT_WINDOW_S = 5.0


@dataclass(frozen=True)
class Weighting:
    """Parameters of one weighting (frequencies in Hz; ``f5 = None``: no upward step; ``f3 = None``: no zero)."""

    name: str
    f1: float
    f2: float
    f3: float | None
    f4: float
    Q4: float
    f5: float | None = None
    Q5: float = 1.0
    f6: float | None = None
    Q6: float = 1.0
    K: float = 1.0


#: ISO 8041:2005 Table 3 (see the module docstring)
WEIGHTINGS: dict[str, Weighting] = {
    "Wb": Weighting("Wb", 0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024),
    "Wd": Weighting("Wd", 0.4, 100.0, 2.0, 2.0, 0.63),
    "Wk": Weighting("Wk", 0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
}


def sections(w: Weighting) -> list[tuple[np.ndarray, np.ndarray]]:
    """Second-order sections ``(num, den)`` in s (highest power first, ``den`` monic) whose product is W.

    Notes
    -----
    High-pass ``s^2/(s^2 + sqrt2 w1 s + w1^2)``, low-pass ``w2^2/(s^2 + sqrt2 w2 s + w2^2)``,
    transition ``(w4^2/w3) (s + w3) / (s^2 + (w4/Q4) s + w4^2)`` and step
    ``(s^2 + (w5/Q5) s + w5^2) / (s^2 + (w6/Q6) s + w6^2)`` (the factor (w5/w6)^2 of
    ISO 8041 cancels the ratio of the monic forms); the gain K multiplies the transition.
    """
    tp = 2 * np.pi
    w1, w2, w4 = tp * w.f1, tp * w.f2, tp * w.f4
    r2 = np.sqrt(2.0)
    out = [(np.array([1.0, 0.0, 0.0]), np.array([1.0, r2 * w1, w1 ** 2])),
           (np.array([0.0, 0.0, w2 ** 2]), np.array([1.0, r2 * w2, w2 ** 2]))]
    if w.f3 is None:
        num = np.array([0.0, 0.0, w.K * w4 ** 2])
    else:
        w3 = tp * w.f3
        num = w.K * (w4 ** 2 / w3) * np.array([0.0, 1.0, w3])
    out.append((num, np.array([1.0, w4 / w.Q4, w4 ** 2])))
    if w.f5 is not None:
        w5, w6 = tp * w.f5, tp * w.f6
        out.append((np.array([1.0, w5 / w.Q5, w5 ** 2]), np.array([1.0, w6 / w.Q6, w6 ** 2])))
    return out


def freqresp(w: Weighting | str, f: np.ndarray) -> np.ndarray:
    """W(j 2 pi f) evaluated factor by factor from the ISO 8041 forms (independent of :func:`block`)."""
    w = WEIGHTINGS[w] if isinstance(w, str) else w
    s = 2j * np.pi * np.asarray(f, dtype=float)
    tp = 2 * np.pi
    w1, w2, w4 = tp * w.f1, tp * w.f2, tp * w.f4
    H = 1.0 / (1 + np.sqrt(2) * w1 / s + (w1 / s) ** 2)
    H = H / (1 + np.sqrt(2) * s / w2 + (s / w2) ** 2)
    num = 1.0 if w.f3 is None else 1 + s / (tp * w.f3)
    H = H * num / (1 + s / (w.Q4 * w4) + (s / w4) ** 2)
    if w.f5 is not None:
        w5, w6 = tp * w.f5, tp * w.f6
        H = H * (1 + s / (w.Q5 * w5) + (s / w5) ** 2) / (1 + s / (w.Q6 * w6) + (s / w6) ** 2) * (w5 / w6) ** 2
    return w.K * H


def _section_ss(num: np.ndarray, den: np.ndarray):
    """Controllable canonical realisation of ``(n2 s^2 + n1 s + n0) / (s^2 + a1 s + a0)``."""
    n2, n1, n0 = num
    _, a1, a0 = den
    A = np.array([[0.0, 1.0], [-a0, -a1]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[n0 - n2 * a0, n1 - n2 * a1]])
    D = np.array([[n2]])
    return A, B, C, D


def realise(w: Weighting | str):
    """Cascade of the second-order sections as one SISO ``(A, B, C, D)`` (D = 0: W is strictly proper)."""
    w = WEIGHTINGS[w] if isinstance(w, str) else w
    A = np.zeros((0, 0)); B = np.zeros((0, 1)); C = np.zeros((1, 0)); D = np.ones((1, 1))
    for num, den in sections(w):
        a, b, c, d = _section_ss(num, den)
        n = A.shape[0]
        A = np.block([[A, np.zeros((n, 2))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D


def block(w: Weighting | str, P: int, inp: str, out: str, prefix: str) -> SSBatch:
    """The weighting as a batch of ``P`` identical SISO blocks from signal ``inp`` to ``out``."""
    A, B, C, D = realise(w)
    n = A.shape[0]
    rep = lambda M: np.broadcast_to(M, (P,) + M.shape).copy()
    return SSBatch(rep(A), rep(B), rep(C), rep(D), tuple(f"{prefix}{i}" for i in range(n)), (inp,), (out,))


def h2_norm_sq(w: Weighting | str) -> float:
    """``int_0^inf |W(j 2 pi f)|^2 df`` by the Lyapunov equation of the realisation.

    Notes
    -----
    For ``x' = A x + b u`` with white ``u`` of two-sided intensity 1,
    ``A X + X A^T + b b^T = 0`` and ``c X c^T = int_{-inf}^{inf} |W|^2 df``; the
    one-sided integral is half of it.
    """
    import scipy.linalg as sla
    A, B, C, _ = realise(w)
    X = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return 0.5 * float((C @ X @ C.T)[0, 0])


def rms_dof(f: np.ndarray, S: np.ndarray, T: float = COMFORT_WINDOW_S, ntau: int = 801) -> np.ndarray:
    """Equivalent degrees of freedom of the mean square over a window ``T`` of a Gaussian process.

    Parameters
    ----------
    f : frequencies (Hz), increasing, shape ``(nf,)``.
    S : one-sided PSD at ``f``, shape ``(..., nf)``.
    T : window (s).

    Returns
    -------
    nu : ``2 sigma^4 / Var(m_T)`` per spectrum, shape ``S.shape[:-1]``.

    Notes
    -----
    For a stationary zero-mean Gaussian x(t) with autocovariance
    ``R(tau) = int_0^inf S(f) cos(2 pi f tau) df`` the mean square over a window,
    ``m_T = (1/T) int_0^T x^2 dt``, has mean ``sigma^2 = R(0)`` and (Isserlis)
    ``Var(m_T) = (4/T) int_0^T (1 - tau/T) R(tau)^2 dtau``.  ``m_T`` is taken as
    a scaled chi-square (a Gamma variable) with the same two moments,
    ``m_T ~ sigma^2 chi^2_nu / nu`` with ``nu = 2 sigma^4 / Var(m_T)``
    (Satterthwaite's approximation; for large T, nu -> 2 B_e T with the
    statistical bandwidth B_e = (int S df)^2 / int S^2 df, Bendat & Piersol).
    """
    f = np.asarray(f, float)
    S = np.asarray(S, float)
    wts = np.zeros_like(f)
    df = np.diff(f)
    wts[:-1] += df / 2
    wts[1:] += df / 2
    tau = np.linspace(0.0, T, ntau)
    R = (S * wts) @ np.cos(2 * np.pi * np.outer(f, tau))          # (..., ntau)
    kern = (1 - tau / T) * R ** 2
    var = 4.0 / T * np.trapezoid(kern, tau, axis=-1)
    return 2 * R[..., 0] ** 2 / var


def p95_rms(sigma: np.ndarray, nu: np.ndarray, q: float = 0.95) -> np.ndarray:
    """``q``-quantile of the window RMS, ``sigma sqrt(chi2_q(nu) / nu)`` (see :func:`rms_dof`)."""
    sigma = np.asarray(sigma, float)
    nu = np.asarray(nu, float)
    with np.errstate(invalid="ignore"):
        from scipy import stats       # imported here: scipy.stats costs ~1 s at start-up
        return sigma * np.sqrt(stats.chi2.ppf(q, nu) / nu)


def sperling_weight(f: np.ndarray) -> np.ndarray:
    """Sperling's vertical frequency weighting B_z(f) (f in Hz).

    Notes
    -----
    ``B_z(f) = 0.588 sqrt( (1.911 f^2 + (0.25 f^2)^2) / ((1 - 0.277 f^2)^2 + (1.563 f - 0.0368 f^3)^2) )``
    (Sperling 1941; Garg & Dukkipati, Dynamics of Railway Vehicle Systems, 1984, Ch. 12).
    """
    f = np.asarray(f, float)
    num = 1.911 * f ** 2 + (0.25 * f ** 2) ** 2
    den = (1 - 0.277 * f ** 2) ** 2 + (1.563 * f - 0.0368 * f ** 3) ** 2
    return 0.588 * np.sqrt(num / den)


def sperling(f: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Sperling's ride index W_z of an acceleration with one-sided PSD ``S`` ((m/s^2)^2/Hz) at ``f`` (Hz).

    Notes
    -----
    Sperling's single-frequency index ``W_z = 0.896 (b^3 F(f) / f)^(1/10)`` (b the
    acceleration amplitude in cm/s^2, F the correction factor) is written with the
    weighting of :func:`sperling_weight` as ``W_z = (b B_z(f))^0.3``.  For a random
    acceleration the amplitude is taken as ``b = sqrt(2) a_B`` with the B_z-weighted
    RMS ``a_B^2 = int_0^inf B_z^2 S df`` (in cm/s^2), so that the index reduces to
    Sperling's formula for a sinusoid:

        W_z = (100 sqrt(2) a_B[m/s^2])^0.3
    """
    f = np.asarray(f, float)
    S = np.asarray(S, float)
    aB2 = np.trapezoid(S * sperling_weight(f) ** 2, f, axis=-1)
    return (100 * np.sqrt(2) * np.sqrt(np.maximum(aB2, 0.0))) ** 0.3
