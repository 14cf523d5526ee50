"""Deterministic response to the railway gradient (thesis Eq. 3.89, Fig. 3.17; J2/J3 peaks Eq. 3.103–3.107).

The design is simulated with :func:`railopt.analysis.gradient.simulate` (exact
zero-order hold of the piecewise-constant track acceleration, wheelset
delays): secondary deflections z_D1, z_D2 (mm), the passive secondary forces
F_s1, F_s2 and the applied actuator forces F_a1, F_a2 (kN), and the body
accelerations at the leading, middle and trailing positions (%g).  The peaks
of the deflection and force columns are the gradient terms of J2 and J3.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..vehicle import delays
from .common import G, figure, save, title
from .results import Design

__all__ = ["gradient_response", "plot_gradient", "GRADIENT_SIGNALS"]

#: output, CSV column, scale from SI, panel
GRADIENT_SIGNALS = (
    ("zD1", "zD1_mm", 1e3, 0), ("zD2", "zD2_mm", 1e3, 0),
    ("Fs1", "Fs1_kN", 1e-3, 1), ("Fs2", "Fs2_kN", 1e-3, 1), ("Fa1", "Fa1_kN", 1e-3, 1), ("Fa2", "Fa2_kN", 1e-3, 1),
    ("acc_L", "acc_L_pct_g", 100 / G, 2), ("acc_M", "acc_M_pct_g", 100 / G, 2), ("acc_T", "acc_T_pct_g", 100 / G, 2),
)
_LABELS = {"zD1": "z_D1 (leading bogie)", "zD2": "z_D2 (trailing bogie)", "Fs1": "F_s1 passive", "Fs2": "F_s2 passive",
           "Fa1": "F_a1 actuator", "Fa2": "F_a2 actuator", "acc_L": "leading", "acc_M": "middle", "acc_T": "trailing"}


def gradient_response(design: Design) -> pd.DataFrame:
    """Time histories over the gradient in edge units (columns ``t_s`` and GRADIENT_SIGNALS)."""
    from ..analysis.gradient import simulate
    from ..system import build
    cl = build(design.values, design.config)
    v = cl.values
    tau = delays(float(v["l_v"][0]), float(v["l_b"][0]), design.config.track.V)
    t, y = simulate(cl.sys, design.config.track, tau, [s[0] for s in GRADIENT_SIGNALS])
    data = {"t_s": t}
    for j, (_, col, scale, _) in enumerate(GRADIENT_SIGNALS):
        data[col] = y[0, :, j] * scale
    return pd.DataFrame(data)


def plot_gradient(design: Design, out_dir: str | Path, stem: str, study_name: str,
                  criterion: str | None = "design point", fmt: str = "png") -> list[str]:
    """Three stacked panels: deflections, forces, body accelerations against time."""
    df = gradient_response(design)
    fig, axes = figure(8.0, 3, 1, sharex=True)
    styles = {"1": "-", "2": "--", "L": "-", "M": "--", "T": ":"}
    active = bool(np.any(np.abs(df[["Fa1_kN", "Fa2_kN"]].to_numpy()) > 1e-9))
    for name, col, _, panel in GRADIENT_SIGNALS:
        if name.startswith("Fa") and not active:
            continue
        color = {"zD": "C0", "Fs": "C0", "Fa": "C3", "ac": "C0"}[name[:2]]
        if name.startswith("acc"):
            color = {"L": "C0", "M": "C2", "T": "C3"}[name[-1]]
        peak = np.max(np.abs(df[col]))
        unit = col.rsplit("_", 1)[-1] if not col.endswith("pct_g") else "%g"
        axes[panel, 0].plot(df["t_s"], df[col], color=color, linestyle=styles[name[-1]],
                            label=f"{_LABELS[name]} (peak {peak:.3g} {unit})")
    axes[0, 0].set_ylabel("secondary deflection [mm]")
    axes[1, 0].set_ylabel("secondary force [kN]")
    axes[2, 0].set_ylabel("body acceleration [%g]")
    axes[2, 0].set_xlabel("time [s]")
    axes[0, 0].set_title("secondary deflections z_D = z_bogie − z_body above it (positive: compression)")
    axes[1, 0].set_title("forces" + ("" if active else " (passive design: no actuator force)"))
    axes[2, 0].set_title("vertical body accelerations")
    for ax in axes[:, 0]:
        ax.axhline(0, color="0.6", linewidth=0.7)
        ax.legend(loc="upper right", fontsize=9)
    axes[2, 0].set_xlim(df["t_s"].iloc[0], df["t_s"].iloc[-1])
    tr = design.config.track
    fig.suptitle(title(study_name, f"response to the gradient ({tr.grad_accel:g} m/s² for {tr.grad_duration:g} s "
                                   f"at {tr.V:g} m/s)", criterion))
    return save(fig, df, out_dir, stem, fmt)
