"""How often does the diagnosis get it right?  Hidden effects, many noise draws (issue 11 item 7).

A *case* plants one effect (or none: the negative control) in a "truth" model, makes
laboratory measurements from it — the mean, standard deviation and count of ``replicates``
runs at seeds the diagnosis never uses — and gives them, with the baseline model, to
:func:`~refdem.diagnosis.investigate.investigate`.  Repeated over ``draws`` independent sets of
laboratory seeds, it reports per case:

* how often the hidden effect is ranked first with the verdict ``likely missing``;
* how often, after adding it, the lack-of-fit test passes (p > 0.05) and the RMS z is at least
  50 % lower than at the start;
* for the negative control, the false-alarm rate (any ``likely missing``; goal ≤ 5 %);
* for a case whose expected verdict is ``cannot tell``, how often that is what it said.

``world="standin"`` uses the closed-form stand-ins (:mod:`refdem.diagnosis.standins`: seconds
per draw, a check of the statistics under their own assumptions); ``world="dem"`` runs the
real tests on a DEM backend at small particle counts (hours for 20 draws — run on demand:
``refdem diagnosis-study --world dem``).
"""
from __future__ import annotations

import math

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats


@dataclass(frozen=True)
class Case:
    name: str
    effect: str | None                 # the hidden effect (None: the negative control)
    values: dict                       # its parameter values in the truth
    points: tuple                      # (experiment, conditions, observable)
    expect: str = "likely missing"     # or "cannot tell with these measurements" / "nothing missing"
    base_values: dict = field(default_factory=dict)   # truth's base parameters (off the start)


def _cond(**kw):
    return kw


def standin_cases() -> list[Case]:
    """The cases of issue 11 item 7 on the stand-ins."""
    funnel = tuple(("StandinFunnel", _cond(particle_diameter=d), "angle_height_deg")
                   for d in (0.006, 0.008, 0.010))
    cylinder = tuple(("StandinCylinder", _cond(particle_diameter=d, cylinder_diameter=dc), "angle_height_deg")
                     for d in (0.006, 0.010) for dc in (0.05, 0.08, 0.12))
    drum = tuple(("StandinDrum", _cond(particle_diameter=0.008, rpm=r), "dynamic_angle_deg")
                 for r in (10.0, 30.0))
    # a size spread shows only in the drum's speed dependence (the static angles take it up
    # uniformly, and so does a recalibrated μ_r): two speeds show it in about half of the
    # draws, four in nearly all (tests/test_diagnosis_loop.py's polydispersity test)
    drum4 = tuple(("StandinDrum", _cond(particle_diameter=0.008, rpm=r), "dynamic_angle_deg")
                  for r in (5.0, 10.0, 20.0, 30.0))
    # effect sizes: a few degrees, as the DEM shows them (docs/diagnosis_steps), and small
    # enough that the baseline's calibration stays inside the paper's parameter ranges
    coh = {"soil_soil.cohesion_energy_density": 2.0e4, "soil_wall.cohesion_energy_density": 2.0e4}
    shifted = {"soil_soil.friction": 0.95, "soil_soil.rolling_friction": 0.42}
    return [
        Case("negative control", None, {}, funnel + cylinder + drum, "nothing missing", shifted),
        Case("cohesion", "cohesion", coh, funnel + cylinder, base_values=shifted),
        Case("polydispersity", "polydispersity", {"size.relative_spread": 0.4}, cylinder + drum,
             base_values=shifted),
        Case("polydispersity, drum at 4 speeds", "polydispersity", {"size.relative_spread": 0.4},
             cylinder + drum4, base_values=shifted),
        Case("wall friction", "wall_friction", {"soil_wall.friction": 0.2}, funnel + cylinder,
             base_values=shifted),
        Case("cohesion, funnel only", "cohesion", coh, funnel,
             "cannot tell with these measurements", shifted),
    ]


def dem_cases() -> list[Case]:
    """The same cases on the DEM tests, at the cheapest sizes where the effects rise above the
    seed noise (docs/diagnosis_steps: SJKR 1e4 J/m³ lifts the lifted cylinder's height angle by
    about 2° at d = 8 mm, Dc = 80 mm, against a seed spread of 1–1.5°).  Each draw is tens of
    DEM runs per model: hours for 20 draws; run on demand."""
    cyl = tuple(("LiftedCylinder", _cond(particle_diameter=d, cylinder_diameter=dc), obs)
                for d, dc in ((0.010, 0.05), (0.010, 0.065), (0.010, 0.08), (0.008, 0.05))
                for obs in ("angle_height_deg", "angle_fit_deg"))
    funnel = tuple(("FunnelRepose", _cond(particle_diameter=d), "angle_height_deg") for d in (0.008, 0.010))
    drum = tuple(("RotatingDrum", _cond(particle_diameter=0.012, rpm=r), "dynamic_angle_deg")
                 for r in (10.0, 30.0))
    coh = {"soil_soil.cohesion_energy_density": 4.0e4, "soil_wall.cohesion_energy_density": 4.0e4}
    shifted = {"soil_soil.friction": 0.95, "soil_soil.rolling_friction": 0.42}
    return [
        Case("negative control", None, {}, cyl + drum, "nothing missing", shifted),
        # the cheapest DEM false-alarm rate: the lifted cylinder alone (a draw is minutes on
        # two workers, where the drum makes it about an hour); what the diagnosis says when
        # nothing is missing, under the DEM's own seed noise rather than a stand-in's
        Case("negative control, lifted cylinder", None, {}, cyl, "nothing missing", shifted),
        Case("cohesion", "cohesion", coh, cyl + funnel, base_values=shifted),
        Case("polydispersity", "polydispersity", {"size.relative_spread": 0.4}, cyl + drum,
             base_values=shifted),
        Case("wall friction", "wall_friction", {"soil_wall.friction": 0.3}, cyl + funnel,
             base_values=shifted),
        Case("cohesion, funnel only", "cohesion", coh, funnel,
             "cannot tell with these measurements", shifted),
    ]


def study_model():
    """The model the study starts from: the paper's (ModelSpec.default()) with its three free
    frictions over wider ranges than the paper's steepest climb (μ_s 0.2–2.0, μ_r 0.05–0.9,
    soil–steel μ_r 0–0.6).  With the paper's narrow ranges a hidden effect of a few degrees
    pushes the baseline's calibration onto a bound, and the diagnosis then (rightly) cannot
    tell the effect from "the range is too narrow" — a finding about the ranges, which the
    study is not about."""
    from refdem.diagnosis.model_spec import ModelSpec

    spec = ModelSpec.default()
    for name, b in (("soil_soil.friction", (0.2, 2.0)), ("soil_soil.rolling_friction", (0.05, 0.9)),
                    ("soil_wall.rolling_friction", (0.0, 0.6))):
        spec = spec.freed(name, b, value=spec.values()[name])
    return spec


def truth_spec(case, base):
    from refdem.diagnosis.effects import get_effect

    spec = base.with_values(case.base_values) if case.base_values else base
    if case.effect is None:
        return spec
    return get_effect(case.effect).apply(spec, {**get_effect(case.effect).null_values(spec),
                                                **case.values})


def laboratory(points, spec, seeds, backend="numpy", predictor_kw=None):
    """Measurements from ``spec`` at ``seeds``: mean, sample std and count per point."""
    from refdem.diagnosis.measurements import Measurements, Point
    from refdem.diagnosis.predict import Predictor

    pts = [Point(e, tuple(sorted(c.items())), o) for e, c, o in points]
    pred = Predictor(pts, backend=backend, seeds=tuple(seeds), progress=False, label="laboratory",
                     **(predictor_kw or {}))
    p = pred.predict(spec)
    rows = []
    for i, (e, c, o) in enumerate(points):
        unit = _unit(e, o)
        rows.append({"experiment": e, **c, "observable": o, "value": float(p.mean[i]),
                     "std": float(p.std[i]), "n": len(seeds), "unit": unit})
    return Measurements.from_frame(pd.DataFrame(rows))


def _unit(exp, obs):
    from refdem.experiments import EXPERIMENTS

    return EXPERIMENTS[exp].UNITS[obs]


def chi2_at(spec, comparison, predictor) -> float:
    """χ² of ``spec``'s predictions on ``comparison``'s measurements at its σ: with the truth as
    ``spec`` and the final comparison, how well the right model with the right values could
    have done on this draw (its noise can be unkind to every model)."""
    z = (comparison.measurements.values - predictor.predict(spec).mean) / comparison.sigma
    return float(z @ z)


FIXED_MODEL_SEEDS = (1001, 1002, 1003)


def model_seeds_for(draw: int, model_seeds="per-draw", m: int = 3) -> tuple:
    """The model's seeds in draw ``draw``.

    ``"per-draw"`` (the study's default): m seeds of the draw's own (1001 + m·draw, ...), so
    each draw draws the model's seed error as well as the laboratory's noise, as every new user
    with new measurements does.  ``"fixed"``: 1001–1003 in every draw (the design of the tables
    before 24 Dec 2026): the draws then vary the laboratory's noise only, and the model's seed
    error is one realisation shared by all of them, which shifts every draw's χ² the same way —
    measured on the stand-ins' negative control, 60 draws: lack-of-fit p-values uniform with
    per-draw seeds (KS p 0.10), piled towards 0 with fixed ones (KS p 0.0007;
    docs/diagnosis/study.md).  A tuple is used as given.  None of them meets a laboratory seed
    (those start at 10,000)."""
    if model_seeds == "fixed":
        return FIXED_MODEL_SEEDS
    if model_seeds == "per-draw":
        return tuple(1001 + m * draw + k for k in range(m))
    if isinstance(model_seeds, str):
        raise ValueError(f"unknown model_seeds {model_seeds!r}; valid: 'fixed', 'per-draw', "
                         "or a tuple of seeds")
    seeds = tuple(int(s) for s in model_seeds)
    if not seeds or any(s >= 10_000 for s in seeds):
        raise ValueError(f"model seeds {seeds} must be non-empty and below 10,000 "
                         "(the laboratory's seeds start there)")
    return seeds


def laboratory_seeds(draw: int, replicates: int = 5) -> range:
    """The laboratory's seeds in draw ``draw``: 10,000 (draw + 1) + 0 … replicates − 1."""
    return range(10_000 * (draw + 1), 10_000 * (draw + 1) + replicates)


def fresh_seeds_for(draw: int, model_seeds="per-draw", m: int = 3) -> tuple:
    """The m seeds at which a draw's calibrated points are judged afresh
    (:func:`refdem.diagnosis.compare.judge_fresh`).  The first three: 2001–2003 with the fixed
    design, else 2001 + 3·draw … 2003 + 3·draw; any more from 5001 on (5001 + (m − 3)·draw …
    per draw), so that a larger m reuses the runs of a smaller one.  None is a model seed of
    any draw below 333, nor a laboratory seed (those start at 10,000)."""
    if int(m) != m or m < 1:
        raise ValueError(f"m (fresh seeds) must be a whole number >= 1; got {m}")
    k = 0 if model_seeds == "fixed" else draw
    first = tuple(2001 + 3 * k + i for i in range(min(m, 3)))
    return first + tuple(5001 + (m - 3) * k + i for i in range(m - 3))


def run_case(case, draw: int, *, backend="numpy", replicates=5, model_seeds="per-draw",
             store=None, executor="serial", workers=None, max_steps=2, jacobian="auto",
             fresh: bool = False, noise_tol=None, close_z=None, race_z=None):
    from refdem.diagnosis.investigate import investigate
    from refdem.diagnosis.model_spec import ModelSpec
    from refdem.diagnosis.predict import Predictor

    base = study_model()
    truth = truth_spec(case, base)
    design, model_seeds = model_seeds, model_seeds_for(draw, model_seeds)
    lab_seeds = laboratory_seeds(draw, replicates)
    if store is None:
        raise ValueError("run_case needs a store (a RunStore or a path)")
    kw = {"store": store, "executor": executor, "workers": workers}
    meas = laboratory(case.points, truth, lab_seeds, backend, kw)
    pred = Predictor(meas, backend=backend, seeds=tuple(model_seeds), progress=False, **kw)
    t0 = time.perf_counter()
    inv = investigate(meas, base, predictor=pred, max_steps=max_steps, progress=None,
                      jacobian=jacobian, noise_tol=noise_tol, close_z=close_z, race_z=race_z)
    h = inv.history()
    cmp0, diag0, _ = inv.steps[0]
    first = diag0.ranked()[0].effect if diag0 is not None and diag0.scores else None
    if case.effect:
        verdict = diag0.verdicts.get(case.effect) if diag0 is not None else None
    else:
        verdict = "nothing missing" if cmp0.lof.p_value > 0.05 else "lack of fit"
    added = [a for _, _, a in inv.steps[1:] if a]
    final = inv.steps[-1][0]
    judged = {}
    if fresh:
        # the start's and the end's calibrated points judged at seeds no calibration ran
        # (compare.judge_fresh): it changes no decision of the loop, it is read beside them
        from refdem.diagnosis.compare import judge_fresh

        fs = fresh_seeds_for(draw, design)
        judged = {"p0_fresh": judge_fresh(cmp0, pred, fs).lof.p_value,
                  "p_final_fresh": judge_fresh(final, pred, fs).lof.p_value}
    return {"case": case.name, "draw": draw, "model_seeds": " ".join(map(str, model_seeds)),
            "p0": h.p_value.iloc[0], "rms_z0": h.rms_z.iloc[0],
            "chi2_final": float(final.lof.chi2), "dof_final": int(final.lof.dof),
            "chi2_truth": chi2_at(truth, final, pred),
            "first": first, "verdict": verdict,
            # a false alarm is the loop adding an effect to a model that lacks none (the
            # calibrated point's leader alone no longer decides: the refits do)
            "false_alarm": bool([a for _, _, a in inv.steps[1:] if a]) if case.effect is None else None,
            "added": ",".join(added), "p_final": h.p_value.iloc[-1],
            "rms_z_final": h.rms_z.iloc[-1], "dem_runs": int(h.dem_runs.iloc[-1]),
            # the contenders refitted, and how many of them gave up outrun (investigate's race)
            "refits": len(inv.trials),
            "outrun": sum(t.comparison.fit.stopped_because.startswith("outrun") for t in inv.trials),
            "wall_s": time.perf_counter() - t0, **judged}


def summarise(rows: pd.DataFrame, cases) -> pd.DataFrame:
    out = []
    for case in cases:
        g = rows[rows.case == case.name]
        if g.empty:
            continue
        rec = {"case": case.name, "draws": len(g), "expected": case.expect}
        if case.effect is None:
            rec["false_alarm_rate"] = float(g.false_alarm.astype(bool).mean())
            rec["nothing_missing_rate"] = float((g.p0 > 0.05).mean())
            # with nothing missing, the lack-of-fit p-value is uniform on (0, 1) when the test
            # is calibrated: a small p here says the noise model (Eq. 1 of refdem.diagnosis.fit)
            # misjudges this engine's seed noise, too small (p piling up near 0) or too large
            rec["p0_uniformity_p"] = (float(stats.kstest(g.p0.astype(float), "uniform").pvalue)
                                      if len(g) >= 5 else math.nan)
            if "p0_fresh" in g:
                rec["fresh_rejection_rate"] = float((g.p0_fresh < 0.05).mean())
                rec["p0_fresh_uniformity_p"] = (float(stats.kstest(g.p0_fresh.astype(float), "uniform").pvalue)
                                                if len(g) >= 5 else math.nan)
        elif case.expect.startswith("cannot"):
            rec["verdict_rate"] = float((g.verdict == case.expect).mean())
        else:
            # the local test at the calibrated point: the hidden effect first and likely missing
            right = (g.first == case.effect) & (g.verdict == "likely missing")
            rec["right_first_rate"] = float(right.mean())
            # the loop's decision: the first effect it added (after the refits chose)
            first_added = g.added.fillna("").astype(str).str.split(",").str[0]
            added_right = first_added == case.effect
            rec["added_right_rate"] = float(added_right.mean())
            rec["added_wrong_rate"] = float(((first_added != "") & ~added_right).mean())
            fixed = added_right & (g.p_final > 0.05) & (g.rms_z_final <= 0.5 * g.rms_z0)
            rec["fixed_rate"] = float(fixed.mean())
            # the two halves of "fixed" apart: the lack of fit passes once the right effect is
            # in, and the RMS z halves — which a right model cannot do when the data started
            # below 2 standard errors, since a model that fits sits at RMS z ≈ 1
            rec["fits_after_rate"] = float((added_right & (g.p_final > 0.05)).mean())
            rec["mean_rms_z0"] = float(g.rms_z0.mean())
            # the power of the two lack-of-fit tests at the start: the calibration's own runs
            # against the same point at fresh seeds (compare.judge_fresh)
            rec["rejected_rate"] = float((g.p0 < 0.05).mean())
            if "p0_fresh" in g:
                rec["fresh_rejected_rate"] = float((g.p0_fresh < 0.05).mean())
            rec["mean_rms_z_final_right"] = float(g.rms_z_final[added_right].mean()) if added_right.any() else math.nan
            if "chi2_truth" in g:
                # the right effect added and the final χ² within 1 of the truth's own on the draw
                # (tests/test_diagnosis_loop.py's fits_as_well_as_truth)
                rec["as_good_as_truth_rate"] = float((added_right & (g.chi2_final <= g.chi2_truth + 1.0)).mean())
        rec["mean_dem_runs"] = float(g.dem_runs.mean())
        out.append(rec)
    return pd.DataFrame(out)


def run_study(out, *, world="standin", draws=20, cases=None, backend=None, store=None,
              executor="serial", workers=None, progress=print,
              jacobian="auto", model_seeds="per-draw", fresh: bool = False,
              noise_tol=None, close_z=None, race_z=None) -> pd.DataFrame:
    """Every case × ``draws``; writes ``runs.csv`` and ``summary.csv``/``summary.md`` in ``out``.
    ``fresh``: also judge each draw's first and last calibrated points at fresh seeds
    (:func:`fresh_seeds_for`; columns ``p0_fresh``, ``p_final_fresh``)."""
    from refdoe.paper.section import md_table

    if world == "standin":
        import refdem.diagnosis.standins  # noqa: F401 - registers the stand-ins
        cases = cases or standin_cases()
        backend = backend or "numpy"
    elif world == "dem":
        cases = cases or dem_cases()
        backend = backend or "numba"
    else:
        raise ValueError(f"unknown world {world!r}; valid: 'standin', 'dem'")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if store is None:
        from refdem.campaign import RunStore

        # one store for the whole study: the draws share many model runs (every draw's
        # calibration starts at the same point with the same seeds); the stand-ins' runs are
        # cheaper than an fsync, hence durable=False there
        store = RunStore(out / "runs.sqlite", durable=(world != "standin"))
    rows = []
    for case in cases:
        for j in range(draws):
            r = run_case(case, j, backend=backend, store=store, executor=executor, workers=workers,
                         jacobian=jacobian, model_seeds=model_seeds, fresh=fresh,
                         noise_tol=noise_tol, close_z=close_z, race_z=race_z)
            rows.append(r)
            if progress:
                progress(f"{case.name} draw {j}: first {r['first']}, verdict {r['verdict']}, "
                         f"p {r['p0']:.3g} → {r['p_final']:.3g}")
            pd.DataFrame(rows).to_csv(out / "runs.csv", index=False)
    df = pd.DataFrame(rows)
    summary = summarise(df, cases)
    nulls = {c.name: df.p0[df.case == c.name] for c in cases if c.effect is None}
    if "p0_fresh" in df:
        nulls.update({f"{c.name}, at fresh seeds": df.p0_fresh[df.case == c.name]
                      for c in cases if c.effect is None})
    if any(len(p) >= 5 for p in nulls.values()):
        from refdem.diagnosis.plots import p_value_ecdf

        # is the lack-of-fit test calibrated? Under the null its p-values are uniform
        p_value_ecdf(nulls, out / "p_values.png", title=f"negative controls ({world}, {draws} draws)")
    summary.to_csv(out / "summary.csv", index=False)
    seeds_note = "model seeds 1001-1003 in every draw" if model_seeds == "fixed" else (
        "model seeds drawn anew in each draw" if model_seeds == "per-draw" else f"model seeds {model_seeds}")
    (out / "summary.md").write_text(f"# Diagnosis study ({world}, backend {backend}, {draws} draws, "
                                    f"{seeds_note})\n\n"
                                    + md_table(summary.round(3), index=False) + "\n")
    return summary
