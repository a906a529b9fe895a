"""The loop: compare → diagnose → refit the contenders → add the best → compare …

It stops when the lack-of-fit test passes (p > 0.05: nothing left that the noise cannot
explain), when no effect is nominated (the rest is either not indicated or cannot be told
apart with these measurements — the report says which, and which test would tell), when no
contender's refit lowers Akaike's criterion, when two contenders' refits end within ΔAIC 2 of
each other, or after ``max_steps``.

The diagnosis's linear tests nominate at most ``max_contenders`` effects
(:meth:`~refdem.diagnosis.diagnose.Diagnosis.contenders`): its ``likely missing`` leader at
the calibrated point, the best one its second look from the user's start point indicates
among the effects the calibrated point could not judge, and — while a place is left — a
``likely missing`` runner-up whose evidence is within ``close_z`` standard errors of the
noise of the leader's (:meth:`~refdem.diagnosis.diagnose.Diagnosis.close_runners_up`: an
order that another draw of the laboratory's noise could swap is no reason to refit the
leader alone).  Each is added and every free
parameter recalibrated on the DEM, starting from the user's values with the effect at its
estimate; the refits' χ² decide (ΔAIC = χ²_before − χ²_refit − 2k).  Why both: a calibration
can absorb a missing effect into a base parameter pushed far from where it started, and there
a local test cannot see the effect (cohesion into a rolling friction raised from 0.46 to 0.81,
measured on the DEM: docs/diagnosis/dem_three_tests); the local leader can then be an effect
that does not fit once refitted.  The error history (χ², RMS z, DEM runs, per step and per
test) is what the user watches fall; every refit, chosen or not, is in ``refits.csv``.

**The race** (``race_z``, default :data:`RACE_Z`): with more than one contender, each
refit's first runs are made first — its start point, and its finite differences where no
seed Jacobian is known — and the contenders are refitted in the order of the χ² their
linearised optimum promises there (plus 2k, Akaike's penalty).  Every refit after the first
races against the best so far (:func:`race_bound`, :class:`~refdem.diagnosis.fit.Race`): it
gives up at a finite-difference Jacobian whose linearised optimum, less ``race_z`` standard
errors of the comparison's seed noise, cannot bring it within ``RIVAL_DELTA_AIC`` of the
best's ΔAIC — a refit the loop would neither add nor call a rival.  The first contender's
search is the one it would be without the race, and a raced one walks the same path until it
stops, so a store made without the race replays with it.  Measured on the DEM three-test loops
(docs/diagnosis/study.md, "The race between contenders"): the rolling law's refit stops after
its first 63 runs instead of 231–294.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

HISTORY_COLUMNS = ["step", "model", "chi2", "dof", "p_value", "rms_z", "dem_runs"]


def add_effect(spec, effect, estimate: dict | None = None, only=None):
    """``spec`` with ``effect`` added: a discrete effect's choice made; a continuous effect's
    parameters freed within their bounds, started at ``estimate`` (clipped into the bounds).
    ``only``: free just these of its parameters (the ones whose fingerprint rose above the
    noise in the diagnosis); the others stay at their null values.  A parameter the data
    cannot see would only feed noise into the refit's finite differences (every change of a
    DEM run's inputs gives another trajectory) and stall it."""
    if effect.discrete:
        return effect.apply(spec)
    if only is not None:
        from dataclasses import replace

        effect = replace(effect, parameters=tuple(p for p in effect.parameters if p.name in set(only)))
    new = effect.add_to(spec)       # applies the effect's choice (e.g. cohesion = sjkr) too
    if estimate:
        start = {}
        for p in effect.parameters:
            if p.name in estimate:
                lo, hi = p.bounds
                v = float(np.clip(estimate[p.name], lo, hi))
                start[p.name] = v
        new = new.with_values(start)
    return new


@dataclass
class Trial:
    """One contender refitted on the DEM at a step (:meth:`Diagnosis.contenders`)."""
    step: int
    effect: str
    source: str                  # "calibrated point" (its leader, or a runner-up close behind
                                 # it: "calibrated point, z … behind …") or "start point" (SecondLook)
    comparison: object           # its refit's comparison
    parameters_added: int        # k: its freed parameters (a discrete choice counts as one)
    delta_aic: float             # χ²(step's model) − χ²(refit) − 2k: > 0 is a lower AIC
    chosen: bool = False
    freed_at_start: list = field(default_factory=list)   # parameters freed by the refit's own look
    look_runs: int = 0           # DEM runs before its search: that look, and the start's runs
                                 # that ordered the contenders (the search reuses them)
    start_promise: float | None = None   # χ² at its linearised optimum from the start's runs

    @property
    def runs(self) -> int:
        return self.comparison.fit.runs + self.look_runs


@dataclass
class Investigation:
    steps: list = field(default_factory=list)        # (comparison, diagnosis or None, added effect)
    stopped_because: str = ""
    trials: list = field(default_factory=list)       # Trial, every contender refitted
    notes: list = field(default_factory=list)        # what the choices between refits left open

    @property
    def final_spec(self):
        return self.steps[-1][0].spec

    def history(self) -> pd.DataFrame:
        rows, total = [], 0
        for k, (cmp, diag, added) in enumerate(self.steps):
            total += cmp.fit.runs + (diag.runs if diag is not None else 0)
            # the contenders refitted at the step before and not chosen cost runs too
            # and the chosen one's look at its start (its refit is this step's comparison)
            total += sum(t.look_runs if t.chosen else t.runs for t in self.trials if t.step == k - 1)
            rows.append({"step": k, "model": model_label(self.steps, k), "chi2": cmp.lof.chi2,
                         "dof": cmp.lof.dof, "p_value": cmp.lof.p_value, "rms_z": cmp.lof.rms_z,
                         "dem_runs": total})
        return pd.DataFrame(rows, columns=HISTORY_COLUMNS)

    def history_by_experiment(self) -> pd.DataFrame:
        rows = []
        for k, (cmp, _, _) in enumerate(self.steps):
            z = cmp.z
            exps = np.array([p.experiment for p in cmp.measurements])
            for e in sorted(set(exps)):
                sel = exps == e
                rows.append({"step": k, "experiment": e, "chi2": float(z[sel] @ z[sel]),
                             "points": int(sel.sum()), "rms_z": float(np.sqrt(np.mean(z[sel] ** 2)))})
        return pd.DataFrame(rows)

    def trials_table(self) -> pd.DataFrame:
        return pd.DataFrame([{"step": t.step, "effect": t.effect, "nominated_at": t.source,
                              "chi2": t.comparison.lof.chi2, "dof": t.comparison.lof.dof,
                              "p_value": t.comparison.lof.p_value, "rms_z": t.comparison.lof.rms_z,
                              "parameters_added": t.parameters_added, "delta_aic": t.delta_aic,
                              "freed_at_start": " ".join(t.freed_at_start),
                              "dem_runs": t.runs, "chosen": t.chosen,
                              "chi2_promised_at_start": t.start_promise,
                              "stopped_because": t.comparison.fit.stopped_because}
                             for t in self.trials])

    def write(self, out) -> Path:
        from refdem.diagnosis import plots, report

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        self.history().to_csv(out / "history.csv", index=False)
        self.history_by_experiment().to_csv(out / "history_by_experiment.csv", index=False)
        if self.trials:
            self.trials_table().to_csv(out / "refits.csv", index=False)
        plots.history(self, out / "history.png")
        for k, (cmp, diag, _) in enumerate(self.steps):
            cmp.write(out / f"step{k}" / "compare")
            if diag is not None:
                diag.write(out / f"step{k}" / "diagnose")
        tables = [d.table() for _, d, _ in self.steps if d is not None]
        if tables:
            pd.concat(tables).to_csv(out / "diagnosis.csv", index=False)
        self.final_spec.to_toml(out / "MODEL.toml")
        (out / "report.md").write_text(report.investigation_markdown(self))
        return out


def model_label(steps, k) -> str:
    added = [a for _, _, a in steps[1:k + 1] if a]
    return "baseline" + "".join(f" + {a}" for a in added)


def investigate(measurements, spec=None, *, predictor, max_steps: int = 3, method="gauss-newton",
                effects=None, candidates=None, alpha: float = 0.05, progress=print,
                max_iterations: int = 8, jacobian: str = "auto",
                max_rejections: int | None = None, refit_jacobian: str | None = None,
                max_contenders: int = 2, refit_max_iterations: int | None = None,
                fresh_seeds=None, noise_tol: float | None = None,
                close_z: float | None = None, race_z: float | None = None,
                next_tests: bool = False) -> Investigation:
    """Run the loop from ``spec`` (default: the paper's model) on ``measurements``.
    ``jacobian``: how the calibrations update their Jacobian (:func:`refdem.diagnosis.fit.fit`):
    ``"auto"`` — finite differences at every accepted step, a refit's search seeded with the
    Jacobian already paid for (the base parameters' from the last calibration, the effect's
    fingerprint); ``"finite-difference"`` — no seeding either; ``"broyden"`` — Broyden's
    update after each accepted step, the refits seeded (fewest runs; measured on the
    stand-ins it stops its refits at a higher χ²: tests/test_diagnosis_jacobian.py).
    ``max_rejections``: every calibration's patience (:func:`refdem.diagnosis.fit.fit`).
    ``refit_jacobian``: the refits' Jacobian update alone (e.g. ``"broyden"``: a refit then
    costs one batch of runs per iteration, its Jacobian seeded from the diagnosis; the first
    calibration, which the diagnosis judges, keeps ``jacobian``'s).
    ``max_contenders``: how many physical effects a step refits on the DEM, each in every
    form nominated (:meth:`~refdem.diagnosis.diagnose.Diagnosis.contenders`); the one whose
    refit lowers Akaike's criterion most is added, none if no refit lowers it, none if two
    different effects end within ΔAIC 2 of each other (the measurements cannot tell them
    apart; two forms of one effect that close: the better form is added and the report says
    the form cannot be told).
    ``refit_max_iterations``: the refits' iteration bound alone (default ``max_iterations``):
    a refit from far off may need more than the first calibration, and raising it leaves
    the calibration — and so the diagnosis it feeds — as it was.
    ``noise_tol``: every calibration's stop within the noise (:func:`refdem.diagnosis.fit.fit`).
    ``close_z``: a ``likely missing`` runner-up fewer than this many standard errors of the
    noise behind the leader is refitted too, while ``max_contenders`` leaves a place
    (default :data:`~refdem.diagnosis.diagnose.CLOSE_Z`; 0 or less: never;
    :meth:`~refdem.diagnosis.diagnose.Diagnosis.close_runners_up`).
    ``race_z``: every contender after the first is raced against the best refit so far
    (:func:`race_bound`, :class:`~refdem.diagnosis.fit.Race`): its search gives up once its
    linearised optimum, less ``race_z`` standard errors of the comparison's seed noise,
    cannot change the step's decision (default :data:`RACE_Z`; a negative value: never).
    ``fresh_seeds``: judge the final model also at these seeds, none of the calibrations'
    (:func:`refdem.diagnosis.compare.judge_fresh`; one batch of runs): a check that it fits
    because it fits, not because the search kept a lucky trial.  It decides nothing.
    ``next_tests``: when the calibrated baseline fits at once, its diagnosis also says where
    a new measurement would see what these could have missed
    (:func:`refdem.diagnosis.candidates.blind_spot_tests`; ``candidates`` as for the
    suggestions: DEM runs at up to 12 candidate conditions)."""
    from refdem.diagnosis.compare import compare, refresh
    from refdem.diagnosis.diagnose import RIVAL_DELTA_AIC, diagnose
    from refdem.diagnosis.effects import get_effect
    from refdem.diagnosis.fit import JACOBIANS, Race, start_promise
    from refdem.diagnosis.model_spec import ModelSpec

    spec = ModelSpec.default() if spec is None else spec
    if jacobian not in ("auto", *JACOBIANS):
        from refdem.errors import InvalidParameterError

        raise InvalidParameterError(f"unknown jacobian {jacobian!r}; valid: {['auto', *JACOBIANS]}")

    def jac_of(step):
        if step > 0 and refit_jacobian is not None:
            return refit_jacobian
        return "finite-difference" if jacobian == "auto" else jacobian

    inv = Investigation()
    added_names: list[str] = []
    chosen = None                  # the refit the last step chose (already computed)
    for k in range(max_steps + 1):
        if progress:
            progress(f"=== step {k}: baseline" + "".join(f" + {a}" for a in added_names))
        if chosen is not None:
            cmp, chosen = chosen, None
        else:
            cmp = compare(measurements, spec, predictor=predictor, method=method,
                          max_iterations=max_iterations, progress=progress,
                          jacobian=jac_of(k), final_jacobian=True, label="calibration",
                          max_rejections=max_rejections, noise_tol=noise_tol)
        if progress:
            progress(cmp.summary())
        if cmp.lof.p_value > alpha:
            # the baseline fits: still diagnosed, so that the report shows the scores and the
            # smallest shift each point could have revealed ("nothing missing" is a finding)
            diag = (diagnose(cmp, predictor=predictor, effects=effects or _all_effects(),
                             suggest=False, alpha=alpha, progress=progress, step=k,
                             candidates=candidates, next_tests=next_tests)
                    if k == 0 else None)
            inv.steps.append((cmp, diag, added_names[-1] if k else None))
            inv.stopped_because = "the lack-of-fit test passes: nothing missing"
            break
        if k == max_steps:
            inv.steps.append((cmp, None, added_names[-1] if k else None))
            inv.stopped_because = f"max_steps = {max_steps} reached with the model still not fitting"
            break
        remaining = [e for e in (effects or _all_effects()) if e.name not in added_names]
        if k > 0:
            cmp = refresh(cmp, predictor)
            if cmp.lof.p_value > alpha:
                # σ steadied by the new finite-difference neighbours: the fit now passes
                inv.steps.append((cmp, None, added_names[-1]))
                inv.stopped_because = "the lack-of-fit test passes: nothing missing"
                break
        diag = diagnose(cmp, predictor=predictor, effects=remaining, candidates=candidates,
                        alpha=alpha, progress=progress, step=k)
        inv.steps.append((cmp, diag, added_names[-1] if k else None))
        names = diag.contenders(limit=max_contenders, close_z=close_z)
        if not names:
            undecided = [e for e, v in diag.verdicts.items() if v.startswith("cannot")]
            inv.stopped_because = ("no effect is likely missing" + (
                f"; cannot tell with these measurements: {', '.join(undecided)}" if undecided else ""))
            break
        # every contender is refitted on the DEM, all free parameters with it: the linear
        # tests nominate, the refits' χ² decide (a local test cannot see an effect that the
        # calibration absorbed far from where it started; docs/diagnosis/dem_three_tests)
        trials = []
        rz = RACE_Z if race_z is None else race_z
        # the race needs Levenberg–Marquardt's finite-difference Jacobians (fit.Race)
        racing = rz >= 0 and method == "gauss-newton"
        ordered = racing and len(names) > 1          # nothing to order or race with one
        starts = []
        for name in names:
            spec_c, J0_c, k_added, source = _contender(spec, cmp, diag, name)
            if progress:
                progress(f"--- {name} (nominated at the {source}): its refit's start")
            runs0 = predictor.runs_needed_total()
            spec_c, J0_c, freed = look_at_refit_start(spec_c, J0_c, get_effect(name), predictor,
                                                      progress=progress)
            seed = J0_c if (jacobian != "finite-difference" or jac_of(k + 1) == "broyden") else None
            promise = None
            if ordered:
                # the runs its refit makes first, and what they promise: the race needs the
                # best contender refitted first to stop the others early
                predictor.label = "refit"
                promise = start_promise(measurements, spec_c, predictor, initial_jacobian=seed)
            starts.append(dict(name=name, spec=spec_c, seed=seed, k=k_added + len(freed),
                               source=source, freed=freed, promise=promise,
                               look_runs=predictor.runs_needed_total() - runs0))
        if ordered:
            # Akaike's order (a promise without a value, last); the sort is stable
            starts.sort(key=lambda c: c["promise"] + 2 * c["k"] if np.isfinite(c["promise"]) else np.inf)
            if progress:
                progress("contenders by their refit's linearised optimum at its start: " + ", ".join(
                    f"{c['name']} (χ² {c['promise']:.1f}, k = {c['k']})" for c in starts))
        for c in starts:
            if progress:
                progress(f"--- refit with {c['name']} (nominated at the {c['source']})")
            race = None
            if trials and ordered:
                lead = max((t for t, _ in trials), key=lambda t: t.delta_aic)
                race = Race(race_bound(lead, c["k"]), f"{lead.effect}'s refit", rz)
            cmp_c = compare(measurements, c["spec"], predictor=predictor, method=method,
                            max_iterations=max_iterations if refit_max_iterations is None else refit_max_iterations,
                            progress=progress, jacobian=jac_of(k + 1), initial_jacobian=c["seed"],
                            final_jacobian=jac_of(k + 1) != "broyden", label="refit",
                            max_rejections=max_rejections, noise_tol=noise_tol, race=race)
            trials.append((Trial(k, c["name"], c["source"], cmp_c, c["k"],
                                 cmp.lof.chi2 - cmp_c.lof.chi2 - 2 * c["k"],
                                 freed_at_start=c["freed"], look_runs=c["look_runs"],
                                 start_promise=c["promise"]), c["spec"]))
        inv.trials += [t for t, _ in trials]
        best, spec_best = max(trials, key=lambda t: t[0].delta_aic)
        close = [t for t, _ in trials if t is not best and t.delta_aic > 0
                 and best.delta_aic - t.delta_aic < RIVAL_DELTA_AIC]
        # another form of the same physical effect that fits about as well: the effect is
        # found, its form is not (said in the report); a different effect that close: the
        # measurements cannot tell which is missing
        kind = get_effect(best.effect).kind
        rivals = [t.effect for t in close if get_effect(t.effect).kind != kind]
        forms = [t for t in close if get_effect(t.effect).kind == kind]
        if forms and not rivals:
            inv.notes.append(
                f"step {k}: {kind} added as {best.effect}; the form cannot be told: "
                + ", ".join(f"{t.effect} ends within ΔAIC {best.delta_aic - t.delta_aic:.1f}" for t in forms))
        if best.delta_aic <= 0:
            inv.stopped_because = ("no contender's refit lowered the error: " + "; ".join(
                f"{t.effect} χ² {t.comparison.lof.chi2:.1f} (ΔAIC {t.delta_aic:.1f})" for t, _ in trials)
                + " — the missing effect is not among those the diagnosis could nominate")
            break
        if rivals:
            inv.stopped_because = (f"cannot tell with these measurements: the refits with {best.effect} "
                                   f"and {', '.join(rivals)} end within ΔAIC {RIVAL_DELTA_AIC:g}")
            break
        best.chosen = True
        added_names.append(best.effect)
        spec, chosen = spec_best, best.comparison
    if fresh_seeds is not None:
        from refdem.diagnosis.compare import judge_fresh

        inv.steps[-1][0].fresh = judge_fresh(inv.steps[-1][0], predictor, fresh_seeds)
        if progress:
            progress(inv.steps[-1][0].fresh.summary())
    return inv


#: the race's margin (investigate's ``race_z``), in standard errors of the comparison's
#: seed noise: a refit gives up only when its linearised optimum lies this far beyond the bound
RACE_Z = 2.0


def race_bound(lead: Trial, k_added: int) -> float:
    """The χ² a refit adding ``k_added`` parameters must end below to change the step's
    decision, given the best refit so far, ``lead``.  The loop adds the refit with the largest
    ΔAIC = χ²_before − χ²_refit − 2k and calls two within ``RIVAL_DELTA_AIC`` of each other
    rivals it cannot tell apart (Akaike 1974; Burnham & Anderson, *Model Selection and
    Multimodel Inference*, §2.6); a refit ending at χ² ≥ χ²_lead + 2(k_lead − k_added) +
    RIVAL_DELTA_AIC is neither — its ΔAIC is at least RIVAL_DELTA_AIC below the lead's.
    Racing candidates against the best so far and dropping one once it cannot win is
    Maron & Moore's "racing" of model selection (NIPS 1993)."""
    from refdem.diagnosis.diagnose import RIVAL_DELTA_AIC

    return float(lead.comparison.lof.chi2 + 2 * (lead.parameters_added - k_added)
                 + RIVAL_DELTA_AIC)


def _contender(spec, cmp, diag, name):
    """(spec, seed Jacobian, k, where nominated) of the refit that adds ``name`` to ``spec``.

    The refit starts from the values the user gave (not from the last fit's, which a missing
    effect may have pushed to a bound) with the new effect at its estimate; an effect the
    second look nominated takes that look's estimate and columns, and its seed Jacobian is
    the one at the start point (where the refit starts)."""
    from refdem.diagnosis.effects import get_effect

    start = spec.with_values({k: v for k, v in cmp.spec.values().items() if k not in spec.free_names()})
    look = diag.second_look
    top = diag.top_missing()
    from_start = name != top and look is not None and name in look.indicated
    eff = get_effect(name)
    if from_start:
        source = "start point"
    elif name == top:
        source = "calibrated point"
    else:                                   # Diagnosis.close_runners_up
        source = (f"calibrated point, {diag.behind_the_leader(name):.2f} standard errors of "
                  f"the noise behind {top}")
    if from_start:
        seen = next(p.names for p in look.probes if p.effect.name == name)
        new = add_effect(start, eff, look.estimates.get(name), only=seen)
        J0 = _seed_from(new, look.comparison, look.sensitivities[name], seen)
    else:
        seen = next((p.names for p in diag.probes if p.effect.name == name), None)
        new = add_effect(start, eff, diag.estimates.get(name), only=seen)
        J0 = seed_jacobian(new, cmp, diag, name)
    k_added = 1 if eff.discrete else len(seen or [p.name for p in eff.parameters])
    return new, J0, k_added, source


def _seed_from(spec, cmp, S, names):
    """The Jacobian over ``spec.free_names()`` from ``cmp``'s base columns and the effect's
    fingerprint ``S`` (columns ``names``); None when a free parameter is in neither."""
    cols = []
    for name in spec.free_names():
        if name in cmp.fit.names:
            cols.append(cmp.fit.jacobian[:, cmp.fit.names.index(name)])
        elif name in names:
            cols.append(S[:, list(names).index(name)])
        else:
            return None
    return np.column_stack(cols) if cols else None


def look_at_refit_start(spec, J0, effect, predictor, *, alpha: float = 0.01, progress=print):
    """(spec, J0, freed): ``spec`` with the effect's parameters that the diagnosis left fixed
    freed where their fingerprint *at the refit's start* rises above its noise.

    The diagnosis screens each parameter's fingerprint at the effect's null value, and a
    column that is only noise there stays fixed (:func:`add_effect`'s ``only``).  But an
    effect's parameters can act together: on the three-test DEM case soil-soil SJKR cohesion
    alone moved nothing above the noise at k_c = 0, yet with the soil-steel cohesion at its
    estimate it mattered (χ² 57 in the refit with the soil-steel column alone, 16 at the true
    values).  So each parameter left fixed gets one finite difference at the refit's starting
    point (the effect's other parameters at their estimates; the model's seeds, so the base
    runs are the refit's own first batch), screened like the diagnosis's
    (:func:`~refdem.diagnosis.diagnose.measurable`); a real column is freed, at its null value,
    and joins the seed Jacobian.  Cost: one batch of runs per parameter left fixed."""
    from refdem.diagnosis.diagnose import crn_sensitivity, measurable

    if effect.discrete:
        return spec, J0, []
    fixed = [p for p in effect.parameters if p.name not in spec.free_names()]
    if not fixed:
        return spec, J0, []
    # a parameter left fixed sits at its null value, so the diagnosis's signed step applies
    steps = {p.name: effect.step_values(spec, p.name)[1] for p in fixed}
    vals = spec.values()
    shifted = [spec.with_values({p.name: vals[p.name] + steps[p.name]}) for p in fixed]
    predictor.label = "refit"
    base, *preds = predictor.predict_many([spec] + shifted, failed="nan")
    m = base.per_seed.shape[0]
    cols = dict(zip(spec.free_names(), J0.T)) if J0 is not None else None
    freed = []
    for p, pr in zip(fixed, preds):
        if not np.isfinite(pr.per_seed - base.per_seed).all():
            continue
        S, se = crn_sensitivity(base, pr, steps[p.name], predictor.points)
        seen, p_noise = measurable(S[:, None], se[:, None], m, alpha)
        if progress:
            progress(f"  {p.name} at the refit's start: fingerprint "
                     + ("seen" if seen else "only noise") + f" (p of only noise {p_noise:.2g})"
                     + (": freed" if seen else ": left at its null value"))
        if seen:
            spec = spec.freed(p.name, p.bounds, value=vals[p.name])
            freed.append(p.name)
            if cols is not None:
                cols[p.name] = S
    if freed and cols is not None:
        J0 = np.column_stack([cols[n] for n in spec.free_names()])
    return spec, J0, freed


def seed_jacobian(spec, cmp, diag, effect: str):
    """The refit's starting Jacobian over ``spec.free_names()``: the base parameters' columns
    from the last calibration (at its θ̂), the added effect's from its fingerprint (at its
    null value) — the best linear model already paid for.  None when a column is not known
    (a discrete effect, or a parameter neither computed), and the refit then starts from
    finite differences."""
    S = diag.sensitivities.get(effect)
    probe = next((p for p in diag.probes if p.effect.name == effect), None)
    if S is None or probe is None or probe.discrete:
        return None
    return _seed_from(spec, cmp, S, probe.names)


def _all_effects():
    from refdem.diagnosis.effects import EFFECTS

    return list(EFFECTS.values())
