"""The lack-of-fit test judged at the linearised optimum: does it undo the bias a stop within
the noise leaves?  The first calibration of every draw of a negative control, with and without
``noise_tol``; per draw the test's p-value as refdem computes it and the same test on the
residual projected off the free parameters' Jacobian.

    python scripts/lack_of_fit_projected.py --world standin --draws 60 --tols 0.5 --csv OUT.csv
    python scripts/lack_of_fit_projected.py --world dem --draws 20 --tols 0.5 --workers 2 \\
        --store STORE --csv OUT.csv

Why: the test's null distribution (refdem.diagnosis.statistics.lack_of_fit, its parametric
bootstrap) draws the noise and refits the base parameters *linearly* — each simulated χ² is
the residual projected off the whitened Jacobian, the χ² at the linearised optimum.  The
observed χ² is taken where the search stopped.  When the search stops short (``noise_tol``,
``max_iterations``, patience) the observed χ² carries the gap to the optimum that the null does
not, and the p-value runs low; when a search chose among trials by their noise it runs high.
The projected statistic χ²_P = ‖(I − Q Qᵀ) r/σ‖² (Q an orthonormal basis of J_free/σ, the
same J_free the bootstrap refits) is computed as the null's is.  Nothing here changes refdem's
test; it measures whether it should.
"""
from __future__ import annotations

import argparse

import numpy as np
import pandas as pd
from scipy import stats


def projected(cmp):
    """The whitened residual of a Comparison projected off its whitened free Jacobian."""
    from refdem.diagnosis.statistics import _orthonormal_basis, _project_off

    z = cmp.residual / cmp.sigma
    J = cmp.jacobian_free if cmp.jacobian_free is not None else np.zeros((z.size, 0))
    return _project_off(_orthonormal_basis(J / cmp.sigma[:, None]), z)


def projected_p(cmp, e) -> float:
    """The test's own bootstrap p-value (statistics.lack_of_fit) for the residual σ·e, whose
    χ² is χ²_P: the null depends on the noise and J, the statistic on the residual alone."""
    from refdem.diagnosis.statistics import lack_of_fit

    J = cmp.jacobian_free
    n_free = 0 if J is None else J.shape[1]
    return lack_of_fit(e * cmp.sigma, cmp.sigma, n_free, noise=cmp.fit.noise,
                       J_base=J if n_free else None).p_value


def main(argv=None) -> pd.DataFrame:
    from refdem.campaign import RunStore
    from refdem.diagnosis import study
    from refdem.diagnosis.compare import compare
    from refdem.diagnosis.predict import Predictor

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="standin", choices=["standin", "dem"])
    ap.add_argument("--case", default=None, help="default: the world's negative control")
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--model-seeds", default="per-draw", choices=["per-draw", "fixed"])
    ap.add_argument("--tols", default="0.5", help="noise_tol values besides none ('' for none only)")
    ap.add_argument("--no-none", action="store_true", help="skip the calibration without the stop")
    ap.add_argument("--max-iterations", type=int, default=8, help="as investigate's default")
    ap.add_argument("--store", default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--csv", default=None)
    a = ap.parse_args(argv)
    if a.world == "standin":
        import refdem.diagnosis.standins  # noqa: F401
        cases, backend = study.standin_cases(), "numpy"
        default_case = "negative control"
    else:
        cases, backend = study.dem_cases(), "numba"
        default_case = "negative control, lifted cylinder"
    case = next(c for c in cases if c.name == (a.case or default_case))
    base = study.study_model()
    truth = study.truth_spec(case, base)
    import tempfile
    from pathlib import Path

    store = RunStore(a.store or Path(tempfile.mkdtemp(prefix="lof-projected-")) / "runs.sqlite",
                     durable=a.world != "standin")
    kw = {"store": store, "executor": "processes" if a.workers else "serial", "workers": a.workers}
    tols = ([] if a.no_none else [None]) + [float(t) for t in a.tols.split(",") if t.strip()]
    rows = []
    for draw in range(a.draws):
        meas = study.laboratory(case.points, truth, study.laboratory_seeds(draw), backend, kw)
        for tol in tols:
            pred = Predictor(meas, backend=backend, seeds=study.model_seeds_for(draw, a.model_seeds),
                             progress=False, **kw)
            cmp = compare(meas, base, predictor=pred, max_iterations=a.max_iterations, progress=None,
                          noise_tol=tol)
            e = projected(cmp)
            rows.append({"draw": draw, "noise_tol": tol, "chi2": cmp.lof.chi2, "chi2_projected": float(e @ e),
                         "chi2_linearised": cmp.fit.chi2_linearised, "dof": cmp.lof.dof,
                         "p_value": cmp.lof.p_value, "p_projected": projected_p(cmp, e),
                         "runs": cmp.fit.runs, "stopped_because": cmp.fit.stopped_because})
        print(f"draw {draw}: " + "; ".join(f"tol {r['noise_tol']}: p {r['p_value']:.3f} / "
                                            f"projected {r['p_projected']:.3f}"
                                            for r in rows[-len(tols):]), flush=True)
    df = pd.DataFrame(rows)
    if a.csv:
        df.to_csv(a.csv, index=False)
    for tol, g in df.groupby(df.noise_tol.fillna(-1.0), sort=True):
        for col in ("p_value", "p_projected"):
            p = g[col].to_numpy()
            print(f"noise_tol {'none' if tol < 0 else tol}, {col}: mean {p.mean():.3f}, below 0.05 in "
                  f"{int((p < 0.05).sum())} of {len(p)}, KS against uniform p "
                  f"{stats.kstest(p, 'uniform').pvalue:.2g}")
        print(f"   χ² − χ²_P: median {np.median(g.chi2 - g.chi2_projected):.2f}, "
              f"max {np.max(g.chi2 - g.chi2_projected):.2f}; runs {g.runs.mean():.0f} a draw")
    return df


if __name__ == "__main__":
    main()
