"""The OD column of Table 6 recomputed from its angle columns (Eqs. 14–15)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from refdoe.checks import check, compare
from refdoe.od import od_values
from refdoe.paper.explain import explain, input_range
from refdoe.paper.inputs import ANGLES, PaperInputs, half_units, rounding_draws
from refdoe.paper.section import Section, md_table, mismatch_lines

ALTERNATIVES = [("column", "geometric"), ("column", "arithmetic"),
                ("global", "geometric"), ("global", "arithmetic")]


def table6_od(inp: PaperInputs) -> tuple[Section, np.ndarray, str]:
    """The section, the recomputed OD of the alternative the paper used, and its name."""
    sec = Section("Table 6: OD from the angle columns (Eqs. 14–15)")
    t6n, t6t = inp.num["table6"], inp.text["table6"]
    Y = t6n[ANGLES].to_numpy(dtype=float)
    printed = t6t["OD"].tolist()
    pv = np.array([float(x) for x in printed])
    half = half_units(t6t[ANGLES])
    draws = rounding_draws(Y, half, n=2000, seed=6)
    results, counts, within, dev, ranges = {}, {}, {}, {}, {}
    for scope, mean in ALTERNATIVES:
        v = od_values(Y, scope=scope, mean=mean)
        dv = np.array([od_values(d, scope=scope, mean=mean) for d in draws])
        tol = np.array([0.5 * 10.0 ** -len(x.split(".")[1]) if "." in x else 0.5 for x in printed])
        lo, hi = dv.min(axis=0), dv.max(axis=0)
        results[(scope, mean)] = v
        ranges[(scope, mean)] = dv
        counts[(scope, mean)] = sum(compare(p, c)[1] == "match" for p, c in zip(printed, v))
        within[(scope, mean)] = int(((pv >= lo - tol) & (pv <= hi + tol)).sum())
        dev[(scope, mean)] = float(np.abs(v - pv).sum())
    # the reading the paper used: most cells consistent once the rounding of the printed
    # angles is allowed for, then the smallest total deviation
    best = max(ALTERNATIVES, key=lambda a: (within[a], -dev[a]))
    name = f"Y_min/Y_max per {'size (column)' if best[0] == 'column' else 'table (all sizes)'}, {best[1]} mean"
    alt = pd.DataFrame({f"{s}/{m}": results[(s, m)] for s, m in ALTERNATIVES},
                       index=pd.Index(t6n["run"].astype(int), name="run"))
    alt.insert(0, "printed", printed)
    sec.add("D_i = (Y_i − Y_min)/(Y_max − Y_min) (Eq. 15) and OD = (Π D_i)^(1/n) (Eq. 14) leave "
            "open whether Y_min/Y_max are taken per particle size or over the whole table, and the "
            "text says 'geometric' only through Eq. 14; all four readings were computed. Cells "
            "within the printed rounding / also allowing for the rounding of the printed angles / "
            "total |difference|: " + ", ".join(
                f"{s}/{m}: {counts[(s, m)]}, {within[(s, m)]} of {len(printed)}, {dev[(s, m)]:.3f}"
                for s, m in ALTERNATIVES) +
            f". The paper used **{name}**" + (" (Eqs. 14–15 read literally)" if best == ("column", "geometric") else "")
            + ": it reproduces the most cells once input rounding is allowed for (ties broken by "
            "the total deviation); runs 14 and 12 hold every size's minimum and maximum angle, "
            "hence OD = 0 and 1 exactly.", md_table(alt))
    v = results[best]
    dv = ranges[best]
    explanations = {}
    for i, (run, p) in enumerate(zip(t6t["run"], printed)):
        c = check("table6", run, "OD", p, float(v[i]))
        sec.checks.append(c)
        if c["status"] == "mismatch":
            why = explain(p, float(v[i]), input_range(dv[:, i]))
            alts = [f"{s}/{m} gives {results[(s, m)][i]:.3f}" for s, m in ALTERNATIVES
                    if (s, m) != best and compare(p, results[(s, m)][i])[1] == "match"]
            if alts:
                why = "; ".join(x for x in [why, "another reading matches this cell (" + ", ".join(alts) + ")"] if x)
            if not why:
                why = "not explained by rounding of the angles or by another reading of Eq. 15"
            explanations[(str(run), "OD")] = why
    sec.add("Cells that do not match (paper's reading), with the likeliest explanation:",
            mismatch_lines(sec.checks, explanations))
    t7 = inp.text["table7"].set_index("source")
    implied_pe = float(t7.loc["Pure error", "mean_square"]) - float(t7.loc["Sum", "mean_square"])
    centre = t6n.index[(t6n[["B", "C", "F"]] == 0).all(axis=1)]
    pc = t6n.loc[centre, "OD"].to_numpy()
    sec.add(f"The three centre runs ({', '.join(str(int(r)) for r in t6n.loc[centre, 'run'])}) print OD "
            f"{', '.join(t6t.loc[centre, 'OD'])} but their angles give "
            f"{', '.join(f'{x:.3f}' for x in v[centre])}. The pure-error sum of squares of the "
            f"printed centre ODs is {((pc - pc.mean()) ** 2).sum():.4f}, of the recomputed ones "
            f"{((v[centre] - v[centre].mean()) ** 2).sum():.4f}; Table 7 implies {implied_pe:.4f} (its "
            "residual SS minus its lack-of-fit SS, printed in the rows labelled 'Pure error' and "
            "'Sum' under the header 'Mean Square', see the Table 7 section), so the paper fitted its "
            "model to the printed OD column, not to ODs recomputed from the printed angles.")
    return sec, v, name
