"""Hidden-effect cases of the diagnosis on real DEM runs (numba), end to end.

    python scripts/diagnosis_dem_case.py --case three_tests_cohesion --out DIR

The "laboratory" is the tutorial's model (docs/diagnosis/tutorial_model.toml: the paper's
optimum with soil-soil mu_s and mu_r free) with the hidden effect on, run at seeds 501-505
(n = 5 replicates); `refdem investigate` then starts from the model without it, at the model's
seeds 1001-1003.  Every run is kept in DIR/runs.sqlite (a second call computes nothing; a
stopped call resumes).  Cases:

* three_tests_cohesion / three_tests_negative: SJKR cohesion 2e4 J/m3 (soil-soil and
  soil-steel) hidden, or nothing hidden, in a three-test set at the sizes where the fingerprint
  table (docs/fingerprints/full) sees cohesion above the seed noise: funnel d = 6, 8 mm,
  lifted cylinder d = 6 mm at Dc = 50, 80 mm, drum d = 6 mm at 30 rpm and d = 8 mm at 10 and
  30 rpm -- 7 conditions, 10 points;
* thirteen_conditions_cohesion: the same cohesion hidden in the fingerprint table's 13
  conditions (funnel d = 6, 8, 10 mm; lifted cylinder Dc = 50, 80, 120 mm at d = 6 and 10 mm;
  drum 10 and 30 rpm at d = 6 and 8 mm), 20 points: issue 11 item 10's "three-test data set
  (about 13 conditions)";
* funnel_only_cohesion: the same laboratory, its funnel points only (the honest failure case:
  the funnel does not see cohesion);
* polydispersity: radii uniform in r(1 +- 0.2) hidden (issue 11 item 7's second effect on the
  DEM), at the one condition where the fingerprint table sees that spread -- the lifted
  cylinder at d = 6 mm, Dc = 120 mm (height and fitted angle, heap height) -- with the cylinder
  at Dc = 80 mm and the funnel at d = 6, 8 mm beside it: 4 conditions, 8 points;
  polydispersity_with_drum: the same with the drum at 30 rpm, d = 6 and 8 mm (6 conditions,
  10 points): the test that the first case's "cannot tell" needs;
* liggghts_cohesion / liggghts_negative: the laboratory is LIGGGHTS (another DEM code, each
  code in its own conventions), the model numba: cohesion as in three_tests_cohesion, or
  nothing, hidden in the funnel and lifted-cylinder points of that set (no drum: too slow on
  LIGGGHTS here);
* two_tests_cohesion: the liggghts_cohesion points with a numba laboratory (the same as
  three_tests_cohesion's at those points): the control that says what the other code changes;
* wall_friction / cohesion: soil-steel mu_s 0.3, or SJKR 4e4, in the lifted cylinder at
  d = 10 mm, Dc = 50, 65, 80 mm (both angles) -- the first DEM cases, which these data cannot
  reveal (docs/diagnosis/dem_wall_friction, dem_cohesion).

`--next-tests`: where the model fits, the diagnosis also names the test that would see what
these measurements could miss (refdem.diagnosis.candidates.blind_spot_tests; DEM runs at the
candidate points).  `--add-next CASE_DIR`: the laboratory also measures the points of
CASE_DIR/step0/diagnose/next_measurements.csv (what a user does with that file), and the loop
runs on the measurements with them (docs/diagnosis/dem_wall_friction/next_test).
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import fields
from pathlib import Path

import pandas as pd

from refdem.campaign import RunStore
from refdem.diagnosis import Measurements, ModelSpec, Point, Predictor, get_effect
from refdem.diagnosis.investigate import investigate

ROOT = Path(__file__).resolve().parents[1]
CYL10 = [("LiftedCylinder", {"particle_diameter": 0.010, "cylinder_diameter": dc}, obs)
         for dc in (0.05, 0.065, 0.08) for obs in ("angle_height_deg", "angle_fit_deg")]
FUNNEL = [("FunnelRepose", {"particle_diameter": 0.006}, "angle_height_deg"),
          ("FunnelRepose", {"particle_diameter": 0.006}, "angle_fit_deg"),
          ("FunnelRepose", {"particle_diameter": 0.008}, "angle_height_deg")]
CYL6 = [("LiftedCylinder", {"particle_diameter": 0.006, "cylinder_diameter": dc}, obs)
        for dc in (0.05, 0.08) for obs in ("angle_height_deg", "spread_radius")]
DRUM = [("RotatingDrum", {"particle_diameter": d, "rpm": rpm}, "dynamic_angle_deg")
        for d, rpm in ((0.006, 30.0), (0.008, 10.0), (0.008, 30.0))]
THREE = FUNNEL + CYL6 + DRUM
#: the fingerprint table's 13 conditions (docs/fingerprints/full): funnel d = 6, 8, 10 mm; lifted
#: cylinder Dc = 50, 80, 120 mm at d = 6 and 10 mm; drum 10 and 30 rpm at d = 6 and 8 mm -- the
#: observables of THREE where it has the condition, the heap height at d = 10 mm (its fitted
#: angle there has a seed spread of 3-15 degrees), 20 points
THIRTEEN = (FUNNEL + [("FunnelRepose", {"particle_diameter": 0.010}, "angle_height_deg")]
            + [("LiftedCylinder", {"particle_diameter": 0.006, "cylinder_diameter": dc}, obs)
               for dc in (0.05, 0.08, 0.12) for obs in ("angle_height_deg", "spread_radius")]
            + [("LiftedCylinder", {"particle_diameter": 0.010, "cylinder_diameter": dc}, obs)
               for dc in (0.05, 0.08, 0.12) for obs in ("angle_height_deg", "heap_height")]
            + [("RotatingDrum", {"particle_diameter": d, "rpm": rpm}, "dynamic_angle_deg")
               for d in (0.006, 0.008) for rpm in (10.0, 30.0)])
#: where the fingerprint table sees a ±20 % radius spread (docs/fingerprints/full): only the
#: lifted cylinder at d = 6 mm, Dc = 120 mm (fitted angle +4.2 deg = 6.2 tau, height angle and
#: heap height +3.8 and +3.9 tau); the cylinder at Dc = 80 mm and the funnel at 6 and 8 mm beside
#: it (the spread moves them by < 1 tau) pin the frictions.  4 conditions, 8 points
POLY = (FUNNEL + [("LiftedCylinder", {"particle_diameter": 0.006, "cylinder_diameter": 0.08}, obs)
                  for obs in ("angle_height_deg", "angle_fit_deg")]
        + [("LiftedCylinder", {"particle_diameter": 0.006, "cylinder_diameter": 0.12}, obs)
           for obs in ("angle_height_deg", "angle_fit_deg", "heap_height")])
#: POLY with the drum at 30 rpm, d = 6 and 8 mm: on POLY alone the spread's projected
#: fingerprint is the rolling law's and JKR cohesion's (|cos| 0.965: "cannot tell"), and the
#: fingerprint table's drum sees the rolling law and cohesion but not the spread
POLY_DRUM = POLY + [("RotatingDrum", {"particle_diameter": d, "rpm": 30.0}, "dynamic_angle_deg")
                    for d in (0.006, 0.008)]
COH2 = {"soil_soil.cohesion_energy_density": 2.0e4, "soil_wall.cohesion_energy_density": 2.0e4}
#: case -> (hidden effect or None, its values, points measured, points given to the diagnosis)
CASES = {
    "three_tests_cohesion": ("cohesion", COH2, THREE, THREE),
    "three_tests_negative": (None, {}, THREE, THREE),
    "thirteen_conditions_cohesion": ("cohesion", COH2, THIRTEEN, THIRTEEN),
    "funnel_only_cohesion": ("cohesion", COH2, THREE, FUNNEL),
    "polydispersity": ("polydispersity", {"size.relative_spread": 0.2}, POLY, POLY),
    "polydispersity_with_drum": ("polydispersity", {"size.relative_spread": 0.2}, POLY_DRUM, POLY_DRUM),
    "wall_friction": ("wall_friction", {"soil_wall.friction": 0.3}, CYL10, CYL10),
    "cohesion": ("cohesion", {"soil_soil.cohesion_energy_density": 4.0e4,
                              "soil_wall.cohesion_energy_density": 4.0e4}, CYL10, CYL10),
    # measurements from another DEM code (issue 11 item 8): LIGGGHTS is the laboratory, numba
    # the model, each in its own conventions; no drum (a LIGGGHTS drum at 6-8 mm takes 5-15 min)
    "liggghts_cohesion": ("cohesion", COH2, FUNNEL + CYL6, FUNNEL + CYL6),
    "liggghts_negative": (None, {}, FUNNEL + CYL6, FUNNEL + CYL6),
    # the liggghts_cohesion points with the laboratory on numba: what the other code changes
    "two_tests_cohesion": ("cohesion", COH2, FUNNEL + CYL6, FUNNEL + CYL6),
}
#: the laboratory's DEM code per case (default numba)
LAB_BACKEND = {"liggghts_cohesion": "liggghts", "liggghts_negative": "liggghts"}
LAB_SEEDS = (501, 502, 503, 504, 505)
#: the calibrations' patience (refdem.diagnosis.fit: 3 rejected trials in a row below the
#: comparison's seed noise end a fit; each trial of the three-test set is 21 DEM runs)
PATIENCE = 3
#: Levenberg-Marquardt iterations per calibration (each one about 63 DEM runs, ~8 min on two
#: cores for the three-test set); the default 8 would make a loop of several hours
MAX_ITERATIONS = 3
MODEL_SEEDS = (1001, 1002, 1003)


def _units(exp: str) -> dict:
    from refdem.experiments import EXPERIMENTS

    return EXPERIMENTS[exp].UNITS


class _InLiggghtsConventions(ModelSpec):
    """The spec's model in LIGGGHTS-PUBLIC 3.8.0's own conventions
    (:meth:`refdem.contact.ContactModel.liggghts`), as LIGGGHTS runs it: the laboratory of the
    liggghts_* cases.  The model under test keeps the reference's conventions (a user with
    another code's measurements does not get to choose)."""

    def contact_model(self):
        from refdem.contact.model import ContactModel

        ch = super().contact_model().choices
        return ContactModel.liggghts(rolling=ch["rolling"], cohesion=ch["cohesion"])


def next_points(case_dir: Path) -> list:
    """The (experiment, conditions, observable) rows of a case folder's
    step0/diagnose/next_measurements.csv: the points its diagnosis said to measure next."""
    from refdem.diagnosis.measurements import points_table

    todo = points_table(Path(case_dir) / "step0" / "diagnose" / "next_measurements.csv")
    return [(q.experiment, dict(q.conditions), q.observable) for q in todo]


def laboratory(case: str, store, executor: str, workers: int | None, extra=()) -> Measurements:
    """The hidden-effect measurements of ``case`` (and of the ``extra`` points): mean,
    sample std and n = 5 per point."""
    name, values, lab_points, _ = CASES[case]
    lab_points = list(lab_points) + [q for q in extra if q not in lab_points]
    base = ModelSpec.from_toml(ROOT / "docs" / "diagnosis" / "tutorial_model.toml")
    truth = base
    if name is not None:
        eff = get_effect(name)
        truth = eff.apply(base, {**eff.null_values(base), **values})
    if LAB_BACKEND.get(case) == "liggghts":
        truth = _InLiggghtsConventions(**{f.name: getattr(truth, f.name) for f in fields(truth)})
    pts = [Point(e, tuple(sorted(c.items())), o) for e, c, o in lab_points]
    with Predictor(pts, backend=LAB_BACKEND.get(case, "numba"), seeds=LAB_SEEDS, store=store, executor=executor,
                   workers=workers, label="laboratory") as lab:
        p = lab.predict(truth)
    return Measurements.from_frame(pd.DataFrame(
        [{"experiment": e, **c, "observable": o, "value": float(p.mean[i]), "std": float(p.std[i]),
          "n": len(LAB_SEEDS), "unit": _units(e)[o]} for i, (e, c, o) in enumerate(lab_points)]))


def main(case: str, out: Path, executor: str, workers: int | None, store_path: Path | None,
         max_steps: int, refit_max_iterations: int | None = None, replay: Path | None = None,
         noise_tol: float | None = None, max_iterations: int | None = None,
         measurements_from: Path | None = None, close_z: float | None = None,
         race_z: float | None = None, next_tests: bool = False, add_next: Path | None = None):
    """Run ``case`` into ``out``; returns the Investigation.  ``replay``: a case folder made
    before (its measurements.csv is read, no laboratory run) whose runs are all in the store:
    the model's Predictor then refuses to compute (``store_only``), so the loop takes seconds
    and a changed engine or decision shows up as missing runs."""
    out.mkdir(parents=True, exist_ok=True)
    store = RunStore(store_path or out / "runs.sqlite")
    base = ModelSpec.from_toml(ROOT / "docs" / "diagnosis" / "tutorial_model.toml")
    name, values, _, given = CASES[case]
    t0 = time.perf_counter()
    if replay is not None or measurements_from is not None:
        meas = Measurements.from_csv(Path(replay or measurements_from) / "measurements.csv")
    else:
        meas = laboratory(case, store, executor, workers,
                          extra=next_points(add_next) if add_next is not None else ())
    keep = {(e, tuple(sorted(c.items())), o) for e, c, o in given}
    if add_next is not None:
        keep |= {(e, tuple(sorted(c.items())), o) for e, c, o in next_points(add_next)}
    meas = Measurements(p for p in meas if (p.experiment, p.conditions, p.observable) in keep)
    meas.to_csv(out / "measurements.csv")
    t_lab = time.perf_counter() - t0
    with Predictor(meas, backend="numba", seeds=MODEL_SEEDS, store=store, store_only=replay is not None,
                   executor=executor, workers=workers) as pred:
        # candidates=[]: no search for a separating test (its candidate runs, a lifted cylinder
        # at Dc = 120 mm or a drum at 10 rpm and d = 6 mm, cost 1-2 min each), unless asked
        # where to measure next
        inv = investigate(meas, base, predictor=pred, max_steps=max_steps, max_rejections=PATIENCE,
                          candidates=None if next_tests else [],
                          max_iterations=max_iterations or MAX_ITERATIONS,
                          refit_jacobian="broyden", refit_max_iterations=refit_max_iterations,
                          noise_tol=noise_tol, close_z=close_z, race_z=race_z,
                          next_tests=next_tests)
        runs = dict(pred.runs_used)
        keys = sorted(pred.keys_used)
        wall_by_label = dict(pred.wall_used)
    inv.write(out)
    wall = time.perf_counter() - t0
    (out / "keys.json").write_text(json.dumps(keys))
    (out / "truth.json").write_text(json.dumps({"hidden": name, "values": values,
                                                 "laboratory_seeds": list(LAB_SEEDS),
                                                 "laboratory_backend": LAB_BACKEND.get(case, "numba")},
                                                indent=1))
    summary = {"case": case, "hidden": name, "truth": values, "runs": runs, "wall_s": wall,
               "laboratory_s": t_lab, "wall_by_label_s": wall_by_label, "executor": executor,
               "workers": workers, "stopped": inv.stopped_because, "noise_tol": noise_tol, "close_z": close_z,
               "race_z": race_z, "next_tests": next_tests,
               "added_next_from": str(add_next) if add_next is not None else None,
               "max_iterations": max_iterations or MAX_ITERATIONS,
               "loop_runs_by_experiment": run_time(store, keys)}
    # a second call, or a replay, computes nothing: keep the first call's cost (the
    # measurement), from this folder or from the replayed one
    old = (Path(replay) if replay is not None else out) / "summary.json"
    if old.exists():
        first = json.loads(old.read_text())
        summary = {**summary, "first_call": first.get("first_call", first)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(inv.history().to_string(index=False))
    print(runs, f"{wall:.0f} s")
    return inv


#: the shipped three-test loops (label, folder under docs/diagnosis, the noise_tol they ran with)
SHIPPED_LOOPS = [("three tests", "dem_three_tests", None),
                 ("three tests, --noise-tol 0.5", "study_noise_tol/dem_three_tests", 0.5)]


def replay_shipped(folder: str, noise_tol, *, race_z=None, quiet: bool = True):
    """One of :data:`SHIPPED_LOOPS` replayed from a copy of its store (replaying writes to a
    store; the shipped one stays as it is), computing nothing; returns the Investigation."""
    import contextlib
    import io
    import shutil
    import tempfile

    case_dir = ROOT / "docs" / "diagnosis" / folder
    with tempfile.TemporaryDirectory(prefix="refdem-replay-") as d:   # removed afterwards
        tmp = Path(d)
        shutil.copy(case_dir / "runs.sqlite", tmp / "runs.sqlite")
        with contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext():
            return main("three_tests_cohesion", tmp / "out", "serial", 1, tmp / "runs.sqlite", 1, 6,
                        replay=case_dir, noise_tol=noise_tol, race_z=race_z)


def replay_first_step(folder: Path, store_path: Path, noise_tol=None):
    """(comparison, diagnosis, run keys) of a case folder's first step — the calibration and the
    diagnosis, as :func:`main`'s loop makes them — replayed from ``store_path`` computing
    nothing: for a loop whose store holds that step's runs and not yet its refits.  A call
    that departs from the loop's own (other settings, a changed engine) finds runs missing."""
    from refdem.diagnosis.compare import compare
    from refdem.diagnosis.diagnose import diagnose

    meas = Measurements.from_csv(Path(folder) / "measurements.csv")
    base = ModelSpec.from_toml(ROOT / "docs" / "diagnosis" / "tutorial_model.toml")
    with Predictor(meas, backend="numba", seeds=MODEL_SEEDS, store=RunStore(store_path),
                   store_only=True, executor="serial", progress=False) as pred:
        # investigate's step 0 with this script's settings (main)
        cmp = compare(meas, base, predictor=pred, max_iterations=MAX_ITERATIONS, progress=None,
                      jacobian="finite-difference", final_jacobian=True, label="calibration",
                      max_rejections=PATIENCE, noise_tol=noise_tol)
        diag = diagnose(cmp, predictor=pred, candidates=[], progress=None, step=0)
        keys = sorted(pred.keys_used)
    return cmp, diag, keys


def run_time(store, keys) -> dict:
    """Runs and run time (s, from each run's provenance) per experiment of the runs ``keys``
    in ``store``: what the loop costs, whether its runs were computed now or found there."""
    out: dict = {}
    for key in keys:
        run = store.get(key)
        rec = out.setdefault(run["experiment"], {"runs": 0, "run_time_s": 0.0})
        rec["runs"] += 1
        rec["run_time_s"] += float((run["provenance"] or {}).get("wall_time", 0.0))
    return out


def export(dirs, store_path: Path, dst: Path) -> int:
    """Copy the runs the cases in ``dirs`` used (their keys.json) from ``store_path`` into a
    new store ``dst`` (what docs/diagnosis/dem_tutorial.py replays); returns the count."""
    import sqlite3

    keys = sorted({k for d in dirs for k in json.loads((Path(d) / "keys.json").read_text())})
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.exists():
        dst.unlink()
    RunStore(dst).close()                # the schema, empty
    con = sqlite3.connect(dst)
    con.execute("ATTACH DATABASE ? AS src", (str(store_path),))
    # failed runs too: a stored outcome the replay must find (e.g. a drum fill with no room)
    con.executemany("INSERT INTO runs SELECT * FROM src.runs WHERE key = ? AND state IN ('done', 'failed')",
                    [(k,) for k in keys])
    con.commit()
    n = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    con.execute("DETACH DATABASE src")
    con.execute("PRAGMA journal_mode = DELETE")
    con.execute("VACUUM")
    con.close()
    if n != len(keys):
        raise SystemExit(f"only {n} of the {len(keys)} runs are done or failed in {store_path}")
    return n


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="three_tests_cohesion", choices=sorted(CASES))
    ap.add_argument("--out", required=True, help="case folder (with --export: the new store)")
    ap.add_argument("--store", default=None, help="run store (default OUT/runs.sqlite)")
    ap.add_argument("--executor", default="processes")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-steps", type=int, default=1)
    ap.add_argument("--refit-max-iterations", type=int, default=None,
                    help="the refits' iterations (default: the calibration's 3; the shipped "
                         "store, docs/diagnosis/dem_three_tests, was made with 6)")
    ap.add_argument("--noise-tol", type=float, default=None,
                    help="every calibration's stop within the noise (refdem.diagnosis.fit; default off, "
                         "as the shipped cases were made)")
    ap.add_argument("--close-z", type=float, default=None,
                    help="refit a likely-missing runner-up this close to the leader too "
                         "(standard errors of the noise; default refdem's CLOSE_Z; 0: never)")
    ap.add_argument("--race-z", type=float, default=None,
                    help="race the contenders after the first (refdem's RACE_Z by default; "
                         "negative: never, as the shipped cases before 25 Dec 2026 were made)")
    ap.add_argument("--max-iterations", type=int, default=None,
                    help=f"Levenberg-Marquardt iterations per calibration (default {MAX_ITERATIONS})")
    ap.add_argument("--replay", default=None, metavar="CASE_DIR",
                    help="replay a case folder made before from --store, computing nothing")
    ap.add_argument("--measurements-from", default=None, metavar="CASE_DIR",
                    help="read the measurements of a case folder made before (no laboratory runs) "
                         "and run the loop, computing what --store lacks (a loop with other settings "
                         "on the same data)")
    ap.add_argument("--export", nargs="+", default=None, metavar="CASE_DIR",
                    help="instead of running: copy the runs these case folders used from "
                         "--store into the new store --out (the tutorial's shipped store)")
    ap.add_argument("--next-tests", action="store_true",
                    help="where the model fits, name the test that would see what these "
                         "measurements could miss (DEM runs at the candidate points)")
    ap.add_argument("--add-next", default=None, metavar="CASE_DIR",
                    help="the laboratory also measures CASE_DIR/step0/diagnose/next_measurements.csv's "
                         "points, and the loop runs with them")
    a = ap.parse_args()
    if a.export:
        print(export(a.export, Path(a.store), Path(a.out)), "runs exported to", a.out)
        raise SystemExit(0)
    main(a.case, Path(a.out), a.executor, a.workers, Path(a.store) if a.store else None, a.max_steps,
         a.refit_max_iterations, Path(a.replay) if a.replay else None, a.noise_tol, a.max_iterations,
         Path(a.measurements_from) if a.measurements_from else None, a.close_z, a.race_z,
         a.next_tests, Path(a.add_next) if a.add_next else None)
