"""The per-size response surfaces at the paper's optimum, the stated errors, and the
optimum that seeks the measured angle at every size at once."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from refdoe.anova import fit_statistics
from refdoe.checks import check
from refdoe.desirability import target
from refdoe.optimize import optimise_desirability, optimise_responses
from refdoe.paper.climb import relative_error
from refdoe.paper.inputs import ANGLES, SIZES, PaperInputs
from refdoe.paper.section import Section, md_table, mismatch_lines
from refdoe.plots import contour_plot
from refdoe.rsm import ResponseSurface, fit_response_surface


def size_models(inp: PaperInputs) -> dict[str, ResponseSurface]:
    t6 = inp.num["table6"]
    x = t6[["B", "C", "F"]].astype(float)
    return {s: fit_response_surface(x, t6[a], factors=inp.factors, order=2, response=f"angle {s}")
            for s, a in zip(SIZES, ANGLES)}


def _least_spread(models) -> float:
    g = np.linspace(-1, 1, 21)
    pts = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    pred = np.column_stack([m.predict(pts) for m in models.values()])
    return float((pred.max(axis=1) - pred.min(axis=1)).min())


def _point_table(models, x_coded, phys) -> pd.DataFrame:
    rows = {}
    for s, m in models.items():
        iv = m.predict_intervals(x_coded[None, :]).iloc[0]
        rows[s.replace("mm", " mm")] = {"predicted angle": iv["mean"], "95% PI low": iv["pi_low"],
                                        "95% PI high": iv["pi_high"],
                                        "error Eq.13 %": float(relative_error(phys, iv["mean"])),
                                        "error vs measured %": 100 * abs(iv["mean"] - phys) / phys}
    return pd.DataFrame.from_dict(rows, orient="index")


def optimum_section(inp: PaperInputs, od_model: ResponseSurface, out_dir: Path) -> Section:
    sec = Section("The paper's optimum on the per-size surfaces, and the optimum for 36.99° at every size")
    f = inp.factors
    opt = inp.optimum_actual
    xo = np.array([fac.to_coded(opt[fac.name]) for fac in f], dtype=float)
    inside = bool(np.all(np.abs(xo) <= 1.0))
    t1 = inp.num["table1"].set_index("parameter")
    sec.add("Box–Behnken region (inferred): " + ", ".join(
        f"{fac.name} {fac.low:g}–{fac.high:g}" for fac in f) + ". The paper's optimum "
        f"(B = {opt['B']}, C = {opt['C']}, F = {opt['F']}) is coded "
        f"({xo[0]:+.3f}, {xo[1]:+.3f}, {xo[2]:+.3f}): "
        + ("inside the cube of the design" + (
            " (" + ", ".join(f"{fac.name} near its {'high' if v > 0 else 'low'} edge"
                             for fac, v in zip(f, xo) if abs(v) > 0.9) + ")"
            if np.any(np.abs(xo) > 0.9) else "") + ", at distance "
           f"{np.linalg.norm(xo):.3f} from the centre (the Box–Behnken edge points lie at √2 = 1.414)."
           if inside else "OUTSIDE the design cube, i.e. an extrapolation of the surfaces.")
        + " The Box–Behnken region itself leaves Table 1's ranges (static friction up to "
        f"{t1.loc['Black soil–black soil static friction coefficient', 'high']:g}, soil–steel rolling "
        f"friction up to {t1.loc['Black soil–stainless steel coefficient of rolling friction', 'high']:g}) "
        f"for B > {t1.loc['Black soil–black soil static friction coefficient', 'high']:g} and "
        f"F > {t1.loc['Black soil–stainless steel coefficient of rolling friction', 'high']:g}.")
    models = size_models(inp)
    fits = pd.DataFrame({s.replace("mm", " mm"): fit_statistics(m) for s, m in models.items()}).T
    sec.add("Per-size full quadratic surfaces of the Table 6 angles (coded units):",
            md_table(fits[["r2", "adj_r2", "pred_r2", "adeq_precision", "std_dev"]], floatfmt=".4g"))
    phys = inp.measured_angle
    at_opt = _point_table(models, xo, phys)
    sec.add(f"Predicted angles at the paper's optimum with 95 % prediction intervals, and the "
            f"relative error against the measured {phys}° (Eq. 13 divides by the simulated angle; "
            "the last column divides by the measured one):", md_table(at_opt, floatfmt=".4g"))
    err = inp.text["errors_normalisation"]
    for (_, r), s in zip(err.iterrows(), SIZES):
        sec.checks.append(check("s3.3.3_errors", f"{s} after normalisation", "error_after_pct",
                                r["error_after_pct"], float(at_opt.loc[s.replace("mm", " mm"), "error Eq.13 %"])))
    for (_, r), s in zip(err.iterrows(), SIZES):
        red = float(r["error_before_pct"]) - float(r["error_after_pct"])
        sec.checks.append(check("s3.3.3_errors", f"{s} reduction", "error_reduction_pct",
                                r["error_reduction_pct"], red))
    red_all = (err["error_before_pct"].astype(float) - err["error_after_pct"].astype(float)).mean()
    rv = inp.text["reported_values"].set_index("quantity")["value"]
    sec.checks.append(check("s3.3.3_errors", "mean reduction", "error_reduction_pct",
                            rv["average error reduction"], float(red_all)))
    implied = []
    for (_, r), sz in zip(err.iterrows(), SIZES):
        z = float(r["error_after_pct"]) / 100
        row = at_opt.loc[sz.replace("mm", " mm")]
        cands = [phys / (1 + z), phys / (1 - z)]  # Eq. 13 solved for the simulated angle
        ok = [c for c in cands if row["95% PI low"] <= c <= row["95% PI high"]]
        implied.append(f"{sz.replace('mm', ' mm')}: {cands[0]:.2f}° or {cands[1]:.2f}° "
                       + ("(one inside the PI)" if ok else "(both outside the 95 % PI)"))
    sec.add("The paper's errors after normalisation came from new simulations at the optimum "
            "whose angles are not printed. Solved for the simulated angle (Eq. 13), they imply: "
            + "; ".join(implied) + ". Where both lie outside the surfaces' 95 % prediction "
            "interval, the paper's own Table 6 surfaces contradict the stated error. The "
            "reductions (before − after) and their mean are arithmetic on the printed numbers and "
            "are checked as such; the 'before' errors (at each size's own optimum) cannot be "
            "recomputed, as those optima are not printed.")
    sec.add("§3.3.3 cells that do not match:", mismatch_lines(
        sec.checks, {(c["row"], c["column"]): "the surfaces fitted to Table 6 predict another angle "
                     "at the optimum than the paper's verification runs gave (see the PI above)"
                     for c in sec.checks if c["column"] == "error_after_pct"}))
    od_opt = float(od_model.predict(xo[None, :])[0])
    # OD value a 36.95/36.99 angle would have at every size
    Y = inp.num["table6"][ANGLES].astype(float)
    d_t = {t: float(np.prod(((t - Y.min()) / (Y.max() - Y.min())).to_numpy()) ** (1 / 6))
           for t in (phys, inp.target_angle_333)}
    od_max = optimise_responses({"OD": od_model}, lambda p: -p["OD"], n_starts=15, seed=1)
    sec.add(f"OD model at the paper's optimum: {od_opt:.3f}. OD grows with every angle (Eq. 15), "
            f"so maximising it drives all angles up (the OD model's maximum in the cube is "
            f"{-od_max.objective:.3f} at coded ({', '.join(f'{v:+.2f}' for v in od_max.coded)})); "
            "'optimised with a target angle of 36.95°' (§3.3.3) has no direct meaning for OD. If "
            "the target is read as the OD of 36.95° (36.99°) at every size, it is "
            f"{d_t[inp.target_angle_333]:.3f} ({d_t[phys]:.3f}); the paper's point, at "
            f"{od_opt:.3f}, is on neither contour. How the paper reached its optimum cannot be "
            "recovered from the text.")
    # ---- the optimum for 36.99 at all sizes
    goals = {s: target(float(models[s].y.min()), phys, float(models[s].y.max())) for s in SIZES}
    ds = optimise_desirability(models, goals, n_starts=40, seed=2)
    ls = optimise_responses(models, lambda p: sum((v - phys) ** 2 for v in p.values()),
                            n_starts=40, seed=3)
    tab = pd.DataFrame({"paper's optimum": list(xo) + [opt[n] for n in "BCF"],
                        "Derringer–Suich (target 36.99°)": list(ds.coded) + list(ds.actual),
                        "least squares to 36.99°": list(ls.coded) + list(ls.actual)},
                       index=[f"{n} coded" for n in "BCF"] + [f"{n} actual" for n in "BCF"])
    sec.add("Seeking 36.99° at all six sizes at once with the per-size surfaces, inside the cube: "
            "Derringer–Suich target-is-best desirabilities (limits: each size's observed range in "
            "Table 6, weights 1, geometric mean), and, as a check, least squares "
            "Σ(ŷ_s − 36.99)². Multi-start bounded Nelder–Mead (40 starts, seeded).",
            md_table(tab, floatfmt=".4g"))
    pt = _point_table(models, ds.coded.to_numpy(), phys)
    pt["desirability d"] = ds.responses["d"].to_numpy()
    sec.add(f"At the desirability optimum (overall D = {ds.desirability:.3f}; at the paper's point "
            f"D = {float(np.prod([goals[s](at_opt.loc[s.replace('mm', ' mm'), 'predicted angle']) for s in SIZES]) ** (1 / 6)):.3f}):",
            md_table(pt, floatfmt=".4g"),
            f"Least squares: RMS deviation {np.sqrt(ls.objective / 6):.3f}° against "
            f"{np.sqrt(((at_opt['predicted angle'] - phys) ** 2).mean()):.3f}° at the paper's point. "
            f"The six surfaces never agree: over a 21³ grid of the cube, the spread "
            f"max_s ŷ_s − min_s ŷ_s is at least {_least_spread(models):.2f}°, so no single parameter "
            "set puts every size at 36.99°.")
    # ---- contour plots like Figs. 7–8
    marks = {"paper": (xo[0], xo[2])}
    p7 = contour_plot(od_model, "B", "F", out_dir / "contour_od_BF.png", fixed={"C": 0.0},
                      title="OD model, B × F at C = 0.37 (cf. Fig. 7)", marks=marks)
    p8 = contour_plot(od_model, "C", "F", out_dir / "contour_od_CF.png", fixed={"B": 0.0},
                      title="OD model, C × F at B = 1.25 (cf. Fig. 8)", marks={"paper": (xo[1], xo[2])})
    sec.figures += [p7.name, p8.name]
    sec.add("Response-surface contours of the OD model like the paper's Figs. 7 (BF) and 8 (CF), "
            "the third factor at its centre, the paper's optimum projected as a star, design points "
            "in the plane as dots:", f"![OD, B × F]({p7.name})", f"![OD, C × F]({p8.name})")
    return sec
