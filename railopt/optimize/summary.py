"""One table over a sweep's criteria picks (the comparison tables of thesis Sections 6.3–6.6).

For each active vertical study: criterion I's J3 and its change against F&S0
(the active-force saving of the inerter layout at a 30 % ride improvement),
and criteria II and III's J1sup with the improvement against S0 and F&S0.
Passive studies are the references and are left out.  Written to
``<root>/sweep/summary.csv`` by ``railopt sweep``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

__all__ = ["summary_table", "format_summary"]

COLUMNS = ["study", "layout", "strategy",
           "I_J1sup_pct_g", "I_J3_kN", "I_change_J3_vs_FS0_pct", "I_method",
           "II_J1sup_pct_g", "II_improvement_J1_vs_S0_pct", "II_improvement_J1_vs_FS0_pct", "II_method",
           "III_J1sup_pct_g", "III_improvement_J1_vs_S0_pct", "III_improvement_J1_vs_FS0_pct", "III_method"]


def _get(row: pd.Series | None, key: str):
    if row is None or key not in row or not bool(str(row.get("met")).lower() == "true"):
        return np.nan
    return row[key]


def summary_table(studies: Iterable, results_dir=lambda st: Path(st.output)) -> pd.DataFrame:
    """Rows for the vertical studies that have a criteria.csv (``results_dir(study)`` holds it)."""
    rows = []
    for st in studies:
        if st.kind != "vertical":
            continue
        f = Path(results_dir(st)) / "criteria.csv"
        if not f.is_file():
            continue
        t = pd.read_csv(f)
        by = {str(r["criterion"]): r for _, r in t.iterrows()}
        row = {"study": st.name, "layout": st.config.layout, "strategy": st.config.strategy}
        if "optimum" in by or st.config.strategy == "passive":
            continue
        i, ii, iii = by.get("I"), by.get("II"), by.get("III")
        row.update({
            "I_J1sup_pct_g": _get(i, "J1sup_pct_g"), "I_J3_kN": _get(i, "J3_kN"),
            "I_change_J3_vs_FS0_pct": _get(i, "change_J3_vs_FS0_pct"),
            "I_method": i["method"] if i is not None else "",
            "II_J1sup_pct_g": _get(ii, "J1sup_pct_g"),
            "II_improvement_J1_vs_S0_pct": _get(ii, "improvement_J1_vs_S0_pct"),
            "II_improvement_J1_vs_FS0_pct": _get(ii, "improvement_J1_vs_FS0_pct"),
            "II_method": ii["method"] if ii is not None else "",
            "III_J1sup_pct_g": _get(iii, "J1sup_pct_g"),
            "III_improvement_J1_vs_S0_pct": _get(iii, "improvement_J1_vs_S0_pct"),
            "III_improvement_J1_vs_FS0_pct": _get(iii, "improvement_J1_vs_FS0_pct"),
            "III_method": iii["method"] if iii is not None else "",
        })
        rows.append(row)
    df = pd.DataFrame(rows)
    for c in COLUMNS:
        if c not in df:
            df[c] = np.nan
    return df[COLUMNS]


def format_summary(df: pd.DataFrame) -> list[str]:
    """Fixed-width text lines of the summary (empty cells: criterion not met or no reference)."""
    def f(v, fmt):
        width = int(fmt.lstrip("+").split(".")[0])
        return format(v, fmt) if isinstance(v, (int, float, np.floating)) and np.isfinite(v) else "-".rjust(width)
    head = (f"{'study':<14} {'I: J3 kN':>9} {'dJ3 FS0%':>9} {'II: J1 %g':>10} {'vs S0%':>7} {'vs FS0%':>8} "
            f"{'III: J1 %g':>11} {'vs S0%':>7} {'vs FS0%':>8}")
    lines = [head]
    for _, r in df.iterrows():
        lines.append(f"{r['study']:<14} {f(r['I_J3_kN'], '9.2f')} {f(r['I_change_J3_vs_FS0_pct'], '+9.1f')} "
                     f"{f(r['II_J1sup_pct_g'], '10.3f')} {f(r['II_improvement_J1_vs_S0_pct'], '+7.1f')} "
                     f"{f(r['II_improvement_J1_vs_FS0_pct'], '+8.1f')} {f(r['III_J1sup_pct_g'], '11.3f')} "
                     f"{f(r['III_improvement_J1_vs_S0_pct'], '+7.1f')} {f(r['III_improvement_J1_vs_FS0_pct'], '+8.1f')}")
    return lines
