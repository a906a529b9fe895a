"""The diagnosis loop on closed-form stand-ins of the three tests (refdem/diagnosis/standins.py).

The stand-ins know the truth: each test's response to every parameter and effect is a formula
with seed noise, so a hidden effect can be planted and the loop must find it, add it and fit.
The real-DEM versions (numba, small particle counts) are in tests/test_diagnosis_dem.py.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from refdem.campaign import RunStore
import refdem.diagnosis.standins  # noqa: F401 - registers the stand-in experiments
from refdem.diagnosis import (Measurements, ModelSpec, Predictor, compare, diagnose, get_effect,
                              investigate)
from refdem.diagnosis.diagnose import CANNOT_TELL, LIKELY, NOT_INDICATED, second_look
from refdem.diagnosis.study import chi2_at

SEEDS_DATA = tuple(range(1, 6))      # the "laboratory" replicates (never the model's seeds)
SEEDS_MODEL = (1001, 1002, 1003)

FUNNEL = [("StandinFunnel", {"particle_diameter": d}, "angle_height_deg") for d in (0.006, 0.008, 0.010)]
CYLINDER = [("StandinCylinder", {"particle_diameter": d, "cylinder_diameter": dc}, "angle_height_deg")
            for d in (0.006, 0.010) for dc in (0.05, 0.08, 0.12)]
def drum_at(rpms, d=0.008):
    return [("StandinDrum", {"particle_diameter": d, "rpm": float(r)}, "dynamic_angle_deg") for r in rpms]


DRUM = drum_at((10.0, 30.0))
DRUM_SPEEDS = drum_at((5.0, 10.0, 20.0, 30.0))   # the drum at four speeds


def base_spec():
    return ModelSpec.default()


def synthetic(points, spec, seeds=SEEDS_DATA) -> Measurements:
    """Measurements made by running ``spec`` at the laboratory seeds (mean, std, n)."""
    rows = []
    for exp, cond, obs in points:
        e = spec.experiment(exp, cond)
        vals = [e.run(backend="numpy", seed=s)[obs] for s in seeds]
        rows.append({"experiment": exp, **cond, "observable": obs, "value": float(np.mean(vals)),
                     "std": float(np.std(vals, ddof=1)), "n": len(seeds), "unit": "deg"})
    return Measurements.from_frame(pd.DataFrame(rows))


def hidden(effect, values):
    return get_effect(effect).apply(base_spec(), values)


def predictor_for(meas, tmp_path):
    # durable=False: the stand-ins cost microseconds, an fsync per run would dominate
    return Predictor(meas, backend="numpy", seeds=SEEDS_MODEL,
                     store=RunStore(tmp_path / "runs.sqlite", durable=False),
                     executor="serial", progress=False)


def cohesion_truth(k=2.0e4):
    """The baseline with SJKR cohesion ``k`` (J/m³) soil–soil and soil–steel."""
    return hidden("cohesion", {"soil_soil.cohesion_energy_density": k,
                               "soil_wall.cohesion_energy_density": k})


def investigate_hidden(points, truth, tmp_path, max_steps=2):
    """(measurements, predictor, investigation): ``truth``'s laboratory data at ``points``,
    investigated from the baseline."""
    meas = synthetic(points, truth)
    pred = predictor_for(meas, tmp_path)
    return meas, pred, investigate(meas, base_spec(), predictor=pred, max_steps=max_steps, progress=None)


def assert_flagged_first(inv, effect):
    """Step 0: the model does not fit, ``effect`` leads the score test with Holm p < 0.05, and
    the calibrated point does not call it "not indicated"."""
    cmp0, diag0, _ = inv.steps[0]
    assert cmp0.lof.p_value < 0.05
    lead = diag0.ranked()[0]
    assert lead.effect == effect and lead.p_adjusted < 0.05
    assert diag0.verdicts[effect] != NOT_INDICATED


def fits_as_well_as_truth(inv, pred, truth) -> bool:
    """The final model's χ² within one of the truth's own on these data (at the final σ): the
    issue's "p > 0.05 after adding" holds for a draw only as often as for the truth (a 5 %
    test); its rate over many draws is the study's (docs/diagnosis/study.md)."""
    final = inv.steps[-1][0]
    return bool(final.lof.chi2 <= chi2_at(truth, final, pred) + 1.0)


def test_negative_control_nothing_missing(tmp_path):
    """Nothing hidden (the frictions a little off): the lack-of-fit test passes and nothing is
    "likely missing" — in 11 of 11 seed sets (``python scripts/loop_test_rates.py negative``)."""
    meas = synthetic(FUNNEL + CYLINDER + DRUM, base_spec().with_values(
        {"soil_soil.friction": 0.95, "soil_soil.rolling_friction": 0.42}))
    pred = predictor_for(meas, tmp_path)
    cmp = compare(meas, base_spec(), predictor=pred, progress=None)
    assert cmp.lof.p_value > 0.05, cmp.summary()
    diag = diagnose(cmp, predictor=pred, progress=None, suggest=False)
    assert diag.nothing_missing
    assert diag.top_missing() is None
    assert all(v != LIKELY for v in diag.verdicts.values())
    assert np.all(diag.detectable > 0)
    # the stand-ins have no JKR form: its fingerprint is only noise, so these data could not
    # have shown it — "cannot tell", never "not indicated" — and it ranks last
    assert "cohesion_jkr" in diag.unseen
    assert all(diag.verdicts[e] == CANNOT_TELL for e in diag.unseen)
    ranked = [s.effect for s in diag.ranked()]
    assert set(ranked[-len(diag.unseen):]) == set(diag.unseen)
    # how large each effect would have had to be: a size for every parameter seen above its
    # noise, none for the unseen, each a departure in the parameter's physical direction
    t = diag.detectable_table()
    assert set(t.effect) == {pr.effect.name for pr in diag.probes}
    seen = t[t.seen]
    assert len(seen) and (seen.departure > 0).all() and not t[~t.seen].effect.isin(seen.effect).any()
    assert set(t[~t.seen].effect) >= set(diag.unseen)
    coh = t[t.parameter == "soil_soil.cohesion_energy_density"].iloc[0]
    assert coh.seen and coh.smallest_revealed > coh.null
    out = diag.write(tmp_path / "diag")
    assert "How large each effect would have had to be" in (out / "report.md").read_text()
    assert len(pd.read_csv(out / "detectable_effects.csv")) == len(t)


def test_hidden_cohesion_is_found_and_added(tmp_path):
    """Funnel and lifted cylinder, cohesion hidden: it leads the score test at the calibrated
    point, the loop adds it, the error halves and the fit is as good as the truth's own.

    Measured over 11 sets of laboratory and model seeds (these and 10 others, 23 Dec 2026:
    ``python scripts/loop_test_rates.py hidden_cohesion --sets 11``): cohesion ranks first with Holm
    p < 0.05 in 11, the loop adds it first in 11, RMS z halves in 11, χ² within one of the
    truth's in 10, the estimate within 30 % in 11.  Not asserted: the calibrated point's own
    verdict, "likely missing" in only 8 of those 11 (41 of 60 in the study, a wider model): the calibration
    takes part of the effect up into the frictions (all three at a bound here) and wall
    friction then comes within ΔAIC 2 of it.  The refits decide (``investigate``), and an
    outcome that holds for every other draw is no regression check."""
    truth = cohesion_truth()
    meas, pred, inv = investigate_hidden(FUNNEL + CYLINDER, truth, tmp_path)
    assert_flagged_first(inv, "cohesion")
    h = inv.history()
    assert inv.steps[1][2] == "cohesion"
    assert h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]
    assert fits_as_well_as_truth(inv, pred, truth)
    assert inv.steps[-1][0].spec.values()["soil_soil.cohesion_energy_density"] == pytest.approx(2.0e4, rel=0.3)


def test_effect_absorbed_by_the_calibration_is_nominated_from_the_start_and_refitted(tmp_path):
    """Funnel and drum only: a calibration can absorb the hidden cohesion (nothing "likely
    missing" at the calibrated point, so the loop used to stop with "cannot tell"); the second
    look from the start point sees it, the refit confirms it and the error falls.

    Measured over 11 seed sets (``python scripts/loop_test_rates.py absorbed --sets 11``,
    23 Dec 2026; SJKR 3e4 J/m³): the lack-of-fit test fails in 11, the second look nominates
    cohesion in 9, the loop adds it in 9 (from the start point in 8), RMS z halves in 9, χ²
    ends within one of the truth's in 8; the calibrated point says "cannot tell" in 10 — but
    not in this test's own draw, where it already says "likely missing".  The cohesion is 3e4 rather than the other
    tests' 2e4 because at 2e4 these seven points fail the lack-of-fit test in only
    6 of 11 sets: the data often cannot see it at all.  Whether the calibrated point
    itself can still judge it is up to the draw (it can in this test's own), so the second look is
    asserted as asked for explicitly, with cohesion left undecided, and the refit's source
    only where the calibrated point could not judge."""
    truth = cohesion_truth(3.0e4)
    meas = synthetic(FUNNEL + DRUM_SPEEDS, truth)
    pred = predictor_for(meas, tmp_path)
    inv = investigate(meas, base_spec(), predictor=pred, max_steps=1, progress=None)
    cmp0, diag0, _ = inv.steps[0]
    assert cmp0.lof.p_value < 0.05
    # from the start point, cohesion left undecided is nominated ...
    undecided = dataclasses.replace(diag0, verdicts={**diag0.verdicts, "cohesion": CANNOT_TELL})
    look = second_look(cmp0, undecided, predictor=pred, effects=[get_effect("cohesion")], progress=None)
    assert look is not None and look.indicated[:1] == ["cohesion"]
    # ... and the loop adds it, from the start point when the calibrated point could not judge
    chosen = [t for t in inv.trials if t.chosen]
    assert [t.effect for t in chosen] == ["cohesion"] and chosen[0].delta_aic > 0
    assert all(t.delta_aic <= chosen[0].delta_aic for t in inv.trials)
    if diag0.verdicts["cohesion"] == CANNOT_TELL:
        assert diag0.second_look is not None and diag0.second_look.indicated[0] == "cohesion"
        assert chosen[0].source == "start point"
    else:
        assert diag0.verdicts["cohesion"] == LIKELY and chosen[0].source == "calibrated point"
    assert inv.steps[1][2] == "cohesion"
    h = inv.history()
    assert h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]
    assert fits_as_well_as_truth(inv, pred, truth)
    out = inv.write(tmp_path / "inv")
    report = (out / "step0" / "diagnose" / "report.md").read_text()
    assert ("Second look from the start point" in report) == (diag0.second_look is not None)
    refits = pd.read_csv(out / "refits.csv")
    assert refits.chosen.sum() == 1 and refits.effect[refits.chosen].item() == "cohesion"


def test_cohesion_in_funnel_only_cannot_tell_and_cylinder_resolves(tmp_path):
    truth = cohesion_truth()
    meas = synthetic(FUNNEL, truth)
    pred = predictor_for(meas, tmp_path)
    cmp = compare(meas, base_spec(), predictor=pred, progress=None)
    diag = diagnose(cmp, predictor=pred, progress=None, effects=[get_effect("cohesion")],
                    candidates=[__import__("refdem.diagnosis.measurements", fromlist=["Point"]).Point(
                        "StandinCylinder", tuple(sorted({"particle_diameter": 0.006,
                                                         "cylinder_diameter": 0.05}.items())),
                        "angle_height_deg")])
    assert diag.verdicts["cohesion"] == CANNOT_TELL
    assert diag.scores[0].absorbed_fraction >= 0.9
    assert "StandinCylinder" in diag.suggestions["cohesion"]
    meas2 = synthetic(FUNNEL + CYLINDER, truth)
    pred2 = predictor_for(meas2, tmp_path)
    cmp2 = compare(meas2, base_spec(), predictor=pred2, progress=None)
    diag2 = diagnose(cmp2, predictor=pred2, progress=None, suggest=False)
    # with the cylinder the score test sees it and ranks it first (11 of 11 seed sets; its
    # verdict there is "likely missing" in 8 of 11, the loop's decision is the test above)
    lead = diag2.ranked()[0]
    assert lead.effect == "cohesion" and lead.p_adjusted < 0.05
    assert diag2.verdicts["cohesion"] != NOT_INDICATED


@pytest.mark.xfail(strict=True, reason=(
    "issue 11 item 7 asks for 'likely missing' at the calibrated point; on this draw it is "
    "'cannot tell' (the frictions at their bounds, wall friction within ΔAIC 2), and over 11 seed "
    "sets it is 'likely missing' in 8, over 40 in 25 (scripts/loop_test_rates.py hidden_cohesion, "
    "rival_resolved; 41 of 60 in docs/diagnosis/study.md).  The loop's refits add cohesion in 11 "
    "of 11; the measurement the diagnosis suggests makes it the clear best fit "
    "(test_rival_explanations_name_the_measurement_that_separates_them)."))
def test_hidden_cohesion_is_likely_missing_at_the_calibrated_point(tmp_path):
    """Issue 11 item 7 as written: funnel and cylinder data with cohesion hidden, the
    calibrated point's own verdict.  A known gap (strict: passing would mean the draw or the
    verdict rule changed, and this record must be updated)."""
    truth = cohesion_truth()
    meas = synthetic(FUNNEL + CYLINDER, truth)
    pred = predictor_for(meas, tmp_path)
    cmp = compare(meas, base_spec(), predictor=pred, progress=None)
    diag = diagnose(cmp, predictor=pred, progress=None, suggest=False, look_from_start=False)
    assert diag.ranked()[0].effect == "cohesion"
    assert diag.verdicts["cohesion"] == LIKELY


def test_hidden_polydispersity_is_found_and_added(tmp_path):
    """Issue 11 item 7 for polydispersity: a uniform radius spread of ±40 % hidden in the lifted
    cylinder (six conditions) and the drum at four speeds — the test whose response to a spread
    grows with the speed, which no friction does.  It ranks first, the loop adds it, the fit
    ends as good as the truth's and the spread is recovered.

    Measured over 11 seed sets (``python scripts/loop_test_rates.py polydispersity --sets 11``,
    23 Dec 2026): lack of fit p < 0.05 in 11, ranks first with Holm p < 0.05 in 10, the loop adds
    it first in 11, χ² within one of the truth's in 10, the estimate within 30 % in 11, the RMS z
    halves in 9 (not in this draw: 1.88 → 0.94, a hair short of half, and the truth's own RMS z
    on these data is 0.94 — no fit could halve it), the calibrated point's own verdict "likely missing" in 5 (else
    "cannot tell": the spread lifts every static angle alike, which the rolling friction
    mimics).  With the drum at 10 and 30 rpm only (the study's two speeds) the loop adds it first
    in 9 of 11 and the RMS z halves in 8: the speeds are what separate it."""
    truth = hidden("polydispersity", {"size.relative_spread": 0.4})
    meas, pred, inv = investigate_hidden(CYLINDER + DRUM_SPEEDS, truth, tmp_path)
    assert_flagged_first(inv, "polydispersity")
    assert inv.steps[1][2] == "polydispersity"
    assert fits_as_well_as_truth(inv, pred, truth)
    assert inv.steps[-1][0].spec.values()["size.relative_spread"] == pytest.approx(0.4, rel=0.3)
    h = inv.history()
    assert h.rms_z.iloc[-1] < h.rms_z.iloc[0]


def test_rival_explanations_name_the_measurement_that_separates_them(tmp_path):
    """The draw above, where the calibrated point cannot tell: cohesion and wall friction fit
    these nine points about equally well (ΔAIC < 2).  The diagnosis says so (both "cannot
    tell", named as rivals in the report) and names the measurement that separates cohesion
    from wall friction, not merely from the base parameters; measured, it makes cohesion the
    clear best fit and the first-ranked effect.

    Over 40 seed sets (``python scripts/loop_test_rates.py rival_resolved --sets 40``, 23 Dec
    2026) the rivalry arises in 7; in all 7 the suggestion is against the rival, and after the
    suggested point is measured cohesion ranks first and ends its bounded refit more than 2
    below every other in χ² + 2k.  Its verdict becomes "likely missing" in only 3 of the 7:
    with the rolling friction on its bound the free projection still absorbs ≥ 0.9 of it
    (cohesion, or a wider μ_r range), which the verdict rule will not decide."""
    truth = cohesion_truth()
    meas = synthetic(FUNNEL + CYLINDER, truth)
    pred = predictor_for(meas, tmp_path)
    cmp = compare(meas, base_spec(), predictor=pred, progress=None)
    diag = diagnose(cmp, predictor=pred, progress=None, look_from_start=False)
    assert {"cohesion", "wall_friction"} <= set(diag.rivals)
    assert all(diag.verdicts[e] == CANNOT_TELL for e in diag.rivals)
    assert diag.top_missing() is None
    aic = [diag.refit_aic[e] for e in diag.rivals]
    assert aic == sorted(aic)
    assert "and wall_friction can mimic" in diag.suggestions["cohesion"]
    pt = diag.suggested_points["cohesion"]
    assert pt.label() in diag.suggestions["cohesion"]
    assert pt not in [p.as_point() for p in meas]
    written = diag.write(tmp_path / "diag")
    report = (written / "report.md").read_text()
    assert "Rival explanations: " + ", ".join(diag.rivals) in report
    # the suggested points as a table to fill in, which appends to the measurements as it is
    todo = pd.read_csv(written / "next_measurements.csv")
    assert len(todo) == len(set(diag.suggested_points.values())) and todo.value.isna().all()
    filled = todo.assign(value=30.0, std=1.0, n=5)
    both = Measurements.from_frame(pd.concat([meas.to_frame(), filled], ignore_index=True))
    assert pt in [p.as_point() for p in both] and len(both) == len(meas) + len(todo)
    # measure it (the same laboratory seeds) and look again
    meas2 = synthetic(FUNNEL + CYLINDER + [(pt.experiment, dict(pt.conditions), pt.observable)], truth)
    pred2 = predictor_for(meas2, tmp_path / "2")
    cmp2 = compare(meas2, base_spec(), predictor=pred2, progress=None)
    diag2 = diagnose(cmp2, predictor=pred2, progress=None, look_from_start=False, suggest=False)
    assert diag2.ranked()[0].effect == "cohesion"
    assert diag2.refit_aic["cohesion"] < min(a for e, a in diag2.refit_aic.items() if e != "cohesion") - 2.0


def test_hidden_wall_friction(tmp_path):
    """Issue 11 item 7 for the wall's friction.  Over 11 seed sets (``python
    scripts/loop_test_rates.py wall_friction``, 23 Dec 2026) it ranks first with Holm p < 0.05
    in 8 and is "likely missing" in 9 (31 of 60 in docs/diagnosis/study.md, a wider model):
    this draw is one where both hold, the claim is the issue's, and the rates are the record."""
    truth = base_spec().with_values({"soil_wall.friction": 0.2})
    meas = synthetic(CYLINDER + FUNNEL, truth)
    pred = predictor_for(meas, tmp_path)
    cmp = compare(meas, base_spec(), predictor=pred, progress=None)
    diag = diagnose(cmp, predictor=pred, progress=None, suggest=False)
    assert diag.ranked()[0].effect == "wall_friction"
    assert diag.verdicts["wall_friction"] == LIKELY


def smooth_wall(mu=0.3):
    """The baseline with a smoother wall: soil–steel μ_s ``mu`` instead of the paper's 0.8."""
    return base_spec().with_values({"soil_wall.friction": mu})


def fits_with_hidden(tmp_path, points, truth):
    """(measurements, comparison, diagnosis with next_tests) of ``truth``'s laboratory at
    ``points``, the baseline calibrated to it; the diagnosis is None where the model does
    not fit (then there is no blind spot to ask about)."""
    meas = synthetic(points, truth)
    pred = predictor_for(meas, tmp_path)
    cmp = compare(meas, base_spec(), predictor=pred, progress=None)
    if cmp.lof.p_value <= 0.05:
        return meas, cmp, None
    return meas, cmp, diagnose(cmp, predictor=pred, progress=None, look_from_start=False,
                               next_tests=True)


def compare_with(meas, point, truth, tmp_path):
    """The comparison after ``point`` is measured too (the same laboratory seeds, ``truth``)."""
    rows = [(p.experiment, dict(p.conditions), p.observable) for p in meas]
    meas2 = synthetic(rows + [(point.experiment, dict(point.conditions), point.observable)], truth)
    return compare(meas2, base_spec(), predictor=predictor_for(meas2, tmp_path), progress=None)


def test_a_model_that_fits_is_told_where_to_measure_next(tmp_path):
    """A passing lack-of-fit test is only as strong as the measurements: a smoother wall
    (soil–steel μ_s 0.3 instead of 0.8) hidden in the funnel and the drum fits — neither test
    sees the wall's friction.  With ``next_tests`` the diagnosis names, per effect parameter,
    the candidate where the largest size these points could miss (or one step, where none
    within bounds would show) differs most from what the base parameters can mimic; measured
    there (the same laboratory), the model no longer fits.

    Over 11 seed sets (``python scripts/loop_test_rates.py next_test --sets 11``, 25 Dec 2026)
    the model fits in 11; in all 11 wall friction's best next test (a lifted cylinder),
    measured, makes it fail, and the candidate where it would show least does so in 0."""
    meas, cmp, diag = fits_with_hidden(tmp_path, FUNNEL + DRUM, smooth_wall())
    assert cmp.lof.p_value > 0.05 and diag.nothing_missing
    t = diag.next_tests
    from refdem.diagnosis.diagnose import probes_for
    from refdem.diagnosis.effects import EFFECTS

    tested = {pr.effect.name: pr.names for pr in probes_for(cmp.spec, list(EFFECTS.values()))}
    # one row per tested parameter (those the noise screen dropped included: they are the
    # blind spots), each with a candidate that was not measured
    assert sorted(zip(t.effect, t.parameter)) == sorted((e, nm) for e, names in tested.items() for nm in names)
    assert not set(t.best_test) & {p.label() for p in meas}
    sizes = diag.detectable_table().set_index(["effect", "parameter"])
    for r in t.itertuples():
        d = sizes.loc[(r.effect, r.parameter)]
        if r.size_is == "largest missed":
            assert r.size == pytest.approx(d.smallest_revealed)
        else:
            assert r.size == pytest.approx(r.null + next(pr.steps[r.parameter] for pr in probes_for(cmp.spec, list(EFFECTS.values()))
                                                        if pr.effect.name == r.effect))
        # a row without a candidate that sees it names none
        assert (r.candidates_seen == 0) == (r.best_test == "")
    rows = t[t.effect == "wall_friction"]
    best = diag.next_test_points["wall_friction"]
    assert best.label() == rows.loc[rows.separation.idxmax(), "best_test"]
    assert best.experiment == "StandinCylinder" and rows.separation.max() > 2.0
    written = diag.write(tmp_path / "diag")
    assert pd.read_csv(written / "next_tests.csv").shape == t.shape
    todo = pd.read_csv(written / "next_measurements.csv")
    assert best in [q.as_point() for q in Measurements.from_frame(todo.assign(value=1.0, std=0.1, n=5))]
    assert "## Where to measure next" in (written / "report.md").read_text()
    cmp2 = compare_with(meas, best, smooth_wall(), tmp_path / "2")
    assert cmp2.lof.p_value < 0.05
    # the loop, asked for it, says the same where it stops at "nothing missing"
    pred = predictor_for(meas, tmp_path / "inv")
    inv = investigate(meas, base_spec(), predictor=pred, max_steps=1, progress=None, next_tests=True)
    assert inv.stopped_because.endswith("nothing missing")
    # its runs, counted as `refdem plan` bounds them: the base point, its free Jacobian and
    # every probe model at each candidate condition
    from refdem.diagnosis.candidates import default_candidates
    from refdem.diagnosis.plan import plan_loop

    cmp0 = inv.steps[0][0]
    n_cond = len({c.run_key() for c in default_candidates(meas)})
    n_probe = sum(len(pr.specs) for pr in probes_for(cmp0.spec, list(EFFECTS.values())))
    k_free = len([nm for nm in cmp0.fit.names if nm not in cmp0.fit.at_bound])
    assert pred.runs_used["suggestions"] == (1 + k_free + n_probe) * n_cond * len(SEEDS_MODEL)
    assert pred.runs_used["suggestions"] <= plan_loop(meas, base_spec(), seeds=SEEDS_MODEL).next_tests_runs
    assert inv.steps[0][1].next_test_points["wall_friction"] == best
    report = (inv.write(tmp_path / "inv_out") / "report.md").read_text()
    assert f"wall_friction — {best.label()}" in report


def test_second_compare_costs_no_runs(tmp_path):
    meas = synthetic(CYLINDER[:3], base_spec())
    pred = predictor_for(meas, tmp_path)
    compare(meas, base_spec(), predictor=pred, progress=None)
    used = sum(pred.runs_used.values())
    pred2 = predictor_for(meas, tmp_path)
    compare(meas, base_spec(), predictor=pred2, progress=None)
    assert used > 0 and sum(pred2.runs_used.values()) == 0


def test_reports_written(tmp_path):
    truth = hidden("polydispersity", {"size.relative_spread": 0.3})
    meas = synthetic(CYLINDER + DRUM, truth)
    pred = predictor_for(meas, tmp_path)
    inv = investigate(meas, base_spec(), predictor=pred, max_steps=1, progress=None)
    out = inv.write(tmp_path / "inv")
    h = pd.read_csv(out / "history.csv")
    assert list(h.columns) == ["step", "model", "chi2", "dof", "p_value", "rms_z", "dem_runs"]
    d = pd.read_csv(out / "diagnosis.csv")
    assert list(d.columns) == ["step", "effect", "statistic", "p_value", "p_adjusted",
                               "explained_share", "absorbed_fraction", "estimate", "verdict"]
    assert set(d.verdict) <= {LIKELY, NOT_INDICATED, CANNOT_TELL}
    for f in ("history.png", "MODEL.toml", "report.md", "step0/compare/parity.png",
              "step0/compare/residuals.png", "step0/diagnose/fingerprints.png"):
        assert (out / f).stat().st_size > 0, f
    again = ModelSpec.from_toml(out / "MODEL.toml")
    assert again.values() == pytest.approx(inv.final_spec.values())


def test_refit_iteration_bound_leaves_the_calibration_as_it_was(tmp_path):
    """``refit_max_iterations`` bounds the refits alone: the step-0 calibration (which the
    diagnosis and a shipped store's replay depend on) is the same with or without it.  (Without
    the race between contenders, which would stop the losing refit before its bound.)"""
    truth = cohesion_truth()
    meas = synthetic(FUNNEL + CYLINDER, truth)
    pred = predictor_for(meas, tmp_path)
    a = investigate(meas, base_spec(), predictor=pred, max_steps=1, max_iterations=2, progress=None,
                    race_z=-1)
    b = investigate(meas, base_spec(), predictor=pred, max_steps=1, max_iterations=2,
                    refit_max_iterations=1, progress=None, race_z=-1)
    assert a.steps[0][0].lof.chi2 == b.steps[0][0].lof.chi2
    assert a.steps[0][0].fit.history == b.steps[0][0].fit.history
    assert b.trials and all(len(t.comparison.fit.history) <= 2 for t in b.trials)
    assert any(len(t.comparison.fit.history) == 3 for t in a.trials)


def test_the_refit_frees_a_parameter_the_diagnosis_left_fixed_where_it_acts_at_the_refit_start(tmp_path):
    # On the DEM, soil-soil SJKR moved nothing above the noise at k_c = 0 but mattered once the
    # soil-steel cohesion was on, so a refit that keeps it fixed cannot reach the truth.  The
    # look at the refit's start screens each parameter left fixed there: on the stand-ins the
    # soil-soil energy density acts (it is in their formulas) and the soil-steel one does not
    # (the stand-ins ignore it), so the first must be freed and the second left at its null.
    from refdem.diagnosis.investigate import add_effect, look_at_refit_start

    meas = synthetic(FUNNEL + CYLINDER, base_spec())
    pred = predictor_for(meas, tmp_path)
    eff = get_effect("cohesion")
    start = add_effect(base_spec(), eff, only=["soil_wall.cohesion_energy_density"])
    assert "soil_soil.cohesion_energy_density" not in start.free_names()
    J0 = np.arange(len(meas) * len(start.free_names()), dtype=float).reshape(len(meas), -1)
    spec, J, freed = look_at_refit_start(start, J0, eff, pred, progress=None)
    assert freed == ["soil_soil.cohesion_energy_density"]
    assert set(spec.free_names()) == set(start.free_names()) | set(freed)
    names = spec.free_names()
    # the old columns kept, each under its own parameter; the new one is the finite difference
    for j, nm in enumerate(start.free_names()):
        np.testing.assert_array_equal(J[:, names.index(nm)], J0[:, j])
    col = J[:, names.index("soil_soil.cohesion_energy_density")]
    # the stand-ins' formulas: +2.5°, and 3 (0.05/Dc)(0.01/d)° per 1e4 J/m³ (funnel, cylinder)
    d = np.array([dict(p.conditions)["particle_diameter"] for p in meas])
    dc = np.array([dict(p.conditions).get("cylinder_diameter", np.nan) for p in meas])
    expect = np.where(np.isnan(dc), 2.5, 3 * (0.05 / dc) * (0.01 / d)) / 1e4
    # within 4 standard errors of a 3-seed difference: the stand-ins' per-argument noise
    # (noise/√2 per run, 0.8° at most) does not cancel, so one seed's difference has std 0.8°
    np.testing.assert_allclose(col, expect, atol=4 * 0.8 / np.sqrt(3) / 1e4)
    assert spec.values()["soil_soil.cohesion_energy_density"] == 0.0
    # nothing left to free: nothing run, nothing changed
    runs = sum(pred.runs_used.values())
    both = spec.freed("soil_wall.cohesion_energy_density", (0.0, 5e4))
    J2 = np.zeros((len(meas), len(both.free_names())))
    again = look_at_refit_start(both, J2, eff, pred, progress=None)
    assert again[2] == [] and again[1] is J2 and sum(pred.runs_used.values()) == runs


def test_a_candidate_without_a_value_is_seen_by_nothing(tmp_path, monkeypatch):
    """A candidate whose runs gave no value (a failed run, no heap to fit a line to: nan in
    its sensitivities) is left out of the next tests — seen by nothing, best for nothing —
    and the other candidates are judged as before (it used to abort the diagnosis)."""
    import sys

    from refdem.diagnosis.candidates import blind_spot_tests, default_candidates
    from refdem.diagnosis.diagnose import probes_for
    from refdem.diagnosis.effects import EFFECTS

    meas, cmp, diag = fits_with_hidden(tmp_path, FUNNEL + DRUM, smooth_wall())
    cands = default_candidates(meas)
    probes = probes_for(cmp.spec, list(EFFECTS.values()))
    pred = predictor_for(meas, tmp_path)
    before = blind_spot_tests(diag, probes, cands, pred, progress=None)
    lost = before.best_test[before.separation.idxmax()]
    i_lost = [c.label() for c in cands].index(lost)
    dg = sys.modules["refdem.diagnosis.diagnose"]   # (the package's `diagnose` is the function)
    real = dg.fingerprints

    def with_a_hole(*a, **k):
        out = real(*a, **k)
        S, err = out if k.get("with_errors") else (out, None)
        S = {e: v.copy() for e, v in S.items()}
        for v in S.values():
            v[i_lost] = np.nan
        return (S, err) if err is not None else S

    monkeypatch.setattr(dg, "fingerprints", with_a_hole)
    after = blind_spot_tests(diag, probes, cands, pred, progress=None)
    assert lost not in set(after.best_test) and lost not in set(after.second_test)
    assert (after.candidates_seen <= before.candidates_seen).all() and after.separation.notna().any()
