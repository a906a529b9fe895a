"""Recompute the black-soil paper's statistics from its own published tables.

``reproduce_paper(out_dir)`` (also ``refdem reproduce-paper --out DIR``) reads the paper's
tables through :func:`refdoe.data.load_table`, recomputes every number the paper derives
from them — Table 4 from Table 3; the OD column of Table 6 from its angles (Eqs. 14–15);
Eq. 16, Table 7 and the §3.3.1 statistics from Table 6; the angles the per-size surfaces
predict at the paper's optimum against the errors of §3.3.3; the optimum that seeks the
measured 36.99° at every size — and writes

* ``DIR/report.md``: readable alone, with a Pareto chart and contour plots (PNG);
* ``DIR/checks.csv``: ``table,row,column,published,computed,difference,status``, status
  ``match`` when the difference is within the published rounding
  (:mod:`refdoe.checks`), else ``mismatch``.

Nothing is tuned to agree with the paper; where a definition is ambiguous the standard
alternatives are computed and the one that reproduces the paper is named.
"""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from refdoe.checks import frame
from refdoe.paper.climb import table5_climb
from refdoe.paper.consistency import text_section
from refdoe.paper.inputs import load_inputs
from refdoe.paper.model import table7_eq16
from refdoe.paper.od import table6_od
from refdoe.paper.optimum import optimum_section
from refdoe.paper.screening import table4

TITLE = ("Reproduction of \"Optimal Discrete Element Parameters for Black Soil Based on "
         "Multi-Objective Total Evaluation Normalized-Response Surface Method\" from its own tables")


def _summary(checks: pd.DataFrame) -> str:
    by = checks.groupby("table")["status"].value_counts().unstack(fill_value=0)
    for c in ("match", "mismatch"):
        if c not in by:
            by[c] = 0
    lines = ["| table | match | mismatch |", "|---|---|---|"]
    lines += [f"| {t} | {int(r['match'])} | {int(r['mismatch'])} |" for t, r in by.iterrows()]
    n_m = int((checks["status"] == "match").sum())
    return (f"{len(checks)} published numbers checked: {n_m} match, {len(checks) - n_m} do not "
            "(`table7` is Table 7 read as printed, `table7_relabelled` the same cells with the "
            "headers swapped and the rows relabelled as found below).\n\n" + "\n".join(lines))


def reproduce_paper(out_dir: str | Path) -> Path:
    """Write ``report.md``, ``checks.csv`` and the figures into ``out_dir``; return the
    path of ``report.md``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    inp = load_inputs()
    s4 = table4(inp, out)
    s5 = table5_climb(inp)
    s6, od_recomputed, od_name = table6_od(inp)
    od_printed = inp.num["table6"]["OD"].to_numpy(dtype=float)
    s7, od_model = table7_eq16(inp, od_printed, od_recomputed)
    so = optimum_section(inp, od_model, out)
    st = text_section(inp)
    sections = [s4, s5, s6, s7, so, st]
    checks = frame([c for s in sections for c in s.checks])
    checks.to_csv(out / "checks.csv", index=False, float_format="%.12g")
    intro = [
        f"# {TITLE}",
        "Made by `refdoe.reproduce.reproduce_paper` (`refdem reproduce-paper`). Inputs: "
        "`validation_data/paper/` (the paper's Tables 1–7 and the numbers of its text, transcribed "
        "as printed). Every derived number the paper prints is recomputed with `refdoe` "
        "(statsmodels OLS underneath) and compared in `checks.csv`; a cell *matches* when the "
        "difference is within half a unit of its last printed digit.",
        "Box–Behnken coding (not printed, inferred): centre = Table 5 level 4, half-range = "
        "Table 5 step: " + ", ".join(f"{f.name} = {f.centre:g} ± {f.half_range:g}" for f in inp.factors)
        + f". OD: the paper's reading of Eqs. 14–15 is {od_name}.",
        "## Summary", _summary(checks),
    ]
    text = "\n\n".join(intro + [s.markdown() for s in sections]) + "\n"
    path = out / "report.md"
    path.write_text(text, encoding="utf-8")
    return path
