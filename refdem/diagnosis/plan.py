"""What an ``investigate`` loop will cost, before it runs (``refdem plan``).

A loop on real DEM runs takes hours on a workstation: the 13-condition three-test set of
docs/diagnosis/dem_thirteen_conditions needs some 1,300–1,600 runs, 3–4 h on two cores.  A
user should know that before starting it, and should see which choices change it (the
seeds, the free parameters, the effects tested, the stop within the noise).  This module
counts the runs of each stage from the same objects the loop uses — the measurements'
conditions, the model's free parameters, :func:`refdem.diagnosis.diagnose.probes_for`'s
probes, :func:`refdem.diagnosis.investigate.add_effect`'s refit models,
:func:`refdem.diagnosis.candidates.default_candidates`' candidate points — and, with
``timings``, turns them into core-seconds and a wall time (each batch of runs packed onto the
workers longest first, so a batch smaller than the workers leaves some idle).

What is counted exactly, and what is assumed (``refdem investigate``'s defaults: Gauss–Newton
with finite-difference Jacobians, the refits seeded by the diagnosis):

* **one model** (a parameter vector) is one run per condition and seed: ``conditions × seeds``
  runs (several observables of one run share it; the Predictor groups them the same way);
* **a calibration** (:mod:`refdem.diagnosis.fit`, k free parameters): the start and its
  Jacobian, ``1 + k`` models; each accepted step the trial and a new Jacobian there,
  ``1 + k``; each rejected trial one model (:func:`calibration_models`);
* **a diagnosis**: the calibrated point again and one model per tested effect parameter (a
  discrete effect: one), all at the sensitivity seeds, which are not the calibration's
  (:func:`refdem.diagnosis.diagnose.sensitivity_seeds` says why); a second look from the
  start point, when the loop takes it, costs at most as much again; the search for a
  separating test, when an effect is "cannot tell" (not with ``--no-suggest``), at most
  ``1 + k`` + the probes' models at the candidate points;
* **a refit** with k' free parameters: its start, one model when the diagnosis seeds its
  Jacobian (a discrete effect is not seeded: ``1 + k'``), then as a calibration, plus a final
  Jacobian (k') when it accepted no step (:func:`refit_models`); the loop frees only the
  effect parameters the diagnosis saw above the noise, so k' is an upper bound; a contender
  raced out by an earlier refit (:func:`refdem.diagnosis.investigate.race_bound`) stops at the
  first finite-difference Jacobian of its own search — a seeded Jacobian never judges — so at
  ``2 + k'`` models when seeded (its start, its first trial, the Jacobian there; measured: the
  stand-ins' draw 53, tests/test_diagnosis_race.py) and ``1 + k'`` when not; the plan charges
  every raced-out contender as seeded (:func:`raced_out_batches`), since even a discrete
  effect is seeded when the second look nominates it (the start point's Jacobian of the base
  parameters: docs/diagnosis/dem_polydispersity, the rolling law with the drum);
* *how many steps* each search takes, how many contenders are refitted, whether a second look
  or a suggestion is taken: not known before the loop runs — the assumptions of each
  scenario (:data:`SCENARIOS`), printed with it.  After an effect is added the next
  diagnosis and refits are priced on the model with it (its parameters free, no longer
  tested).

The counts of shipped loops, for scale: the 7-condition three-test loop with ``--noise-tol
0.5`` took 630 runs (calibration 1 accepted step; refits: cohesion 12 models, the rolling law
raced out after 3), the same loop without the stop 1,512 (docs/diagnosis/README.md,
"Measured"; both made by scripts/diagnosis_dem_case.py, without suggestions and with
Broyden-updated refits).
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field

from refdem.errors import InvalidParameterError


@dataclass(frozen=True)
class Scenario:
    """One set of assumptions about a loop's path (the module docstring says which are)."""
    name: str
    calibration_steps: int          # accepted steps of the first calibration
    calibration_rejected: int       # its rejected trials
    refit_steps: int                # accepted steps of the winning refit
    refit_rejected: int             # its rejected trials
    contenders: int                 # effects refitted per step (the winner and those raced out)
    second_looks: bool              # a second look from the start at each diagnosis
    suggestions: bool               # a search for a separating test at each diagnosis
    added: int                      # effects added before the model fits

    def assumption(self) -> str:
        if self.added == 0:
            return (f"calibration {self.calibration_steps} accepted step(s), "
                    f"{self.calibration_rejected} rejected; no effect added (--max-steps 0)")
        return (f"calibration {self.calibration_steps} accepted step(s), {self.calibration_rejected} "
                f"rejected; {self.contenders} contender(s) refitted per step, the winner in "
                f"{self.refit_steps} step(s) ({self.refit_rejected} rejected); {self.added} effect(s) "
                "added, then the model fits"
                + ("; a second look at each diagnosis" if self.second_looks else "")
                + ("; a search for a separating test at each diagnosis" if self.suggestions else ""))


#: the scenarios :func:`plan_loop` prices, chosen to bracket the shipped DEM loops: "short" is
#: the 7-condition loop with --noise-tol 0.5 (measured 630 runs, its loser the rolling law
#: raced out after 3 models; priced here with finite-difference refits and the two dearest
#: contenders, 714), "typical" the same with the
#: 13-condition loop's first calibration (3 accepted steps), a second look from the start and
#: one search for a separating test (a loop takes the second look when its calibration moved a
#: base parameter by more than its step and the calibrated point left an effect undecided: two
#: of the four shipped DEM loops, dem_three_tests and dem_polydispersity with the drum; the
#: 7-condition loop with the stop found cohesion "likely missing" at once, dem_polydispersity's
#: first case did not move), "long" a loop without the stop that takes every second look and
#: search and adds two effects
SCENARIOS = (
    Scenario("short", 1, 0, 2, 2, 2, False, False, 1),
    Scenario("typical", 3, 0, 2, 2, 2, True, True, 1),
    Scenario("long", 6, 3, 4, 3, 2, True, True, 2),
)


def calibration_models(k: int, accepted: int, rejected: int) -> int:
    """Models a Gauss–Newton calibration with finite-difference Jacobians runs (module
    docstring): the start and its Jacobian, the trial and a new Jacobian per accepted step,
    one model per rejected trial."""
    return (1 + k) * (1 + accepted) + rejected


def refit_models(k: int, accepted: int, rejected: int, *, seeded: bool = True, looked: int = 0) -> int:
    """Models a refit with ``k`` free parameters runs: its start (seeded by the diagnosis: one
    model; else with its Jacobian, ``1 + k``), one finite difference there for each of the
    effect's parameters the diagnosis left fixed (``looked``:
    :func:`refdem.diagnosis.investigate.look_at_refit_start`), each accepted step ``1 + k``,
    each rejected trial one, and a final Jacobian when no step was accepted after a seeded
    start.  The plan prices every effect parameter freed (``looked`` 0, k the largest)."""
    start = 1 if seeded else 1 + k
    final = k if (seeded and accepted == 0) else 0
    return start + looked + (1 + k) * accepted + rejected + final


def raced_out_batches(k: int, *, seeded: bool = True) -> list[int]:
    """The fewest models a contender raced out by an earlier refit runs, batch by batch
    (module docstring): the race judges only a finite-difference Jacobian of the refit's own
    search, so a seeded refit runs its start, its first trial and the Jacobian there
    (``[1, 1, k]``; more when that trial is rejected), an unseeded one its start and the
    Jacobian there (``[1, k]``)."""
    return [1, 1, k] if seeded else [1, k]


@dataclass
class StageCost:
    """One stage of the loop: its batches of models (each batch run at once), runs, and with
    timings its core-seconds and wall time."""
    stage: str
    batches: list                   # models per batch
    runs: int
    core_s: float | None = None
    wall_s: float | None = None
    note: str = ""

    @property
    def models(self) -> int:
        return sum(self.batches)


@dataclass
class LoopPlan:
    """The priced loop (:func:`plan_loop`)."""
    points: int
    conditions: int
    seeds: int
    free: list
    probes: list                    # (effect name, parameters tested, models), on the start model
    refits: list                    # (effect name, free parameters of its refit, discrete?)
    candidate_conditions: int       # conditions of the candidate points (suggestions)
    core_s_per_model: float | None  # Σ over conditions of one run's time × seeds (timed), else None
    timed: dict = field(default_factory=dict)       # condition label -> seconds of its timed run
    scenarios: list = field(default_factory=list)   # (Scenario, [StageCost ...])
    workers: int = 1
    max_steps: int | None = None

    @property
    def runs_per_model(self) -> int:
        return self.conditions * self.seeds

    @property
    def next_tests_runs(self) -> int:
        """At most, the runs of "where to measure next" (``--next-tests``; taken only when the
        calibrated model fits): the base point, its Jacobian and every tested effect parameter
        at each candidate condition (:func:`refdem.diagnosis.candidates.blind_spot_tests`)."""
        n_probe = sum(m for _, _, m in self.probes)
        return (1 + len(self.free) + n_probe) * self.candidate_conditions * self.seeds

    def totals(self) -> list[tuple]:
        """(scenario name, runs, core-seconds or None, wall hours on ``workers`` or None)."""
        out = []
        for sc, stages in self.scenarios:
            runs = sum(s.runs for s in stages)
            timed = self.core_s_per_model is not None
            cs = sum(s.core_s for s in stages) if timed else None
            wall = sum(s.wall_s for s in stages) / 3600 if timed else None
            out.append((sc.name, runs, cs, wall))
        return out

    def report(self) -> str:
        k = len(self.free)
        n_probe = sum(m for _, _, m in self.probes)
        lines = [f"Loop plan: {self.points} points at {self.conditions} conditions, "
                 f"{self.seeds} model seeds: one model = {self.runs_per_model} DEM runs",
                 f"free parameters (k = {k}): {', '.join(self.free) or 'none'}",
                 "the diagnosis tests: " + "; ".join(f"{e} ({', '.join(n)}: {m} model{'s' * (m != 1)})"
                                                    for e, n, m in self.probes)
                 + f" — with the calibrated point at the sensitivity seeds {1 + n_probe} models, "
                   f"{(1 + n_probe) * self.runs_per_model} runs",
                 "a refit's free parameters: " + "; ".join(
                     f"{e} {kr}" + (" (another sub-model)" if d else "") for e, kr, d in self.refits)]
        if self.timed:
            lines.append("one run at the start point (seed as timed), per condition:")
            total = sum(self.timed.values())
            for c, t in sorted(self.timed.items(), key=lambda kv: -kv[1]):
                lines.append(f"  {t:8.1f} s  {100 * t / total:4.0f} %  {c}")
            lines.append(f"  one model: {self.core_s_per_model:.0f} core-s ({self.seeds} seeds); runs "
                         "at calibrated parameters can cost more (on the 13-condition loop the first "
                         "calibration's runs took 1.25x its start point's: the fit raised the frictions)")
        if self.max_steps is not None:
            lines.append(f"at most {self.max_steps} effect(s) added (--max-steps)")
        lines.append("")
        for sc, stages in self.scenarios:
            lines.append(f"scenario {sc.name!r}: {sc.assumption()}")
            for s in stages:
                t = "" if s.core_s is None else f"  {s.core_s / 3600:6.2f} core-h {s.wall_s / 3600:5.2f} h"
                lines.append(f"  {s.stage:<34s} {s.models:4d} models {s.runs:6d} runs{t}"
                             + (f"  ({s.note})" if s.note else ""))
        lines.append("")
        for name, runs, cs, wall in self.totals():
            t = "" if cs is None else (f", {cs / 3600:.1f} core-h, about {wall:.1f} h on "
                                       f"{self.workers} worker{'s' * (self.workers != 1)}")
            lines.append(f"{name:>8s}: {runs:6d} runs{t}")
        if self.candidate_conditions:
            lines.append(f"where to measure next (--next-tests; only when the calibrated model fits): "
                         f"at most {self.next_tests_runs} runs at {self.candidate_conditions} "
                         "candidate conditions")
        lines.append("A rerun on the same store computes only what is missing; the commands' "
                     "--noise-tol auto (0.5 on DEM tests) makes the short scenarios likely on DEM "
                     "data (docs/diagnosis/study.md); --no-suggest "
                     "leaves out the searches for a separating test.")
        return "\n".join(lines)


def makespan(times, workers: int) -> float:
    """Seconds for ``workers`` to run jobs of these times, longest first onto the first free
    worker: the order in which :func:`refdem.campaign.run_tasks` starts a batch's runs
    (:mod:`refdem.campaign.schedule`, estimated there from the store's earlier run times)."""
    free = [0.0] * max(int(workers), 1)
    for t in sorted(times, reverse=True):
        heapq.heapreplace(free, free[0] + t)
    return max(free) if len(times) else 0.0


def _condition_label(experiment: str, conditions) -> str:
    return experiment + " " + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                        for k, v in conditions)


def plan_loop(measurements, spec=None, *, seeds=(1001, 1002, 1003), effects=None,
              timings: dict | None = None, workers: int = 1, max_steps: int | None = None,
              max_contenders: int | None = None, suggest: bool = True,
              scenarios=SCENARIOS) -> LoopPlan:
    """The runs (and, with ``timings``, the time) of ``investigate`` on ``measurements`` from
    ``spec`` (default: the paper's model), in each of ``scenarios``.

    ``timings``: (experiment, conditions) -> seconds of one run (:func:`time_conditions`
    measures them; a candidate point's condition is priced at its experiment's mean);
    ``workers``: the runs in parallel, for the wall time; ``max_steps``, ``max_contenders``,
    ``suggest``: as :func:`refdem.diagnosis.investigate.investigate`'s, capping the
    scenarios' effects added and contenders, and leaving out the suggestions."""
    from dataclasses import replace

    from refdem.diagnosis.candidates import default_candidates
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
    candidates = default_candidates(points) if suggest else []
    cand_groups = sorted({p.run_key() for p in candidates})
    m = len(seeds)

    per_run = None
    timed = {}
    if timings is not None:
        missing = [g for g in groups if g not in timings]
        if missing:
            raise InvalidParameterError(f"no timing for {len(missing)} condition(s), e.g. "
                                        f"{_condition_label(*missing[0])}")
        timed = {_condition_label(*g): float(timings[g]) for g in groups}
        per_run = [float(timings[g]) for g in groups for _ in seeds]   # one model's runs
        by_exp = {}
        for g in groups:
            by_exp.setdefault(g[0], []).append(float(timings[g]))
        mean_all = sum(per_run) / len(per_run)
        per_cand = [sum(by_exp[g[0]]) / len(by_exp[g[0]]) if g[0] in by_exp else mean_all
                    for g in cand_groups for _ in seeds]

    def probes_of(s):
        return [(p.effect.name, list(p.names), len(p.specs)) for p in probes_for(s, effects)]

    def refits_of(s):
        out = []
        for name, _, _ in probes_of(s):
            eff = next(e for e in effects if e.name == name)
            out.append((name, len(add_effect(s, eff).free_names()), bool(eff.discrete)))
        return out

    plan = LoopPlan(points=len(points), conditions=len(groups), seeds=m, free=list(spec.free_names()),
                    probes=probes_of(spec), refits=refits_of(spec), candidate_conditions=len(cand_groups),
                    core_s_per_model=None if per_run is None else sum(per_run), timed=timed,
                    workers=int(workers), max_steps=max_steps)

    def stage(name, batches, note="", at_candidates=False):
        batches = [b for b in batches if b > 0]
        runs_per = len(cand_groups) * m if at_candidates else plan.runs_per_model
        runs = sum(batches) * runs_per
        if per_run is None:
            return StageCost(name, batches, runs, note=note)
        times = per_cand if at_candidates else per_run
        core = sum(batches) * sum(times)
        wall = sum(makespan(times * b, workers) for b in batches)
        return StageCost(name, batches, runs, core, wall, note)

    for sc in scenarios:
        added = sc.added if max_steps is None else min(sc.added, max_steps)
        contenders = sc.contenders if max_contenders is None else min(sc.contenders, max_contenders)
        sc = replace(sc, added=added, contenders=contenders, suggestions=sc.suggestions and suggest)
        k = len(spec.free_names())
        stages = [stage("calibration", [1, k] + [1, k] * sc.calibration_steps + [1] * sc.calibration_rejected,
                        f"{sc.calibration_steps} accepted step(s), {sc.calibration_rejected} rejected")]
        cur = spec
        for step in range(added):
            n_probe = sum(n for _, _, n in probes_of(cur))
            k = len(cur.free_names())
            stages.append(stage(f"diagnosis {step}", [1 + n_probe]))
            if sc.second_looks:
                stages.append(stage(f"diagnosis {step}: second look", [1 + n_probe],
                                    "at most; from the start point"))
            if sc.suggestions and cand_groups:
                stages.append(stage(f"diagnosis {step}: suggestion", [1 + k + n_probe],
                                    f"at most; {len(cand_groups)} candidate conditions", at_candidates=True))
            # the winner priced as the dearest refit, the other contenders raced out
            refits = sorted(refits_of(cur), key=lambda r: -refit_models(r[1], 1, 0, seeded=not r[2]))
            if not refits:
                break
            name, kw, discrete = refits[0]
            acc, rej = sc.refit_steps, sc.refit_rejected
            start = [1] if not discrete else [1, kw]
            stages.append(stage(f"refit {step + 1}: {name}", start + [1, kw] * acc + [1] * rej
                                + ([kw] if acc == 0 and not discrete else []),
                                f"the dearest; {acc} accepted step(s), {rej} rejected"))
            for other, ko, _ in refits[1:contenders]:
                # raced out at the first finite-difference Jacobian of its search, priced as
                # seeded (the dearer way; a discrete effect too, as when the second look
                # nominates it)
                stages.append(stage(f"refit {step + 1}: {other}", raced_out_batches(ko),
                                    "raced out at its first own Jacobian"))
            cur = add_effect(cur, next(e for e in effects if e.name == name))
        plan.scenarios.append((sc, stages))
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
        t = (run.get("provenance") or {}).get("wall_time")
        if t is None:
            raise InvalidParameterError(f"the stored run of {_condition_label(g0, g1)} (key "
                                        f"{task.key[:12]}…) records no wall time: it cannot price the loop")
        out[(g0, g1)] = float(t)
    return out
