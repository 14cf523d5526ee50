"""Track inputs, thesis 3.7.1–3.7.2.

Stochastic: the vertical track velocity is white with one-sided PSD
S(f) = (2 pi)^2 Omega V in (m/s)^2/Hz (Eq. 3.85, 3.88), passed through a
first-order low-pass with time constant eps = 0.008 s (20 Hz), applied at each
wheelset with its delay tau_j.  J1 and every other RMS value is taken over
positive frequencies (thesis: "J1 = sigma/sqrt(2)" of the two-sided
computation), so in a Lyapunov solve the white noise has intensity S/2.

Deterministic: a railway gradient whose transition has a constant vertical
acceleration of 0.4 m/s^2 for 1 s at 55 m/s (Eq. 3.89, Fig. 3.17); the track
velocity ramps from 0 to 0.4 m/s and then stays there.

Other irregularity spectra (:mod:`railopt.spectra`, ``Track.spectrum``) drive
the same four delayed wheelset inputs through their own rational filter
``G = L R``: ``L`` the first-order low-pass of time constant ``eps`` (set from
the spectrum and the speed) and ``R`` the remainder (:func:`remainder_block`);
the white input then has the one-sided level ``2 pi V``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear import SSBatch
from .spectra import Spectrum

__all__ = ["Track", "velocity_psd", "noise_intensity", "lowpass_block", "remainder_block", "gradient_grid",
           "gradient_accel", "velocity_filter"]


@dataclass(frozen=True)
class Track:
    """Track description (SI units)."""

    Omega: float = 1.1e-7          # m, vertical roughness coefficient
    V: float = 55.0                # m/s, speed
    eps: float = 0.008             # s, low-pass time constant (20 Hz)
    grad_accel: float = 0.4        # m/s^2, transition acceleration
    grad_duration: float = 1.0     # s, transition time
    grad_start: float = 0.1        # s, start of the transition at wheelset 1
    t_end: float = 10.0            # s, length of the gradient simulation
    dt_max: float = 0.01           # s, largest simulation step
    #: irregularity spectrum other than the thesis's (None: thesis; then eps is the study's)
    spectrum: Spectrum | None = None

    def __post_init__(self):
        if self.spectrum is not None:      # eps follows the spectrum's fastest pole at this speed
            object.__setattr__(self, "eps", 1.0 / (self.spectrum.lowpass_pole() * self.V))


def _white_level(track: Track) -> float:
    if getattr(track, "spectrum", None) is None:
        return (2 * np.pi) ** 2 * track.Omega * track.V
    return 2 * np.pi * track.V


def velocity_psd(track: Track, f: np.ndarray | float = 0.0) -> np.ndarray:
    """One-sided PSD of the white input before the track filters: thesis (2 pi)^2 Omega V (Eq. 3.85).

    The one definition of the track intensity; any track with ``Omega`` and
    ``V`` (the lateral irregularity too) uses it; a track with another
    spectrum (:mod:`railopt.spectra`) has the white level 2 pi V.
    """
    return np.full(np.shape(f), _white_level(track))


def noise_intensity(track: Track) -> float:
    """White-noise intensity for a Lyapunov solve that returns positive-frequency variances: S/2."""
    return 0.5 * _white_level(track)


def velocity_filter(track: Track) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` in s of the whole track filter from the white input to one wheelset's velocity."""
    if track.spectrum is None:
        return np.array([1.0]), np.array([track.eps, 1.0])
    num, den, _ = track.spectrum.temporal(track.V)
    return num, den


def remainder_block(track: Track, P: int = 1) -> SSBatch | None:
    """Four copies of ``R = G / L = G (eps s + 1)`` (inputs ``vw1..4``, outputs ``vr1..4``); None for the thesis.

    ``G`` is the spectrum's temporal filter (:meth:`railopt.spectra.Spectrum.temporal`)
    and ``L`` the first-order low-pass of :func:`lowpass_block`, so that
    ``L R = G`` exactly; ``R`` is proper because ``G`` is strictly proper.
    """
    if track.spectrum is None:
        return None
    from scipy.signal import tf2ss
    num, den = velocity_filter(track)
    num = np.polymul(num, [track.eps, 1.0])
    a, b, c, d = tf2ss(num, den)
    n = a.shape[0]
    A = np.kron(np.eye(4), a)
    B = np.kron(np.eye(4), b)
    C = np.kron(np.eye(4), c)
    D = np.kron(np.eye(4), d)
    rep = lambda M: np.broadcast_to(M, (P,) + M.shape).copy()
    states = tuple(f"trkR{j}_{i}" for j in range(1, 5) for i in range(n))
    return SSBatch(rep(A), rep(B), rep(C), rep(D), states, ("vw1", "vw2", "vw3", "vw4"), ("vr1", "vr2", "vr3", "vr4"))


def lowpass_block(track: Track, P: int = 1) -> SSBatch:
    """Four first-order low-passes ``vw_j = w_j / (eps s + 1)`` (inputs w1..w4, outputs vw1..vw4)."""
    a = -1.0 / track.eps
    A = np.broadcast_to(a * np.eye(4), (P, 4, 4)).copy()
    B = np.broadcast_to(-a * np.eye(4), (P, 4, 4)).copy()
    C = np.broadcast_to(np.eye(4), (P, 4, 4)).copy()
    D = np.zeros((P, 4, 4))
    return SSBatch(A, B, C, D, ("trk1", "trk2", "trk3", "trk4"),
                   ("w1", "w2", "w3", "w4"), ("vw1", "vw2", "vw3", "vw4"))


def gradient_grid(track: Track, tau: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Time step and the step indices at which each wheelset's transition starts and ends.

    The step is chosen so that every delay, the start and the transition time are
    whole numbers of steps, which makes the zero-order-hold simulation of the
    piecewise-constant track acceleration exact.  When the geometry admits no such
    step (no common divisor >= 1 mm of travel) the delays are rounded to a step of
    at most ``dt_max / 10``.
    Returns ``(dt, on, off)`` with ``on, off`` integer arrays of length 4.
    """
    times = np.concatenate([[track.grad_start, track.grad_duration], tau[1:]])
    step = _common_step(times * track.V, 1e-3)
    if step is not None:
        k = int(np.ceil(step / track.V / track.dt_max - 1e-9))
        dt = step / track.V / k
    else:
        dt = track.dt_max / 10
    on = np.round((track.grad_start + tau) / dt).astype(int)
    off = on + int(round(track.grad_duration / dt))
    return dt, on, off


def _common_step(values: np.ndarray, smallest: float) -> float | None:
    """Largest step >= smallest dividing every value to within 1e-9 relative (values > 0)."""
    vals = np.asarray([v for v in values if v > 0], dtype=float)
    if vals.size == 0:
        return None
    for q in range(1, int(vals.min() / smallest) + 1):
        step = vals.min() / q
        r = vals / step
        if np.all(np.abs(r - np.round(r)) < 1e-9 * np.maximum(1, r)):
            return step
    return None


_ACCEL: dict = {}


def gradient_accel(track: Track, tau: np.ndarray) -> tuple[float, np.ndarray]:
    """Track vertical acceleration at the four wheelsets on the simulation grid, shape ``(N, 4)``.

    Kept per track and delays (the same for every generation of a study); the
    array is read-only.
    """
    tau = np.asarray(tau, dtype=float)
    try:
        key = (track, tau.tobytes())
        hit = _ACCEL.get(key)
    except TypeError:                  # an unhashable spectrum: no cache
        key, hit = None, None
    if hit is not None:
        return hit
    dt, on, off = gradient_grid(track, tau)
    N = int(np.ceil(track.t_end / dt)) + 1
    a = np.zeros((N, 4))
    for j in range(4):
        a[on[j]:off[j], j] = track.grad_accel
    a.flags.writeable = False
    if key is not None:
        if len(_ACCEL) > 64:
            _ACCEL.clear()
        _ACCEL[key] = (dt, a)
    return dt, a
