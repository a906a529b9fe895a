"""How far a refit ends from where its linearised optimum said it would: the premise of the
race between contenders (refdem.diagnosis.investigate, ``race_z``).

    python scripts/race_premise.py --draws 20 --csv OUT.csv
    python scripts/race_premise.py --dem --csv OUT.csv     # the shipped DEM loops, replayed

Every refit of the stand-in study's hidden-effect cases (the loop run without the race, so
that each refit goes to its end), and every fresh finite-difference Jacobian on its way
(``FitResult.history``: ``chi2_linearised`` and ``comparison_noise`` per iteration), gives

    q = (χ²_lin − χ²_end) / noise,

χ²_lin the χ² at the linearised optimum from that Jacobian, χ²_end the χ² the search ended
at (both under the σ the search held fixed), noise the comparison's seed noise there
(refdem.diagnosis.fit.comparison_noise).  The race gives a refit up when χ²_lin − z·noise
stays above the bound it must beat; it gives up wrongly only if the refit would have ended
below the bound, which needs q > z.  So the share of q above z bounds the race's wrong
give-ups, whatever the bound.  A refit's own χ² at the iteration is printed beside it
(q_now = (χ²_now − χ²_end)/noise: what giving up on the current χ² alone would risk).
``--dem``: the same from the two shipped three-test DEM loops (docs/diagnosis/dem_three_tests
and docs/diagnosis/study_noise_tol/dem_three_tests), replayed from copies of their stores
without the race: seconds, nothing computed.
"""
from __future__ import annotations

import argparse

import numpy as np
import pandas as pd


def _fit_rows(inv, **labels) -> list:
    """One row per fresh finite-difference Jacobian of every fit of ``inv``."""
    fits = [("calibration", inv.steps[0][0].fit)] + [(f"refit {t.effect}", t.comparison.fit)
                                                     for t in inv.trials]
    rows = []
    for what, f in fits:
        end = f.history[-1]["chi2"]
        for h in f.history:
            if "chi2_linearised" not in h:
                continue
            rows.append({**labels, "fit": what, "iteration": h["iteration"],
                         "chi2_now": h["chi2"], "chi2_linearised": h["chi2_linearised"],
                         "chi2_end": end, "noise": h["comparison_noise"],
                         "q": (h["chi2_linearised"] - end) / h["comparison_noise"],
                         "q_now": (h["chi2"] - end) / h["comparison_noise"]})
    return rows


def dem_rows() -> list:
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("dem_case", root / "scripts" / "diagnosis_dem_case.py")
    dem_case = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dem_case)
    rows = []
    for label, folder, tol in dem_case.SHIPPED_LOOPS:
        rows += _fit_rows(dem_case.replay_shipped(folder, tol, race_z=-1), case=label, draw=0)
    return rows


def main(argv=None) -> pd.DataFrame:
    import refdem.diagnosis.standins  # noqa: F401 - registers the stand-ins
    from refdem.campaign import RunStore
    from refdem.diagnosis import study
    from refdem.diagnosis.investigate import investigate
    from refdem.diagnosis.predict import Predictor

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--first-draw", type=int, default=0)
    ap.add_argument("--cases", default="cohesion,polydispersity,wall friction,polydispersity, drum at 4 speeds",
                    help="stand-in case names, comma-separated (a name with a comma is recognised whole)")
    ap.add_argument("--store", default=None, help="a RunStore to reuse (default: in memory per run)")
    ap.add_argument("--dem", action="store_true", help="the shipped DEM loops instead")
    ap.add_argument("--csv", default=None)
    a = ap.parse_args(argv)
    if a.dem:
        return _report(pd.DataFrame(dem_rows()), a.csv)
    allc = study.standin_cases()
    names = [c.name for c in allc]
    from refdem.app.diagnosis_cli import _case_names

    want = _case_names(a.cases, names)
    cases = [c for c in allc if c.name in want]
    import tempfile
    from pathlib import Path

    store = RunStore(a.store or Path(tempfile.mkdtemp(prefix="race-premise-")) / "runs.sqlite",
                     durable=False)
    base = study.study_model()
    rows = []
    for case in cases:
        truth = study.truth_spec(case, base)
        for draw in range(a.first_draw, a.first_draw + a.draws):
            kw = {"store": store, "executor": "serial", "workers": None}
            meas = study.laboratory(case.points, truth, study.laboratory_seeds(draw, 5), "numpy", kw)
            pred = Predictor(meas, backend="numpy", seeds=study.model_seeds_for(draw, "per-draw"),
                             progress=False, **kw)
            inv = investigate(meas, base, predictor=pred, max_steps=2, progress=None, race_z=-1)
            rows += _fit_rows(inv, case=case.name, draw=draw)
            print(f"{case.name} draw {draw}: {len(inv.trials)} refits", flush=True)
    return _report(pd.DataFrame(rows), a.csv)


def _report(df, csv) -> pd.DataFrame:
    if csv:
        df.to_csv(csv, index=False)
    refits = df[df.fit.str.startswith("refit")]
    first = refits.groupby(["case", "draw", "fit"], sort=False).head(1)
    for label, g in [("all fits", df), ("refits", refits),
                     ("refits, their first fresh Jacobian", first)]:
        q = g.q.to_numpy()
        if not len(q):
            continue
        print(f"{label}: {len(q)} fresh Jacobians; q median {np.median(q):.2f}, "
              f"above 1: {np.mean(q > 1):.3f}, above 2: {np.mean(q > 2):.3f}, "
              f"above 3: {np.mean(q > 3):.3f}, max {q.max():.2f}; "
              f"q_now above 2: {np.mean(g.q_now > 2):.3f}")
    return df


if __name__ == "__main__":
    main()
