"""Stochastic mean power bars (thesis Fig. 6.7, Eq. 3.114, 4.2).

Per configuration (S0, F&S0, F&S1 ...) and criterion: P_s, the mean power
dissipated in the passive secondary (E[sum_i F_si z'_Di]), and J4, the mean
actuator power E[sum_i F_ai z'_Di] (> 0: the actuators absorb power on
average; < 0: they supply it).  The bars are the indices of the results
tables (front.csv / criteria.csv) and of S0, so the CSV equals those indices.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .common import CRITERION_LABELS, figure, save, title

__all__ = ["plot_power"]


def plot_power(configs: list[tuple[str, dict[str, dict]]], out_dir: str | Path, stem: str, name: str,
               fmt: str = "png", criteria: tuple[str, ...] = ("I", "II", "III")) -> list[str]:
    """Grouped bars of P_s and J4 per configuration, one panel per criterion.

    ``configs``: (configuration label, {criterion: indices}) in drawing order;
    a configuration without a pick for a criterion is left out of that panel
    (the passive reference S0 uses the key ``"*"`` for every criterion).
    CSV rows: ``criterion``, ``configuration``, ``Ps_W``, ``J4_W``, ``note``.
    """
    present = [c for c in criteria if any(c in picks for _, picks in configs)]
    if not present:
        present = ["optimum"]
    rows = []
    active = any(float(ind.get("J4_W", 0.0)) != 0.0 for _, picks in configs for ind in picks.values())
    fig, axes = figure(5.0, 1, len(present), sharey=True)
    for ax, crit in zip(axes[0], present):
        labels, ps, j4 = [], [], []
        for label, picks in configs:
            ind = picks.get(crit, picks.get("*"))
            if ind is None:
                continue
            labels.append(label)
            ps.append(float(ind.get("Ps_W", np.nan)))
            j4.append(float(ind.get("J4_W", 0.0)))
            rows.append({"criterion": crit, "configuration": label, "Ps_W": ps[-1], "J4_W": j4[-1],
                         "note": "reference (no criterion)" if crit not in picks else str(ind.get("note", ""))})
        x = np.arange(len(labels))
        width = 0.38 if active else 0.55
        bars = [ax.bar(x - (width / 2 if active else 0), ps, width, color="C0",
                       label="P_s passive secondary (dissipated)")]
        if active:
            bars.append(ax.bar(x + width / 2, j4, width, color="C1", label="J4 actuators (> 0: absorbed)"))
        for b in bars:
            ax.bar_label(b, fmt="%.0f", fontsize=9, padding=2)
        ax.set_xlim(-0.7, max(len(labels), 3) - 0.3)
        tags = [l.split(" ")[0] for l in labels]
        if len(labels) > 4 and len(set(tags)) == len(tags):
            ticks, rot = tags, 0                   # many configurations: the thesis tags (S0 ref., F&S2, ...)
        else:
            ticks = [l.replace(" ", "\n", 1) for l in labels]
            rot = 30 if len(labels) > 4 else 0
        ax.set_xticks(x, ticks, rotation=rot, ha="right" if rot else "center", fontsize=9 if len(labels) > 4 else 10)
        ax.axhline(0, color="k", linewidth=0.8)
        ax.set_title(CRITERION_LABELS.get(crit, crit), fontsize=11)
        ax.grid(False, axis="x")
        ax.margins(y=0.15)
    axes[0, 0].set_ylabel("stochastic mean power [W]")
    handles, lbls = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, lbls, loc="outside lower center", ncol=2, frameon=False)
    crit = "optimum" if present == ["optimum"] else "criteria " + ", ".join(present)
    fig.suptitle(title(name, "stochastic mean power in the secondary suspension", crit))
    return save(fig, pd.DataFrame(rows), out_dir, stem, fmt)
