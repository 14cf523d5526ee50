"""Pareto fronts: design trade-off curves (thesis Fig. 6.4) and parameter-tuning patterns (Fig. 6.3).

Trade-off: the (J1sup, J3, J2) front of each study projected on the planes
J1sup–J3 and J1sup–J2 (dots; the line joins the points non-dominated in that
plane), several studies on the same axes, the criterion picks
marked, and the limits of the criteria drawn: J3 = 10 kN, J2 = 3.5 cm
(criteria III and II) and J1sup = 0.70 x S0 (criterion I).

Tuning pattern: each free parameter along the front against J1sup, divided by
its mean over the front, so that parameters of different units share one axis.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .common import CRITERION_MARKERS, figure, save, title
from .results import CRITERIA, Pick, ResultSet, S0_FRACTION
from ..optimize.criteria import tradeoff_curve

__all__ = ["plot_tradeoff", "plot_tuning", "J2_LIMIT_CM", "J3_LIMIT_KN"]

J2_LIMIT_CM = CRITERIA["II"][1]
J3_LIMIT_KN = CRITERIA["III"][1]


def plot_tradeoff(sets: list[tuple[ResultSet, list[Pick]]], s0: dict, out_dir: str | Path, stem: str,
                  name: str, fmt: str = "png") -> list[str]:
    """Fig. 6.4 for one or several fronts.

    ``sets``: (results, picks) per study, drawn in order; ``s0``: indices of S0
    (its J1sup sets criterion I's target and is drawn as a reference point).
    CSV rows: every front point and pick (``series``, ``kind``, ``J1sup_pct_g``,
    ``J3_kN``, ``J2_cm``) and the limits (``kind`` = limit).
    """
    rows = []
    active = any(rs.strategy != "passive" for rs, _ in sets)
    panels = [("J3_kN", "J3 active force [kN]", "ride quality vs active force")] if active else []
    panels.append(("J2_cm", "J2 suspension deflection [cm]", "ride quality vs suspension deflection"))
    fig, axes = figure(5.4, 1, len(panels), sharex=True)
    axs = list(zip(axes[0], [p[0] for p in panels]))
    target = S0_FRACTION * s0["J1sup_pct_g"]
    for i, (rs, picks) in enumerate(sets):
        color = f"C{i % 10}"
        fr = rs.front.sort_values("J1sup_pct_g")
        x = fr["J1sup_pct_g"].to_numpy(float)
        lab = f"{rs.label} front ({len(fr)} point{'s' if len(fr) != 1 else ''})"
        for ax, col in axs:
            y = fr[col].to_numpy(float)
            ax.plot(x, y, "o", color=color, markersize=4, alpha=0.75,
                    label=lab if (len(sets) == 1 or len(fr) == 1) else None)
            if len(fr) > 1:
                k = tradeoff_2d(x, y)
                ax.plot(x[k], y[k], "-", marker="o", markersize=4, color=color, linewidth=1.2, alpha=0.8,
                        label=None if len(sets) == 1 else lab)
        for _, r in fr.iterrows():
            rows.append({"series": rs.name, "kind": "front", "J1sup_pct_g": r["J1sup_pct_g"],
                         "J3_kN": r["J3_kN"], "J2_cm": r["J2_cm"]})
        for p in picks:
            ind = p.indices
            if not all(k in ind for k in ("J1sup_pct_g", "J3_kN", "J2_cm")):
                continue
            marker = CRITERION_MARKERS.get(p.criterion, "o")
            # one study: every pick in the legend; several: the legend explains the markers once
            plab = f"{rs.label} {p.label}" if len(sets) == 1 else None
            for ax, col in axs:
                ax.plot(ind["J1sup_pct_g"], ind[col], marker, color=color, markersize=14 if marker == "*" else 9,
                        markeredgecolor="k", markeredgewidth=1.2, linestyle="none", label=plab,
                        alpha=1.0 if p.met else 0.5)
            rows.append({"series": rs.name, "kind": f"pick {p.criterion}" + ("" if p.met else " (not met, nearest)"),
                         "J1sup_pct_g": ind["J1sup_pct_g"], "J3_kN": ind["J3_kN"], "J2_cm": ind["J2_cm"]})
    # references and limits
    for ax, col in axs:
        ax.plot(s0["J1sup_pct_g"], s0.get(col, 0.0), "X", color="0.25", markersize=9, linestyle="none",
                label=f"S0 reference, airspring only (J1sup {s0['J1sup_pct_g']:.2f} %g)")
        ax.axvline(target, color="C2", linestyle=":", linewidth=1.4, label=f"criterion I target {target:.2f} %g")
        if col == "J3_kN":
            ax.axhline(J3_LIMIT_KN, color="C3", linestyle="--", linewidth=1.4, label=f"J3 limit {J3_LIMIT_KN:g} kN")
        else:
            ax.axhline(J2_LIMIT_CM, color="C3", linestyle="--", linewidth=1.4, label=f"J2 limit {J2_LIMIT_CM:g} cm")
    rows.append({"series": "S0", "kind": "reference", "J1sup_pct_g": s0["J1sup_pct_g"],
                 "J3_kN": s0.get("J3_kN", 0.0), "J2_cm": s0.get("J2_cm", np.nan)})
    rows.append({"series": "limits", "kind": "limit", "J1sup_pct_g": target, "J3_kN": J3_LIMIT_KN,
                 "J2_cm": J2_LIMIT_CM})
    for (ax, _), (_, ylabel, sub) in zip(axs, panels):
        ax.set_ylabel(ylabel)
        ax.set_title(sub)
        ax.set_xlabel("J1sup worst body acceleration [%g]")
        ax.set_ylim(bottom=0)
    if not active:
        axs[0][0].set_title("ride quality vs suspension deflection (passive: J3 = 0)")
    if len(sets) > 1:
        from matplotlib.lines import Line2D
        kinds = sorted({(p.criterion, p.met) for _, picks in sets for p in picks}, key=lambda c: (c[0], not c[1]))
        for crit in dict.fromkeys(c for c, _ in kinds):
            m = CRITERION_MARKERS.get(crit, "o")
            axs[0][0].add_line(Line2D([], [], marker=m, color="w", markeredgecolor="k", markersize=12 if m == "*" else 8,
                                      linestyle="none", label=f"criterion {crit} pick" if crit != "optimum"
                                      else "passive optimum"))
        if any(not met for _, met in kinds):
            axs[0][0].add_line(Line2D([], [], marker="o", color="0.6", markeredgecolor="k", alpha=0.5,
                                      linestyle="none", label="faded: criterion not met (nearest point)"))
    _legend_below(fig)
    fig.suptitle(title(name, "design trade-off curves",
                       "criterion picks I–III marked" if active else "passive optima marked"))
    return save(fig, pd.DataFrame(rows), out_dir, stem, fmt)


def tradeoff_2d(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points non-dominated in (x, y), both minimised, in increasing x: the 2-D trade-off curve.

    A 3-objective front projected on a plane holds points dominated in that
    plane (better in the third objective); the curve joins only the others.
    """
    return tradeoff_curve(np.asarray(x), np.asarray(y))


def _legend_below(fig) -> None:
    """One legend for both panels, below them (duplicate labels merged)."""
    handles, labels = [], []
    for a in fig.axes:
        for h, l in zip(*a.get_legend_handles_labels()):
            if l not in labels:
                handles.append(h)
                labels.append(l)
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, max(1, len(labels))), fontsize=9,
               frameon=False)


def plot_tuning(rs: ResultSet, picks: list[Pick], out_dir: str | Path, stem: str, fmt: str = "png",
                xcol: str = "J1sup_pct_g") -> list[str]:
    """Fig. 6.3: each free parameter along the front / its mean, against J1sup (or ``xcol``).

    Returns [] (nothing drawn) when the front has fewer than two points, the
    study has no free parameter or the front has no ``xcol``.  CSV: ``xcol``,
    each parameter column (``b1_kg`` ...) and its normalised value (``b1_kg / mean``).
    """
    if len(rs.front) < 2 or not rs.study.free or xcol not in rs.front:
        return []
    fr = rs.front.sort_values(xcol)
    x = fr[xcol].to_numpy(float)
    data = {xcol: x}
    fig, axes = figure(5.2)
    ax = axes[0, 0]
    spread = 1.0
    markers = "osD^v<>ph"
    for i, fp in enumerate(rs.study.free):
        v = fr[fp.column].to_numpy(float)
        norm = v / np.mean(v)
        spread = max(spread, np.nanmax(norm) / max(np.nanmin(norm), 1e-300))
        data[fp.column] = v
        data[f"{fp.column} / mean"] = norm
        ax.plot(x, norm, marker=markers[i % len(markers)], markersize=5, linewidth=0.9, alpha=0.85,
                label=f"{fp.key} (mean {np.mean(v):.3g} {fp.unit})")
    if spread > 20:
        ax.set_yscale("log")
    for n, p in enumerate(sorted((p for p in picks if xcol in p.indices), key=lambda p: p.indices[xcol])):
        ax.axvline(p.indices[xcol], color="0.4", linestyle=":", linewidth=1.2)
        ax.annotate(f"crit. {p.criterion}" + ("" if p.met else " (nearest)"), (p.indices[xcol], 1.0),
                    xycoords=("data", "axes fraction"), xytext=(3, -13 - 13 * (n % 2)), textcoords="offset points",
                    fontsize=9, color="0.25")
    ax.axhline(1.0, color="0.5", linewidth=0.8)
    ax.set_xlabel("J1sup worst body acceleration [%g]" if xcol == "J1sup_pct_g" else xcol)
    ax.set_ylabel("parameter / its mean along the front [-]")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)), fontsize=9, frameon=False)
    fig.suptitle(title(rs.name, "parameter tuning pattern along the front",
                       "dotted lines: criterion picks I–III" if picks else None))
    ax.set_title("each free parameter divided by its mean over the front", fontsize=10, color="0.3")
    return save(fig, pd.DataFrame(data), out_dir, stem, fmt)
