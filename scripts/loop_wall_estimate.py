"""The wall time of a shipped DEM loop on W workers, from its stored run times and its batches.

    python scripts/loop_wall_estimate.py [--workers 2] [--race-z Z]

Core-seconds / W is the wall time only if every batch of runs packed perfectly onto the
workers.  The loop's runs come in batches (one ``Predictor.predict_many`` call each: a trial
point's 21 runs, a Jacobian's 21·k), and a batch ends with its slowest worker, so each batch's
tail is idle time.  This replays the two shipped three-test loops (docs/diagnosis/dem_three_tests,
docs/diagnosis/study_noise_tol/dem_three_tests; nothing computed), records the runs each batch
asked for that no earlier batch had, and schedules them longest first on W workers (as
``refdem.campaign.runner.run_tasks`` does, greedy onto the first free worker), with each run's
wall time from its provenance in the store.  The runs' stored times were taken with other jobs
sharing the machine at times, so all three figures are upper bounds of an idle machine's.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import sqlite3
from pathlib import Path

from refdem.diagnosis.plan import makespan   # the longest-first packing refdem plan uses too

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--race-z", type=float, default=None, help="as investigate's (default RACE_Z)")
    a = ap.parse_args(argv)
    spec = importlib.util.spec_from_file_location("dem_case", ROOT / "scripts" / "diagnosis_dem_case.py")
    dem_case = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dem_case)
    from refdem.diagnosis.predict import Predictor

    out = []
    for label, folder, tol in dem_case.SHIPPED_LOOPS:
        batches, seen = [], set()
        orig = Predictor.predict_many

        def spy(self, specs, seeds=None, **kw):
            keys = {t.key for s in specs for t in self.tasks(s, self.seeds if seeds is None else seeds).values()}
            new = keys - seen
            seen.update(new)
            if new:
                batches.append(sorted(new))
            return orig(self, specs, seeds, **kw)

        Predictor.predict_many = spy
        try:
            dem_case.replay_shipped(folder, tol, race_z=a.race_z)
        finally:
            Predictor.predict_many = orig
        # immutable: the shipped store is read, never written
        store = ROOT / "docs" / "diagnosis" / folder / "runs.sqlite"
        con = sqlite3.connect(f"file:{store}?mode=ro&immutable=1", uri=True)
        wall = {k: json.loads(p)["wall_time"] for k, p in
                con.execute("SELECT key, provenance FROM runs WHERE state IN ('done', 'failed')")}
        con.close()
        times = [[wall[k] for k in b] for b in batches]
        core = sum(map(sum, times))
        span = sum(makespan(t, a.workers) for t in times)
        rec = {"loop": label, "batches": len(batches), "runs": sum(map(len, times)),
               "core_s": core, "perfect_packing_h": core / a.workers / 3600,
               "batch_schedule_h": span / 3600, "idle_share": 1 - core / (a.workers * span)}
        out.append(rec)
        print(f"{label}: {rec['runs']} runs in {rec['batches']} batches, {core:,.0f} core-s; on "
              f"{a.workers} workers {rec['perfect_packing_h']:.2f} h if perfectly packed, "
              f"{rec['batch_schedule_h']:.2f} h batch by batch (idle {100 * rec['idle_share']:.0f} %)")
    return out


if __name__ == "__main__":
    main()
