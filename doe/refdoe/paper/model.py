"""The quadratic model of OD (Eq. 16, Table 7, §3.3.1) refitted to Table 6."""
from __future__ import annotations

import numpy as np
import pandas as pd

from refdoe.anova import anova_table, fit_statistics
from refdoe.checks import check, compare
from refdoe.paper.inputs import PaperInputs
from refdoe.paper.section import Section, md_table, mismatch_lines
from refdoe.rsm import ResponseSurface, fit_response_surface

PRINTED_COLUMNS = {"mean_square": "Mean Square", "freedom": "df", "quadratic_sum": "Sum of Squares",
                   "f_value": "F-value", "p_value": "p-value"}
SWAPPED = {**PRINTED_COLUMNS, "mean_square": "Sum of Squares", "quadratic_sum": "Mean Square"}
ROW_ALIASES = {"Sum": "Cor Total", "Lack of fit": "Lack of Fit", "Pure error": "Pure Error"}


def _row_name(printed: str) -> str:
    return ROW_ALIASES.get(printed, printed.replace("²", "^2"))


def _value(anova: pd.DataFrame, row: str, col: str) -> float:
    if row not in anova.index:
        return np.nan
    return float(anova.loc[row, col])


def fit_od_model(inp: PaperInputs, od: np.ndarray) -> ResponseSurface:
    t6 = inp.num["table6"]
    return fit_response_surface(t6[["B", "C", "F"]].astype(float), od, factors=inp.factors,
                                order=2, response="OD")


def _best_mapping(t7: pd.DataFrame, anova: pd.DataFrame, columns: dict) -> tuple[dict, int]:
    """For each printed row, the ANOVA row that matches most of its cells."""
    mapping, total = {}, 0
    for _, r in t7.iterrows():
        best, score = None, -1
        for cand in anova.index:
            s = sum(compare(r[c], _value(anova, cand, col))[1] == "match"
                    for c, col in columns.items() if r[c] != "")
            if s > score:
                best, score = cand, s
        mapping[r["source"]] = best
        total += score
    return mapping, total


def table7_eq16(inp: PaperInputs, od_printed: np.ndarray, od_recomputed: np.ndarray) -> tuple[Section, ResponseSurface]:
    sec = Section("Eq. 16, Table 7 and §3.3.1: the quadratic model of OD")
    model = fit_od_model(inp, od_printed)
    anova = anova_table(model)
    stats = fit_statistics(model)
    f = inp.factors
    sec.add("Full quadratic model of the printed OD column of Table 6, least squares in coded "
            "units (statsmodels OLS), converted to actual units with the coding inferred from "
            "Table 5: " + ", ".join(f"{x.name} = {x.centre:g} ± {x.half_range:g}" for x in f) + ".",
            "Coded: `" + model.equation(actual=False) + "`",
            "Actual: `" + model.equation(actual=True) + "`")
    # ---- Eq. 16
    eq = inp.text["eq16"]
    act = model.actual_coefficients()
    expl = {}
    for _, r in eq.iterrows():
        term = r["term"]
        c = check("eq16", f"{term} (printed {r['term_as_printed']})", "coefficient", r["coefficient"],
                  float(act[term]))
        sec.checks.append(c)
        if c["status"] == "mismatch":
            expl[(c["row"], c["column"])] = "rounding of a coefficient that ends in 5 in the third decimal" \
                if abs(abs(float(act[term]) * 100) % 1 - 0.5) < 0.02 else ""
    n_ok = sum(c["status"] == "match" for c in sec.checks)
    sec.add(f"Eq. 16 against the recomputed actual-unit coefficients: {n_ok} of {len(eq)} match "
            "at the printed two decimals. Eq. 16 is the OD model (its left side says θ), in actual "
            "units, with the letters A, B, C standing for the factors B, C, F. That the printed "
            "coefficients follow confirms the inferred Box–Behnken levels.")
    if n_ok < len(eq):
        sec.add("Coefficients that do not match:", mismatch_lines(sec.checks, expl))
    # ---- Table 7
    t7 = inp.text["table7"]
    literal = []
    for _, r in t7.iterrows():
        for c, col in PRINTED_COLUMNS.items():
            if r[c] == "":
                continue
            literal.append(check("table7", r["source"], c, r[c], _value(anova, _row_name(r["source"]), col)))
    n_lit = sum(c["status"] == "match" for c in literal)
    mapping, _ = _best_mapping(t7, anova, SWAPPED)
    relab = []
    for _, r in t7.iterrows():
        row = mapping[r["source"]]
        for c, col in SWAPPED.items():
            if r[c] == "":
                continue
            relab.append(check("table7_relabelled", f"{row} (printed {r['source']})",
                               f"{col} (printed {c})", r[c], _value(anova, row, col)))
    n_rel = sum(c["status"] == "match" for c in relab)
    sec.checks += literal + relab
    sec.add("Recomputed ANOVA (partial sums of squares, Design-Expert layout):",
            md_table(anova, floatfmt=".4g"))
    moved = {k: v for k, v in mapping.items() if _row_name(k) != v}
    labels = {_row_name(k) for k in mapping}
    lost = [r for r in anova.index if r not in labels and r in model.term_names]
    unprinted = [r for r in anova.index if r not in mapping.values()]
    sec.add(f"Table 7 read as printed: {n_lit} of {len(literal)} cells match (table `table7` in "
            "checks.csv). The printed headers 'Mean Square' and 'Quadratic Sum' are swapped "
            "(Model: 1.22 / 9 = 0.1355 is SS / df = MS), and the row labels are shifted: matching "
            "each printed row to the recomputed row it agrees with best gives "
            + ", ".join(f"printed '{k}' = {v}" for k, v in moved.items()) +
            f". With headers swapped and rows relabelled so, {n_rel} of {len(relab)} cells match "
            f"(table `table7_relabelled`). So the printed label column lacks {', '.join(lost) or 'nothing'}, "
            "the labels below them moved up, and these recomputed rows have no printed "
            "counterpart: " + ", ".join(f"{r} (SS {anova.loc[r, 'Sum of Squares']:.4f} on "
                                        f"{anova.loc[r, 'df']:.0f} df)" for r in unprinted) + ".")
    lit_expl = {}
    for c, rc in zip(literal, [r for r in relab]):
        if c["status"] == "mismatch":
            lit_expl[(c["row"], c["column"])] = (
                f"the printed number is the recomputed {rc['row'].split(' (')[0]} / "
                f"{rc['column'].split(' (')[0]} ({rc['computed']:.4g}, {rc['status']}): "
                "swapped header and/or shifted row label")
    sec.add("Table 7 as printed, cell by cell where it does not match:",
            mismatch_lines(literal, lit_expl))
    bad = [c for c in relab if c["status"] == "mismatch"]
    if bad:
        sec.add("Cells still not matching after relabelling:", mismatch_lines(bad, {}))
    # ---- §3.3.1
    rv = inp.text["reported_values"].set_index("quantity")["value"]
    fs = [("R2 of the OD model", "r2"), ("adjusted R2", "adj_r2"), ("predicted R2", "pred_r2"),
          ("adequate precision", "adeq_precision")]
    s331 = [check("s3.3.1", q, "value", rv[q], stats[k]) for q, k in fs]
    s331.append(check("s3.3.1", "model p value", "value", rv["model p value"],
                      float(anova.loc["Model", "p-value"])))
    sec.checks += s331
    sec.add("§3.3.1 fit statistics, printed / recomputed: " + "; ".join(
        f"{c['row']} {c['published']} / {c['computed']:.5g} ({c['status']})" for c in s331) +
        f". Also: Std. Dev. {stats['std_dev']:.4f}, C.V. {stats['cv_pct']:.2f} %, PRESS "
        f"{stats['press']:.4f}. Adequate precision is Design-Expert's (max ŷ − min ŷ)/√(p·MS_res/n).")
    # ---- the same model on recomputed ODs
    m2 = fit_od_model(inp, od_recomputed)
    s2 = fit_statistics(m2)
    a2 = anova_table(m2)
    sec.add("For contrast, the same model fitted to the ODs recomputed from the angles: R² "
            f"{s2['r2']:.4f}, adjusted {s2['adj_r2']:.4f}, predicted {s2['pred_r2']:.4f}, adequate "
            f"precision {s2['adeq_precision']:.2f}, lack of fit p = {a2.loc['Lack of Fit', 'p-value']:.3g}; "
            "`" + m2.equation(actual=True) + "`.")
    return sec, model
