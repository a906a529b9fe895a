"""The diagnosis on real DEM runs (numba): a cheap end-to-end check, and the hidden-effect cases.

The default test runs the whole chain — measurements made by the DEM at laboratory seeds,
calibration, the fingerprints of every built-in effect (each one run on the real experiment:
SJKR and JKR cohesion, a size spread, the wall's friction, EPSD, restitution), the verdicts and
the reports — on the lifted cylinder at 12 mm, where a run takes about a second.  At that size
a heap has 65–250 grains and its angle scatters by ±2–6° between seeds, too much to find a
small effect, so this test checks the plumbing and the negative control only.

The hidden-effect cases of issue 11 item 7 at sizes where the effects rise above the seed
noise are ``slow`` (tens of minutes each on one core): ``pytest -m slow tests/test_diagnosis_dem.py``.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from refdem.diagnosis import Measurements, ModelSpec, Point, Predictor, compare, diagnose, get_effect
from refdem.diagnosis.diagnose import CANNOT_TELL, LIKELY, NOT_INDICATED, probes_for
from refdem.diagnosis.effects import EFFECTS
from refdem.diagnosis.investigate import investigate

pytest.importorskip("numba")

LAB_SEEDS = (501, 502, 503, 504, 505)
MODEL_SEEDS = (1001, 1002, 1003)


def laboratory(points, spec, tmp_path, seeds=LAB_SEEDS) -> Measurements:
    pts = [Point(e, tuple(sorted(c.items())), o) for e, c, o in points]
    with Predictor(pts, backend="numba", seeds=seeds, store=tmp_path / "lab.sqlite",
                   progress=False) as pred:
        p = pred.predict(spec)
    rows = [{"experiment": e, **c, "observable": o, "value": float(p.mean[i]),
             "std": float(p.std[i]), "n": len(seeds), "unit": "deg"}
            for i, (e, c, o) in enumerate(points)]
    return Measurements.from_frame(pd.DataFrame(rows))


def small_model():
    """The paper's model with only μ_r free: the cheapest calibration that still is one."""
    base = ModelSpec.default()
    for name in ("soil_soil.friction", "soil_wall.rolling_friction"):
        base = base.fixed(name)
    return base


def test_negative_control_on_dem_end_to_end(tmp_path):
    points = [("LiftedCylinder", {"particle_diameter": 0.012, "cylinder_diameter": dc,
                                  "lift_speed": 0.2}, "angle_height_deg") for dc in (0.05, 0.08)]
    spec = small_model()
    meas = laboratory(points, spec.with_values({"soil_soil.rolling_friction": 0.42}), tmp_path)
    with Predictor(meas, backend="numba", seeds=MODEL_SEEDS, store=tmp_path / "runs.sqlite",
                   progress=False) as pred:
        cmp = compare(meas, spec, predictor=pred, progress=None)
        assert cmp.fit.runs > 0 and len(cmp.fit.names) == 1
        diag = diagnose(cmp, predictor=pred, progress=None, suggest=False)
        runs = dict(pred.runs_used)
    # the negative control: data from the model itself (other seeds, another μ_r) fit
    assert cmp.lof.p_value > 0.05, cmp.summary()
    assert diag.top_missing() is None
    assert set(diag.verdicts.values()) <= {NOT_INDICATED, CANNOT_TELL}
    # every built-in effect was actually run on the DEM (none skipped as unrunnable)
    assert {s.effect for s in diag.scores} == {"cohesion", "cohesion_jkr", "polydispersity",
                                               "wall_friction", "rolling_law", "restitution"}
    # every tested parameter was run: the baseline and each probe, per point and seed (counted
    # before the noise screen, which may drop a column from diag.probes afterwards)
    tested = probes_for(cmp.spec, list(EFFECTS.values()))
    assert runs["sensitivities"] == 2 * len(MODEL_SEEDS) * (1 + sum(len(p.specs) for p in tested))
    assert sum(len(p.specs) for p in diag.probes) <= sum(len(p.specs) for p in tested)
    out = diag.write(tmp_path / "diag")
    cmp.write(tmp_path / "cmp")
    d = pd.read_csv(out / "diagnosis.csv")
    assert len(d) == 6 and np.isfinite(d.statistic).all()


# ----------------------------------------------------------------------------- slow cases
#: the points of scripts/diagnosis_dem_case.py (its runs are the measured ones in docs/diagnosis)
CYL = [("LiftedCylinder", {"particle_diameter": 0.010, "cylinder_diameter": dc}, obs)
       for dc in (0.05, 0.065, 0.08) for obs in ("angle_height_deg", "angle_fit_deg")]
COHESION = {"soil_soil.cohesion_energy_density": 4.0e4, "soil_wall.cohesion_energy_density": 4.0e4}


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured (docs/diagnosis/study.md, dem_cohesion/): with these points, 5 laboratory seeds and "
    "3 model seeds the recalibrated baseline already fits (chi2 = 8.10 on 4 dof, p = 0.16): the "
    "lifted cylinder at d = 10 mm, Dc <= 80 mm is too noisy to reveal SJKR 4e4 J/m3"))
def test_hidden_cohesion_in_the_lifted_cylinder_is_found(tmp_path):
    """Issue 11 item 7 on the DEM: cohesion hidden in lifted-cylinder data is ranked first,
    likely missing, and adding it brings p > 0.05 and the RMS z down by half."""
    from pathlib import Path

    base = ModelSpec.from_toml(Path(__file__).parents[1] / "docs" / "diagnosis" / "tutorial_model.toml")
    eff = get_effect("cohesion")
    meas = laboratory(CYL, eff.apply(base, {**eff.null_values(base), **COHESION}), tmp_path)
    with Predictor(meas, backend="numba", seeds=MODEL_SEEDS, store=tmp_path / "runs.sqlite",
                   executor="processes", progress=False) as pred:
        inv = investigate(meas, base, predictor=pred, max_steps=1, progress=print)
    cmp0, diag0, _ = inv.steps[0]
    assert cmp0.lof.p_value < 0.05, "the baseline already fits: the hidden cohesion was not seen"
    assert diag0.ranked()[0].effect == "cohesion"
    assert diag0.verdicts["cohesion"] == LIKELY
    h = inv.history()
    assert h.p_value.iloc[-1] > 0.05
    assert h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]
