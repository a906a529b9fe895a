"""What an ``investigate`` loop will cost, before it runs (``refdem plan``).

A loop on real DEM runs takes hours on a workstation: the 13-condition three-test set of
docs/diagnosis/dem_thirteen_conditions needs about 1,300 runs, 4–5 h on two cores.  A user
should know that before starting it, and should see which choices change it (the seeds, the
free parameters, the effects tested, the stop within the noise).  This module counts the runs
of each stage from the same objects the loop uses — the measurements' conditions, the model's
free parameters, :func:`refdem.diagnosis.diagnose.probes_for`'s probes, and
:func:`refdem.diagnosis.investigate.add_effect`'s refit models — and, with ``timings``, turns
them into core-seconds and wall time.

What is counted exactly and what is assumed:

* **one model** (a parameter vector) is one run per condition and seed: ``conditions × seeds``
  runs (several observables of one run share it; the Predictor groups them the same way);
* **the calibration** (Levenberg–Marquardt with finite-difference Jacobians,
  :mod:`refdem.diagnosis.fit`): ``1 + k`` models for the first Jacobian (k free parameters),
  ``1 + k`` more for each accepted step (the trial, then a new Jacobian there), one model for
  each rejected trial.  *How many steps* a calibration takes is not known in advance — that
  is the assumption of each scenario, printed with it;
* **the diagnosis**: the calibrated point again and one model per tested effect parameter (a
  discrete effect: one), all at the sensitivity seeds, which are not the calibration's
  (:func:`refdem.diagnosis.diagnose.sensitivity_seeds` says why); a second look from the
  start point, when the loop takes it, costs at most the same again;
* **a refit** of effect e (``refdem investigate``'s default Jacobian; ``--refit-jacobian
  broyden`` costs one model per step until its final check): ``1 + k + p_e`` models per accepted step (p_e: the effect's
  parameters freed; 0 for a discrete effect; the loop frees only those the diagnosis saw
  above the noise, so this is an upper bound), its first Jacobian taken from the diagnosis
  (``jacobian="auto"``, the default), plus its rejected trials; a contender raced out by an
  earlier refit stops after its first step (:func:`refdem.diagnosis.investigate.race_bound`).

The counts of shipped loops, for scale: the 7-condition three-test loop with ``--noise-tol
0.5`` took 630 runs (calibration 1 accepted step; refits: cohesion 12 models, the rolling law
raced out after 3), the same loop without the stop 1,512
(docs/diagnosis/README.md, "Measured").
"""
from __future__ import annotations

from dataclasses import dataclass, field

from refdem.errors import InvalidParameterError

#: the scenarios :func:`plan_loop` prices: (name, calibration's accepted steps, its rejected
#: trials, refits' accepted steps, their rejected trials, contenders refitted, second looks,
#: effects added).  Each ends with the model fitting after its last effect is added (the loop
#: then stops without a further diagnosis).  Chosen to bracket the shipped DEM loops (module
#: docstring): "short" is the 7-condition loop with --noise-tol 0.5 (measured 630 runs; priced
#: here at 672, with the dearest contender raced and finite-difference refits — that loop,
#: run by scripts/diagnosis_dem_case.py, refitted with Broyden's update, whose relinearisation
#: at convergence made its cohesion refit 12 models all the same), "typical" the same with the 13-condition
#: loop's first calibration (3 accepted steps), "long" a loop without the stop that takes a
#: second look at each diagnosis and adds two effects.
SCENARIOS = (
    ("short", 1, 0, 2, 2, 2, 0, 1),
    ("typical", 3, 0, 2, 2, 2, 0, 1),
    ("long", 6, 3, 4, 3, 2, 1, 2),
)


@dataclass
class StageCost:
    """One stage of the loop: how many models, and so runs (and core-seconds, when timed)."""
    stage: str
    models: int
    runs: int
    core_s: float | None = None
    note: str = ""


@dataclass
class LoopPlan:
    """The priced loop (:func:`plan_loop`)."""
    points: int
    conditions: int
    seeds: int
    free: list
    probes: list                    # (effect name, parameters tested, models)
    refits: list                    # (effect name, parameters freed, models per accepted step)
    core_s_per_model: float | None  # Σ over conditions of one run's time × seeds (timed), else None
    timed: dict = field(default_factory=dict)   # condition label -> seconds of its timed run
    scenarios: list = field(default_factory=list)   # (name, assumption, [StageCost ...])
    workers: int = 1

    @property
    def runs_per_model(self) -> int:
        return self.conditions * self.seeds

    def totals(self) -> list[tuple]:
        """(scenario, runs, core-seconds or None, wall hours on ``workers`` or None)."""
        out = []
        for name, _, stages in self.scenarios:
            runs = sum(s.runs for s in stages)
            cs = None if self.core_s_per_model is None else sum(s.core_s for s in stages)
            out.append((name, runs, cs, None if cs is None else cs / max(self.workers, 1) / 3600))
        return out

    def report(self) -> str:
        k = len(self.free)
        lines = [f"Loop plan: {self.points} points at {self.conditions} conditions, "
                 f"{self.seeds} model seeds: one model = {self.runs_per_model} DEM runs",
                 f"free parameters (k = {k}): {', '.join(self.free) or 'none'}",
                 "the diagnosis tests: " + "; ".join(f"{e} ({', '.join(n)}: {m} model{'s' * (m != 1)})"
                                                    for e, n, m in self.probes)
                 + f" — with the calibrated point at the sensitivity seeds "
                   f"{1 + sum(m for _, _, m in self.probes)} models, "
                   f"{(1 + sum(m for _, _, m in self.probes)) * self.runs_per_model} runs",
                 "a refit costs, per accepted step: " + "; ".join(
                     f"{e} {m} models ({m * self.runs_per_model} runs)" for e, _, m in self.refits)]
        if self.timed:
            lines.append("one run at the start point (seed as timed), per condition:")
            for c, t in sorted(self.timed.items(), key=lambda kv: -kv[1]):
                share = t / sum(self.timed.values())
                lines.append(f"  {t:8.1f} s  {100 * share:4.0f} %  {c}")
            lines.append(f"  one model: {self.core_s_per_model:.0f} core-s "
                         f"({self.seeds} seeds); runs at calibrated parameters can cost more "
                         "(on the 13-condition loop the first calibration's runs took 1.25x "
                         "its start point's: the fit raised the frictions)")
        lines.append("")
        for name, assumption, stages in self.scenarios:
            lines.append(f"scenario {name!r}: {assumption}")
            for s in stages:
                t = "" if s.core_s is None else f"  {s.core_s / 3600:6.2f} core-h"
                lines.append(f"  {s.stage:<34s} {s.models:4d} models {s.runs:6d} runs{t}"
                             + (f"  ({s.note})" if s.note else ""))
        lines.append("")
        for name, runs, cs, wall in self.totals():
            t = "" if cs is None else (f", {cs / 3600:.1f} core-h, about {wall:.1f} h on "
                                       f"{self.workers} worker{'s' * (self.workers != 1)}")
            lines.append(f"{name:>8s}: {runs:6d} runs{t}")
        lines.append("A rerun on the same store computes only what is missing; --noise-tol 0.5 is "
                     "what makes the short scenarios likely on DEM data (docs/diagnosis/study.md).")
        return "\n".join(lines)


def _condition_label(experiment: str, conditions) -> str:
    return experiment + " " + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                        for k, v in conditions)


def plan_loop(measurements, spec=None, *, seeds=(1001, 1002, 1003), effects=None,
              timings: dict | None = None, workers: int = 1) -> LoopPlan:
    """The runs (and, with ``timings``, the time) of ``investigate`` on ``measurements`` from
    ``spec`` (default: the paper's model), in the scenarios of :data:`SCENARIOS`.

    ``timings``: (experiment, conditions) -> seconds of one run (:func:`time_conditions`
    measures them); ``workers``: the runs in parallel, for the wall-time column."""
    from refdem.diagnosis.diagnose import probes_for
    from refdem.diagnosis.effects import EFFECTS
    from refdem.diagnosis.investigate import add_effect
    from refdem.diagnosis.model_spec import ModelSpec

    spec = ModelSpec.default() if spec is None else spec
    seeds = tuple(seeds)
    if not seeds:
        raise InvalidParameterError("a loop needs at least one model seed")
    if int(workers) < 1:
        raise InvalidParameterError(f"workers must be >= 1, got {workers}")
    points = list(measurements)
    groups = {}
    for p in points:
        groups.setdefault(p.run_key(), []).append(p)
    effects = list(EFFECTS.values()) if effects is None else list(effects)
    k = len(spec.free_names())
    probes = [(p.effect.name, list(p.names), len(p.specs)) for p in probes_for(spec, effects)]
    refits = []
    for name, names, _ in probes:
        eff = next(e for e in effects if e.name == name)
        k_refit = len(add_effect(spec, eff).free_names())
        refits.append((name, names, 1 + k_refit))
    per_model = None
    timed = {}
    if timings is not None:
        missing = [g for g in groups if g not in timings]
        if missing:
            raise InvalidParameterError(f"no timing for {len(missing)} condition(s), e.g. "
                                        f"{_condition_label(*missing[0])}")
        timed = {_condition_label(*g): float(timings[g]) for g in groups}
        per_model = sum(timed.values()) * len(seeds)
    plan = LoopPlan(points=len(points), conditions=len(groups), seeds=len(seeds),
                    free=list(spec.free_names()), probes=probes, refits=refits,
                    core_s_per_model=per_model, timed=timed, workers=int(workers))
    n_probe = sum(m for _, _, m in probes)
    # the refits priced: the dearest contenders first (a pessimistic choice of which are refitted)
    dearest = sorted((m for _, _, m in refits), reverse=True)

    def stage(name, models, note=""):
        return StageCost(name, models, models * plan.runs_per_model,
                         None if per_model is None else models * per_model, note)

    for name, cal_acc, cal_rej, ref_acc, ref_rej, contenders, looks, added in SCENARIOS:
        stages = []
        for step in range(added + 1):
            if step == 0:
                stages.append(stage("calibration", (1 + k) * (1 + cal_acc) + cal_rej,
                                    f"{cal_acc} accepted step(s), {cal_rej} rejected"))
            if step == added or not dearest:
                continue              # the model fits: the loop stops without diagnosing it
            stages.append(stage(f"diagnosis {step}", (1 + n_probe) * (1 + looks),
                                "and a second look from the start" if looks else ""))
            first = dearest[0]
            stages.append(stage(f"refit {step + 1}: the winner", first * ref_acc + ref_rej,
                                f"{ref_acc} accepted step(s), {ref_rej} rejected"))
            for c in range(1, min(contenders, len(dearest))):
                stages.append(stage(f"refit {step + 1}: contender {c + 1}", dearest[c],
                                    "raced out after its first step"))
        assumption = (f"calibration {cal_acc} accepted step(s), {cal_rej} rejected; {contenders} "
                      f"contender(s) refitted per step, the winner in {ref_acc} step(s); "
                      f"{added} effect(s) added, then the model fits"
                      + (", a second look at each diagnosis" if looks else ""))
        plan.scenarios.append((name, assumption, stages))
    return plan


def time_conditions(measurements, spec=None, *, predictor, seed: int | None = None) -> dict:
    """One run per condition at ``spec``'s start point and ``seed`` (default: the predictor's
    first seed), through ``predictor`` (so through its store: these are the first runs the
    calibration needs, not extra ones); returns (experiment, conditions) -> the run's own
    wall time (s), from its stored provenance."""
    from refdem.diagnosis.model_spec import ModelSpec

    spec = ModelSpec.default() if spec is None else spec
    seed = predictor.seeds[0] if seed is None else int(seed)
    predictor.predict(spec, seeds=(seed,), label="calibration")
    out = {}
    for (g0, g1, s), task in predictor.tasks(spec, (seed,)).items():
        run = predictor.store.get(task.key)
        out[(g0, g1)] = float((run.get("provenance") or {}).get("wall_time", 0.0))
    return out
