"""Table 4 (Plackett–Burman % contributions and ranks) recomputed from Table 3."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from refdoe.checks import check
from refdoe.designs import plackett_burman
from refdoe.paper.explain import explain, input_range
from refdoe.paper.inputs import ANGLES, PB_COLUMNS, REAL, SIZES, PaperInputs, half_units, rounding_draws
from refdoe.paper.section import Section, md_table, mismatch_lines
from refdoe.plots import pareto_chart
from refdoe.screening import dummy_error_test, effects


def _pct(design: pd.DataFrame, y: np.ndarray) -> np.ndarray:
    """% contributions of A–F, vectorised over rounding draws (rows of y)."""
    x = design.to_numpy(dtype=float)
    fact = ~np.all(x == 0, axis=1)
    eff = (y[:, fact] @ x[fact][:, :6]) / (fact.sum() / 2)
    ss = fact.sum() * eff ** 2 / 4
    sst = ((y - y.mean(axis=1, keepdims=True)) ** 2).sum(axis=1, keepdims=True)
    return 100 * ss / sst


def _single_cell_search(design: pd.DataFrame, y: np.ndarray, published: np.ndarray):
    """The single angle of Table 3 whose change brings the six contributions closest to
    ``published``: (run number, value, max |difference|)."""
    grid = np.round(np.arange(10.0, 40.0, 0.01), 2)
    best = (0, float("nan"), np.inf)
    for i in range(len(y)):
        ys = np.repeat(y[None, :], len(grid), axis=0)
        ys[:, i] = grid
        dev = np.abs(_pct(design, ys) - published[None, :]).max(axis=1)
        k = int(np.argmin(dev))
        if dev[k] < best[2]:
            best = (i + 1, float(grid[k]), float(dev[k]))
    return best


def table4(inp: PaperInputs, out_dir: Path) -> Section:
    sec = Section("Table 4 from Table 3: Plackett–Burman contributions")
    t3, t4 = inp.num["table3"], inp.text["table4"].set_index("parameter")
    design = t3[PB_COLUMNS].astype(float)
    fact_rows = design[(design != 0).any(axis=1)].to_numpy()
    pb = plackett_burman(11, n_runs=12).to_numpy()
    same_rows = sorted(map(tuple, fact_rows)) == sorted(map(tuple, pb))
    orth = float(np.abs(fact_rows.T @ fact_rows - 12 * np.eye(11)).max())
    sec.add(f"Table 3's 12 non-centre runs {'are' if same_rows else 'are NOT'} the 12-run "
            "Plackett–Burman design of Plackett & Burman (1946) (the 11 cyclic shifts of its "
            "generator plus a row of −1, in another run order); max |X'X − 12 I| = "
            f"{orth:g} (columns orthogonal), each column balanced. Run 2 is the centre point.",
            "Method: effect = mean(+1) − mean(−1) over the 12 factorial runs, SS = 12·effect²/4, "
            "% contribution = SS / corrected total SS of all 13 runs (centre point included) — "
            "Design-Expert's definition. Alternatives tried: the total over the 12 factorial runs "
            "only, and the sum of the six real SS; only the Design-Expert definition reproduces "
            "the printed cells (see the table below).")
    half = half_units(inp.text["table3"][ANGLES])
    rows, alt, sig = {}, {}, {}
    contributions = {}
    explanations = {}
    for j, (s, col) in enumerate(zip(SIZES, ANGLES)):
        y = t3[col].to_numpy(dtype=float)
        eff = effects(design, y)
        test = dummy_error_test(eff)
        contributions[s.replace("mm", " mm")] = eff.loc[PB_COLUMNS + ["Curvature"], "pct_contribution"]
        draws = _pct(design, rounding_draws(y, half[:, j], n=2000, seed=j))
        yf = y[(design != 0).any(axis=1).to_numpy()]
        ss = eff.loc[REAL, "sum_of_squares"]
        alt[s] = {"SST of 12 runs": 100 * ss / ((yf - yf.mean()) ** 2).sum(),
                  "sum of real SS": 100 * ss / ss.sum()}
        rank = test.loc[REAL, "rank"]
        for k, f in enumerate(REAL):
            pub_c = t4.loc[f, f"contribution_pct_{s}"]
            pub_r = t4.loc[f, f"rank_{s}"]
            comp = float(eff.loc[f, "pct_contribution"])
            c1 = check("table4", f, f"contribution_pct_{s}", pub_c, comp)
            c2 = check("table4", f, f"rank_{s}", pub_r, float(rank[f]))
            sec.checks += [c1, c2]
            if c2["status"] == "mismatch":
                printed_rank = pd.to_numeric(t4[f"contribution_pct_{s}"]).rank(ascending=False, method="min")
                if int(printed_rank[f]) != int(pub_r):
                    explanations[(f, c2["column"])] = (
                        f"the printed rank contradicts the printed contributions, which rank {f} "
                        f"{int(printed_rank[f])}")
            if c1["status"] == "mismatch":
                others = {f"Table 4 {g}/{t}": t4.loc[g, f"contribution_pct_{t}"]
                          for g in REAL for t in SIZES if (g, t) != (f, s)}
                explanations[(f, c1["column"])] = explain(pub_c, comp, input_range(draws[:, k]), others)
            rows[(f, s)] = (pub_c, comp, pub_r, int(rank[f]))
        sig[s] = test
    # printed vs recomputed, one table per quantity
    comp_tab = pd.DataFrame({s.replace("mm", " mm"): [f"{rows[(f, s)][0]} / {rows[(f, s)][1]:.2f}"
                                                      f" ({rows[(f, s)][2]}/{rows[(f, s)][3]})"
                                                      for f in REAL] for s in SIZES},
                            index=pd.Index(REAL, name="factor"))
    sec.add("Printed / recomputed % contribution (printed rank / recomputed rank):",
            md_table(comp_tab))
    for s, col in zip(SIZES, ANGLES):
        bad = [c for c in sec.checks if c["column"] == f"contribution_pct_{s}" and c["status"] == "mismatch"]
        if len(bad) < 3:
            continue
        pub = pd.to_numeric(t4[f"contribution_pct_{s}"]).to_numpy()
        run, value, worst = _single_cell_search(design, t3[col].to_numpy(dtype=float), pub)
        if worst > 0.5:
            why = (f"the whole {s} column disagrees ({len(bad)} cells): changing any single angle "
                   f"of Table 3's {s} column (10°–40°) reproduces the printed column at best to "
                   f"{worst:.1f} percentage points, so it is no single typo in Table 3; the printed "
                   "column probably comes from another data set or analysis")
        else:
            why = (f"the printed {s} column follows if Table 3 run {run} read {value:.2f}° "
                   f"(max deviation {worst:.3f} points): a typo in Table 3")
        for c in sec.checks:
            if c["column"].endswith(f"_{s}") and c["status"] == "mismatch":
                explanations[(c["row"], c["column"])] = why
    sec.add("Cells that do not match, with the likeliest explanation:",
            mismatch_lines(sec.checks, explanations))
    alt_tab = pd.DataFrame({s: [f"{alt[s]['SST of 12 runs'][f]:.2f} / {alt[s]['sum of real SS'][f]:.2f}"
                                for f in REAL] for s in SIZES}, index=pd.Index(REAL, name="factor"))
    sec.add("Alternative denominators (total of the 12 factorial runs / sum of the six real SS), "
            "for comparison; neither is what the paper printed:", md_table(alt_tab))
    p_tab = pd.DataFrame({s: [f"{sig[s].loc[f, 'p']:.3g}" for f in REAL] for s in SIZES},
                         index=pd.Index(REAL, name="factor"))
    sec.add("Screening significance with the five dummy factors V1–V5 as the error (F on 1 and 5 "
            "df, p below). The paper calls B, C and F significant at every size; at α = 0.05 the "
            "recomputation finds: " + "; ".join(
                f"{s.replace('mm', ' mm')}: {', '.join(f for f in REAL if sig[s].loc[f, 'p'] < 0.05) or 'none'}"
                for s in SIZES) + ".", md_table(p_tab))
    same46 = list(sig["4mm"]["rank"].sort_values().index) == list(sig["6mm"]["rank"].sort_values().index)
    sec.add(f"§3.1 says the ranking is the same at 4 mm and 6 mm: recomputed, it is "
            f"{'the same' if same46 else 'not the same'} "
            f"({', '.join(sig['4mm']['rank'].sort_values().index)} vs "
            f"{', '.join(sig['6mm']['rank'].sort_values().index)}).")
    fig = pareto_chart(contributions, out_dir / "pareto_screening.png",
                       dummies=[f"V{i}" for i in range(1, 6)] + ["Curvature"],
                       title="Plackett–Burman % contributions recomputed from Table 3 (grey: dummies, curvature)")
    sec.figures.append(fig.name)
    sec.add(f"![Pareto chart of the screening contributions]({fig.name})")
    return sec
