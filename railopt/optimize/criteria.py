"""Criterion picks on a front (docs/MODEL.md Section 6, thesis Section 6.3 onwards).

* Criterion I:   J1sup = 0.70 x J1sup(S0) +/- 0.01 %g  -> the point with the smallest J3;
* Criterion II:  J2 = 3.5 +/- 0.1 cm                  -> the point with the smallest J1sup;
* Criterion III: J3 = 10 +/- 0.2 kN                   -> the point with the smallest J1sup.

The pick is the front point inside the tolerance band with the smallest
minimised index, when that point lies on the front's trade-off curve for the
pair (the non-dominated set of (target index, minimised index)).  Otherwise
(no point in the band, or the best one sits on a dominated branch of the 3-D
front) the two curve neighbours that bracket the target are interpolated, the
parameters in the optimiser's coordinates (log10 for log-scaled ones); with an
evaluator, designs along that segment are evaluated and one is kept only if it
really meets the band (and beats the in-band point if there is one); it is
labelled ``interpolated`` in the ``method`` column.  Otherwise the row says ``not met`` and why, with empty value cells:
a wrong point is never reported.

Each criterion is also solved as its own constrained problem on the
evaluator (:mod:`.refine`); that design is a second row of the criterion,
``pick = refined`` (``method = refined``), beside the front pick
(``pick = front``), refined row first.  ``front_rows`` are the row numbers a
spreadsheet shows for ``front.csv`` (the header is row 1, the first design
row 2); two numbers ``a;b`` for an interpolated pick.

Percentages: ``improvement_J1_vs_S0_pct = 100 (J1_S0 - J1) / J1_S0``,
``improvement_J1_vs_FS0_pct`` likewise against the F&S0 pick of the same
criterion, ``change_J3_vs_FS0_pct = 100 (J3 - J3_FS0) / J3_FS0`` (negative: less
active force), ``change_J2_vs_FS0_pct`` likewise; a refined row is compared
with F&S0's refined row, a front row with F&S0's front row (either, when F&S0
has only one).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd

__all__ = ["Criterion", "criteria_for", "criteria_of", "pick", "pick_all", "fs0_pick", "percentages",
           "passive_optimum_row", "tradeoff_curve", "CRITERIA_COLUMNS", "S0_RATIO", "refined_row", "spreadsheet_rows"]

#: criterion I: J1sup = S0_RATIO x J1sup(S0) (a 30 % improvement)
S0_RATIO = 0.70

CRITERIA_COLUMNS = ["criterion", "pick", "target_column", "target", "tolerance", "minimised", "met", "method",
                    "front_rows"]
#: spreadsheet row of front.csv data row i (0-based): the header is row 1
ROW_OFFSET = 2
PCT_COLUMNS = ["improvement_J1_vs_S0_pct", "improvement_J1_vs_FS0_pct", "change_J3_vs_FS0_pct",
               "change_J2_vs_FS0_pct"]


@dataclass(frozen=True)
class Criterion:
    name: str
    column: str          # the index held at the target
    target: float
    tol: float
    minimise: str        # the index minimised among the points within the band

    def within(self, values: np.ndarray) -> np.ndarray:
        return np.abs(np.asarray(values, dtype=float) - self.target) <= self.tol + 1e-12


def criteria_for(s0_J1sup: float | None, j3: str = "J3_kN", comfort: str = "J1sup_pct_g") -> list[Criterion]:
    """The three criteria of thesis Section 6.1 (criterion I needs S0's J1sup).

    ``j3``: the force column (``J3ac_kN``, the applied force, with a real actuator); ``comfort``: the
    ride index the criteria hold and minimise (default J1sup; a weighted study uses its comfort column,
    e.g. ``J1wbsup_pct_g``, with S0's value of it).
    """
    out = []
    if s0_J1sup is not None:
        out.append(Criterion("I", comfort, S0_RATIO * s0_J1sup, 0.01, j3))
    out += [Criterion("II", "J2_cm", 3.5, 0.1, comfort), Criterion("III", j3, 10.0, 0.2, comfort)]
    return out


def criteria_of(specs, column_of: Callable[[str], str], s0_row: dict | None) -> tuple[list[Criterion], dict]:
    """Criteria of a study's ``criteria:`` entries; the names whose S0-relative target has no S0 value, with why.

    ``column_of``: index column of a name (``Study.index_column``: J3 is the applied force with a real
    actuator); ``s0_row``: S0's index values (for ``target: f x S0``).
    """
    out, missing = [], {}
    for c in specs:
        col, mcol = column_of(c["held"]), column_of(c["minimised"])
        target = float(c["target"])
        if c.get("relative_to") == "S0":
            v = (s0_row or {}).get(col)
            if v is None or not np.isfinite(v):
                missing[c["name"]] = Criterion(c["name"], col, np.nan, float(c["tolerance"]), mcol)
                continue
            target *= float(v)
        out.append(Criterion(c["name"], col, target, float(c["tolerance"]), mcol))
    return out, missing


def spreadsheet_rows(rows: str, mapping: dict[int, int] | None = None) -> str:
    """``"3;4"`` (0-based data rows) -> spreadsheet rows of front.csv; ``mapping``: old -> new data row."""
    if rows == "" or rows is None:
        return ""
    out = []
    for r in str(rows).split(";"):
        i = int(r)
        if mapping is not None:
            if i not in mapping:
                return ""
            i = mapping[i]
        out.append(str(i + ROW_OFFSET))
    return ";".join(out)


def tradeoff_curve(c: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Indices of the points non-dominated in (c, m), both minimised, sorted by ``c``."""
    order = np.lexsort((m, c))
    keep, best = [], np.inf
    for i in order:
        if m[i] < best:
            keep.append(i)
            best = m[i]
    return np.array(keep, dtype=int)


def _row(crit: Criterion, met: bool, method: str, rows: str, values: dict, note: str) -> dict:
    return {"criterion": crit.name, "pick": "front", "target_column": crit.column, "target": crit.target,
            "tolerance": crit.tol, "minimised": crit.minimise, "met": met, "method": method, "front_rows": rows,
            **values, "note": note}


def refined_row(crit: Criterion, met: bool, values: dict, note: str) -> dict:
    """The refined design of a criterion as a flat row (``pick = method = refined``)."""
    r = _row(crit, met, "refined" if met else "not met", "", values, note)
    r["pick"] = "refined"
    return r


def pick(front: pd.DataFrame, crit: Criterion, param_columns: Sequence[str], index_columns: Sequence[str],
         to_z: Callable[[np.ndarray], np.ndarray] | None = None,
         from_z: Callable[[np.ndarray], np.ndarray] | None = None,
         evaluate: Callable[[np.ndarray], pd.DataFrame] | None = None) -> dict:
    """The chosen design of one criterion as a flat row (see the module docstring)."""
    empty = {c: np.nan for c in list(param_columns) + list(index_columns)}
    if front.empty or crit.column not in front or crit.minimise not in front:
        return _row(crit, False, "not met", "", empty, f"no front with {crit.column} and {crit.minimise}")
    c = front[crit.column].to_numpy(dtype=float)
    m = front[crit.minimise].to_numpy(dtype=float)
    inside = np.flatnonzero(crit.within(c))
    curve = tradeoff_curve(c, m)
    best_inside = None
    if inside.size:
        i = int(inside[np.argmin(m[inside])])
        vals = {k: front[k].iloc[i] for k in empty if k in front}
        best_inside = _row(crit, True, "front point", str(i), vals,
                           f"{inside.size} front point(s) within {crit.column} = {crit.target:.4g} +/- {crit.tol:g}")
        if i in curve or evaluate is None:
            return best_inside
    span = f"{crit.column} on the front spans {np.nanmin(c):.4g} to {np.nanmax(c):.4g}"
    cc = c[curve]
    k = np.searchsorted(cc, crit.target)
    if k == 0 or k == len(cc):
        return best_inside or _row(crit, False, "not met", "", empty,
                                   f"not met: target {crit.target:.4g} +/- {crit.tol:g} outside the front ({span})")
    a, b = curve[k - 1], curve[k]
    w = (crit.target - c[a]) / (c[b] - c[a])
    rows = f"{a};{b}"
    P = front[list(param_columns)].to_numpy(dtype=float)
    if evaluate is None:
        if to_z is not None and from_z is not None:
            Z = to_z(P[[a, b]])
            x = from_z(((1 - w) * Z[0] + w * Z[1])[None, :])[0]
        else:
            x = (1 - w) * P[a] + w * P[b]
        vals = dict(zip(param_columns, x))
        for col in index_columns:
            if col in front:
                vals[col] = (1 - w) * front[col].iloc[a] + w * front[col].iloc[b]
        return _row(crit, True, "interpolated", rows, {**empty, **vals},
                    f"interpolated (not evaluated) between front rows {a} and {b}, weight {w:.3f}; {span}")
    t, x, w, n_eval = _search_segment(crit, P[a], P[b], c[a], c[b], w, to_z, from_z, evaluate)
    if t is None or (best_inside is not None and float(t[crit.minimise]) >= best_inside[crit.minimise]):
        return best_inside or _row(crit, False, "not met", rows, empty,
                                   f"not met: no front point within the band ({span}); no design on the segment "
                                   f"between rows {a} and {b} meets it ({n_eval} evaluated)")
    vals = dict(zip(param_columns, x))
    vals.update({col: t[col] for col in index_columns if col in t})
    why = (f"no front point within the band ({span})" if best_inside is None else
           f"better than the best front point within the band (row {best_inside['front_rows']}, "
           f"{crit.minimise} {best_inside[crit.minimise]:.4g}), which is off the trade-off curve")
    return _row(crit, True, "interpolated", rows, vals,
                f"interpolated between front rows {a} and {b} of the {crit.column}-{crit.minimise} trade-off "
                f"(weight {w:.3f}, {n_eval} evaluation(s)) and evaluated; {why}")


def _search_segment(crit: Criterion, xa, xb, ca: float, cb: float, w: float, to_z, from_z, evaluate,
                    rounds: int = 3, n_grid: int = 9):
    """Evaluate designs on the segment between two front points until some meet the band.

    Each round evaluates, in one batched call, ``n_grid`` designs spread over
    the current bracket (the first round around the linear-interpolation
    weight ``w``), in optimiser coordinates; among those within the band the
    one with the smallest minimised index is returned; otherwise the bracket
    shrinks to the two grid points on either side of the target.
    Returns (index row, parameters, weight, evaluations); the row is None when none meets it.
    """
    if to_z is not None and from_z is not None:
        Za, Zb = to_z(np.vstack([xa, xb]))
        points = lambda ws: from_z((1 - ws)[:, None] * Za + ws[:, None] * Zb)
    else:
        xa, xb = np.asarray(xa, float), np.asarray(xb, float)
        points = lambda ws: (1 - ws)[:, None] * xa + ws[:, None] * xb
    lo, hi = 0.0, 1.0
    n_eval = 0
    x = points(np.array([w]))[0]
    for r in range(rounds):
        if r == 0:
            half = min(w - lo, hi - w, 0.25)
            ws = np.unique(np.concatenate([[w], np.linspace(max(lo, w - half), min(hi, w + half), n_grid - 1)]))
        else:
            ws = np.linspace(lo, hi, n_grid + 2)[1:-1]
        X = points(ws)
        t = evaluate(X).reset_index(drop=True)
        n_eval += len(ws)
        stable = t["stable"].to_numpy(bool) if "stable" in t else np.ones(len(t), bool)
        v = t[crit.column].to_numpy(float)
        good = stable & np.isfinite(v) & crit.within(v)
        if good.any():
            i = np.flatnonzero(good)[np.argmin(t[crit.minimise].to_numpy(float)[good])]
            return t.iloc[i], X[i], float(ws[i]), n_eval
        # new bracket: the grid (with the ends) around the target
        wg = np.concatenate([[lo], ws[stable], [hi]])
        vg = np.concatenate([[ca if lo == 0.0 else np.nan], v[stable], [cb if hi == 1.0 else np.nan]])
        side = np.sign(vg - crit.target)
        change = np.flatnonzero((side[:-1] * side[1:]) < 0)
        if not change.size:
            return None, x, w, n_eval
        j = change[0]
        lo, hi = float(wg[j]), float(wg[j + 1])
        ca, cb = vg[j], vg[j + 1]
        x = X[min(np.searchsorted(ws, lo), len(ws) - 1)]
    return None, x, w, n_eval


def percentages(row: dict, s0_J1sup: float | None, fs0: pd.Series | None, j3: str = "J3_kN",
                comfort: str = "J1sup_pct_g") -> dict:
    """The comparison columns of one criterion row (NaN where a reference or the pick is missing).

    ``j3``: the force column compared (``J3ac_kN``, the applied force, with a real actuator);
    ``comfort``: the ride index compared (J1sup, or the study's weighted comfort column).
    """
    def pct(new: float, ref: float | None) -> float:
        if ref is None or not np.isfinite(ref) or ref == 0 or not np.isfinite(new):
            return np.nan
        return 100.0 * (new - ref) / ref
    J1, J2, J3 = (float(row.get(k, np.nan)) for k in (comfort, "J2_cm", j3))
    out = {"improvement_J1_vs_S0_pct": -pct(J1, s0_J1sup)}
    if fs0 is None:
        out.update({"improvement_J1_vs_FS0_pct": np.nan, "change_J3_vs_FS0_pct": np.nan,
                    "change_J2_vs_FS0_pct": np.nan})
    else:
        out.update({"improvement_J1_vs_FS0_pct": -pct(J1, float(fs0.get(comfort, np.nan))),
                    "change_J3_vs_FS0_pct": pct(J3, float(fs0.get(j3, np.nan))),
                    "change_J2_vs_FS0_pct": pct(J2, float(fs0["J2_cm"]))})
    return out


def fs0_pick(table: pd.DataFrame | None, criterion: str, kind: str = "refined",
             comfort: str = "J1sup_pct_g") -> pd.Series | None:
    """The met pick of ``criterion`` in an F&S0 criteria table, of ``kind`` (front/refined) when it has one."""
    if table is None or "criterion" not in table or "met" not in table:
        return None
    text = lambda col: np.array([str(v) for v in table[col]], dtype=object)     # the rows as text, as written
    rows = np.flatnonzero((text("criterion") == criterion) & (np.char.lower(text("met").astype(str)) == "true"))
    if comfort in table:
        values = table[comfort].to_numpy()
        rows = rows[[np.isfinite(float(values[i])) for i in rows]]
    else:
        rows = rows[:0]
    if not rows.size:
        return None
    if "pick" in table:
        same = rows[text("pick")[rows] == kind]
        if same.size:
            return table.iloc[int(same[0])]
    return table.iloc[int(rows[0])]


def pick_all(front: pd.DataFrame, s0_J1sup: float | None, param_columns: Sequence[str],
             index_columns: Sequence[str], fs0_table: pd.DataFrame | None = None, fs0_note: str = "",
             s0_note: str = "", criteria: Sequence[Criterion] | None = None, missing: dict | None = None,
             refiner: Callable[[list[Criterion], list[dict]], list[dict | None]] | None = None, comfort: str = "J1sup_pct_g",
             **kw) -> pd.DataFrame:
    """Criteria picks on ``front`` with their percentages: per criterion the refined row, then the front row.

    ``criteria``: default the thesis's three (:func:`criteria_for`); ``missing``: criteria whose target
    could not be set (no S0), reported not met.  ``refiner(criteria, front_pick_rows)``: the refined row
    of each criterion (None: none), all criteria at once so that they can be solved side by side.
    ``fs0_table``: the F&S0 study's criteria table (None: ``fs0_note`` says why it is missing, and the note
    column repeats it).
    """
    rows = []
    if criteria is None:
        criteria = criteria_for(s0_J1sup, comfort=comfort)
        if s0_J1sup is None:
            missing = {"I": Criterion("I", comfort, np.nan, 0.01, "J3_kN")}
    empty = {c: np.nan for c in list(param_columns) + list(index_columns)}
    j3 = next((c for k in criteria for c in (k.minimise, k.column) if c.startswith("J3")), "J3_kN")
    for crit in missing.values() if missing else ():
        rows.append(_row(crit, False, "not met", "", empty, f"not met: no S0 reference ({s0_note})"))
    picks = [pick(front, crit, param_columns, index_columns, **kw) for crit in criteria]
    refined = refiner(list(criteria), picks) if refiner is not None else [None] * len(picks)
    for crit, front_pick, ref_row in zip(criteria, picks, refined):
        for r in (ref_row, front_pick):
            if r is None:
                continue
            ref = fs0_pick(fs0_table, crit.name, r["pick"], comfort) if r["met"] else None
            r.update(percentages(r, s0_J1sup, ref, j3, comfort))
            if r["met"] and ref is None:
                r["note"] += (f"; {fs0_note}" if fs0_table is None else
                              f"; F&S0 has no pick for criterion {crit.name}")
            rows.append(r)
    return _order_columns(pd.DataFrame(rows), param_columns, index_columns)


def passive_optimum_row(front: pd.DataFrame, s0_J1sup: float | None, param_columns: Sequence[str],
                        index_columns: Sequence[str], s0_note: str = "") -> pd.DataFrame:
    """Passive (single-objective) studies: one 'optimum' row, the best J1sup, with its improvement vs S0."""
    empty = {c: np.nan for c in list(param_columns) + list(index_columns)}
    base = {"criterion": "optimum", "pick": "front", "target_column": "J1sup_pct_g", "target": np.nan, "tolerance": np.nan,
            "minimised": "J1sup_pct_g"}
    if front.empty:
        row = {**base, "met": False, "method": "not met", "front_rows": "", **empty,
               "note": "no feasible design"}
    else:
        i = int(np.argmin(front["J1sup_pct_g"].to_numpy(dtype=float)))
        row = {**base, "met": True, "method": "front point", "front_rows": str(i),
               **{k: front[k].iloc[i] for k in empty if k in front},
               "note": "passive optimum (Eq. 6.2)" + ("" if s0_J1sup else f"; no S0 reference ({s0_note})")}
    row.update(percentages(row, s0_J1sup, None))
    return _order_columns(pd.DataFrame([row]), param_columns, index_columns)


def _order_columns(df: pd.DataFrame, param_columns, index_columns) -> pd.DataFrame:
    cols = CRITERIA_COLUMNS + list(param_columns) + [c for c in index_columns if c in df] + PCT_COLUMNS + ["note"]
    for c in cols:
        if c not in df:
            df[c] = np.nan
    return df[cols]
