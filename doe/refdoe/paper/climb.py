"""Table 5 (steepest ascent) and the size trends stated for Tables 3, 5 and 6."""
from __future__ import annotations

import numpy as np
import pandas as pd

from refdoe.checks import check
from refdoe.factors import Factor
from refdoe.paper.inputs import ANGLES, SIZES, PaperInputs
from refdoe.paper.section import Section, md_table
from refdoe.steepest import first_order_coefficients, steepest_path


def relative_error(physical: float, simulated):
    """Eq. 13, zeta = (theta - theta_1) / theta_1, theta physical, theta_1 simulated (abs, %)."""
    s = np.asarray(simulated, dtype=float)
    return 100.0 * np.abs(physical - s) / s


def _size(mm: str) -> float:
    return float(mm.replace("mm", ""))


def table5_climb(inp: PaperInputs) -> Section:
    sec = Section("Table 5 and the size trends of Tables 3, 5, 6")
    t5 = inp.num["table5"]
    err = pd.DataFrame({s.replace("mm", " mm"): relative_error(inp.measured_angle, t5[a])
                        for s, a in zip(SIZES, ANGLES)},
                       index=pd.Index(t5["level"].astype(int), name="level"))
    for s, a in zip(SIZES, ANGLES):
        best = int(t5["level"].iloc[int(np.argmin(relative_error(inp.measured_angle, t5[a])))])
        sec.checks.append(check("table5", f"level of least relative error, {s}", "level", "4", best))
    sec.add("Relative error (Eq. 13, |θ − θ₁|/θ₁ with θ = 36.99° measured, θ₁ simulated, in %) "
            "of each steepest-ascent level; §3.2 says level 4 is the least at every size:",
            md_table(err, floatfmt=".2f"))
    # steepest-ascent direction implied by the screening
    t3 = inp.num["table3"]
    t2 = inp.num["table2"].set_index("symbol")
    pbf = [Factor(n, float(t2.loc[n, "low"]), float(t2.loc[n, "high"])) for n in "BCF"]
    steps = t5.iloc[1] - t5.iloc[0]
    rows = {}
    for s, a in zip(SIZES, ANGLES):
        b = first_order_coefficients(t3[list("ABCDEF")].astype(float), t3[a], columns=list("ABCDEF"))
        path = steepest_path(b, pbf, base="B", base_step=float(steps.iloc[1]), n_steps=1)
        rows[s.replace("mm", " mm")] = [path.loc[1, n] - path.loc[0, n] for n in "BCF"]
    d = pd.DataFrame(rows, index=["ΔB", "ΔC", "ΔF"]).T
    d.loc["Table 5 (printed)"] = [float(steps.iloc[i]) for i in (1, 2, 3)]
    sec.add("Steps of the path of steepest ascent (Myers & Montgomery §5.2) implied by the "
            "first-order fit of Table 3 in the Table 2 coding, with the static-friction step fixed "
            "at Table 5's 0.35, against the steps Table 5 used. The paper does not say how its "
            "steps were chosen; they do not follow the screening gradient, and the path starts at "
            "(0.2, 0.01, 0.05), not at the screening centre (0.3, 0.075, 0.075):",
            md_table(d, floatfmt=".3g"))
    # size trends
    claims = [("table3", "Table 3", "6", "10"), ("table5", "Table 5", "4", "10"),
              ("table6", "Table 6", "4", "10")]
    lines = []
    for key, label, big, small in claims:
        m = inp.num[key][ANGLES].astype(float).mean()
        mx, mn = SIZES[int(np.argmax(m.to_numpy()))], SIZES[int(np.argmin(m.to_numpy()))]
        sec.checks.append(check(f"{key}_claims", "particle size of the largest mean angle", "size_mm", big, _size(mx)))
        sec.checks.append(check(f"{key}_claims", "particle size of the smallest mean angle", "size_mm", small, _size(mn)))
        lines.append(("- MISMATCH " if (_size(mx), _size(mn)) != (float(big), float(small)) else "- ")
                     + f"{label}: the text says the angle peaks at {big} mm and is least at "
                     f"{small} mm; the run-averaged angles peak at {mx} and are least at {mn} "
                     f"(means: {', '.join(f'{v:.2f}' for v in m)}).")
    sec.add("Size trends (mean over the runs of each table; the text's statements are loose, the "
            "likeliest explanation of a mismatch is that they describe a few runs, not the table):",
            "\n".join(lines))
    return sec
