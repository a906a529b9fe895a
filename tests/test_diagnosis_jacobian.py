"""The calibration's Jacobian: Broyden's update against finite differences (issue 11 item 10,
the DEM runs of a loop).  On the closed-form stand-ins, where a run costs microseconds and the
truth is known, both ways must reach the same calibration, Broyden's with fewer runs; the
Jacobian handed to the diagnosis must be the finite-difference one at θ̂ either way."""
from __future__ import annotations

import numpy as np
import pytest

import refdem.diagnosis.standins  # noqa: F401 - registers the stand-in experiments
from refdem.diagnosis import compare, investigate
from refdem.diagnosis.fit import broyden_update, linearise
from refdem.errors import InvalidParameterError

from test_diagnosis_loop import CYLINDER, DRUM, FUNNEL, base_spec, hidden, predictor_for, synthetic


def test_broyden_update_reproduces_the_step_and_keeps_the_rest():
    rng = np.random.default_rng(3)
    J = rng.normal(size=(6, 3))
    scale = np.array([0.1, 1.0e4, 0.5])          # parameters of very different units
    d = np.array([0.02, 3.0e3, -0.1])
    dmu = rng.normal(size=6)
    J1 = broyden_update(J, d, dmu, scale)
    assert J1 @ d == pytest.approx(dmu, rel=1e-12, abs=1e-12)
    # unchanged along any direction orthogonal to the step in the scaled parameters
    u = d / scale
    w = np.cross(u, [1.0, 0.0, 0.0])
    assert J1 @ (w * scale) == pytest.approx(J @ (w * scale), rel=1e-12, abs=1e-12)
    # a zero step changes nothing
    assert np.array_equal(broyden_update(J, np.zeros(3), dmu, scale), J)


def test_broyden_calibration_hands_on_the_finite_difference_jacobian(tmp_path):
    truth = base_spec().with_values({"soil_soil.friction": 0.9, "soil_soil.rolling_friction": 0.40,
                                     "soil_wall.rolling_friction": 0.25})
    meas = synthetic(FUNNEL + CYLINDER + DRUM, truth)
    pred = predictor_for(meas, tmp_path)
    b = compare(meas, base_spec(), predictor=pred, progress=None, jacobian="broyden")
    assert any(h["jacobian"] == "Broyden" for h in b.fit.history)   # the update was used
    assert b.fit.chi2 < 0.1 * b.fit.history[0]["chi2"]               # and the fit went downhill
    # the diagnosis gets the finite-difference Jacobian at θ̂, not Broyden's estimate
    assert b.fit.jacobian_fresh
    _, J, _ = linearise(meas, b.spec, pred, b.fit.names, seeds=b.prediction.seeds,
                        base_prediction=b.prediction)
    assert b.fit.jacobian == pytest.approx(J, rel=1e-12, abs=1e-12)


def test_refit_starts_from_the_diagnosis_jacobian_and_reaches_the_same_fit(tmp_path):
    """``jacobian="auto"`` seeds each refit's search with the Jacobian already paid for
    (the base parameters' columns and the effect's fingerprint) instead of new finite
    differences; it must reach the same model.

    What it saves, measured over 11 seed sets (``python scripts/loop_test_rates.py jacobian``,
    23 Dec 2026): the refits' runs, auto over finite differences, median 0.82 (0.37 to 1.74;
    fewer in 6 of 11), all runs median 0.88 (0.66 to 1.34; fewer in 7), χ² after the loop
    median +0.46 (−4.0 to +6.6; within 2 in 8).  An earlier single draw had read "40–48 %
    fewer runs at the same χ²"; over draws the saving is smaller and not sure, so it is not
    asserted.  Asserted, holding in 11 of 11: both add cohesion, from one first calibration, to
    estimates within 30 % of each other."""
    truth = hidden("cohesion", {"soil_soil.cohesion_energy_density": 2.0e4,
                                "soil_wall.cohesion_energy_density": 2.0e4})
    meas = synthetic(FUNNEL + CYLINDER, truth)
    runs, final, first_jacobian = {}, {}, {}
    for jac in ("auto", "finite-difference"):
        (tmp_path / jac).mkdir()
        pred = predictor_for(meas, tmp_path / jac)
        inv = investigate(meas, base_spec(), predictor=pred, max_steps=2, progress=None, jacobian=jac)
        assert inv.steps[1][2] == "cohesion", jac
        runs[jac] = dict(pred.runs_used)
        final[jac] = inv.steps[-1][0]
        chosen = next(t for t in inv.trials if t.chosen)
        first_jacobian[jac] = chosen.comparison.fit.history[0]["jacobian"]
    # the same first calibration: auto differs only from the refit on
    assert runs["auto"]["calibration"] == runs["finite-difference"]["calibration"], runs
    # the seeded refit began without finite differences; the other with them
    assert first_jacobian == {"auto": "Broyden", "finite-difference": "finite differences"}
    k = "soil_soil.cohesion_energy_density"
    assert final["auto"].spec.values()[k] == pytest.approx(final["finite-difference"].spec.values()[k], rel=0.3)


def test_bad_jacobian_options_are_refused(tmp_path):
    meas = synthetic(CYLINDER[:3], base_spec())
    pred = predictor_for(meas, tmp_path)
    with pytest.raises(InvalidParameterError, match="valid"):
        compare(meas, base_spec(), predictor=pred, progress=None, jacobian="secant")
    with pytest.raises(InvalidParameterError, match="valid"):
        investigate(meas, base_spec(), predictor=pred, progress=None, jacobian="secant")
    with pytest.raises(InvalidParameterError, match="shape"):
        compare(meas, base_spec(), predictor=pred, progress=None, initial_jacobian=np.zeros((2, 2)))


def test_comparison_noise_is_the_first_order_spread_of_a_chi2_difference():
    from refdem.diagnosis.fit import comparison_noise

    rng = np.random.default_rng(5)
    n, m = 8, 3
    sigma, tau = rng.uniform(0.5, 1.5, n), rng.uniform(0.3, 1.0, n)
    r = rng.normal(0.0, sigma)
    # two independent model means per point, each of variance τ²/m: Monte Carlo of Δχ²
    eps = rng.normal(0.0, np.sqrt(2.0 / m) * tau, size=(200_000, n))
    d = np.sum(((r - eps) ** 2 - r ** 2) / sigma ** 2, axis=1)
    sd = comparison_noise(r, sigma, tau, m)
    # exact for Gaussian noise; 200,000 draws pin the sd to ≈ 0.3 %
    assert np.std(d) == pytest.approx(sd, rel=0.02)
    # a measured difference variance replaces 2τ²: half of it, less noise
    half = comparison_noise(r, sigma, tau, m, tau ** 2)
    assert half < sd
    eps = eps / np.sqrt(2.0)
    d = np.sum(((r - eps) ** 2 - r ** 2) / sigma ** 2, axis=1)
    assert np.std(d) == pytest.approx(half, rel=0.02)


def test_patience_stops_a_calibration_that_only_chases_noise(tmp_path):
    truth = base_spec().with_values({"soil_soil.friction": 0.9, "soil_soil.rolling_friction": 0.40,
                                     "soil_wall.rolling_friction": 0.25})
    meas = synthetic(FUNNEL + CYLINDER + DRUM, truth)
    fits = {}
    for patience in (None, 1):
        (tmp_path / str(patience)).mkdir()
        pred = predictor_for(meas, tmp_path / str(patience))
        fits[patience] = compare(meas, base_spec(), predictor=pred, progress=None,
                                 max_rejections=patience).fit
    # this draw's calibration has rejected trials (measured: 6 iterations without patience);
    # with a patience of one it ends at the first rejection whose step promised less than the
    # comparison's noise: fewer runs, on the path the unpatient fit took
    assert fits[1].runs < fits[None].runs
    assert len(fits[1].history) <= len(fits[None].history)
    assert fits[1].history == fits[None].history[:len(fits[1].history)]


def test_noise_tol_stops_where_a_step_promises_less_than_the_comparisons_noise(tmp_path):
    """``noise_tol``: the search ends before a trial whose promised drop is below F × the
    comparison's seed noise — on the path the fit without it took (the same runs, fewer of
    them), and it says why.  F = 0 can never stop a search (a promise below tol_chi2 already
    does), so it must give the fit without the option exactly."""
    truth = base_spec().with_values({"soil_soil.friction": 0.9, "soil_soil.rolling_friction": 0.40,
                                     "soil_wall.rolling_friction": 0.25})
    meas = synthetic(FUNNEL + CYLINDER + DRUM, truth)
    fits = {}
    for tol in (None, 0.0, 0.5):
        (tmp_path / str(tol)).mkdir()
        pred = predictor_for(meas, tmp_path / str(tol))
        fits[tol] = compare(meas, base_spec(), predictor=pred, progress=None, noise_tol=tol).fit
    assert fits[0.0].history == fits[None].history and fits[0.0].runs == fits[None].runs
    assert fits[0.0].stopped_because == fits[None].stopped_because
    stopped = fits[0.5]
    assert stopped.stopped_because.startswith("converged within the noise")
    assert stopped.runs < fits[None].runs
    assert stopped.history == fits[None].history[:len(stopped.history)]
    assert stopped.jacobian_fresh         # the diagnosis still gets finite differences at θ̂
    with pytest.raises(InvalidParameterError, match="noise_tol"):
        compare(meas, base_spec(), predictor=predictor_for(meas, tmp_path), progress=None, noise_tol=-1)


def test_broyden_refits_cost_one_batch_per_iteration(tmp_path):
    """refit_jacobian="broyden" (the DEM case's choice, docs/diagnosis/dem_tutorial.py): the
    first calibration and the diagnosis as before, the refit seeded from them and updated by
    Broyden — fewer runs than the default refit, the hidden effect still added and the error
    still falling by more than half.

    Without the race between contenders (``race_z=-1``): both refits go to their end, so that
    the runs compare the two Jacobian updates.  With the race (the default) the losing
    polydispersity refit stops after its first finite differences either way (135 runs), and
    what is left is cohesion's refit, 351 runs with finite differences against 378 with
    Broyden's update on this draw (refits 486 against 513 in all; 1,242 against 675 without)."""
    truth = hidden("cohesion", {"soil_soil.cohesion_energy_density": 2.0e4,
                                "soil_wall.cohesion_energy_density": 2.0e4})
    meas = synthetic(FUNNEL + CYLINDER, truth)
    runs, invs = {}, {}
    for name, kw in (("auto", {}), ("broyden", {"refit_jacobian": "broyden"})):
        (tmp_path / name).mkdir()
        pred = predictor_for(meas, tmp_path / name)
        invs[name] = investigate(meas, base_spec(), predictor=pred, max_steps=1, progress=None,
                                 race_z=-1, **kw)
        runs[name] = dict(pred.runs_used)
    assert runs["broyden"]["calibration"] == runs["auto"]["calibration"]
    assert runs["broyden"]["sensitivities"] == runs["auto"]["sensitivities"]
    assert runs["broyden"]["refit"] < runs["auto"]["refit"], runs
    inv = invs["broyden"]
    assert inv.steps[1][2] == "cohesion"
    h = inv.history()
    assert h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]
