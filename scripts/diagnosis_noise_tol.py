"""The first calibration of every draw of a stored DEM study, with and without the stop within
the noise (``noise_tol``, refdem.diagnosis.fit): runs, χ² and the lack-of-fit p-value per draw.

    python scripts/diagnosis_noise_tol.py STORE --case "negative control, lifted cylinder" \\
        --model-seeds per-draw --draws 20 --tols 0.25,0.5,0.75 --csv OUT.csv

A calibration stopped within the noise walks the path of the one without the stop, and ends
earlier (with finite-difference Jacobians, the first calibration's default: the stop needs no
new Jacobian), so its runs are all in the store of a study made without it: this computes nothing
(the predictor is ``store_only``) and takes seconds per draw.  The negative control's loop adds
an effect only when the lack-of-fit test fails, so where every p is above 0.05 its false
alarms are 0 without the diagnosis being run again.
"""
from __future__ import annotations

import argparse

import numpy as np
import pandas as pd
from scipy import stats


def main(argv=None) -> pd.DataFrame:
    from refdem.campaign import RunStore
    from refdem.diagnosis import study
    from refdem.diagnosis.compare import compare
    from refdem.diagnosis.predict import Predictor

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--case", default="negative control, lifted cylinder")
    ap.add_argument("--model-seeds", default="per-draw", choices=["per-draw", "fixed"])
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--tols", default="0.25,0.5,0.75", help="noise_tol values besides none")
    ap.add_argument("--max-iterations", type=int, default=8, help="as investigate's default")
    ap.add_argument("--csv", default=None)
    a = ap.parse_args(argv)
    case = next(c for c in study.dem_cases() if c.name == a.case)
    base = study.study_model()
    truth = study.truth_spec(case, base)
    store = RunStore(a.store)
    kw = {"store": store, "executor": "serial", "workers": None}
    tols = [None] + [float(t) for t in a.tols.split(",") if t.strip()]
    rows = []
    for draw in range(a.draws):
        meas = study.laboratory(case.points, truth, study.laboratory_seeds(draw), "numba",
                                {**kw, "store_only": True})
        for tol in tols:
            pred = Predictor(meas, backend="numba", seeds=study.model_seeds_for(draw, a.model_seeds),
                             progress=False, store_only=True, **kw)
            cmp = compare(meas, base, predictor=pred, max_iterations=a.max_iterations, progress=None,
                          noise_tol=tol)
            rows.append({"draw": draw, "noise_tol": tol, "chi2": cmp.lof.chi2, "dof": cmp.lof.dof,
                         "p_value": cmp.lof.p_value, "runs": cmp.fit.runs,
                         "iterations": len(cmp.fit.history) - 1,
                         "stopped_because": cmp.fit.stopped_because})
    df = pd.DataFrame(rows)
    if a.csv:
        df.to_csv(a.csv, index=False)
    for tol, g in df.groupby(df.noise_tol.fillna(-1.0), sort=True):
        p = g.p_value.to_numpy()
        print(f"noise_tol {'none' if tol < 0 else tol}: χ² mean {g.chi2.mean():.2f} (sd {g.chi2.std():.2f}); "
              f"p mean {p.mean():.3f}, below 0.05 in {int((p < 0.05).sum())} of {len(p)}, "
              f"KS against uniform p {stats.kstest(p, 'uniform').pvalue:.2g}; "
              f"runs {g.runs.sum()} ({g.runs.mean():.0f} a draw)")
    return df


if __name__ == "__main__":
    main()
