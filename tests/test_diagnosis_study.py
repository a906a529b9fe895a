"""The study's rates (refdem.diagnosis.study.summarise) count what the loop decided: the first
effect it added after the refits chose, not only the calibrated point's leader."""
import numpy as np
import pandas as pd
import pytest

from refdem.diagnosis.study import Case, summarise


def test_rates_follow_the_effect_the_loop_added():
    case = Case("cohesion", "cohesion", {}, ())
    rows = pd.DataFrame([
        # the leader at the calibrated point right, added, fixed
        dict(case="cohesion", first="cohesion", verdict="likely missing", added="cohesion",
             p0=1e-4, rms_z0=3.0, p_final=0.4, rms_z_final=1.0, dem_runs=10),
        # the leader wrong, the second look's refit chose cohesion: right by the loop, not locally
        dict(case="cohesion", first="rolling_law", verdict="cannot tell with these measurements",
             added="cohesion", p0=1e-4, rms_z0=3.0, p_final=0.2, rms_z_final=1.2, dem_runs=20),
        # a wrong effect added
        dict(case="cohesion", first="wall_friction", verdict="not indicated", added="wall_friction",
             p0=1e-4, rms_z0=3.0, p_final=0.01, rms_z_final=2.0, dem_runs=30),
        # nothing added
        dict(case="cohesion", first="cohesion", verdict="cannot tell with these measurements", added=None,
             p0=1e-4, rms_z0=3.0, p_final=1e-4, rms_z_final=3.0, dem_runs=40),
    ])
    r = summarise(rows, [case]).iloc[0]
    assert r.right_first_rate == pytest.approx(0.25)
    assert r.added_right_rate == pytest.approx(0.5)
    assert r.added_wrong_rate == pytest.approx(0.25)
    assert r.fixed_rate == pytest.approx(0.5)
    assert r.mean_dem_runs == pytest.approx(25.0)


def test_negative_control_false_alarm_is_an_added_effect():
    case = Case("negative control", None, {}, (), expect="nothing missing")
    rows = pd.DataFrame([dict(case="negative control", false_alarm=f, p0=p, dem_runs=1)
                         for f, p in ((False, 0.5), (True, 0.01), (False, 0.02), (False, 0.3))])
    r = summarise(rows, [case]).iloc[0]
    assert r.false_alarm_rate == pytest.approx(0.25)
    assert r.nothing_missing_rate == pytest.approx(0.5)
    assert np.isnan(r.p0_uniformity_p)          # too few draws to judge the p-values' spread


def test_negative_control_p_values_are_checked_for_uniformity():
    """Under the null the lack-of-fit p is uniform: evenly spread p's pass, p's piled up near 0
    (a noise model that is too small for the engine's seed noise) fail."""
    case = Case("negative control", None, {}, (), expect="nothing missing")

    def uniformity(ps):
        rows = pd.DataFrame([dict(case="negative control", false_alarm=False, p0=p, dem_runs=1) for p in ps])
        return summarise(rows, [case]).iloc[0].p0_uniformity_p

    assert uniformity((np.arange(20) + 0.5) / 20) > 0.5
    assert uniformity(np.linspace(0.001, 0.2, 20)) < 1e-6


def test_fits_after_counts_the_lack_of_fit_apart_from_the_halving():
    """A right effect added whose refit passes the lack-of-fit test but whose RMS z cannot halve
    (the data began at 1.6 standard errors; a fitting model sits near 1) fits, yet is not
    "fixed"; the mean RMS z after is taken over the draws that added the right effect."""
    case = Case("polydispersity", "polydispersity", {}, ())
    rows = pd.DataFrame([
        dict(case="polydispersity", first="polydispersity", verdict="likely missing", added="polydispersity",
             p0=1e-3, rms_z0=1.6, p_final=0.3, rms_z_final=0.95, dem_runs=10),      # fits, not halved
        dict(case="polydispersity", first="polydispersity", verdict="likely missing", added="polydispersity",
             p0=1e-4, rms_z0=2.4, p_final=0.5, rms_z_final=0.85, dem_runs=10),      # fits and halved
        dict(case="polydispersity", first="cohesion", verdict="likely missing", added="cohesion",
             p0=1e-4, rms_z0=2.0, p_final=0.2, rms_z_final=0.5, dem_runs=10),       # wrong effect
    ])
    r = summarise(rows, [case]).iloc[0]
    assert r.fixed_rate == pytest.approx(1 / 3)
    assert r.fits_after_rate == pytest.approx(2 / 3)
    assert r.mean_rms_z0 == pytest.approx(2.0)
    assert r.mean_rms_z_final_right == pytest.approx(0.9)


def test_as_good_as_truth_counts_a_final_fit_within_one_of_the_truths_chi2():
    case = Case("cohesion", "cohesion", {}, ())
    common = dict(case="cohesion", first="cohesion", verdict="likely missing", p0=1e-4, rms_z0=3.0,
                  rms_z_final=1.3, dem_runs=1, dof_final=5)
    rows = pd.DataFrame([
        dict(common, added="cohesion", p_final=0.02, chi2_final=15.9, chi2_truth=14.9),   # as good (p < 0.05)
        dict(common, added="cohesion", p_final=0.01, chi2_final=21.1, chi2_truth=17.4),   # short of the truth
        dict(common, added="wall_friction", p_final=0.3, chi2_final=5.0, chi2_truth=9.0), # wrong effect
    ])
    r = summarise(rows, [case]).iloc[0]
    assert r.as_good_as_truth_rate == pytest.approx(1 / 3)
    assert r.fits_after_rate == 0.0


def test_model_seeds_fixed_or_drawn_per_draw():
    """``fixed``: one set for every draw (the model's seed error shared by all draws);
    ``per-draw``: each draw its own, never a laboratory seed (those start at 10,000)."""
    from refdem.diagnosis.study import FIXED_MODEL_SEEDS, model_seeds_for

    assert model_seeds_for(0, "fixed") == model_seeds_for(7, "fixed") == FIXED_MODEL_SEEDS
    drawn = [model_seeds_for(j) for j in range(20)]                # per-draw, the default
    assert all(len(s) == 3 for s in drawn)
    flat = [x for s in drawn for x in s]
    assert len(set(flat)) == len(flat) and max(flat) < 10_000
    assert model_seeds_for(3, (5, 6)) == (5, 6)
    with pytest.raises(ValueError, match="valid: 'fixed', 'per-draw'"):
        model_seeds_for(0, "random")
    with pytest.raises(ValueError, match="below 10,000"):
        model_seeds_for(0, (10_001,))


def test_a_study_draws_its_model_seeds_and_plots_the_null_p_values(tmp_path, monkeypatch):
    """run_study hands each draw its design of model seeds, records them, names the design in
    summary.md and draws the negative controls' p-values against the uniform (p_values.png);
    the draws themselves are stood in for here (the real ones: docs/diagnosis/study.md)."""
    from refdem.diagnosis import study

    seen = []

    def fake_case(case, draw, *, model_seeds, **kw):
        seeds = study.model_seeds_for(draw, model_seeds)
        seen.append(seeds)
        return {"case": case.name, "draw": draw, "model_seeds": " ".join(map(str, seeds)),
                "p0": (draw + 0.5) / 6, "false_alarm": False, "first": None, "verdict": "nothing missing",
                "p_final": (draw + 0.5) / 6, "dem_runs": 1}

    monkeypatch.setattr(study, "run_case", fake_case)
    cases = [Case("negative control", None, {}, (), expect="nothing missing")]
    summary = study.run_study(tmp_path, draws=6, cases=cases, store=object(), progress=None,
                              model_seeds="per-draw")
    assert len(set(seen)) == 6
    assert pd.read_csv(tmp_path / "runs.csv").model_seeds.nunique() == 6
    assert "model seeds drawn anew in each draw" in (tmp_path / "summary.md").read_text()
    assert (tmp_path / "p_values.png").stat().st_size > 10_000
    assert summary.iloc[0].p0_uniformity_p > 0.5


def test_fresh_seeds_meet_no_model_or_laboratory_seed():
    from refdem.diagnosis.study import fresh_seeds_for, laboratory_seeds, model_seeds_for

    model = {s for j in range(333) for s in model_seeds_for(j)}
    fresh = [s for j in range(333) for s in fresh_seeds_for(j)]
    assert len(set(fresh)) == len(fresh) and not model & set(fresh)
    assert max(fresh) < min(laboratory_seeds(0))
    assert fresh_seeds_for(0, "fixed") == fresh_seeds_for(9, "fixed") == (2001, 2002, 2003)
    # more fresh seeds reuse the first three's runs, and still meet no other seed
    nine = [fresh_seeds_for(j, m=9) for j in range(333)]
    assert all(n[:3] == fresh_seeds_for(j) for j, n in enumerate(nine))
    flat = [s for n in nine for s in n]
    assert len(set(flat)) == len(flat) and not model & set(flat) and max(flat) < 10_000


def test_a_draw_judged_at_fresh_seeds(tmp_path):
    """``fresh=True``: a real stand-in draw's first and last calibrated points judged at
    fresh seeds — a p-value each, the loop's decisions untouched (the same draw without it
    gives the same row), and the summary's rates of both tests."""
    import dataclasses

    import refdem.diagnosis.standins  # noqa: F401
    from refdem.campaign import RunStore
    from refdem.diagnosis import study

    case = next(c for c in study.standin_cases() if c.name == "cohesion, funnel only")
    case = dataclasses.replace(case, points=case.points + study.standin_cases()[1].points[3:5])
    store = RunStore(tmp_path / "runs.sqlite", durable=False)
    plain = study.run_case(case, 0, store=store)
    judged = study.run_case(case, 0, store=store, fresh=True)
    assert 0 < judged["p0_fresh"] <= 1 and 0 < judged["p_final_fresh"] <= 1
    same = [k for k in plain if k != "wall_s"]
    assert pd.Series({k: judged[k] for k in same}).equals(pd.Series({k: plain[k] for k in same}))
    control = Case("control", None, {}, (), expect="nothing missing")
    rows = pd.DataFrame([{**judged, "case": "control", "false_alarm": False}] * 5)
    s = summarise(rows, [control]).iloc[0]
    assert s.fresh_rejection_rate == float(judged["p0_fresh"] < 0.05)


def test_a_close_runner_up_refitted_replaces_a_wrong_first_addition(tmp_path):
    """docs/diagnosis/study.md, "A runner-up close behind the leader": the stand-ins' hidden
    cohesion, draw 53 of the study.  Refitting the leader alone (``close_z=0``) the loop adds
    wall friction first, then cohesion; with the rule (the default) the runner-up's refit is
    run beside it at step 0 and cohesion alone is added — in fewer model runs."""
    import refdem.diagnosis.standins  # noqa: F401
    from refdem.campaign import RunStore
    from refdem.diagnosis import study

    case = next(c for c in study.standin_cases() if c.name == "cohesion")
    store = RunStore(tmp_path / "runs.sqlite", durable=False)
    alone = study.run_case(case, 53, store=store, close_z=0)
    rule = study.run_case(case, 53, store=store)
    assert alone["added"] == "wall_friction,cohesion"
    assert rule["added"] == "cohesion" and rule["p_final"] > 0.05
    assert rule["dem_runs"] < alone["dem_runs"]
