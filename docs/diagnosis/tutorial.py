"""Tutorial: the model against measurements — where it fails, what is missing, the error falling.

Run:  python docs/diagnosis/tutorial.py --out out/tutorial
(The test suite runs it: tests/test_diagnosis_docs.py.)

The story.  A laboratory measured the static angle of repose of a soil in the lifted-cylinder
test, at two grain sizes and three cylinder diameters, and its funnel angle at three grain
sizes, five replicates each (``tutorial_measurements.csv``, beside this file).  We have the
paper's calibrated model of that soil: Hertz–Mindlin contacts with constant-directional-torque
rolling friction, no cohesion.  Does it fit?  If not, what is missing?

The measurements were made — this is a tutorial — by a model with one physical effect switched
on that ours lacks; which one is in ``tutorial_truth.json``, read only at the end.
``make_tutorial_data.py`` made both files.

So that this page runs in seconds, the tests here are the closed-form stand-ins of
:mod:`refdem.diagnosis.standins` (``StandinCylinder``, ``StandinFunnel``: formulas with the
structure the DEM tests show, plus seed noise), not DEM.  Everything below is the same for the
DEM tests — put ``LiftedCylinder`` and ``FunnelRepose`` in the CSV, ``--backend numba`` — only
slower (tens of DEM runs per model; see README.md "Where the runs go").
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import refdem.diagnosis.standins  # noqa: F401 - registers the stand-in tests
from refdem.campaign import RunStore
from refdem.diagnosis import Measurements, ModelSpec, Predictor, compare, diagnose, get_effect
from refdem.diagnosis.investigate import Investigation, add_effect

HERE = Path(__file__).resolve().parent
DATA = HERE / "tutorial_measurements.csv"
MODEL = HERE / "tutorial_model.toml"
TRUTH = HERE / "tutorial_truth.json"
#: the model's seeds (the measurements used others: see make_tutorial_data.py)
SEEDS = (1001, 1002, 1003)
#: the effects this tutorial considers (all built in; `refdem effects` lists them)
EFFECTS = ("cohesion", "polydispersity", "wall_friction", "rolling_law", "restitution")


def say(text=""):
    print(text, flush=True)


def main(out: Path, backend: str = "numpy", executor: str = "serial") -> dict:
    out.mkdir(parents=True, exist_ok=True)
    # every run is kept by its content key: run this page twice and the second computes nothing
    store = RunStore(out / "runs.sqlite", durable=False)

    say("## 1. The measurements")
    meas = Measurements.from_csv(DATA)
    say(meas.to_frame().to_string(index=False))

    say("\n## 2. The model: the paper's soil, with its free parameters")
    spec = ModelSpec.from_toml(MODEL)
    say(spec.describe())
    predictor = Predictor(meas, backend=backend, seeds=SEEDS, store=store, executor=executor,
                          progress=False)

    say("\n## 3. The first comparison (after calibrating the free parameters to all points)")
    cmp = compare(meas, spec, predictor=predictor, progress=say)
    cmp.write(out / "1_compare")
    say(cmp.summary())
    say(cmp.table()[["particle_diameter", "cylinder_diameter", "observable", "measured", "model",
                     "z"]].round({"particle_diameter": 3, "cylinder_diameter": 3, "measured": 2,
                                  "model": 2, "z": 2}).to_string(index=False))
    z = cmp.z
    exps = np.array([p.experiment for p in meas])
    say("Look at 1_compare/residuals.png and 1_compare/parity.png.  RMS z per test: "
        + ", ".join(f"{e} {np.sqrt(np.mean(z[exps == e] ** 2)):.2f}" for e in sorted(set(exps)))
        + ".  Residuals of a right model are noise (RMS z about 1, no pattern against the "
        "conditions); a pattern the frictions cannot follow is what the diagnosis looks for.")

    say("\n## 4. The diagnosis: which effect leans the residuals this way?")
    diag = diagnose(cmp, predictor=predictor, effects=[get_effect(e) for e in EFFECTS],
                    progress=say, suggest=False)
    diag.write(out / "2_diagnose")
    say(diag.printed_table()[["effect", "statistic", "p_adjusted", "absorbed_fraction", "estimate",
                      "verdict"]].to_string(index=False))
    top = diag.top_missing()
    if top is None:
        raise SystemExit("the diagnosis found nothing likely missing: see 2_diagnose/report.md")
    say(f"Most likely missing: {top}.  Why: its fingerprint (2_diagnose/fingerprints.png), once "
        "the part the frictions could mimic is removed, has the same shape as the residuals; "
        "the absorbed fraction says how much of it recalibration alone would have hidden.  "
        "Several effects can be 'likely missing' at once when the misfit is large — each alone "
        "would improve the fit — so only the best explanation (the lowest χ² + 2k after a "
        "first-order refit within the bounds) is added, and the diagnosis is run again after it.  "
        "(`refdem investigate` goes one step further: it refits on the model both this leader "
        "and, when the calibration moved far, the best effect seen from the start point, and "
        "keeps the one whose refit lowers the error most — dem_tutorial.py shows why.)")

    say(f"\n## 5. Add {top}, recalibrate, compare again")
    spec2 = add_effect(cmp.spec, get_effect(top), diag.estimates[top])
    cmp2 = compare(meas, spec2, predictor=predictor, progress=say)
    cmp2.write(out / f"3_compare_with_{top}")
    say(cmp2.summary())

    inv = Investigation(steps=[(cmp, diag, None), (cmp2, None, top)],
                        stopped_because="the tutorial stops after one added effect")
    inv.write(out / "history")
    h = inv.history()
    say("\n## 6. The error history")
    say(h.round(3).to_string(index=False))

    truth = json.loads(TRUTH.read_text())
    say(f"\n## 7. The truth: the measurements were made with {truth['effect']} "
        f"({truth['values']}); the refit found "
        + ", ".join(f"{k} = {v:.4g}" for k, v in cmp2.spec.values().items() if k in truth["values"]))
    say("\n## 8. It fits now.  What could it still be missing, and where would you look?")
    # a passing test says only that nothing large enough to show is missing: how large each
    # remaining effect could be and go unseen, and which unmeasured test would see it best
    # (DEM runs at the candidate tests: here the stand-ins' drum and other sizes)
    rest = [get_effect(e) for e in EFFECTS if e != top]
    diag2 = diagnose(cmp2, predictor=predictor, effects=rest, progress=None, suggest=False,
                     next_tests=True)
    diag2.write(out / "4_diagnose_after")
    nt = diag2.next_tests
    say(nt[["effect", "parameter", "size", "size_is", "best_test", "separation"]]
        .round({"size": 4, "separation": 1}).to_string(index=False))
    say("Each row: the parameter moved alone by the largest size these points could miss ('largest "
        "missed') — or by one step where no size within its bounds would show — and the test "
        "where a new measurement of five replicates would see it by that many standard errors "
        "beyond what recalibrating the frictions can mimic.  4_diagnose_after/next_measurements.csv "
        "has those tests as rows to fill in and append to the measurements.")
    summary = {"top": top, "verdict": diag.verdicts[top], "truth": truth["effect"],
               "after_fit": bool(diag2.nothing_missing),
               "next_tests": {e: pt.label() for e, pt in diag2.next_test_points.items()},
               "p_before": float(cmp.lof.p_value), "p_after": float(cmp2.lof.p_value),
               "rms_z_before": float(cmp.lof.rms_z), "rms_z_after": float(cmp2.lof.rms_z),
               "runs": {k: int(v) for k, v in predictor.runs_used.items()},
               "fitted": {k: float(v) for k, v in cmp2.spec.values().items() if k in truth["values"]}}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    predictor.close()
    return summary


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/tutorial")
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--executor", default="serial", choices=["serial", "processes", "dask"])
    a = ap.parse_args()
    main(Path(a.out), a.backend, a.executor)
