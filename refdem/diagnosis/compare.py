"""The model against the measurements: calibrate, predict every measured point, judge the fit.

For each measured point i (one observable of one test at one condition):

* the model's mean μ_i over m seeds the measurements did not use, and its seed-to-seed std τ_i;
* the residual r_i = y_i − μ_i and z_i = r_i / σ_i with σ_i² = s_i²/n_i + τ_i²/m
  (the uncertainty of a difference of two independent means; :mod:`refdem.diagnosis.fit`);
* over all points, χ² = Σ z_i² with dof = (points − free parameters) and its p-value: the
  chance that a correct model would fit this badly or worse (the lack-of-fit test; Bevington &
  Robinson, *Data Reduction and Error Analysis*, 3rd ed., §11.1).

The free parameters are calibrated first, to all observables at once
(:func:`refdem.diagnosis.fit.fit`), because a diagnosis of an uncalibrated model finds the
calibration's error, not a missing effect.  Every DEM run goes through the campaign store, so
nothing is computed twice: a second comparison with the same model and seeds costs no run.

**Judged at fresh seeds** (``fresh_seeds``): the same point also run at seeds the calibration
did not use, and χ²_F = Σ ((y_i − μ_F,i)/σ_i)² judged against its own null distribution
(:func:`refdem.diagnosis.statistics.fresh_lack_of_fit`).  On a chaotic flow the calibration
keeps the trial point whose seed noise happened to match the data, so its own χ² runs low and
its test is conservative; the fresh runs carry none of that selection (measured on the DEM:
docs/diagnosis/study.md, "Judged at fresh seeds").  It costs one more batch (m runs per
condition) and power, so the calibrated test stays the one ``investigate`` decides by.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from refdem.diagnosis import statistics
from refdem.diagnosis.statistics import p_phrase
from refdem.diagnosis.fit import FitResult, fit

#: the seeds of the model's runs unless told otherwise; measurements must not use them
DEFAULT_SEEDS = (1001, 1002, 1003)


@dataclass
class FreshJudgement:
    """The calibrated point run again at seeds the calibration did not use."""

    seeds: tuple
    prediction: object           # Prediction at the calibrated point, the fresh seeds
    residual: np.ndarray         # (n,) y − μ_F
    lof: object                  # statistics.LackOfFit from fresh_lack_of_fit

    def summary(self) -> str:
        if not self.lof.testable:
            return f"at fresh seeds {list(self.seeds)}: {self.lof.note}"
        verdict = "fits" if self.lof.p_value > 0.05 else "does NOT fit"
        return (f"at fresh seeds {list(self.seeds)}: chi2 = {self.lof.chi2:.2f}, "
                f"p {p_phrase(self.lof.p_text())} (against its own null): {verdict}")


@dataclass
class Comparison:
    measurements: object
    spec: object                 # the calibrated ModelSpec
    fit: FitResult
    residual: np.ndarray         # (n,) y − μ
    sigma: np.ndarray            # (n,)
    lof: object                  # statistics.LackOfFit
    backend: str = "numba"
    notes: list = field(default_factory=list)
    jacobian_free: np.ndarray | None = None   # J of the parameters still free (not on a bound)
    start: object = None         # the ModelSpec the calibration started from (the user's values)
    fresh: FreshJudgement | None = None   # the calibrated point judged at fresh seeds

    @property
    def prediction(self):
        return self.fit.prediction

    @property
    def z(self) -> np.ndarray:
        return self.residual / self.sigma

    def table(self) -> pd.DataFrame:
        """One row per measured point: its test, conditions, the measurement, the model, z."""
        rows = []
        pred = self.prediction
        for i, p in enumerate(self.measurements):
            rows.append({"experiment": p.experiment, **p.conditions_dict(),
                         "observable": p.observable, "unit": p.unit, "measured": p.value,
                         "std": p.std, "n": p.n, "model": pred.mean[i],
                         "model_seed_std": self.fit.tau[i], "residual": self.residual[i],
                         "sigma": self.sigma[i], "z": self.z[i]})
            if self.fresh is not None:
                rows[-1].update({"model_fresh": self.fresh.prediction.mean[i],
                                 "z_fresh": self.fresh.residual[i] / self.sigma[i]})
        return pd.DataFrame(rows)

    def worst(self, k: int = 5) -> pd.DataFrame:
        t = self.table()
        return t.reindex(t["z"].abs().sort_values(ascending=False).index).head(k)

    def summary(self) -> str:
        lof = self.lof
        verdict = ("the model fits within the noise" if lof.p_value > 0.05 else
                   "the model does NOT fit: something is missing or a parameter is wrong")
        text = (f"chi2 = {lof.chi2:.2f} on {lof.dof} dof, p {p_phrase(lof.p_text())}, "
                f"RMS z = {lof.rms_z:.2f}: {verdict}")
        return text if self.fresh is None else f"{text}; {self.fresh.summary()}"

    def write(self, out) -> Path:
        """``report.md``, ``points.csv``, ``parity.png`` and one residual panel per test."""
        from refdem.diagnosis import plots, report

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        self.table().to_csv(out / "points.csv", index=False)
        plots.parity(self, out / "parity.png")
        plots.residuals(self, out / "residuals.png")
        (out / "report.md").write_text(report.comparison_markdown(self))
        self.spec.to_toml(out / "model_calibrated.toml")
        return out


def compare(measurements, spec=None, *, predictor=None, backend: str = "numba",
            seeds=DEFAULT_SEEDS, store=None, executor: str = "serial", workers=None,
            calibrate: bool = True, method: str = "gauss-newton", max_iterations: int = 8,
            jacobian: str = "finite-difference", initial_jacobian=None, final_jacobian: bool = True,
            label: str = "calibration", max_rejections: int | None = None,
            noise_tol: float | None = None, fresh_seeds=None, race=None,
            progress=print) -> Comparison:
    """Calibrate ``spec``'s free parameters to ``measurements`` and compare point by point.

    ``spec`` defaults to :meth:`ModelSpec.default` (the paper's calibrated model);
    ``predictor`` defaults to one over the measured points with ``backend``, ``seeds``,
    ``store`` and ``executor``.  ``calibrate=False`` judges the spec as it is (its free
    parameters' dof are then not subtracted).  ``jacobian``, ``initial_jacobian`` and
    ``final_jacobian``: how the calibration gets its Jacobian (:func:`refdem.diagnosis.fit.fit`);
    a comparison made with ``final_jacobian=False`` is brought up to date for a diagnosis by
    :func:`refresh`.  ``label``: the name its DEM runs are counted under (``"refit"`` in
    investigate's later steps).  ``max_rejections``: the calibration's patience (fit's);
    ``noise_tol``: its stop within the noise (fit's); ``race``: a refit's bound to beat
    (:class:`refdem.diagnosis.fit.Race`).
    ``fresh_seeds``: also judge the calibrated point at these seeds (none of the calibration's;
    :class:`FreshJudgement`, the module docstring)."""
    from refdem.diagnosis.model_spec import ModelSpec
    from refdem.diagnosis.predict import Predictor

    spec = ModelSpec.default() if spec is None else spec
    if predictor is None:
        predictor = Predictor(measurements, backend=backend, seeds=tuple(seeds), store=store,
                              executor=executor, workers=workers, progress=bool(progress))
    predictor.label = label          # where the runs are counted (Predictor.runs_used)
    if calibrate:
        result = fit(measurements, spec, predictor, method=method,
                     max_iterations=max_iterations, jacobian=jacobian,
                     initial_jacobian=initial_jacobian, final_jacobian=final_jacobian,
                     max_rejections=max_rejections, noise_tol=noise_tol, race=race,
                     progress=progress)
    else:
        result = fit(measurements, spec, predictor, method="gauss-newton", max_iterations=0,
                     progress=progress)
    out = _comparison(measurements, result, predictor, calibrate, backend)
    out.start = spec if calibrate else None
    if fresh_seeds is not None:
        out.fresh = judge_fresh(out, predictor, fresh_seeds)
    return out


def judge_fresh(comparison: Comparison, predictor, seeds) -> FreshJudgement:
    """Run ``comparison``'s calibrated point at ``seeds`` (disjoint from the calibration's) and
    judge it with :func:`refdem.diagnosis.statistics.fresh_lack_of_fit`."""
    from refdem.errors import InvalidParameterError

    seeds = tuple(int(s) for s in seeds)
    used = set(comparison.prediction.seeds)
    if not seeds or used & set(seeds):
        raise InvalidParameterError(
            f"fresh seeds must be given and none of the calibration's {sorted(used)}; got {list(seeds)}")
    pred = predictor.predict(comparison.spec, seeds=seeds, label="fresh seeds")
    residual = np.asarray(comparison.measurements.values, float) - pred.mean
    J = comparison.jacobian_free
    n_free = 0 if J is None else J.shape[1]
    lof = statistics.fresh_lack_of_fit(
        residual, comparison.sigma, n_free, noise=comparison.fit.noise,
        fresh_variance=comparison.fit.tau ** 2 / len(seeds), J_base=J if n_free else None)
    return FreshJudgement(seeds, pred, residual, lof)


def refresh(comparison: Comparison, predictor) -> Comparison:
    """``comparison`` with the finite-difference Jacobian at its calibrated point, when its
    calibration ended on Broyden's estimate (``final_jacobian=False``); the diagnosis needs
    the true one (the directions the base parameters can absorb)."""
    from refdem.diagnosis.fit import refresh_jacobian

    if comparison.fit.jacobian_fresh:
        return comparison
    result = refresh_jacobian(comparison.measurements, comparison.fit, predictor)
    out = _comparison(comparison.measurements, result, predictor, True, comparison.backend)
    out.start = comparison.start
    if comparison.fresh is not None:     # the same point: its fresh runs stay; the test is redone
        out.fresh = judge_fresh(out, predictor, comparison.fresh.seeds)
    return out


def _comparison(measurements, result, predictor, calibrate, backend) -> Comparison:
    # a parameter the fit left on a bound, with the data pulling it outward, is not free any
    # more: it cannot move the way the residuals want, so it neither uses up a degree of
    # freedom nor can it absorb an effect's fingerprint (its column leaves J for the tests;
    # the usual active-set reading of an inequality-constrained fit)
    J = result.jacobian
    interior = [j for j, nm in enumerate(result.names) if nm not in result.at_bound]
    J_free = J[:, interior] if calibrate else np.zeros((J.shape[0], 0))
    n_free = J_free.shape[1]
    residual = np.asarray(measurements.values, float) - result.prediction.mean
    # p from a parametric bootstrap that knows σ itself is estimated from few replicates and
    # seeds (statistics.NoiseModel; taking σ as known rejects a right model far too often)
    lof = statistics.lack_of_fit(residual, result.sigma, n_free, noise=result.noise,
                                 J_base=J_free if n_free else None)
    notes = list(result.notes)
    if result.at_bound:
        notes.append("parameters on a bound after the fit (the measurements want them beyond "
                     f"their range): {', '.join(result.at_bound)}")
    return Comparison(measurements=measurements, spec=result.spec, fit=result, residual=residual,
                      sigma=result.sigma, lof=lof, backend=getattr(predictor, "backend", backend),
                      notes=notes, jacobian_free=J_free)
