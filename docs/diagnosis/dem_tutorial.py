"""Tutorial, part 2: the loop on real DEM measurements with a hidden effect.

    python docs/diagnosis/dem_tutorial.py [--out DIR]

Part 1 (tutorial.py) runs on closed-form stand-ins so that every step takes seconds.  This
part runs the same loop on the DEM itself: the "laboratory" measurements in
``dem_three_tests/measurements.csv`` were made with the numba engine, five replicates per
point (seeds 501-505), from the paper's calibrated black soil *with an effect switched on that
the model under test does not have* (``dem_three_tests/truth.json`` says which; read it after
the diagnosis, not before).  Three tests, seven conditions, ten measured points:

* the funnel (the paper's test) at d = 6 and 8 mm — the height angle, and at 6 mm the fitted
  flank angle too;
* the lifted cylinder at d = 6 mm, Dc = 50 and 80 mm — the height angle and the heap's spread;
* the rotating drum at d = 6 mm, 30 rpm and d = 8 mm, 10 and 30 rpm — the dynamic angle.

Then the same laboratory's funnel points alone (the funnel cannot see this effect), and a
negative control: the same three tests measured on the model under test itself.

The DEM runs the three loops need (about five hours on two cores) are shipped in
``dem_three_tests/runs.sqlite``, the campaign store, each under the content key of what
determines it.  The tutorial replays them: ``store_only=True`` makes the Predictor refuse to
compute anything, so it takes seconds — and a changed engine shows up as missing runs instead
of an hour of computing.  ``tests/test_diagnosis_docs.py`` runs this file, and recomputes one
stored run to check that the store is still what the code gives.  To make the store again::

    python scripts/diagnosis_dem_case.py --case three_tests_cohesion --out DIR --refit-max-iterations 6
    python scripts/diagnosis_dem_case.py --case funnel_only_cohesion --out DIR2 --store DIR/runs.sqlite
    python scripts/diagnosis_dem_case.py --case three_tests_negative --out DIR3 --store DIR/runs.sqlite --refit-max-iterations 6
    python scripts/diagnosis_dem_case.py --export DIR DIR2 DIR3 --store DIR/runs.sqlite --out docs/diagnosis/dem_three_tests/runs.sqlite

Read the printed text from top to bottom; every number in it is computed here.
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from refdem.diagnosis import Measurements, ModelSpec, Predictor, get_effect
from refdem.diagnosis.investigate import investigate

HERE = Path(__file__).resolve().parent
DATA = HERE / "dem_three_tests"
MODEL_SEEDS = (1001, 1002, 1003)
#: the calibrations' patience, as the store was made (scripts/diagnosis_dem_case.py: a fit stops
#: after 3 rejected trials in a row that promise less than the seed noise of a comparison)
PATIENCE = 3
#: and its iterations per calibration, and per refit (cost bounds, as the store was made:
#: scripts/diagnosis_dem_case.py --refit-max-iterations 6)
MAX_ITERATIONS = 3
REFIT_MAX_ITERATIONS = 6


def say(text=""):
    print(text)


def replay(meas, model, store):
    """``refdem investigate`` on ``meas`` from the stored runs alone, with the settings the
    store was made with (scripts/diagnosis_dem_case.py); returns it and the runs computed."""
    with Predictor(meas, backend="numba", seeds=MODEL_SEEDS, store=store, store_only=True,
                   progress=False) as pred:
        inv = investigate(meas, model, predictor=pred, max_steps=1, progress=None,
                          max_rejections=PATIENCE, candidates=[], max_iterations=MAX_ITERATIONS,
                          refit_jacobian="broyden", refit_max_iterations=REFIT_MAX_ITERATIONS)
        return inv, sum(pred.runs_used.values())


def replay_and_show(meas, model, store, out: Path):
    """:func:`replay`, its outputs written to ``out``, and its first comparison and diagnosis
    printed; returns (investigation, its first diagnosis or None, runs computed)."""
    inv, computed = replay(meas, model, store)
    inv.write(out)
    cmp, diag, _ = inv.steps[0]
    say(cmp.summary())
    if diag is not None:
        say(diag.printed_table()[["effect", "statistic", "p_adjusted", "absorbed_fraction", "verdict"]]
            .round(4).to_string(index=False))
    return inv, diag, computed


def main(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    # a copy of the shipped store: replaying writes bookkeeping rows, the original stays as
    # shipped; the copy is removed afterwards (it is 5 MB, and the suite runs this each time)
    with tempfile.TemporaryDirectory(prefix="refdem-dem-tutorial-") as tmp:
        store = Path(tmp) / "runs.sqlite"
        shutil.copy(DATA / "runs.sqlite", store)
        return _tutorial(out, store)


def _tutorial(out: Path, store: Path) -> dict:
    meas = Measurements.from_csv(DATA / "measurements.csv")
    model = ModelSpec.from_toml(HERE / "tutorial_model.toml")

    say("=== 1. The measurements")
    say(meas.to_frame().to_string(index=False))
    say()
    say("The model under test: the paper's calibrated soil (tutorial_model.toml), soil-soil")
    say("friction and rolling friction free.  Its seeds (1001-1003) are not the laboratory's.")

    inv, computed = replay(meas, model, store)
    inv.write(out / "investigate")
    cmp0, diag0, _ = inv.steps[0]

    say()
    say("=== 2. Compare: calibrate the free frictions to all ten points, then judge the fit")
    say(cmp0.summary())
    t = cmp0.table()
    say(t[["experiment", "particle_diameter", "observable", "measured", "model", "z"]]
        .round(3).to_string(index=False))
    by_test = {e: float(np.sqrt(np.mean(g.z ** 2))) for e, g in t.groupby("experiment")}
    say("RMS z per test: " + ", ".join(f"{e} {v:.2f}" for e, v in by_test.items()))
    say("Pictures: investigate/step0/compare/parity.png and residuals.png.")
    say("Reading: the recalibrated frictions fit the funnel, but not the drum and the")
    say("cylinder at the same time -- no pair (mu_s, mu_r) fits all three tests.")

    say()
    say("=== 3. Diagnose: which effect would explain what the frictions cannot?")
    say(diag0.table()[["effect", "statistic", "p_adjusted", "absorbed_fraction", "verdict"]]
        .round(4).to_string(index=False))
    top = diag0.top_missing()
    say(f"The local test's leader at the calibrated point: {top}")
    say("Each effect was switched on by one step at the calibrated point (same seeds on both")
    say("sides) to get its fingerprint; what the frictions can mimic was projected out; the")
    say("score statistic says how well the rest lines up with the residuals.  An effect whose")
    say("fingerprint is below its own seed noise at these conditions is 'cannot tell'.")
    say("Fingerprints below their noise here: " + (", ".join(
        f"{e} (p of 'only noise' {diag0.fingerprint_p[e]:.2g})" for e in diag0.unseen) or "none"))
    fitted0 = {k: round(v, 4) for k, v in cmp0.fit.values.items()}
    say(f"The calibration moved the free frictions from the model's {dict((k, model.values()[k]) for k in fitted0)}")
    say(f"to {fitted0}: that is where every fingerprint above was taken.")

    look = diag0.second_look
    if look is not None:
        say()
        say("=== 4. A second look from where the calibration started")
        say("A local test cannot see what the calibration has absorbed.  So the effects the")
        say("calibrated point could not judge are tested again at the start point (the model's")
        say("own values): their fingerprints there, the residual there, the frictions' Jacobian")
        say("there (the calibration's first, already paid for).")
        say(f"Bounded linear refit from the start, frictions alone: chi2 {look.base_chi2:.1f}")
        by = {sc.effect: sc for sc in look.scores}
        for pr in look.probes:
            e = pr.effect.name
            seen, pn = look.screen[e]
            if e in by:
                est = ", ".join(f"{k} = {v:.3g}" for k, v in look.estimates[e].items())
                say(f"  {e}: fingerprint seen (p of 'only noise' {pn:.2g}), statistic {by[e].statistic:.3g}, "
                    f"p (Holm) {by[e].p_adjusted_text()}, chi2 with it {look.refit_chi2[e]:.1f} "
                    f"(dAIC {look.delta_aic(e):.1f}), estimate {est}"
                    + (" -> nominated" if e in look.indicated else ""))
            else:
                say(f"  {e}: fingerprint not above its noise there either (p {pn:.2g})")
        say("This linearisation only nominates: the DEM refits below decide.")

    say()
    final = inv.steps[-1][0]
    h = inv.history()
    added = inv.steps[1][2] if len(inv.steps) > 1 else None
    say("=== 5. Refit each contender on the DEM, add the one that lowers the error most")
    if inv.trials:
        say(inv.trials_table()[["effect", "nominated_at", "chi2", "dof", "p_value", "rms_z",
                                "parameters_added", "delta_aic", "dem_runs", "chosen"]]
            .round(4).to_string(index=False))
        say("dAIC = chi2(baseline) - chi2(refit) - 2k, k the parameters the effect adds (Akaike).")
    say(h.round(4).to_string(index=False))
    say(f"Stopped because {inv.stopped_because}.")
    change = 100 * (1 - h.rms_z.iloc[-1] / h.rms_z.iloc[0])
    say(f"RMS z went from {h.rms_z.iloc[0]:.2f} to {h.rms_z.iloc[-1]:.2f} "
        + (f"({change:.0f} % lower)." if change > 0 else f"({-change:.0f} % higher): the added "
           "effect did not explain the misfit."))
    fitted = {k: v for k, v in final.spec.values().items() if k in final.spec.free_names()}
    say("Fitted: " + ", ".join(f"{k} = {v:.4g}" for k, v in fitted.items()))

    truth = json.loads((DATA / "truth.json").read_text())
    say()
    say("=== 6. The answer (dem_three_tests/truth.json)")
    say(f"hidden: {truth['hidden']} with {truth['values']}, the frictions at the model's start values")
    if top != truth["hidden"]:
        say(f"The local test at the calibrated point named {top}, not {truth['hidden']}.  The")
        say("calibration could not fit the data, so it pushed the rolling friction far up to make")
        say("up for the missing attraction.  There heaps are already held by rolling friction and")
        say("one step of cohesion changes little: its fingerprint at the calibrated point sank")
        say("into the seed noise.  Another effect that does move these heaps there led instead.")
    kind = get_effect(added).kind if added else None
    trial = {t.effect: t for t in inv.trials}
    # a refit raced against a better one stops where it can no longer change the decision
    # (study.md, "The race between contenders"): its chi2 is where it stopped
    others = "; ".join(f"{t.effect} chi2 {t.comparison.lof.chi2:.1f} (dAIC {t.delta_aic:.1f}"
                       + (f"; outrun after {t.runs} runs" if t.comparison.fit.stopped_because.startswith("outrun")
                          else "") + ")"
                       for t in inv.trials if not t.chosen)
    if added == truth["hidden"]:
        say(f"The loop added {added}, the hidden effect, in the laboratory's own form: its refit")
        say(f"from the start point lowered the error most (dAIC {trial[added].delta_aic:.1f}); the other")
        say(f"refits: {others}.")
        freed = trial[added].freed_at_start
        if freed:
            say(f"Its refit freed {', '.join(freed)} too: that parameter's fingerprint was noise at")
            say("the null value, but not at the refit's start (with the effect's other parameter at")
            say("its estimate) -- the parameters of one effect can act together.")
        # the truth: the hidden values, and the frictions at the model's start values
        true = {**model.values(), **truth["values"]}
        say("Fitted against the truth: " + ", ".join(
            f"{k} {v:.3g} (truth {true[k]:.3g})" for k, v in fitted.items()))
    elif added and kind == get_effect(truth["hidden"]).kind:
        say(f"The loop added {kind} -- the hidden physical effect -- in another form ({added})")
        say(f"than the laboratory's ({truth['hidden']}).  The other refits: {others}.")
    elif added:
        say(f"The loop added {added}, not the hidden {truth['hidden']}: a wrong attribution.")
    else:
        say(f"The loop added nothing: {inv.stopped_because}.")

    say()
    say("=== 7. The same laboratory, funnel points only")
    inv_f, diag_f, more = replay_and_show(meas.subset("FunnelRepose"), model, store, out / "funnel_only")
    computed += more
    say(f"Stopped because {inv_f.stopped_because}.")
    say("Reading: the funnel alone is blind to this effect; the report says so instead of")
    say("guessing.  The drum and the lifted cylinder are what showed above that the model")
    say("lacks something.")

    say()
    say("=== 8. The negative control: the same three tests, nothing hidden")
    neg_meas = Measurements.from_csv(DATA / "negative" / "measurements.csv")
    say("Laboratory runs of the model under test itself (the same seeds 501-505, no cohesion):")
    say("a diagnosis that finds something here raises a false alarm.")
    inv_n, diag_n, more = replay_and_show(neg_meas, model, store, out / "negative")
    computed += more
    cmp_n = inv_n.steps[0][0]
    added_n = [a for _, _, a in inv_n.steps[1:] if a]
    say(f"Stopped because {inv_n.stopped_because}; effects added: {', '.join(added_n) or 'none'}.")
    say()
    say(f"DEM runs computed by this tutorial: {computed} (all replayed from the store).")
    res = {"top": top, "verdict_top": diag0.verdicts.get(top) if top else None, "added": added,
           "added_kind": kind, "hidden_kind": get_effect(truth["hidden"]).kind,
           "nominated_from_start": list(look.indicated) if look is not None else [],
           "trials": [{"effect": t.effect, "source": t.source, "chi2": t.comparison.lof.chi2,
                       "delta_aic": t.delta_aic, "chosen": t.chosen, "runs": t.runs,
                       "stopped_because": t.comparison.fit.stopped_because,
                       "freed_at_start": list(t.freed_at_start)} for t in inv.trials],
           "fitted": fitted, "truth_values": truth["values"],
            "hidden": truth["hidden"], "rms_z": list(h.rms_z), "p": list(h.p_value),
            "hidden_verdict": diag0.verdicts.get(truth["hidden"]),
            "hidden_unseen": truth["hidden"] in diag0.unseen,
            "calibrated": dict(cmp0.fit.values),
            "funnel_verdict": (diag_f.verdicts.get(truth["hidden"]) if diag_f is not None else None),
            "funnel_stopped": inv_f.stopped_because, "computed": computed,
           "negative_p": float(cmp_n.lof.p_value), "negative_added": added_n,
           "negative_stopped": inv_n.stopped_because,
           "negative_verdicts": dict(diag_n.verdicts) if diag_n is not None else {}}
    (out / "summary.json").write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="output folder (default: a temporary one)")
    a = ap.parse_args()
    main(Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="refdem-dem-tutorial-out-")))
