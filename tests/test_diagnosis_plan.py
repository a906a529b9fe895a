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


def _path(lines) -> tuple[int, int]:
    """(accepted steps, rejected trials) of one search, from its progress lines."""
    its = sum(1 for ln in lines if ln.startswith("fit iteration"))
    return its - 1, sum(1 for ln in lines if "step rejected" in ln)


def test_the_plan_counts_what_the_loop_runs(tmp_path):
    """Each stage's count against the loop's own (Predictor.runs_used per label) on the
    stand-ins, the path the searches took read from their progress lines: the calibration
    (calibration_models), the diagnosis (1 + the probes' models, plus the second look the
    report records), the refit (refit_models with the diagnosis's seed).  One contender, no
    suggestion search, so that each label holds one stage."""
    from refdem.diagnosis import investigate
    from refdem.diagnosis.plan import calibration_models, refit_models

    meas = _measurements()
    spec = ModelSpec.default()
    plan = plan_loop(meas, spec, seeds=SEEDS, max_contenders=1, suggest=False)
    assert (plan.points, plan.conditions, plan.seeds) == (len(POINTS), CONDITIONS, 3)
    assert plan.runs_per_model == CONDITIONS * 3
    rpm, k = plan.runs_per_model, len(spec.free_names())
    lines = []
    with _predictor(meas, tmp_path / "runs.sqlite") as pred:
        inv = investigate(meas, spec, predictor=pred, max_steps=1, max_contenders=1, candidates=[],
                          progress=lines.append)
        used = dict(pred.runs_used)
    cut = next(i for i, ln in enumerate(lines) if ln.startswith("diagnosis"))
    acc, rej = _path(lines[:cut])
    assert used["calibration"] == calibration_models(k, acc, rej) * rpm
    diag0 = inv.steps[0][1]
    added = inv.steps[1][2]
    n_probe = sum(m for _, _, m in plan.probes)
    look = diag0.second_look.runs if diag0.second_look is not None else 0
    assert used["sensitivities"] == (1 + n_probe) * rpm + look
    assert {e for e, _, _ in plan.probes} == {sc.effect for sc in diag0.scores}
    # the refit of the effect the loop added: the plan frees every effect parameter (an upper
    # bound: the loop frees those the diagnosis saw above the noise, here one of cohesion's
    # two, and looks once more at the start at each one left fixed); with the parameters it
    # did free and look at, refit_models counts its runs exactly
    assert added == "cohesion"
    refit = next(t for t in inv.trials if t.effect == added)
    k_used = len(refit.comparison.spec.free_names())
    n_effect = len(get_effect(added).parameters)
    assert dict((e, kr) for e, kr, _ in plan.refits)[added] == k + n_effect >= k_used > k
    looked = n_effect - (k_used - k) + len(refit.freed_at_start)
    assert looked == 1
    r0 = next(i for i, ln in enumerate(lines) if ln.startswith("--- refit with"))
    acc_r, rej_r = _path(lines[r0:])
    assert used["refit"] == refit_models(k_used, acc_r, rej_r, seeded=True, looked=looked) * rpm
    # the scenarios: each stage is whole models, the stages add up to the scenario's total
    for (sc, stages), (_, total, _, _) in zip(plan.scenarios, plan.totals()):
        assert sum(st.runs for st in stages) == total
        assert all(st.runs == st.models * rpm for st in stages)
        assert sum(1 for st in stages if st.stage.startswith("refit")) == sc.added  # one contender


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
    plan = plan_loop(meas, spec, seeds=SEEDS, timings=timings, workers=2, suggest=False)
    assert plan.core_s_per_model == pytest.approx(3 * sum(timings.values()))
    for name, runs, core_s, wall_h in plan.totals():
        assert core_s == pytest.approx(runs / plan.runs_per_model * plan.core_s_per_model)
        # two workers: never faster than half the core time, never slower than all of it
        assert core_s / 2 <= wall_h * 3600 * (1 + 1e-12) and wall_h * 3600 <= core_s * (1 + 1e-12)
    assert "core-h" in plan.report()


def test_a_batch_is_packed_onto_the_workers_longest_first():
    """The wall time of a batch: one worker runs it all; more workers than runs wait for the
    longest; longest-first on two workers packs 3, 3, 2, 2, 2 into 7 s (the best packing is
    6: the greedy rule's, like a pool handing out runs as workers free up)."""
    from refdem.diagnosis.plan import makespan

    assert makespan([3.0, 1.0, 2.0], 1) == 6.0
    assert makespan([3.0, 1.0, 2.0], 8) == 3.0
    assert makespan([3.0, 3.0, 2.0, 2.0, 2.0], 2) == 7.0
    assert makespan([], 4) == 0.0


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
    assert "scenario 'typical'" in out and "refit 1:" in out and "suggestion" in out
    # the loop's options reach the plan: no effect added, no refit; no separating-test search
    assert cli(["plan", str(csv), "--max-steps", "0", "--no-suggest",
                "--modules", "refdem.diagnosis.standins"]) == 0
    out = capsys.readouterr().out
    assert "refit 1:" not in out and "diagnosis 0" not in out and "suggestion" not in out
    assert "no effect added" in out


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
    short = dict((sc.name, st) for sc, st in plan.scenarios)["short"]
    step0 = [s for s in short if s.stage in ("calibration", "diagnosis 0")]
    history = pd.read_csv(case / "history.csv")
    assert sum(s.runs for s in step0) == history.dem_runs.iloc[0] == 315
