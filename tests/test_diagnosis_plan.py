"""``refdem plan``: the runs a loop will cost, counted before it runs (refdem/diagnosis/plan.py).

The plan's unit costs are checked against what the loop's own stages count on the closed-form
stand-ins (seconds): the diagnosis's sensitivities, the calibration's models, and the timed
runs being the calibration's first ones (found in the store, not computed twice).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import refdem.diagnosis.standins  # noqa: F401 - registers the stand-in experiments
from refdem.app.cli import main as cli
from refdem.campaign import RunStore
from refdem.diagnosis import Measurements, ModelSpec, Predictor, compare, diagnose, get_effect
from refdem.diagnosis.plan import plan_loop, time_conditions
from refdem.errors import InvalidParameterError

SEEDS = (1001, 1002, 1003)
POINTS = ([("StandinFunnel", {"particle_diameter": d}, "angle_height_deg") for d in (0.006, 0.010)]
          + [("StandinCylinder", {"particle_diameter": 0.006, "cylinder_diameter": dc}, obs)
             for dc in (0.05, 0.12) for obs in ("angle_height_deg", "angle_fit_deg")]
          + [("StandinDrum", {"particle_diameter": 0.008, "rpm": r}, "dynamic_angle_deg") for r in (10.0, 30.0)])
#: the conditions of POINTS: the cylinder's two observables share a run
CONDITIONS = 6


def _measurements() -> Measurements:
    truth = get_effect("cohesion").apply(ModelSpec.default(), {"soil_soil.cohesion_energy_density": 2e4,
                                                               "soil_wall.cohesion_energy_density": 2e4})
    rows = []
    for exp, cond, obs in POINTS:
        vals = [truth.experiment(exp, cond).run(backend="numpy", seed=s)[obs] for s in range(1, 6)]
        rows.append({"experiment": exp, **cond, "observable": obs, "value": float(np.mean(vals)),
                     "std": float(np.std(vals, ddof=1)), "n": 5, "unit": "deg"})
    return Measurements.from_frame(pd.DataFrame(rows))


def _predictor(meas, path):
    return Predictor(meas, backend="numpy", seeds=SEEDS, store=RunStore(path, durable=False),
                     executor="serial", progress=False)


def test_the_plan_counts_what_the_loop_runs(tmp_path):
    meas = _measurements()
    spec = ModelSpec.default()
    plan = plan_loop(meas, spec, seeds=SEEDS)
    assert (plan.points, plan.conditions, plan.seeds) == (len(POINTS), CONDITIONS, 3)
    assert plan.runs_per_model == CONDITIONS * 3
    k = len(spec.free_names())
    with _predictor(meas, tmp_path / "runs.sqlite") as pred:
        cmp = compare(meas, spec, predictor=pred, progress=None)
        # the calibration: (1 + k) models per Jacobian (the start and each accepted step), one
        # per rejected trial — so at least (1 + k) × its accepted points, in whole models
        cal = pred.runs_used["calibration"]
        assert cal % plan.runs_per_model == 0
        assert cal >= (1 + k) * len(cmp.fit.history) * plan.runs_per_model
        diag = diagnose(cmp, predictor=pred, progress=None, suggest=False)
        # the diagnosis: the calibrated point at the sensitivity seeds and one model per
        # tested effect parameter — exactly the plan's count — plus the second look from the
        # start when it is taken (here it is: the model does not fit), at most as much again
        n_probe = sum(m for _, _, m in plan.probes)
        look = diag.second_look
        assert look is not None and 0 < look.runs <= (1 + n_probe) * plan.runs_per_model
        assert pred.runs_used["sensitivities"] == (1 + n_probe) * plan.runs_per_model + look.runs
    assert {e for e, _, _ in plan.probes} == {s.effect for s in diag.scores}
    # a refit frees the effect's parameters: 1 + k + p models per accepted step
    refit = dict((e, m) for e, _, m in plan.refits)
    assert refit["cohesion"] == 1 + k + 2 and refit["rolling_law"] == 1 + k
    # every scenario's stages add up to its total, and the scenarios are ordered by cost
    totals = [runs for _, runs, _, _ in plan.totals()]
    assert totals == sorted(totals) and totals[0] > 0
    for (_, _, stages), total in zip(plan.scenarios, totals):
        assert sum(s.runs for s in stages) == total
        assert all(s.runs == s.models * plan.runs_per_model for s in stages)


def test_the_timed_runs_are_the_calibrations_first(tmp_path):
    """``--time`` runs each condition once at the start point; the calibration then finds those
    runs in the store: it computes exactly one run per condition fewer than on a fresh store
    (the stand-ins are deterministic, so both calibrations take the same path)."""
    meas = _measurements()
    spec = ModelSpec.default()
    with _predictor(meas, tmp_path / "fresh.sqlite") as pred:
        compare(meas, spec, predictor=pred, progress=None)
        fresh = pred.runs_used["calibration"]
    with _predictor(meas, tmp_path / "timed.sqlite") as pred:
        timings = time_conditions(meas, spec, predictor=pred)
        assert len(timings) == CONDITIONS and all(t > 0 for t in timings.values())
        pred.runs_used.clear()
        compare(meas, spec, predictor=pred, progress=None)
        assert pred.runs_used["calibration"] == fresh - CONDITIONS
    plan = plan_loop(meas, spec, seeds=SEEDS, timings=timings, workers=2)
    assert plan.core_s_per_model == pytest.approx(3 * sum(timings.values()))
    for name, runs, core_s, wall_h in plan.totals():
        assert core_s == pytest.approx(runs / plan.runs_per_model * plan.core_s_per_model)
        assert wall_h == pytest.approx(core_s / 2 / 3600)
    assert "core-h" in plan.report()


def test_bad_plans_are_refused():
    meas = _measurements()
    with pytest.raises(InvalidParameterError, match="at least one model seed"):
        plan_loop(meas, seeds=())
    with pytest.raises(InvalidParameterError, match="workers must be >= 1"):
        plan_loop(meas, workers=0)
    with pytest.raises(InvalidParameterError, match="no timing for 6 condition"):
        plan_loop(meas, timings={})


def test_plan_command(tmp_path, capsys):
    csv = tmp_path / "m.csv"
    _measurements().to_frame().to_csv(csv, index=False)
    assert cli(["plan", str(csv), "--workers", "2", "--modules", "refdem.diagnosis.standins"]) == 0
    out = capsys.readouterr().out
    assert f"{len(POINTS)} points at {CONDITIONS} conditions" in out
    assert "scenario 'typical'" in out and "runs" in out


def test_the_plan_prices_the_shipped_dem_loops_first_step():
    """docs/diagnosis/study_noise_tol/dem_three_tests: the 7-condition DEM loop with
    --noise-tol 0.5, whose first calibration took one accepted step and no rejected trial
    (tests/test_diagnosis_docs.py replays it), used 315 runs in its step 0 (history.csv).
    The plan's unit costs give the same: (1 + k) × 2 calibration models and 1 + 8 diagnosis
    models, 15 × 21 runs."""
    from pathlib import Path

    root = Path(__file__).parents[1] / "docs" / "diagnosis"
    case = root / "study_noise_tol" / "dem_three_tests"
    meas = Measurements.from_csv(case / "measurements.csv")
    spec = ModelSpec.from_toml(root / "tutorial_model.toml")
    plan = plan_loop(meas, spec)
    short = dict((n, st) for n, _, st in plan.scenarios)["short"]
    step0 = [s for s in short if s.stage in ("calibration", "diagnosis 0")]
    history = pd.read_csv(case / "history.csv")
    assert sum(s.runs for s in step0) == history.dem_runs.iloc[0] == 315
