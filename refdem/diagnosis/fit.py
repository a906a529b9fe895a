"""Calibrating the free parameters of a model to measurements: weighted least squares on DEM runs.

Before a model can be judged, its free parameters must be set as well as the measurements
allow: a diagnosis of an uncalibrated model finds the calibration's error, not a missing effect.
The fit minimises

    χ²(θ) = Σ_i (y_i − μ_i(θ))² / σ_i²,      σ_i² = s_i²/n_i + τ_i²/m            (1)

over the free parameters θ within their bounds, with y_i the measured mean of n_i replicates
of sample standard deviation s_i, μ_i(θ) the model's mean over m seeds and τ_i its
seed-to-seed standard deviation.  Every observable of every test enters at once, each weighted
by its own uncertainty (issue 11 item 3).

Two methods, one result type:

* ``"gauss-newton"`` — Levenberg–Marquardt on finite differences (Nocedal & Wright, *Numerical
  Optimization*, 2nd ed., §10.3).  The Jacobian J_ij = ∂μ_i/∂θ_j comes from one DEM batch
  at θ and at θ + h_j e_j, all with the **same seeds** (common random numbers: the seed noise
  largely cancels in the differences; Glasserman, *Monte Carlo Methods in Financial
  Engineering*, §7.1).  The step solves (JᵀWJ + λ D) δ = JᵀW r, W = diag(1/σ²), D = diag(JᵀWJ).
  It stops when the step would lower χ² by less than ``tol_chi2`` (a fraction of one unit of
  χ²: below what the noise can tell), or after ``max_iterations`` — and, when
  ``max_rejections`` is given (a patience, off by default), after that many rejected trials in
  a row whose step promises less than the seed noise of the comparison
  (:func:`comparison_noise`).  The rejections matter on a DEM: a trial point is run at the same
  seeds, but a chaotic granular flow shares little of its noise between two parameter values,
  so a trial's χ² differs from the current one by seed noise of order 2·sqrt(1.25·χ²) (each
  point's two means, σ² = s²/n + τ²/m with n = 5, m = 3); a trial that promises less than that
  is accepted or rejected by chance, and chasing it costs a batch of runs per try (measured on
  the three-test DEM case, docs/diagnosis/dem_three_tests: rejected trials at χ² 230 and 222
  against 214, each 21 runs).  The patience saves those batches at a price measured on the
  stand-ins: it stops some fits early (the by-hand page's refit ended at p = 0.007 instead of
  above 0.05, one refit of tests/test_diagnosis_jacobian.py 3 units of χ² higher), so it is an
  option (``--patience`` of the diagnosis commands), not the default.  Its last Jacobian is at
  the returned θ̂ exactly — the diagnosis needs it (the directions the base parameters absorb).

  **Stop within the noise** (``noise_tol`` = F, ``--noise-tol`` of the diagnosis commands; off
  by default): the search ends, before any trial is run, when the next step promises a drop
  of χ² smaller than F times the seed noise of the comparison that would judge it
  (:func:`comparison_noise`, with the difference variance the last finite differences
  measured).  Such a trial is accepted or rejected mostly by chance, and every acceptance
  keeps the trial whose noise happened to favour it: the calibrated χ² is then biased low
  (measured on the DEM negative controls, docs/diagnosis/study.md: 3–4 standard errors below
  what the measured noise predicts, the lack-of-fit p-values piled towards 1), and each trial
  costs a batch of runs, an acceptance k more.  The price is the drop left on the table, at
  most F times that noise: the stop is a gap to the least-squares optimum that the
  lack-of-fit test does not know of.  Measured (docs/diagnosis/study.md, "Stop within the
  noise"): on the 40 DEM negative-control draws F = 0.5 cut the first calibration's runs by
  57 % and brought the p-values from piled towards 1 (KS p 1e-4) to uniform (KS p 0.2); on
  the stand-ins, whose noise is half common to nearby parameter values (less selection to
  remove), it cut a loop's runs by 22–29 % with the loop's decisions unchanged within their
  sampling error, but the null p-values there pile towards 0 instead (6 of 60 below 0.05;
  no false alarm, the refits still decide).  Hence an option, not yet the default.

  The Jacobian costs k batches of DEM runs, the trial point one.  With ``jacobian="broyden"``
  an accepted step does not pay for a new finite-difference Jacobian: the
  Jacobian is corrected by Broyden's rank-one update from the step just taken (Broyden 1965;
  Nocedal & Wright §11.1, Eq. 11.27; in the parameters scaled by their steps, so that a
  cohesion in J/m³ and a friction coefficient weigh alike), and it is recomputed by finite
  differences only when that model fails — two rejected trials in a row (one may be only the
  seed noise of the comparison), or a predicted drop below ``tol_chi2``, which must then be
  confirmed by the true Jacobian before the fit stops.  A
  known Jacobian can seed the search (``initial_jacobian``: the refit after the diagnosis
  starts from the base parameters' J and the effect's fingerprint, both already computed);
  ``final_jacobian=False`` skips the finite differences at θ̂ when the search ends for another
  reason than convergence (``max_iterations``) and nothing downstream needs them (a refit
  whose lack-of-fit test passes ends the loop; :func:`refresh_jacobian` computes them later if
  it does not); a convergence is always confirmed by finite differences, since on the noisy
  objective Broyden's estimate alone stops early (measured on the stand-ins: χ² 14.5 instead
  of 9.8 after a refit).  ``jacobian="finite-difference"`` (the default) recomputes J at
  every accepted step.  Measured on the stand-ins (tests/test_diagnosis_jacobian.py, 8 truths):
  Broyden's search saves about 10 % of a calibration's runs but sometimes stops early on the
  noisy objective (χ² 20.5 against 9.7 in one of the 8), so a calibration that the diagnosis
  will judge uses finite differences; a refit after an effect was added (investigate) starts
  from the Jacobian already paid for and uses Broyden's update.
  **The linearised optimum.**  At every finite-difference Jacobian the search also records
  the χ² the local linear model reaches within the bounds (:func:`linearised_optimum`:
  bounded linear least squares; ``chi2_linearised`` and ``comparison_noise`` per iteration of
  ``history``, and ``FitResult.chi2_linearised`` at θ̂): how much lower the least-squares
  optimum lies by that model — after a stop within the noise, the gap the stop left.  It is
  not made a test: judged there, the lack-of-fit p-values of the DEM negative controls piled
  towards 1 (the finite differences share the base runs' noise, which the projection then
  takes for misfit; scripts/lack_of_fit_projected.py, docs/diagnosis/study.md).  A
  refit raced against a better one (``race``, :class:`Race`; investigate's contenders after
  the first) gives up when that χ², less z times the comparison's seed noise, stays above
  the χ² it must beat to change the loop's decision; only a finite-difference Jacobian
  judges, never Broyden's estimate or a seeded one.  Measured (docs/diagnosis/study.md,
  "The race between contenders"): how far the searches on the stand-ins end below their
  linearised optimum, in units of that noise, bounds the race's wrong give-ups.
* ``"bayes"`` — the sequential Gaussian-process calibration of :mod:`refdem.calibration`
  (fewer DEM runs for more parameters); the Jacobian at θ̂ is then computed by the same
  common-random-number differences, so that both methods hand the diagnosis the same thing.

The seed noise τ is taken per (experiment, observable), pooled over the conditions (the RMS
of the per-point sample standard deviations): with m = 3 seeds a single point's τ is itself
uncertain by ±50 %, and a point whose τ came out small by chance would otherwise dominate χ².
Where a measurement gives no spread (n = 1, std missing), the model's τ stands in for the
spread of one measurement (σ² = τ² + τ²/m) and the report says so.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from refdem.errors import InvalidParameterError

METHODS = ("gauss-newton", "bayes")
JACOBIANS = ("broyden", "finite-difference")


@dataclass(frozen=True)
class Race:
    """A refit raced against a better one already made (investigate's contenders after the
    first): the search gives up as soon as even its linearised optimum, less ``z`` times the
    comparison's seed noise, stays above ``chi2`` — the χ² it must beat to change the loop's
    decision (:func:`refdem.diagnosis.investigate.race_bound`).  Judged only on a
    finite-difference Jacobian of the search itself, never on Broyden's estimate or a seed."""
    chi2: float                       # the bound: a final χ² above it changes nothing
    against: str                      # what set it, for the report ("cohesion's refit")
    z: float = 2.0                    # the margin, in standard errors of the comparison's noise


@dataclass
class FitResult:
    """What a calibration hands on: the parameters, the model there, and its local linearisation."""

    spec: object                      # the ModelSpec with the fitted values
    names: list                       # free parameter names (columns of jacobian)
    values: dict                      # name -> fitted value
    prediction: object                # Prediction at the fitted values (the fit's seeds)
    sigma: np.ndarray                 # (n,) σ of Eq. (1) at the fitted values
    tau: np.ndarray                   # (n,) pooled seed-to-seed std of the model
    jacobian: np.ndarray              # (n, k) ∂μ/∂θ at the fitted values (CRN differences)
    steps: dict                       # name -> finite-difference step used
    chi2: float
    history: list = field(default_factory=list)   # one dict per iteration: values, chi2, lambda
    method: str = "gauss-newton"
    runs: int = 0                     # DEM runs computed by the fit
    notes: list = field(default_factory=list)
    at_bound: list = field(default_factory=list)  # parameters that ended on a bound
    noise: object = None              # statistics.NoiseModel of sigma (its dofs: bootstrap p-values)
    jacobian_fresh: bool = True       # jacobian from finite differences at θ̂ (False: Broyden's estimate)
    stopped_because: str = ""         # why the search ended (the report's calibration section)
    #: χ² at the linearised optimum from the last finite-difference Jacobian of the search
    #: (:func:`linearised_optimum`): how far below ``chi2`` the least-squares optimum lies by
    #: the local linear model, e.g. what a stop within the noise left; None if never fresh
    chi2_linearised: float | None = None


def pooled_tau(points, per_seed: np.ndarray) -> np.ndarray:
    """Seed-to-seed std per point, pooled over the points of one (experiment, observable):
    τ_g = sqrt(mean_i s_i²) over the group's points (see the module docstring)."""
    m = per_seed.shape[0]
    if m < 2:
        return np.zeros(per_seed.shape[1])
    var = np.var(per_seed, axis=0, ddof=1)
    tau = np.empty_like(var)
    groups: dict = {}
    for i, p in enumerate(points):
        groups.setdefault((p.experiment, p.observable), []).append(i)
    for idx in groups.values():
        tau[idx] = np.sqrt(np.mean(var[idx]))
    return tau


def noise_model(measurements, points, tau: np.ndarray, m: int):
    """Eq. (1)'s two variance components with their degrees of freedom, for the bootstrap
    p-values of :mod:`refdem.diagnosis.statistics` (``NoiseModel``): std²/n on n − 1 dof (the
    model's τ² stands in, on its dof, where a measurement gives no spread) and the pooled τ²/m
    on (m − 1) × (points pooled) dof."""
    from refdem.diagnosis.statistics import NoiseModel

    stds = np.asarray(measurements.stds, float)
    ns = np.asarray(measurements.ns, float)
    group_size = np.ones(len(points))
    groups: dict = {}
    for i, p in enumerate(points):
        groups.setdefault((p.experiment, p.observable), []).append(i)
    for idx in groups.values():
        group_size[idx] = len(idx)
    dof_tau = np.where(m > 1, (m - 1) * group_size, np.inf)
    missing = ~np.isfinite(stds)
    vm = np.where(missing, tau ** 2, np.where(np.isfinite(stds), stds, 0.0) ** 2 / ns)
    dm = np.where(missing, dof_tau, np.where(ns > 1, ns - 1, np.inf))
    vt = tau ** 2 / max(m, 1)
    return NoiseModel(np.vstack([vm, vt]), np.vstack([dm, dof_tau]))


def noise_sigma(measurements, tau: np.ndarray, m: int) -> tuple[np.ndarray, list]:
    """σ_i of Eq. (1); the notes name the points whose spread was missing."""
    stds = np.asarray(measurements.stds, float)
    ns = np.asarray(measurements.ns, float)
    meas_var = np.where(np.isfinite(stds), stds ** 2 / ns, tau ** 2)
    notes = []
    missing = ~np.isfinite(stds)
    if missing.any():
        notes.append(f"{int(missing.sum())} point(s) without a measured spread: the model's "
                     "seed-to-seed std stands in for one measurement's")
    sigma = np.sqrt(meas_var + tau ** 2 / max(m, 1))
    if np.any(sigma <= 0):
        bad = [measurements[i].label() for i in np.flatnonzero(sigma <= 0)]
        raise InvalidParameterError(
            f"zero uncertainty at {bad}: the measured std is 0 and the model's seeds agree "
            "exactly; give the measurement's real spread (std > 0)")
    return sigma, notes


def _steps(names, bounds, values, rel_step):
    """Finite-difference steps: ``rel_step`` of each parameter's range, pointing inward."""
    steps = {}
    for j, nm in enumerate(names):
        lo, hi = bounds[j]
        h = rel_step * (hi - lo)
        steps[nm] = h if values[nm] + h <= hi else -h
    return steps


def fit(measurements, spec, predictor, *, method: str = "gauss-newton", seeds=None,
        max_iterations: int = 5, rel_step: float = 0.1, tol_chi2: float = 0.5,
        jacobian: str = "finite-difference", initial_jacobian=None, final_jacobian: bool = True,
        max_rejections: int | None = None, noise_tol: float | None = None,
        race: Race | None = None, progress=print, **bayes_options) -> FitResult:
    """Fit ``spec``'s free parameters to ``measurements`` with DEM runs from ``predictor``
    (a :class:`~refdem.diagnosis.predict.Predictor` over the same points).  See the module
    docstring for Eq. (1), the methods and the Jacobian options (``jacobian``,
    ``initial_jacobian`` (n_points, k) in the order of ``spec.free_names()``,
    ``final_jacobian``); ``seeds`` default to the predictor's.  ``race``: give up once the
    refit cannot beat a bound (:class:`Race`; Gauss–Newton only)."""
    if method not in METHODS:
        raise InvalidParameterError(f"unknown calibration method {method!r}; valid: {list(METHODS)}")
    if jacobian not in JACOBIANS:
        raise InvalidParameterError(f"unknown Jacobian update {jacobian!r}; valid: {list(JACOBIANS)}")
    if noise_tol is not None and not (np.isfinite(noise_tol) and noise_tol >= 0):
        raise InvalidParameterError(f"noise_tol must be None or a number >= 0 (a multiple of the "
                                    f"comparison's seed noise); got {noise_tol!r}")
    names = list(spec.free_names())
    if initial_jacobian is not None:
        initial_jacobian = np.asarray(initial_jacobian, float)
        if initial_jacobian.shape != (len(measurements), len(names)):
            raise InvalidParameterError(
                f"initial_jacobian has shape {initial_jacobian.shape}; the fit needs "
                f"({len(measurements)} points, {len(names)} free parameters {names})")
    if method == "bayes" and names:
        return _fit_bayes(measurements, spec, predictor, names, seeds=seeds, rel_step=rel_step,
                          progress=progress, **bayes_options)
    return _fit_gauss_newton(measurements, spec, predictor, names, seeds=seeds,
                             max_iterations=max_iterations, rel_step=rel_step,
                             tol_chi2=tol_chi2, update=jacobian, J0=initial_jacobian,
                             final_jacobian=final_jacobian, max_rejections=max_rejections,
                             noise_tol=noise_tol, race=race, progress=progress)


def linearised_optimum(J, sigma, residual, x, bounds) -> tuple[float, np.ndarray]:
    """(drop, step): the largest drop of χ² the local linear model μ(θ + δ) ≈ μ(θ) + J δ
    allows within the bounds, and the step δ that gives it: the bounded linear least-squares
    problem min ‖W^½ (r − J δ)‖² with lo − x ≤ δ ≤ hi − x, W = diag(1/σ²), solved by
    bounded-variable least squares (Stark & Parker 1995, scipy.optimize.lsq_linear).  χ² − drop
    is the χ² at the linearised optimum: where the search would end if the model were linear
    and the Jacobian exact.  On a noisy, curved DEM response it is an estimate, not a bound."""
    from scipy.optimize import lsq_linear

    Jw = np.asarray(J, float) / sigma[:, None]
    rw = np.asarray(residual, float) / sigma
    lo, hi = bounds[:, 0] - x, bounds[:, 1] - x
    # a parameter on its bound has lo = 0 or hi = 0 there; lsq_linear wants lo < hi
    hi = np.maximum(hi, lo + 1e-300)
    d = lsq_linear(Jw, rw, bounds=(lo, hi), method="bvls", tol=1e-12).x
    chi2_now = float(rw @ rw)
    rest = rw - Jw @ d
    return float(max(chi2_now - rest @ rest, 0.0)), d


def start_promise(measurements, spec, predictor, *, initial_jacobian=None, seeds=None,
                  rel_step: float = 0.1) -> float:
    """χ² at the linearised optimum of a fit started at ``spec`` (:func:`linearised_optimum`),
    from the runs that fit makes first: the start point alone when ``initial_jacobian`` seeds
    its search, the start point and its finite differences otherwise (:func:`fit` asks for the
    same runs, so they are not run twice).  What a refit promises before it has taken a step;
    investigate orders its contenders by it, so that the race has the best one to run against."""
    names = list(spec.free_names())
    base, J, _, tau, _, _ = _start(measurements, spec, predictor, names, seeds=seeds,
                                   rel_step=rel_step, J0=initial_jacobian)
    sigma, _ = noise_sigma(measurements, tau, base.per_seed.shape[0])
    if not names:
        return _chi2(measurements, base.mean, sigma)
    return _linearised_chi2(measurements, spec, names, J, sigma, base.mean)


def _linearised_chi2(measurements, spec, names, J, sigma, mean) -> float:
    """χ² at ``spec`` less the drop its linearised optimum promises (:func:`linearised_optimum`)."""
    vals = spec.values()
    x = np.array([vals[nm] for nm in names])
    r = np.asarray(measurements.values, float) - mean
    return _chi2(measurements, mean, sigma) - linearised_optimum(
        J, sigma, r, x, np.asarray(spec.bounds(), float))[0]


def _start(measurements, spec, predictor, names, *, seeds, rel_step, J0=None):
    """(base, J, steps, tau, fresh, dvar): the runs a Gauss–Newton search makes first — the
    starting point alone when a known Jacobian ``J0`` seeds it, the point and its finite
    differences otherwise (:func:`_linearise`).  One function, so that
    :func:`start_promise` asks for exactly the runs the search will reuse."""
    if J0 is not None and names:
        base = predictor.predict_many([spec], seeds=seeds)[0]
        bounds = np.asarray(spec.bounds(), float)
        return (base, np.array(J0, float), _steps(names, bounds, spec.values(), rel_step),
                pooled_tau(predictor.points, base.per_seed), False, None)
    base, J, steps, tau, dvar = _linearise(measurements, spec, predictor, names, seeds=seeds,
                                           rel_step=rel_step)
    return base, J, steps, tau, True, dvar


def broyden_update(J: np.ndarray, d: np.ndarray, dmu: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Broyden's rank-one correction of the Jacobian J after a step d that changed the model
    by dmu (Broyden 1965; Nocedal & Wright, *Numerical Optimization*, Eq. 11.27), done in the
    scaled parameters u = d/scale so that parameters of very different units weigh alike:
    J_u ← J_u + (dmu − J_u u) uᵀ / (uᵀu), J = J_u / scale.  The new J reproduces the step
    (J d = dmu) and is unchanged in every direction orthogonal to it."""
    scale = np.abs(np.asarray(scale, float))
    u = np.asarray(d, float) / scale
    uu = float(u @ u)
    if uu == 0.0:
        return J.copy()
    Ju = J * scale[None, :]
    Ju = Ju + np.outer(np.asarray(dmu, float) - Ju @ u, u) / uu
    return Ju / scale[None, :]


def _say(progress, text):
    if progress:
        progress(text)


def linearise(measurements, spec, predictor, names, *, seeds=None, rel_step=0.1,
              base_prediction=None, steps=None):
    """The model at ``spec`` and its CRN finite-difference Jacobian over ``names``: one batch
    of 1 + k specs (the base's runs reused when ``base_prediction`` is given; ``steps``, name
    -> step, instead of ``rel_step`` of each range).  Returns (base, J, steps)."""
    return _linearise(measurements, spec, predictor, names, seeds=seeds, rel_step=rel_step,
                      base_prediction=base_prediction, steps=steps)[:3]


def _linearise(measurements, spec, predictor, names, *, seeds=None, rel_step=0.1,
               base_prediction=None, steps=None):
    """:func:`linearise`, and τ at the point steadied over its neighbours (:func:`_tau_near`)."""
    bounds = np.asarray(spec.bounds(), float) if names else np.zeros((0, 2))
    values = spec.values()
    if steps is None:
        steps = _steps(names, bounds, values, rel_step)
    specs = [spec.with_values({nm: values[nm] + steps[nm]}) for nm in names]
    if base_prediction is None:
        specs = [spec] + specs
    preds = predictor.predict_many(specs, seeds=seeds) if specs else []
    base = base_prediction if base_prediction is not None else preds[0]
    shifted = preds if base_prediction is not None else preds[1:]
    J = np.zeros((len(base.mean), len(names)))
    for j, (nm, pr) in enumerate(zip(names, shifted)):
        # per-seed differences, then their mean: the common seeds cancel most of the noise
        J[:, j] = np.mean(pr.per_seed - base.per_seed, axis=0) / steps[nm]
    if not np.all(np.isfinite(base.mean)) and measurements is not None:
        bad = [measurements[i].label() for i in np.flatnonzero(~np.isfinite(base.mean))]
        raise InvalidParameterError(
            f"the model gives no value at {bad} (e.g. no heap to fit a line to): choose another "
            "observable or condition for these points, or other starting parameter values")
    # a neighbour without a value leaves its column at 0 (that parameter does not move there)
    J[~np.isfinite(J)] = 0.0
    return base, J, steps, _tau_near(predictor, base, shifted), _difference_variance(predictor, base, shifted)


def _difference_variance(predictor, base, shifted) -> np.ndarray | None:
    """Seed-to-seed variance of the per-seed differences between each finite-difference
    neighbour and the base, pooled per (experiment, observable) as τ is (:func:`pooled_tau`)
    and averaged over the neighbours: the noise a comparison between two nearby parameter
    values carries per seed, common random numbers included (2τ²(1 − ρ), ρ the correlation
    the shared seeds leave).  None without neighbours."""
    if not shifted or base.per_seed.shape[0] < 2:
        return None
    return np.mean([pooled_tau(predictor.points, pr.per_seed - base.per_seed) ** 2
                    for pr in shifted], axis=0)


def _tau_near(predictor, base, shifted) -> np.ndarray:
    """τ at a point from its own seeds and those of its finite-difference neighbours: the
    seed-to-seed variance hardly changes over one step, so averaging the 1 + k estimates
    (each pooled per experiment and observable) steadies it; its dof are still counted as
    one point's (the neighbours share the seeds), which keeps the bootstrap conservative."""
    var = [pooled_tau(predictor.points, base.per_seed) ** 2]
    var += [pooled_tau(predictor.points, pr.per_seed) ** 2 for pr in shifted]
    return np.sqrt(np.mean(var, axis=0))


def comparison_noise(residual, sigma, tau, m: int, difference_variance=None) -> float:
    """The standard deviation of the seed noise in χ²(trial) − χ²(current) for a trial point
    run at the same seeds.  Each point's model mean moves by noise of variance v_i/m, v_i the
    per-seed variance of a difference between two nearby parameter values — measured on the
    last finite differences (``difference_variance``; 2τ²(1 − ρ) with the correlation ρ the
    common seeds leave), else 2τ_i² (no shared noise, as in a chaotic flow).  With ε_i that
    noise, Δχ² = Σ (ε_i² − 2 r_i ε_i)/σ_i², whose variance for Gaussian ε is
    Var Δχ² = Σ (4 z_i² s_i + 2 s_i²), z_i = r_i/σ_i, s_i = (v_i/m)/σ_i²."""
    z2 = (np.asarray(residual, float) / sigma) ** 2
    tau2 = 2.0 * np.asarray(tau, float) ** 2
    v = tau2 if difference_variance is None else np.asarray(difference_variance, float)
    share = np.where(np.isfinite(v), v, tau2) / max(m, 1) / sigma ** 2
    return float(np.sqrt(np.sum(4.0 * z2 * share + 2.0 * share ** 2)))


def _bounded_step(A, g, lam, x, bounds) -> np.ndarray:
    """The damped Gauss–Newton step (A + λ diag A) δ = g with the parameters that sit on a
    bound and would step beyond it held there (an active set; Nocedal & Wright §16.5): clipping
    the free step instead would spoil the other parameters' share of it."""
    k = len(x)
    active = np.zeros(k, bool)
    for _ in range(k + 1):
        free = ~active
        delta = np.zeros(k)
        if free.any():
            Af = A[np.ix_(free, free)]
            delta[free] = np.linalg.solve(Af + lam * np.diag(np.maximum(np.diag(Af), 1e-12)), g[free])
        out = ((x <= bounds[:, 0] + 1e-12) & (delta < 0)) | ((x >= bounds[:, 1] - 1e-12) & (delta > 0))
        if not (out & free).any():
            return delta
        active |= out
    return delta


def _chi2(measurements, mean, sigma):
    r = (np.asarray(measurements.values, float) - mean) / sigma
    return float(r @ r)


def _fit_gauss_newton(measurements, spec, predictor, names, *, seeds, max_iterations,
                      rel_step, tol_chi2, progress, update="finite-difference", J0=None,
                      final_jacobian=True, max_rejections=None, noise_tol=None,
                      race=None) -> FitResult:
    y = np.asarray(measurements.values, float)
    runs0 = predictor.runs_needed_total()
    bounds = np.asarray(spec.bounds(), float) if names else np.zeros((0, 2))
    lam = 1e-3
    history = []
    cur = spec
    # a known Jacobian seeds the search (only the starting point is run), else finite differences
    base, J, steps, tau, fresh, dvar = _start(measurements, cur, predictor, names, seeds=seeds,
                                              rel_step=rel_step, J0=J0)

    def relinearise():
        # the finite-difference Jacobian at the current point (its base runs reused)
        nonlocal base, J, steps, tau, fresh, dvar
        base, J, steps, tau, dvar = _linearise(measurements, cur, predictor, names, seeds=seeds,
                                               rel_step=rel_step, base_prediction=base)
        fresh = True

    # σ is held fixed during the search (estimated at the start): with σ re-estimated at every
    # iterate the objective itself would move, and a step judged downhill under one σ could
    # end uphill under the next
    m = base.per_seed.shape[0]
    sigma_fit, _ = noise_sigma(measurements, tau, m)
    chi2 = _chi2(measurements, base.mean, sigma_fit)
    stop = "no free parameters" if not names else f"max_iterations = {max_iterations} reached"
    raced_out = False
    for it in range(max_iterations + 1):
        vals = cur.values()
        history.append({"iteration": it, **{nm: vals[nm] for nm in names}, "chi2": chi2,
                        "lambda": lam, "jacobian": "finite differences" if fresh else "Broyden"})
        _say(progress, f"fit iteration {it}: chi2 = {chi2:.2f} at "
             + ", ".join(f"{nm} = {vals[nm]:.4g}" for nm in names))
        if not names or it == max_iterations:
            break
        x = np.array([vals[nm] for nm in names])
        accepted, rejected = False, 0
        while lam < 1e6:
            if fresh:
                drop_lin, _ = linearised_optimum(J, sigma_fit, y - base.mean, x, bounds)
                chi2_lin = chi2 - drop_lin
                noise = comparison_noise(y - base.mean, sigma_fit, tau, m, dvar)
                # per iteration, from its last fresh Jacobian (scripts/race_premise.py reads them)
                history[-1].update(chi2_linearised=chi2_lin, comparison_noise=noise)
                if race is not None:
                    if chi2_lin - race.z * noise > race.chi2:
                        # even the linear model's best, less z noise, cannot beat the bound:
                        # every further batch of runs would be spent on a refit that loses
                        stop = (f"outrun by {race.against}: the linearised optimum χ² "
                                f"{chi2_lin:.1f}, less {race.z:g} × the comparison's seed noise "
                                f"{noise:.1f}, stays above {race.chi2:.1f}")
                        _say(progress, "  " + stop)
                        raced_out = True
                        break
            Jw = J / sigma_fit[:, None]
            rw = (y - base.mean) / sigma_fit
            A = Jw.T @ Jw
            g = Jw.T @ rw
            delta = _bounded_step(A, g, lam, x, bounds)
            x_new = np.clip(x + delta, bounds[:, 0], bounds[:, 1])
            d = x_new - x
            predicted_drop = float(2 * g @ d - d @ A @ d)
            within_noise = False
            if noise_tol is not None and predicted_drop >= tol_chi2:
                # a trial promising less than this cannot be judged by its own comparison
                # (module docstring, "stop within the noise")
                noise = comparison_noise(y - base.mean, sigma_fit, tau, m, dvar)
                within_noise = predicted_drop < noise_tol * noise
            if predicted_drop < tol_chi2 or within_noise:
                if not fresh:
                    # converged by Broyden's model: confirmed (or not) by the true Jacobian
                    _say(progress, "  converged on the updated Jacobian; checking with finite differences")
                    relinearise()
                    continue
                stop = (f"converged within the noise: the next step promised {predicted_drop:.2f}, "
                        f"less than {noise_tol:g} × the comparison's seed noise {noise:.2f}"
                        if within_noise else
                        f"converged: the next step promised {predicted_drop:.2g} < tol_chi2 = {tol_chi2:g}")
                _say(progress, "  " + stop)
                break                       # converged: what is left is below the noise
            trial = cur.with_values(dict(zip(names, x_new)))
            # the trial point alone first; a new Jacobian only if the step is kept
            t_base = predictor.predict_many([trial], seeds=seeds)[0]
            t_chi2 = _chi2(measurements, t_base.mean, sigma_fit)
            if t_chi2 < chi2:
                if update == "broyden":
                    J = broyden_update(J, d, t_base.mean - base.mean,
                                       [steps[nm] for nm in names])
                    base, cur, fresh = t_base, trial, False
                    tau = pooled_tau(predictor.points, base.per_seed)
                else:
                    cur = trial
                    base, J, steps, tau, dvar = _linearise(measurements, trial, predictor, names,
                                                           seeds=seeds, rel_step=rel_step,
                                                           base_prediction=t_base)
                    fresh = True
                chi2 = t_chi2
                lam = max(lam / 10, 1e-6)
                accepted = True
                break
            rejected += 1
            noise = comparison_noise(y - base.mean, sigma_fit, tau, m, dvar)
            if max_rejections is not None and rejected >= max_rejections and predicted_drop < noise:
                # on a noisy objective a trial's χ² differs from the current one by seed noise
                # (comparison_noise): after this many rejections in a row, with the step
                # promising less than that noise, the improvement left cannot be told from
                # chance, and every further trial is a full batch of DEM runs
                stop = (f"patience: {rejected} rejected trials in a row, the step promising "
                        f"{predicted_drop:.1f} < the comparison's noise {noise:.1f}")
                _say(progress, f"  step rejected (chi2 {t_chi2:.2f} ≥ {chi2:.2f}); " + stop)
                break
            if not fresh and rejected >= 2:
                # the updated Jacobian mispredicted twice (once may be the seed noise of the
                # comparison): the true one before more damping
                _say(progress, f"  step rejected (chi2 {t_chi2:.2f} ≥ {chi2:.2f}); "
                     "Jacobian recomputed by finite differences")
                relinearise()
                continue
            lam *= 10
            _say(progress, f"  step rejected (chi2 {t_chi2:.2f} ≥ {chi2:.2f}); damping λ = {lam:g}")
        if not accepted:
            if lam >= 1e6 and not raced_out:
                stop = "no step lowered χ² (damping λ ≥ 1e6)"
            break
    if names and final_jacobian and not fresh:
        relinearise()
    # the noise at the fitted point (tau from its last linearisation), for the comparison and tests
    sigma, notes = noise_sigma(measurements, tau, m)
    vals = cur.values()
    at_bound = [nm for j, nm in enumerate(names)
                if np.isclose(vals[nm], bounds[j, 0]) or np.isclose(vals[nm], bounds[j, 1])]
    runs = predictor.runs_needed_total() - runs0
    # the lack of fit at the linearised optimum, under the σ the comparison judges with
    chi2_lin = (_linearised_chi2(measurements, cur, names, J, sigma, base.mean)
                if names and fresh else None)
    return FitResult(spec=cur, names=names, values={nm: vals[nm] for nm in names},
                     prediction=base, sigma=sigma, tau=tau, jacobian=J, steps=steps,
                     chi2=_chi2(measurements, base.mean, sigma), history=history,
                     method="gauss-newton", runs=runs, notes=notes, at_bound=at_bound,
                     noise=noise_model(measurements, predictor.points, tau, m),
                     jacobian_fresh=fresh or not names, stopped_because=stop,
                     chi2_linearised=chi2_lin)


def refresh_jacobian(measurements, result: FitResult, predictor, *, rel_step: float = 0.1) -> FitResult:
    """``result`` with the finite-difference Jacobian at its θ̂ (and τ, σ steadied over the
    neighbours) when it only had Broyden's estimate; unchanged otherwise."""
    from dataclasses import replace

    if result.jacobian_fresh or not result.names:
        return result
    runs0 = predictor.runs_needed_total()
    base, J, steps, tau, _ = _linearise(measurements, result.spec, predictor, result.names,
                                     seeds=result.prediction.seeds,
                                     base_prediction=result.prediction, rel_step=rel_step)
    m = base.per_seed.shape[0]
    sigma, notes = noise_sigma(measurements, tau, m)
    return replace(result, jacobian=J, steps=steps, tau=tau, sigma=sigma,
                   chi2=_chi2(measurements, base.mean, sigma), notes=notes,
                   chi2_linearised=_linearised_chi2(measurements, result.spec, result.names, J,
                                                    sigma, base.mean),
                   noise=noise_model(measurements, predictor.points, tau, m),
                   runs=result.runs + predictor.runs_needed_total() - runs0, jacobian_fresh=True)


def _fit_bayes(measurements, spec, predictor, names, *, seeds, rel_step, progress,
               **options) -> FitResult:
    """The sequential GP calibration (issue 10 item 6), then the CRN Jacobian at its optimum."""
    from refdem.calibration.adapters import targets_from_measurements
    from refdem.calibration.bayes import calibrate_bayes

    runs0 = predictor.runs_needed_total()
    # one target per point, σ = std/√n, the tolerance from its unit (0.5° for angles)
    targets = targets_from_measurements(measurements, options.pop("tolerance", None))
    eval_seeds = options.pop("evaluation_seeds", None)

    def evaluate(points):
        preds = predictor.predict_many([spec.with_values(p) for p in points], seeds=eval_seeds)
        return [(pr.mean, pr.std, pr.per_seed.shape[0]) for pr in preds]

    bounds = np.asarray(spec.bounds(), float)
    start = spec.values()
    res = calibrate_bayes(evaluate, names, bounds, targets,
                          start={nm: start[nm] for nm in names}, progress=progress, **options)
    fitted = spec.with_values(dict(res.best))
    base, J, steps, tau, _ = _linearise(measurements, fitted, predictor, names, seeds=seeds,
                                     rel_step=rel_step)
    sigma, notes = noise_sigma(measurements, tau, base.per_seed.shape[0])
    vals = fitted.values()
    at_bound = [nm for j, nm in enumerate(names)
                if np.isclose(vals[nm], bounds[j, 0]) or np.isclose(vals[nm], bounds[j, 1])]
    runs = predictor.runs_needed_total() - runs0
    hist = res.history.to_dict("records") if hasattr(res.history, "to_dict") else list(res.history)
    return FitResult(spec=fitted, names=names, values={nm: vals[nm] for nm in names},
                     prediction=base, sigma=sigma, tau=tau, jacobian=J, steps=steps,
                     chi2=_chi2(measurements, base.mean, sigma), history=hist, method="bayes",
                     runs=runs, notes=notes, at_bound=at_bound,
                     noise=noise_model(measurements, predictor.points, tau, base.per_seed.shape[0]))
