"""The diagnosis by hand, in the Python API — and an effect of your own (issue 11 item 9, page 2).

Run:  python docs/diagnosis/by_hand.py --out out/by_hand
(The test suite runs it: tests/test_diagnosis_docs.py.)

`refdem investigate` does all of this in one command.  Here each step is spelled out, for
someone who wants to see the numbers behind the verdict or to add an effect of their own.
So that the page runs in seconds it uses the closed-form stand-ins of the three tests
(:mod:`refdem.diagnosis.standins`, formulas with seed noise: ``StandinCylinder`` etc.); put
``LiftedCylinder``, ``RotatingDrum`` and ``FunnelRepose`` in their place and the same code
runs DEM (the tutorial, docs/diagnosis/tutorial.py, does).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

import refdem.diagnosis.standins  # noqa: F401 - registers the stand-in tests
from refdem.campaign import RunStore
from refdem.diagnosis import (Effect, EffectParameter, Measurements, ModelSpec, Predictor, compare,
                              diagnose, get_effect, register_effect)
from refdem.diagnosis.diagnose import probes_for
from refdem.diagnosis.investigate import add_effect


def laboratory(spec, points, seeds=range(1, 6)) -> Measurements:
    """Step 0, only because this page has no laboratory: measurements made by a hidden truth."""
    rows = []
    for exp, cond, obs in points:
        vals = [spec.experiment(exp, cond).run(backend="numpy", seed=s)[obs] for s in seeds]
        rows.append({"experiment": exp, **cond, "observable": obs, "value": np.mean(vals),
                     "std": np.std(vals, ddof=1), "n": len(vals), "unit": "deg"})
    return Measurements.from_frame(pd.DataFrame(rows))


def main(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)

    # 1. An effect of your own: the wall's sliding friction alone (the built-in `wall_friction`
    #    frees the wall's rolling friction too).  It declares what it changes (a ModelSpec
    #    parameter), where it vanishes (null=None: at the baseline's current value), its bounds,
    #    the physical sign (0: either way) and the finite-difference step.  A plugin package
    #    would register it through the entry-point group "refdem.effects" instead.
    wall_sliding = Effect(
        name="wall_sliding",
        physics="Grains slide on a smoother or rougher steel than assumed: the soil–steel "
                "sliding friction differs from the model's.",
        parameters=(EffectParameter("soil_wall.friction", None, (0.05, 1.2), sign=0, step=0.2),))
    register_effect(wall_sliding)

    # 2. Measurements: the lifted cylinder at three diameters and two grain sizes, and the
    #    funnel at three sizes.  The hidden truth has a smoother wall (soil–steel μ_s 0.2
    #    instead of 0.8).  The funnel matters: the wall's sliding friction barely acts there, so
    #    the funnel pins the soil's own frictions, and those can then no longer mimic the
    #    wall's effect in the cylinder (with the cylinder alone the diagnosis says "cannot
    #    tell": 97 % of the wall's fingerprint is a uniform shift that μ_r reproduces).
    points = ([("StandinCylinder", {"particle_diameter": d, "cylinder_diameter": dc}, "angle_height_deg")
               for d in (0.006, 0.010) for dc in (0.05, 0.08, 0.12)]
              + [("StandinFunnel", {"particle_diameter": d}, "angle_height_deg")
                 for d in (0.006, 0.008, 0.010)])
    base = ModelSpec.default()
    meas = laboratory(base.with_values({"soil_wall.friction": 0.2}), points)
    meas.to_csv(out / "measurements.csv")

    # 3. A predictor: the model's runs at these points, three seeds the laboratory did not use,
    #    kept in a store (a second call with the same model computes nothing).
    pred = Predictor(meas, backend="numpy", seeds=(1001, 1002, 1003),
                     store=RunStore(out / "runs.sqlite", durable=False), progress=False)

    # 4. Compare: calibrate the free parameters (μ_s, μ_r soil–soil, μ_r soil–steel), then z.
    cmp = compare(meas, base, predictor=pred, progress=None)
    print(cmp.summary())
    print(cmp.table()[["cylinder_diameter", "particle_diameter", "measured", "model", "z"]].round(2))

    # 5. Fingerprints by hand: switch each effect on by one step, same seeds on both sides.
    effects = [get_effect("cohesion"), get_effect("polydispersity"), wall_sliding]
    for probe in probes_for(cmp.spec, effects):
        print(f"{probe.effect.name}: one step = {probe.steps}")

    # 6. The diagnosis: score tests after projecting off what μ_s, μ_r can mimic.
    diag = diagnose(cmp, predictor=pred, effects=effects, progress=None, suggest=False)
    print(diag.printed_table()[["effect", "statistic", "p_adjusted", "absorbed_fraction", "verdict"]])
    diag.write(out / "diagnose")

    # 7. Add the most likely one, refit with its parameter free, compare again.
    top = diag.top_missing()
    if top is None:
        raise SystemExit("nothing is likely missing: see diagnose/report.md")
    fixed = compare(meas, add_effect(cmp.spec, get_effect(top), diag.estimates[top]),
                    predictor=pred, progress=None)
    print(f"after adding {top}: {fixed.summary()}")
    summary = {"top": top, "verdict": diag.verdicts[top], "p_before": cmp.lof.p_value,
               "p_after": fixed.lof.p_value, "rms_z_before": cmp.lof.rms_z,
               "rms_z_after": fixed.lof.rms_z, "wall_friction": fixed.spec.values()["soil_wall.friction"]}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/by_hand")
    main(Path(ap.parse_args().out))
