"""The race between contenders (refdem.diagnosis.investigate, ``race_z``): a refit after the
first gives up once even its linearised optimum cannot change the step's decision.

Checked here: the linearised optimum against a bounded linear least-squares solver, the
bound against the loop's own ΔAIC rule, a race that cannot be won stops at the first
finite-difference Jacobian, and a race that is never lost leaves the refit's path exactly as
without it (so a replayed store still holds every run the race asks for)."""
from __future__ import annotations

import math
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import refdem.diagnosis.standins  # noqa: F401 - registers the stand-in experiments
from refdem.diagnosis import compare
from refdem.diagnosis.diagnose import RIVAL_DELTA_AIC
from refdem.diagnosis.fit import Race, linearised_optimum
from refdem.diagnosis.investigate import Trial, race_bound

from test_diagnosis_loop import CYLINDER, FUNNEL, base_spec, cohesion_truth, predictor_for, synthetic


@pytest.mark.parametrize("bounded", [False, True])
def test_linearised_optimum_is_the_bounded_linear_least_squares_optimum(bounded):
    rng = np.random.default_rng(7)
    n, k = 12, 3
    J = rng.normal(size=(n, k))
    sigma = rng.uniform(0.5, 2.0, n)
    r = rng.normal(size=n) * sigma + J @ np.array([0.8, -0.5, 0.3])
    x = np.zeros(k)
    bounds = np.array([[-1.0, 1.0], [-0.2, 1.0], [-1.0, 1.0]]) if bounded else \
        np.array([[-np.inf, np.inf]] * k)
    drop, d = linearised_optimum(J, sigma, r, x, bounds)
    W = 1.0 / sigma
    ref = lsq_linear(J * W[:, None], r * W, bounds=(bounds[:, 0], bounds[:, 1]), tol=1e-12)
    chi2_now = float((r * W) @ (r * W))
    chi2_opt = float(np.sum((W * (r - J @ ref.x)) ** 2))
    assert chi2_now - drop == pytest.approx(chi2_opt, rel=1e-9, abs=1e-9)
    assert d == pytest.approx(ref.x, abs=1e-7)
    if bounded:
        assert d[1] == pytest.approx(-0.2)       # the bound binds: the free optimum lies below it


def _trial(chi2_before, chi2, k):
    return Trial(0, "e", "calibrated point", SimpleNamespace(lof=SimpleNamespace(chi2=chi2)), k,
                 chi2_before - chi2 - 2 * k)


@pytest.mark.parametrize("k_lead,k_new", [(1, 1), (2, 1), (1, 3)])
def test_a_refit_ending_above_the_bound_changes_no_decision(k_lead, k_new):
    before, lead = 300.0, _trial(300.0, 12.0, k_lead)
    bound = race_bound(lead, k_new)
    at = _trial(before, bound, k_new)
    # ending at the bound: exactly RIVAL_DELTA_AIC behind the lead, the edge of "cannot tell"
    assert lead.delta_aic - at.delta_aic == pytest.approx(RIVAL_DELTA_AIC)
    above = _trial(before, bound + 1e-6, k_new)
    assert lead.delta_aic - above.delta_aic > RIVAL_DELTA_AIC
    below = _trial(before, bound - 1.0, k_new)
    assert lead.delta_aic - below.delta_aic < RIVAL_DELTA_AIC


def test_a_race_that_cannot_be_won_stops_at_the_first_finite_difference_jacobian(tmp_path):
    meas = synthetic(FUNNEL + CYLINDER, cohesion_truth())
    (tmp_path / "free").mkdir()
    free = compare(meas, base_spec(), predictor=predictor_for(meas, tmp_path / "free"), progress=None)
    # a bound no fit without cohesion can reach: a tenth of where the free fit ends
    pred = predictor_for(meas, tmp_path)
    lost = compare(meas, base_spec(), predictor=pred, progress=None,
                   race=Race(free.fit.chi2 / 10, "a better refit"))
    k = len(lost.fit.names)
    assert lost.fit.stopped_because.startswith("outrun by a better refit")
    assert len(lost.fit.history) == 1                       # not one trial point run
    conditions = {(p.experiment, p.conditions) for p in meas}
    assert lost.fit.runs == (1 + k) * len(pred.seeds) * len(conditions)   # the base and its J
    assert lost.fit.values == {n: base_spec().values()[n] for n in lost.fit.names}
    assert lost.fit.jacobian_fresh and lost.fit.chi2_linearised < lost.fit.chi2


def test_a_race_never_lost_leaves_the_refit_as_it_was(tmp_path):
    meas = synthetic(FUNNEL + CYLINDER, cohesion_truth())
    pred = predictor_for(meas, tmp_path)
    free = compare(meas, base_spec(), predictor=pred, progress=None)
    raced = compare(meas, base_spec(), predictor=pred, progress=None, race=Race(math.inf, "nothing"))
    assert raced.fit.history == free.fit.history
    assert raced.fit.values == free.fit.values and raced.fit.stopped_because == free.fit.stopped_because
    # the lack of fit at the linearised optimum: below the fit's own χ², by less than the
    # comparison's noise once the search has converged
    assert free.fit.chi2_linearised <= free.fit.chi2
    assert free.fit.chi2 - free.fit.chi2_linearised < free.fit.history[-1]["comparison_noise"]


def test_the_race_stops_the_losing_refit_and_keeps_the_decision(tmp_path, monkeypatch):
    """docs/diagnosis/study.md, "The race between contenders": the stand-ins' hidden cohesion,
    draw 53 (wall friction leads at the calibrated point, cohesion is the close runner-up).
    Ordered by their promise at the start, cohesion is refitted first and wall friction,
    raced against it, gives up; the loop adds cohesion as without the race, to the same χ²,
    in fewer runs (measured: 2,808 → 2,160)."""
    from refdem.campaign import RunStore
    from refdem.diagnosis import study

    case = next(c for c in study.standin_cases() if c.name == "cohesion")
    store = RunStore(tmp_path / "runs.sqlite", durable=False)
    free = study.run_case(case, 53, store=store, race_z=-1)
    # the raced loop's Investigation, to price its outrun refit
    loop = sys.modules["refdem.diagnosis.investigate"]
    investigate, investigations = loop.investigate, []

    def kept(*args, **kwargs):
        investigations.append(investigate(*args, **kwargs))
        return investigations[-1]

    monkeypatch.setattr(loop, "investigate", kept)
    raced = study.run_case(case, 53, store=store)
    assert free["added"] == raced["added"] == "cohesion"
    assert free["outrun"] == 0 and raced["outrun"] == 1 and raced["refits"] == free["refits"] == 2
    assert raced["chi2_final"] == free["chi2_final"]          # the winner's refit, unchanged
    assert raced["dem_runs"] < 0.9 * free["dem_runs"]
    # what `refdem plan` charges a raced-out contender (plan.raced_out_batches): wall friction,
    # seeded by the diagnosis, runs its start, one accepted trial and the Jacobian there
    from refdem.diagnosis.plan import raced_out_batches

    (inv,) = investigations
    (out,) = [t for t in inv.trials if t.comparison.fit.stopped_because.startswith("outrun")]
    fit = out.comparison.fit
    assert out.effect == "wall_friction" and len(fit.history) == 2     # start, one trial
    runs_per_model = (len({p.run_key() for p in inv.steps[0][0].measurements})
                      * len(raced["model_seeds"].split()))
    assert out.runs == sum(raced_out_batches(len(fit.names), seeded=True)) * runs_per_model
