"""One batch of the three-test DEM loop's runs on the processes executor and on Dask, timed
(issue 11 item 10: the loop "with numba and 2 workers, and with Dask").

    python scripts/dask_loop_batch.py [--workers 2] [--specs 2]

The batch is the first calibration's start: the tutorial model at the points of
docs/diagnosis/study_noise_tol/dem_three_tests/measurements.csv (7 conditions, 3 model seeds),
its start point and ``--specs − 1`` finite-difference neighbours (21 runs each), computed
afresh into a new store per executor (nothing is taken from the shipped store), one executor
after the other on the same machine.  It prints each executor's wall time, the runs' summed
run time, and whether both gave the same numbers (they must: a run is its key's, wherever it
is computed).  The whole loop's wall time with either executor is its batches' (the loop waits
for each batch), so the ratio here carries over to the loop.
"""
from __future__ import annotations

import argparse
import json
import sqlite3
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> dict:
    from refdem.diagnosis.measurements import Measurements
    from refdem.diagnosis.model_spec import ModelSpec
    from refdem.diagnosis.predict import Predictor

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--specs", type=int, default=2, help="the start point and this many − 1 neighbours")
    a = ap.parse_args(argv)
    meas = Measurements.from_csv(ROOT / "docs" / "diagnosis" / "study_noise_tol" / "dem_three_tests"
                                 / "measurements.csv")
    base = ModelSpec.from_toml(ROOT / "docs" / "diagnosis" / "tutorial_model.toml")
    names = base.free_names()
    vals, bounds = base.values(), base.bounds()
    specs = [base] + [base.with_values({n: vals[n] + 0.1 * (hi - lo)})
                      for n, (lo, hi) in zip(names, bounds)][:a.specs - 1]
    out, means = {}, {}
    for executor in ("processes", "dask"):
        store = Path(tempfile.mkdtemp(prefix=f"dask-batch-{executor}-")) / "runs.sqlite"
        with Predictor(meas, backend="numba", seeds=(1001, 1002, 1003), store=store,
                       executor=executor, workers=a.workers, progress=False) as pred:
            t0 = time.perf_counter()
            preds = pred.predict_many(specs)
            wall = time.perf_counter() - t0
        con = sqlite3.connect(store)
        run_s = sum(json.loads(p)["wall_time"] for (p,) in
                    con.execute("SELECT provenance FROM runs WHERE state = 'done'"))
        n = con.execute("SELECT COUNT(*) FROM runs WHERE state = 'done'").fetchone()[0]
        con.close()
        means[executor] = np.concatenate([p.per_seed.ravel() for p in preds])
        out[executor] = {"runs": n, "wall_s": wall, "run_time_s": run_s,
                         "packing": run_s / (a.workers * wall)}
        print(f"{executor}: {n} runs, wall {wall:.1f} s on {a.workers} workers, their run time "
              f"{run_s:.1f} s (packing {out[executor]['packing']:.3f})", flush=True)
    same = bool(np.array_equal(means["processes"], means["dask"], equal_nan=True))
    out["same_numbers"] = same
    out["dask_over_processes"] = out["dask"]["wall_s"] / out["processes"]["wall_s"]
    print(f"the same numbers: {same}; Dask's wall time / the processes executor's: "
          f"{out['dask_over_processes']:.3f}")
    return out


if __name__ == "__main__":
    main()
