"""Why is the lack-of-fit test conservative on the DEM negative control?  Measured per draw.

    python scripts/diagnosis_null_noise.py STORE [--draws 0-9] [--model-seeds fixed] [--fresh]

STORE is the ``runs.sqlite`` of ``refdem diagnosis-study --world dem --cases "negative control,
lifted cylinder" --out OUT`` (its runs are replayed; nothing is computed except, with
``--fresh``, 12 runs per draw at fresh model seeds).  For each draw it prints:

* the calibrated χ² (the comparison's own runs) and its expectation under the *measured* noise,
  tr((I − H) S): S the whitened covariance of the residual from the laboratory's 100 runs per
  condition (each observable's own variance, the height/flank correlation), H the hat matrix
  of the whitened Jacobian of the free parameters — against n − p for independent points of
  the variance σ̂² says;
* the same without the correlation (what the correlated observables account for);
* the truth's own χ² at the model's seeds (nothing fitted, the same σ̂) and its expectation tr(S);
* the lack-of-fit p with τ's bootstrap degrees of freedom as counted (×1) and as if the 1 + k
  averaged estimates of :func:`refdem.diagnosis.fit._tau_near` were independent (×(1 + k));
* with ``--fresh`` (and ``--fresh-m`` ≥ 3): the seed variance at the calibrated point, point by
  point, over the pooled τ² of the statistics (at the end);
* with ``--fresh``: χ² at the calibrated point and σ̂ with the model at fresh seeds, and its
  expectation tr(R S_L) − tr(R S_M) + 2 tr(S_M) (S_L, S_M the laboratory's and the model's
  shares of S, R = I − H) if the search's choice of point carried none of its runs' noise,
  and that statistic's p-value against its own null (``statistics.fresh_lack_of_fit``;
  fresh seeds 2001 + 3k … 2003 + 3k for draw k with ``--model-seeds per-draw``).

The numbers are in docs/diagnosis/study.md ("The model's seeds").
"""
from __future__ import annotations

import argparse
import collections
import json
import sqlite3

import numpy as np

from refdem.campaign import RunStore
from refdem.diagnosis import predict, study
from refdem.diagnosis.compare import compare, judge_fresh
from refdem.diagnosis.statistics import NoiseModel, fresh_lack_of_fit, lack_of_fit

CASE = "negative control, lifted cylinder"
OBS = ("angle_height_deg", "angle_fit_deg")


def _cond(d: dict) -> tuple:
    return round(d["particle_diameter"], 6), round(d["cylinder_diameter"], 6)


def laboratory_covariances(store_path) -> dict:
    """(d, Dc) -> 2×2 covariance of (height, flank) angle over the laboratory's runs."""
    con = sqlite3.connect(f"file:{store_path}?mode=ro", uri=True)
    lab = collections.defaultdict(list)
    # laboratory seeds are 10,000(k + 1) + 0…4; the fingerprints' are 1,000,000 + the model's
    for args, obs in con.execute("SELECT arguments, observables FROM runs WHERE state = 'done' "
                                 "AND seed >= 10000 AND seed < 1000000"):
        a, o = json.loads(args), json.loads(obs)
        if isinstance(a["particle_diameter"], dict):      # a size spread: a fingerprint's run
            continue
        lab[_cond(a)].append([o["values"][k] for k in OBS])
    return {c: np.cov(np.array(v).T) for c, v in lab.items()}


def point_covariance(meas, cov) -> np.ndarray:
    """The covariance of one replicate at every pair of points (zero across conditions)."""
    pts = list(meas)
    V = np.zeros((len(pts), len(pts)))
    for i, p in enumerate(pts):
        for k, q in enumerate(pts):
            c = _cond(p.conditions_dict())
            if _cond(q.conditions_dict()) == c:
                V[i, k] = cov[c][OBS.index(p.observable), OBS.index(q.observable)]
    return V


def misfit_patterns(meas) -> dict:
    """Shapes of a missing effect over the points, in degrees per unit: "narrow" grows as the
    cylinder and the grains get smaller, (0.05/Dc)(0.01/d), on both angles (cohesion's shape in
    the lifted cylinder); "flank" lifts the fitted flank angle alone."""
    cond = [p.conditions_dict() for p in meas]
    narrow = np.array([(0.05 / c["cylinder_diameter"]) * (0.01 / c["particle_diameter"]) for c in cond])
    flank = np.array([1.0 if p.observable == "angle_fit_deg" else 0.0 for p in meas])
    return {"narrow": narrow, "flank": flank}


def residual_maker(cmp) -> np.ndarray:
    """R = I − H, H the hat matrix of the free parameters' Jacobian whitened by σ̂."""
    Jw = cmp.jacobian_free * (1 / cmp.sigma)[:, None]
    return np.eye(cmp.sigma.size) - Jw @ np.linalg.pinv(Jw.T @ Jw) @ Jw.T


def power_p_values(cmp, fresh, lambdas) -> dict:
    """Both lack-of-fit tests with a misfit delta added to the measurements, to first order:
    the recalibration then takes up H delta (H the calibration's hat matrix in the whitened
    space), so either residual grows by (I - H) delta; delta is scaled so that
    |(I - H) W delta|² = lambda (W = 1/sigma: the noncentrality).  The draw's own noise —
    the calibration's choice among seeds included — stays as the DEM gave it."""
    out = {}
    if not lambdas:
        return out
    s = cmp.sigma
    J = cmp.jacobian_free
    n_free = J.shape[1]
    R = residual_maker(cmp)
    noise = cmp.fit.noise
    for name, pattern in misfit_patterns(cmp.measurements).items():
        u = R @ (pattern / s)
        for lam in lambdas:
            shift = s * u * np.sqrt(lam / (u @ u))         # (I - H) delta in degrees
            out[f"p_{name}_{lam:g}"] = lack_of_fit(cmp.residual + shift, s, n_free, noise=noise,
                                                   J_base=J if n_free else None).p_value
            out[f"p_fresh_{name}_{lam:g}"] = fresh_lack_of_fit(
                fresh.residual + shift, s, n_free, noise=noise,
                fresh_variance=cmp.fit.tau ** 2 / len(fresh.seeds), J_base=J if n_free else None).p_value
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--draws", default="0-9", help="a range a-b or a comma-separated list")
    ap.add_argument("--model-seeds", default="fixed", choices=["fixed", "per-draw"])
    ap.add_argument("--fresh", action="store_true", help="also run the model at fresh seeds")
    ap.add_argument("--fresh-m", type=int, default=3, help="fresh seeds per point (study.fresh_seeds_for)")
    ap.add_argument("--power", default="", metavar="L1,L2,...",
                    help="with --fresh: both tests' p-values with a misfit of these noncentralities "
                         "added to the data, to first order (see power_p_values)")
    ap.add_argument("--csv", default=None, help="write the per-draw rows here")
    a = ap.parse_args(argv)
    lambdas = [float(x) for x in a.power.split(",") if x.strip()]
    if lambdas and not a.fresh:
        ap.error("--power needs --fresh")
    draws = (range(int(a.draws.split("-")[0]), int(a.draws.split("-")[1]) + 1) if "-" in a.draws
             else [int(x) for x in a.draws.split(",")])
    cov = laboratory_covariances(a.store)
    case = next(c for c in study.dem_cases() if c.name == CASE)
    store = RunStore(a.store)
    base = study.study_model()
    truth = study.truth_spec(case, base)
    rows, ratios, points = [], [], []
    for j in draws:
        seeds = study.model_seeds_for(j, a.model_seeds)
        kw = {"store": store, "executor": "serial", "workers": None}
        meas = study.laboratory(case.points, truth, study.laboratory_seeds(j), "numba", kw)
        pred = predict.Predictor(meas, backend="numba", seeds=seeds, progress=False,
                                 store_only=not a.fresh, **kw)
        cmp = compare(meas, base, predictor=pred, progress=None)
        m = len(seeds)
        V = point_covariance(meas, cov)
        W = np.diag(1 / cmp.sigma)
        S_lab, S_model = W @ (V / 5) @ W, W @ (V / m) @ W
        J = cmp.jacobian_free
        R = residual_maker(cmp)
        S = S_lab + S_model
        rec = {"draw": j, "chi2": cmp.lof.chi2, "expected": np.trace(R @ S),
               "expected_uncorrelated": np.trace(R @ np.diag(np.diag(S))), "n_minus_p": len(V) - J.shape[1],
               "p": cmp.lof.p_value,
               # the truth itself at the model's seeds, nothing fitted, at the same σ̂: E = tr(S)
               "chi2_truth": study.chi2_at(truth, cmp, pred), "expected_truth": np.trace(S)}
        # τ's dof as if the 1 + k averaged estimates were independent
        nm = cmp.fit.noise
        boosted = NoiseModel(nm.variances, nm.dofs * np.array([[1.0], [1.0 + J.shape[1]]]))
        rec["p_tau_dof_x_1_plus_k"] = lack_of_fit(cmp.residual, cmp.sigma, J.shape[1], noise=boosted,
                                                  J_base=J if J.shape[1] else None).p_value
        if a.fresh:
            fresh = judge_fresh(cmp, pred, study.fresh_seeds_for(j, a.model_seeds, a.fresh_m))
            rec["chi2_fresh"] = fresh.lof.chi2
            rec["expected_fresh"] = (np.trace(R @ S_lab) - np.trace(R @ S_model) + np.trace(S_model)
                                     + np.trace(S_model) * m / a.fresh_m)
            rec["p_fresh"] = fresh.lof.p_value
            rec.update(power_p_values(cmp, fresh, lambdas))
            if a.fresh_m >= 3:
                # the seed variance at θ̂ from the fresh seeds, point by point, against the
                # pooled τ² the statistics use (fit.pooled_tau: one per experiment and observable)
                ratios.append(np.var(fresh.prediction.per_seed, axis=0, ddof=1) / cmp.fit.tau ** 2)
                points = list(meas)
        rows.append(rec)
        print("  ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in rec.items()), flush=True)
    keys = [k for k in rows[0] if k != "draw"]
    print("means over", len(rows), "draws:", "  ".join(f"{k} {np.mean([r[k] for r in rows]):.3g}" for k in keys))
    print("p < 0.05 in:", "  ".join(f"{k} {sum(r[k] < 0.05 for r in rows)}/{len(rows)}"
                                   for k in keys if k.startswith("p")))
    if ratios:
        r = np.array(ratios)
        print(f"the model's seed variance at the calibrated point ({a.fresh_m} fresh seeds) over the "
              f"pooled tau², mean over {len(r)} draws (standard error):")
        for k, p in enumerate(points):
            print(f"  {p.label():<60s} {r[:, k].mean():.2f} ({r[:, k].std(ddof=1) / np.sqrt(len(r)):.2f})")
    if a.csv:
        import pandas as pd

        pd.DataFrame(rows).to_csv(a.csv, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
