"""How often each claim of the stand-in loop tests holds, over independent seed sets.

    python scripts/loop_test_rates.py hidden_cohesion [--sets 11] [--cohesion 2e4]
    python scripts/loop_test_rates.py absorbed        [--sets 11] [--cohesion 3e4]
    python scripts/loop_test_rates.py wall_friction   [--sets 11]
    python scripts/loop_test_rates.py negative        [--sets 11]
    python scripts/loop_test_rates.py rival_resolved  [--sets 11] [--cohesion 2e4]
    python scripts/loop_test_rates.py polydispersity  [--sets 11] [--cohesion 0.4]   (the spread)
    python scripts/loop_test_rates.py jacobian        [--sets 11]   (tests/test_diagnosis_jacobian.py)
    python scripts/loop_test_rates.py next_test       [--sets 11] [--cohesion 0.3]  (the wall's μ_s)

tests/test_diagnosis_loop.py checks the diagnosis loop on one noise draw (laboratory seeds
1–5, model seeds 1001–1003).  A claim that holds for that draw but only for half of the others
is a coin flip, not a regression check; this script runs each test's scenario on set 0 (the
test's own seeds) and on sets 1, 2, … (laboratory seeds 1 + 100k …, model seeds 1001 + 100k …)
and prints, per claim, in how many sets it held.  The tests assert the claims that hold in
(nearly) every set and quote these counts in their docstrings.  About 10 s a set.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_diagnosis_loop as T  # noqa: E402 - the tests' own scenario helpers

from refdem.diagnosis import get_effect  # noqa: E402
from refdem.diagnosis.diagnose import CANNOT_TELL, LIKELY, NOT_INDICATED, second_look  # noqa: E402


def hidden_cohesion(tmp: Path, c: float) -> dict:
    """test_hidden_cohesion_is_found_and_added: funnel ×3 and cylinder ×6."""
    truth = T.cohesion_truth(c)
    meas, pred, inv = T.investigate_hidden(T.FUNNEL + T.CYLINDER, truth, tmp, max_steps=2)
    cmp0, diag0, _ = inv.steps[0]
    lead = diag0.ranked()[0]
    h = inv.history()
    return {"lack of fit p < 0.05": cmp0.lof.p_value < 0.05,
            "cohesion ranks first, Holm p < 0.05": lead.effect == "cohesion" and lead.p_adjusted < 0.05,
            "calibrated point: not 'not indicated'": diag0.verdicts["cohesion"] != NOT_INDICATED,
            "calibrated point: 'likely missing'": diag0.verdicts["cohesion"] == LIKELY,
            "the loop adds cohesion first": len(inv.steps) > 1 and inv.steps[1][2] == "cohesion",
            "RMS z halves": bool(h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]),
            "χ² within 1 of the truth's": T.fits_as_well_as_truth(inv, pred, truth),
            "estimate within 30 %": abs(inv.steps[-1][0].spec.values()["soil_soil.cohesion_energy_density"] / c - 1) < 0.3}


def absorbed(tmp: Path, c: float) -> dict:
    """test_effect_absorbed_by_the_calibration_...: funnel ×3 and drum ×4."""
    truth = T.cohesion_truth(c)
    meas, pred, inv = T.investigate_hidden(T.FUNNEL + T.DRUM_SPEEDS, truth, tmp, max_steps=1)
    cmp0, diag0, _ = inv.steps[0]
    chosen = [t for t in inv.trials if t.chosen]
    undecided = dataclasses.replace(diag0, verdicts={**diag0.verdicts, "cohesion": CANNOT_TELL})
    look = second_look(cmp0, undecided, predictor=pred, effects=[get_effect("cohesion")], progress=None)
    h = inv.history()
    return {"lack of fit p < 0.05": cmp0.lof.p_value < 0.05,
            "calibrated point: 'cannot tell'": diag0.verdicts["cohesion"] == CANNOT_TELL,
            "second look from the start nominates cohesion": look is not None and look.indicated[:1] == ["cohesion"],
            "the loop adds cohesion": [t.effect for t in chosen] == ["cohesion"]
            and len(inv.steps) > 1 and inv.steps[1][2] == "cohesion",
            "added from the start point": bool(chosen) and chosen[0].source == "start point",
            "final p > 0.05": bool(h.p_value.iloc[-1] > 0.05),
            "RMS z halves": bool(h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]),
            "χ² within 1 of the truth's": T.fits_as_well_as_truth(inv, pred, truth)}


def rival_resolved(tmp: Path, c: float) -> dict:
    """test_rival_explanations_name_the_measurement_that_separates_them: the hidden-cohesion
    data (funnel ×3, cylinder ×6) at the calibrated point; where cohesion and a rival fit about
    equally well ("cannot tell"), the suggested point is measured (the same laboratory seeds)
    and the diagnosis run again."""
    truth = T.cohesion_truth(c)
    points = T.FUNNEL + T.CYLINDER
    meas = T.synthetic(points, truth)
    pred = T.predictor_for(meas, tmp)
    cmp = T.compare(meas, T.base_spec(), predictor=pred, progress=None)
    diag = T.diagnose(cmp, predictor=pred, progress=None, look_from_start=False)
    out = {"calibrated point: 'likely missing'": diag.verdicts["cohesion"] == LIKELY,
           "cohesion among rivals": "cohesion" in diag.rivals}
    if "cohesion" in diag.rivals and "cohesion" in diag.suggested_points:
        pt = diag.suggested_points["cohesion"]
        meas2 = T.synthetic(points + [(pt.experiment, dict(pt.conditions), pt.observable)], truth)
        (tmp / "2").mkdir()
        pred2 = T.predictor_for(meas2, tmp / "2")
        cmp2 = T.compare(meas2, T.base_spec(), predictor=pred2, progress=None)
        diag2 = T.diagnose(cmp2, predictor=pred2, progress=None, look_from_start=False, suggest=False)
        out["rivals: suggested point measured, then 'likely missing'"] = diag2.verdicts["cohesion"] == LIKELY
        out["rivals: ... and ranked first"] = diag2.ranked()[0].effect == "cohesion"
        others = [a for e, a in diag2.refit_aic.items() if e != "cohesion"]
        out["rivals: ... cohesion's χ² + 2k > 2 below every other"] = \
            diag2.refit_aic["cohesion"] < min(others) - 2.0
        out["rivals: the suggestion separates cohesion from its rival"] = \
            any(f"and {r} can mimic" in diag.suggestions["cohesion"] for r in diag.rivals if r != "cohesion")
    return out


#: the drum at four speeds (the polydispersity scenario; ``--drum-speeds`` changes them)
DRUM_SPEEDS = T.DRUM_SPEEDS


def polydispersity(tmp: Path, spread: float) -> dict:
    """test_hidden_polydispersity_is_found_and_added: cylinder ×6 and the drum at four speeds
    (``--drum-speeds``), a uniform radius spread hidden (``--cohesion`` is read as the spread)."""
    truth = T.hidden("polydispersity", {"size.relative_spread": spread})
    meas, pred, inv = T.investigate_hidden(T.CYLINDER + DRUM_SPEEDS, truth, tmp, max_steps=2)
    cmp0, diag0, _ = inv.steps[0]
    lead = diag0.ranked()[0]
    h = inv.history()
    got = inv.steps[-1][0].spec.values()["size.relative_spread"]
    return {"lack of fit p < 0.05": cmp0.lof.p_value < 0.05,
            "polydispersity ranks first, Holm p < 0.05": lead.effect == "polydispersity" and lead.p_adjusted < 0.05,
            "calibrated point: 'likely missing'": diag0.verdicts["polydispersity"] == LIKELY,
            "calibrated point: not 'not indicated'": diag0.verdicts["polydispersity"] != NOT_INDICATED,
            "the loop adds polydispersity first": len(inv.steps) > 1 and inv.steps[1][2] == "polydispersity",
            "RMS z halves": bool(h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]),
            "χ² within 1 of the truth's": T.fits_as_well_as_truth(inv, pred, truth),
            "estimate within 30 %": abs(got / spread - 1) < 0.3}


def wall_friction(tmp: Path, _c: float) -> dict:
    """test_hidden_wall_friction: cylinder ×6 and funnel ×3, soil–steel μ_s 0.2 (not 0.8)."""
    truth = T.base_spec().with_values({"soil_wall.friction": 0.2})
    meas = T.synthetic(T.CYLINDER + T.FUNNEL, truth)
    pred = T.predictor_for(meas, tmp)
    cmp = T.compare(meas, T.base_spec(), predictor=pred, progress=None)
    diag = T.diagnose(cmp, predictor=pred, progress=None, suggest=False)
    lead = diag.ranked()[0]
    return {"lack of fit p < 0.05": cmp.lof.p_value < 0.05,
            "wall friction ranks first, Holm p < 0.05": lead.effect == "wall_friction" and lead.p_adjusted < 0.05,
            "calibrated point: 'likely missing'": diag.verdicts["wall_friction"] == LIKELY}


def negative(tmp: Path, _c: float) -> dict:
    """test_negative_control_nothing_missing: all three tests, nothing hidden (frictions off)."""
    meas = T.synthetic(T.FUNNEL + T.CYLINDER + T.DRUM, T.base_spec().with_values(
        {"soil_soil.friction": 0.95, "soil_soil.rolling_friction": 0.42}))
    pred = T.predictor_for(meas, tmp)
    cmp = T.compare(meas, T.base_spec(), predictor=pred, progress=None)
    diag = T.diagnose(cmp, predictor=pred, progress=None, suggest=False)
    return {"lack of fit p > 0.05": cmp.lof.p_value > 0.05,
            "nothing missing": bool(diag.nothing_missing),
            "no effect 'likely missing'": all(v != LIKELY for v in diag.verdicts.values())}


def jacobian(tmp: Path, c: float) -> dict:
    """tests/test_diagnosis_jacobian.py::test_refit_starts_from_the_diagnosis_jacobian_...:
    the cohesion scenario investigated twice, refits seeded ("auto") and not."""
    truth = T.cohesion_truth(c)
    meas = T.synthetic(T.FUNNEL + T.CYLINDER, truth)
    runs, final, added = {}, {}, {}
    for jac in ("auto", "finite-difference"):
        (tmp / jac).mkdir()
        pred = T.predictor_for(meas, tmp / jac)
        inv = T.investigate(meas, T.base_spec(), predictor=pred, max_steps=2, progress=None, jacobian=jac)
        added[jac] = len(inv.steps) > 1 and inv.steps[1][2] == "cohesion"
        runs[jac] = dict(pred.runs_used)
        final[jac] = inv.steps[-1][0]
    k = "soil_soil.cohesion_energy_density"
    return {"both add cohesion": added["auto"] and added["finite-difference"],
            "the same first calibration": runs["auto"]["calibration"] == runs["finite-difference"]["calibration"],
            "auto's refits cost fewer runs": runs["auto"].get("refit", 0) < runs["finite-difference"].get("refit", 0),
            "auto costs fewer runs in all": sum(runs["auto"].values()) < sum(runs["finite-difference"].values()),
            "the estimates within 30 %": abs(final["auto"].spec.values()[k] / final["finite-difference"].spec.values()[k] - 1) < 0.3,
            "auto's χ² within 2 of finite differences'": final["auto"].lof.chi2 <= final["finite-difference"].lof.chi2 + 2.0,
            "refit runs, auto / finite differences": runs["auto"].get("refit", 0) / max(runs["finite-difference"].get("refit", 0), 1),
            "all runs, auto / finite differences": sum(runs["auto"].values()) / sum(runs["finite-difference"].values()),
            "χ², auto − finite differences": float(final["auto"].lof.chi2 - final["finite-difference"].lof.chi2)}


def next_test(tmp: Path, mu: float) -> dict:
    """test_a_model_that_fits_is_told_where_to_measure_next: funnel ×3 and drum ×2 with a
    smoother wall (soil–steel μ_s ``mu``) hidden; where the model fits, wall friction's best
    next test and, as a control, the candidate where it would show least, each measured alone."""
    from refdem.diagnosis import statistics
    from refdem.diagnosis.candidates import _candidate_sensitivities, default_candidates

    truth = T.smooth_wall(mu)
    meas, cmp, diag = T.fits_with_hidden(tmp, T.FUNNEL + T.DRUM, truth)
    if diag is None:
        return {"the model fits (p > 0.05)": False}
    rows = diag.next_tests[diag.next_tests.effect == "wall_friction"]
    row = rows.loc[rows.separation.idxmax()]
    best = diag.next_test_points["wall_friction"]
    cands = default_candidates(cmp.measurements)
    from refdem.diagnosis.diagnose import probes_for

    pr = next(p for p in probes_for(cmp.spec, [get_effect("wall_friction")]))
    cand, n, _ = _candidate_sensitivities(diag, ["wall_friction"], cands, T.predictor_for(meas, tmp),
                                       probes=[pr])
    amp = [row["size"] - row["null"] if nm == row.parameter else 0.0 for nm in pr.names]
    worst_label = statistics.separating_point("wall_friction", None, cand, amplitude=amp).table.label.iloc[-1]
    worst = next(p for p in cands if p.label() == worst_label)
    out = {"the model fits (p > 0.05)": True, "best test is a lifted cylinder": best.experiment == "StandinCylinder",
           "predicted separation, best": float(row.separation)}
    for name, pt in (("best", best), ("least-separating", worst)):
        cmp2 = T.compare_with(meas, pt, truth, tmp / name)
        out[f"measured at the {name} test: no longer fits"] = cmp2.lof.p_value < 0.05
    return out


SCENARIOS = {"jacobian": (jacobian, 2.0e4), "hidden_cohesion": (hidden_cohesion, 2.0e4), "absorbed": (absorbed, 3.0e4),
             "rival_resolved": (rival_resolved, 2.0e4), "polydispersity": (polydispersity, 0.4),
             "wall_friction": (wall_friction, 0.0), "negative": (negative, 0.0),
             "next_test": (next_test, 0.3)}


def _show(v) -> str:
    return ("yes" if v else "no") if isinstance(v, (bool, np.bool_)) else f"{v:.3g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", choices=sorted(SCENARIOS))
    ap.add_argument("--sets", type=int, default=11, help="seed sets, the test's own first (default 11)")
    ap.add_argument("--cohesion", type=float, default=None,
                    help="SJKR energy density hidden, J/m³ (polydispersity: the relative radius "
                         "spread; next_test: the wall's μ_s; default: the test's)")
    ap.add_argument("--drum-speeds", default=None,
                    help="polydispersity: the drum's rpm, comma-separated (default 5,10,20,30)")
    a = ap.parse_args(argv)
    if a.drum_speeds:
        global DRUM_SPEEDS
        DRUM_SPEEDS = T.drum_at(a.drum_speeds.split(","))
    run, c = SCENARIOS[a.scenario]
    c = a.cohesion if a.cohesion is not None else c
    lab0, model0 = T.synthetic.__defaults__, T.SEEDS_MODEL
    held: dict[str, list[bool]] = {}
    for k in range(a.sets):
        if k:
            T.synthetic.__defaults__ = (tuple(1 + 100 * k + i for i in range(len(lab0[0]))),)
            T.SEEDS_MODEL = tuple(1001 + 100 * k + i for i in range(len(model0)))
        with tempfile.TemporaryDirectory() as d:
            r = run(Path(d), c)
        T.synthetic.__defaults__, T.SEEDS_MODEL = lab0, model0
        print(f"set {k}: " + ", ".join(f"{n}: {_show(v)}" for n, v in r.items()), flush=True)
        for n, v in r.items():
            held.setdefault(n, []).append(v)
    what = (f", radius spread {c:g}" if a.scenario == "polydispersity" else
            f", the wall's μ_s {c:g}" if a.scenario == "next_test" else
            f", cohesion {c:g} J/m³" if c else "")
    print(f"\n{a.scenario}{what}, {a.sets} seed sets (set 0: the test's seeds)")
    for n, v in held.items():
        if isinstance(v[0], (bool, np.bool_)):
            print(f"  {n:48s} {sum(map(bool, v)):3d} of {len(v)}   (set 0: {_show(v[0])})")
        else:   # a measured number: its median and range
            print(f"  {n:48s} median {np.median(v):.3g}, {min(v):.3g} to {max(v):.3g}   (set 0: {_show(v[0])})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
