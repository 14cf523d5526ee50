"""Gain responses of the vehicle to the leading-wheelset input (thesis Fig. 3.9).

|G(jw)| from the track displacement z_w1 under wheelset 1 (the other
wheelsets held still) to the velocities of the bodies: bounce and pitch of the
vehicle body, the front bogie and the rear bogie.  The plant's inputs are
track velocities (z'_w1 = jw z_w1), so G_{z_w1 -> q'} = jw H_{z'_w1 -> q'}:
units 1/s for bounce ((m/s)/m) and rad/(s m) for pitch.  The damped mode
frequencies of :func:`railopt.analysis.modes.modes` are marked.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .common import figure, plain_log, save, title
from .results import Design

__all__ = ["gain_responses", "plot_gains", "GAIN_OUTPUTS", "GAIN_BAND"]

GAIN_BAND = (0.1, 30.0)
#: (row, column) -> output: rows body / front bogie / rear bogie, columns bounce / pitch
GAIN_OUTPUTS = {(0, 0): "z_v_dot", (0, 1): "beta_v_dot", (1, 0): "z_b1_dot", (1, 1): "beta_b1_dot",
                (2, 0): "z_b2_dot", (2, 1): "beta_b2_dot"}
_ROWS = ("vehicle body", "front bogie", "rear bogie")


def gain_responses(design: Design, f: np.ndarray):
    """|G_{z_w1 -> q'}(j 2 pi f)| for every GAIN_OUTPUTS entry, and the closed loop, ``(nf, 6)``."""
    from ..system import build
    cl = build(design.values, design.config)
    outs = list(GAIN_OUTPUTS.values())
    H = cl.sys.select(inputs=["vw1"], outputs=outs).freqresp(2 * np.pi * f)[0, :, :, 0]
    return np.abs(1j * 2 * np.pi * f[:, None] * H), cl


def plot_gains(design: Design, out_dir: str | Path, stem: str, study_name: str,
               criterion: str | None = "design point", fmt: str = "png") -> list[str]:
    """Fig. 3.9: 3 x 2 panels (body, front bogie, rear bogie; bounce, pitch velocity)."""
    from ..analysis.modes import modes
    f = np.logspace(np.log10(GAIN_BAND[0]), np.log10(GAIN_BAND[1]), 1500)
    G, cl = gain_responses(design, f)
    rows = modes(cl.sys, cl.values)
    fig, axes = figure(9.0, 3, 2, sharex=True)
    data = {"f_Hz": f}
    for j, ((r, c), out) in enumerate(GAIN_OUTPUTS.items()):
        ax = axes[r, c]
        unit = "1/s" if c == 0 else "rad/(s m)"
        col = f"|G z_w1 -> {out}| [{unit.replace('/', '_per_').replace(' ', '').replace('(', '').replace(')', '')}]"
        data[col] = G[:, j]
        zero = G[:, j].max() < 1e-9 * G.max()
        ax.semilogx(f, np.zeros_like(f) if zero else G[:, j], color="C0")
        if zero:
            # rounding noise only: the secondary transmits no bogie pitch moment (thesis 3.5)
            ax.text(0.5, 0.5, "zero: no pitch moment reaches the rear bogie\n(rounding noise < 1e-9 of the largest gain)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=10, color="0.3")
            ax.set_ylim(-0.05, 1)
        else:
            k = int(np.argmax(G[:, j]))
            ax.plot(f[k], G[k, j], "v", color="C3", label=f"peak {G[k, j]:.3g} at {f[k]:.2f} Hz")
            ax.legend(loc="upper right", fontsize=9)
            ax.set_ylim(bottom=0)
        plain_log(ax, "x")
        ax.set_title(f"{_ROWS[r]}: {'bounce' if c == 0 else 'pitch'} velocity")
        ax.set_ylabel(f"gain [{unit}]")
        for m in rows:
            if GAIN_BAND[0] <= m["damped_freq_hz"] <= GAIN_BAND[1]:
                ax.axvline(m["damped_freq_hz"], color="0.6", linestyle=":", linewidth=1.0)
    for c in (0, 1):
        axes[2, c].set_xlabel("frequency [Hz]")
        axes[2, c].set_xlim(*GAIN_BAND)
    import textwrap
    modes_txt = ", ".join(f"{m['name']} {m['damped_freq_hz']:.2f} Hz (ζ {m['damping_ratio']:.2f})" for m in rows)
    fig.suptitle(title(study_name, "gain from the leading-wheelset track displacement to body velocities",
                       criterion))
    if modes_txt:
        fig.supxlabel("\n".join(textwrap.wrap("dotted lines: damped modes — " + modes_txt, 170)), fontsize=9,
                      color="0.3")
    return save(fig, pd.DataFrame(data), out_dir, stem, fmt)
