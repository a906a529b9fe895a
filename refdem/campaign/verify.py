"""Does a store still hold what this code computes, and what would its runs cost here?

A run store serves every result by its content key (:mod:`.store`), and the key holds the
backend's package *version*, not the code's commit: a store made by an older engine is served
to a newer one as long as that version string did not change.  That is what makes a shipped
store replayable in seconds, and it is also how a store can serve a result the current code no
longer makes (docs/diagnosis/dem_three_tests: failed runs that a later fix made succeed).
:func:`verify_store` checks it by sampling: it reruns a few of the store's finished runs of each
*condition* here, at the same seeds, without writing anything, and compares

* the observables, value by value (``wall_time`` aside): ``identical`` to the last bit, or
  ``differs`` with the largest relative change;
* the run time, the rerun's against the one in the stored provenance; per condition the median
  ratio, and from it the time the whole store (or one campaign) would take here — each stored
  run's time times its condition's ratio, summed (core-seconds: divide by the workers).

A *condition* is an experiment with its arguments that are not model parameters: every top-level
argument that is a plain value (``particle_diameter``, ``rpm``, ``cylinder_diameter``, …) or a
dictionary other than a material, pair property set or contact model (a size distribution).
Runs of one condition differ only in the model's parameters and the seed, so their time ratio
between two engines or machines is nearly the same; it is sampled rather than assumed.

The ratio compares this machine now with the machine and load the store was made under: rerun
where and when the comparison means something (the provenance names the host), and read a ratio
together with its spread over the sample.
"""
from __future__ import annotations

import json
import math
import random
import statistics
from dataclasses import dataclass, field, replace

from refdem.campaign.task import Task

#: argument dictionaries that are model parameters, not conditions (their "type" field)
PARAMETER_TYPES = ("Material", "PairProperties", "ContactModel")
#: observables that are a measurement of the run's own cost, not of the physics
TIMING_VALUES = ("wall_time",)


def condition_parts(experiment: str, arguments: dict) -> tuple:
    """The (argument, value) pairs that make a run's condition (module docstring)."""
    parts = []
    for k in sorted(arguments):
        v = arguments[k]
        if k == "experiment" or (isinstance(v, dict) and v.get("type") in PARAMETER_TYPES):
            continue
        parts.append((k, json.dumps(v, sort_keys=True) if isinstance(v, dict) else str(v)))
    return tuple(parts)


def condition_of(experiment: str, arguments: dict) -> str:
    """The condition a run belongs to, as a stable string: ``Experiment(arg=value, …)``."""
    return experiment + "(" + ", ".join(f"{k}={v}" for k, v in condition_parts(experiment, arguments)) + ")"


def short_labels(conditions: dict) -> dict:
    """condition string -> a label naming only the arguments that vary between the conditions
    of its experiment (``conditions``: condition string -> (experiment, parts))."""
    by_exp: dict = {}
    for cond, (exp, parts) in conditions.items():
        by_exp.setdefault(exp, []).append((cond, dict(parts)))
    out = {}
    for exp, items in by_exp.items():
        keys = sorted({k for _, d in items for k in d})
        varying = [k for k in keys if len({d.get(k) for _, d in items}) > 1]
        for cond, d in items:
            out[cond] = exp + "(" + ", ".join(f"{k}={d.get(k)}" for k in varying) + ")"
    return out


def _matches(cond: str, match) -> bool:
    if match is None:
        return True
    return all(m in cond for m in ([match] if isinstance(match, str) else match))


def compare_values(stored: dict, new: dict) -> tuple[bool, str, float]:
    """(identical, the value that moved most, its relative change) between two observables'
    ``values`` (timing values aside).  NaN equals NaN; a value present in one only differs."""
    worst, worst_rel, same = "", 0.0, True
    for k in sorted(set(stored) | set(new)):
        if k in TIMING_VALUES:
            continue
        a, b = stored.get(k), new.get(k)
        if a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
            continue
        same = False
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            rel = abs(b - a) / max(abs(a), abs(b), 1e-300)
        else:
            rel = math.inf              # missing, or not a number (a list, a string)
        if rel > worst_rel or not worst:
            worst, worst_rel = k, rel
    return same, worst, worst_rel


@dataclass
class Rerun:
    key: str
    condition: str
    stored_s: float            # the stored provenance's wall time
    new_s: float               # the rerun's
    ok: bool                   # the rerun finished without an error
    identical: bool            # every value equal to the stored one (timing aside)
    worst: str = ""            # the value that moved most, when not identical
    worst_rel: float = 0.0
    error: str = ""

    @property
    def ratio(self) -> float:
        return self.new_s / self.stored_s if self.stored_s > 0 else math.nan


@dataclass
class Verification:
    """The reruns and the store's done runs per condition (named by :func:`short_labels`)."""
    reruns: list
    runs_by_condition: dict = field(default_factory=dict)     # condition -> done runs in the store
    stored_s_by_condition: dict = field(default_factory=dict)  # condition -> their stored run time

    @property
    def reproduced(self) -> bool:
        return bool(self.reruns) and all(r.ok and r.identical for r in self.reruns)

    def ratio(self, condition: str) -> float:
        rs = [r.ratio for r in self.reruns if r.condition == condition and r.ok and math.isfinite(r.ratio)]
        return statistics.median(rs) if rs else math.nan

    def table(self):
        """One row per condition: runs in the store, sampled, identical, the time ratio's median
        and range, the stored and the estimated run time here (core-seconds)."""
        import pandas as pd

        rows = []
        for cond in sorted(self.runs_by_condition):
            rs = [r for r in self.reruns if r.condition == cond]
            ratios = [r.ratio for r in rs if r.ok and math.isfinite(r.ratio)]
            med = self.ratio(cond)
            stored = self.stored_s_by_condition[cond]
            rows.append({"condition": cond, "runs": self.runs_by_condition[cond], "sampled": len(rs),
                         "identical": sum(r.identical for r in rs),
                         "ratio_median": med,
                         "ratio_min": min(ratios) if ratios else math.nan,
                         "ratio_max": max(ratios) if ratios else math.nan,
                         "stored_core_s": stored,
                         "estimated_core_s": stored * med if math.isfinite(med) else math.nan})
        return pd.DataFrame(rows)

    def totals(self) -> tuple[float, float, int]:
        """(stored, estimated here) run time in core-seconds of the done runs of every condition
        with a timed rerun, and how many runs that is (a condition whose reruns all failed has
        no ratio and is left out of both sums)."""
        t = self.table()
        t = t[t.estimated_core_s.notna()]
        return float(t.stored_core_s.sum()), float(t.estimated_core_s.sum()), int(t.runs.sum())

    def summary(self) -> str:
        n, same = len(self.reruns), sum(r.identical for r in self.reruns)
        stored, here, runs = self.totals()
        lines = [f"{same} of {n} reruns identical to the stored results (timing aside)"]
        for r in self.reruns:
            if not r.ok:
                lines.append(f"  {r.key[:12]} {r.condition}: failed here: {r.error}")
            elif not r.identical:
                lines.append(f"  {r.key[:12]} {r.condition}: differs, most in {r.worst} "
                             f"(relative {r.worst_rel:.3g})")
        total = sum(self.runs_by_condition.values())
        if runs and stored > 0:
            lines.append(f"run time of {runs} of the store's {total} done runs: stored {stored:.0f} "
                         f"core-s, estimated here {here:.0f} core-s ({here / stored:.2f}×)")
        else:
            lines.append(f"no rerun finished: no estimate of the {total} runs' time here")
        return "\n".join(lines)


def sample_runs(rows, per_condition: int, seed: int = 0, match: str | None = None) -> tuple[list, dict, dict]:
    """(sample, runs per condition, stored time per condition) from a store's done rows:
    ``per_condition`` runs drawn at random (``seed``) from each condition (only the conditions
    whose string of :func:`condition_of` contains ``match`` — a string, or several that must
    all be in it — when given).  The sample is of (label, row); conditions are named by their
    :func:`short_labels` (unique: two conditions of one experiment differ in some argument,
    which then varies)."""
    if per_condition < 1:
        raise ValueError(f"per_condition must be >= 1, got {per_condition}")
    groups: dict = {}
    for r in rows:
        cond = condition_of(r["experiment"], r["arguments"])
        if _matches(cond, match):
            groups.setdefault(cond, []).append(r)
    labels = short_labels({c: (rs[0]["experiment"], condition_parts(rs[0]["experiment"], rs[0]["arguments"]))
                           for c, rs in groups.items()})
    rng = random.Random(seed)
    sample, counts, times = [], {}, {}
    for cond in sorted(groups):
        rs = sorted(groups[cond], key=lambda r: r["key"])
        label = labels[cond]
        counts[label] = len(rs)
        times[label] = sum(float((r["provenance"] or {}).get("wall_time") or 0.0) for r in rs)
        sample += [(label, r) for r in rng.sample(rs, min(per_condition, len(rs)))]
    return sample, counts, times


def computed_arguments(row) -> dict:
    """The arguments a stored run was computed at: its observables' ``info["experiment"]``
    (``Experiment.run`` records the arguments it ran, rounded as the key rounds them), or the
    task's arguments where the observables do not say.  A DEM run is chaotic in its inputs'
    last bits, so a rerun must use exactly these: runs stored before 25 Dec 2026 were computed
    at the floats a calibration proposed, newer ones at their key's rounding."""
    obs = row.get("observables")
    info = obs.get("info") if isinstance(obs, dict) else None
    exp = (info or {}).get("experiment")
    return exp if isinstance(exp, dict) and exp.get("experiment") == row["experiment"] else row["arguments"]


def verify_store(store, *, campaign: str | None = None, per_condition: int = 2, seed: int = 0,
                 match: str | None = None, warmup: bool = True, executor="processes",
                 workers: int | None = None, scheduler: str | None = None,
                 progress=print) -> Verification:
    """Rerun ``per_condition`` of ``store``'s done runs of each condition (of one ``campaign``,
    or all; with ``match``, of the conditions whose name contains it, or all of several) here
    and compare them with what the store holds (module docstring); ``warmup``: one untimed
    run per worker before the timed ones.  Nothing is written to the store.  Runs go through
    an executor of :mod:`.executors` (one thread per run in ``processes`` and ``dask``: time
    them as the store's were made)."""
    from refdem.campaign.executors import Executor, make_executor

    rows = store.rows(campaign, state="done")
    if not rows:
        raise ValueError(f"no finished runs in {store.path}" + (f" for campaign {campaign!r}" if campaign else ""))
    sample, counts, times = sample_runs(rows, per_condition, seed, match)
    if not sample:
        conds = sorted({condition_of(r["experiment"], r["arguments"]) for r in rows})
        raise ValueError(f"no condition of {store.path} matches {match!r}; there are: {conds}")
    tasks = {r["key"]: (cond, r, Task(key=r["key"], arguments=computed_arguments(r), backend=r["backend"],
                                      seed=r["seed"], modules=tuple(r["modules"] or ()), as_given=True))
             for cond, r in sample}
    if progress:
        progress(f"rerunning {len(tasks)} of {len(rows)} runs ({len(counts)} conditions, "
                 f"{per_condition} each) here")
    owned = not isinstance(executor, Executor)
    ex = make_executor(executor, workers, scheduler) if owned else executor
    reruns, queue, in_flight = [], list(tasks), 0
    try:
        if warmup:
            # one untimed run per worker first (the cheapest sampled): a fresh worker's first
            # run loads the backend's compiled code, which no stored run of a long campaign
            # paid more than once per worker — in a sample of a few dozen it would weigh
            cheapest = min(sample, key=lambda cr: float((cr[1]["provenance"] or {}).get("wall_time") or 0.0))
            task = tasks[cheapest[1]["key"]][2]
            if progress:
                progress(f"warming up {ex.slots} worker(s) with one untimed run each")
            for _ in range(ex.slots):
                ex.submit(replace(task))       # a new object each (Dask keys a task by its id)
            pending = ex.slots
            while pending:
                pending -= len(ex.wait(timeout=0.5))
        while queue or in_flight:
            while queue and in_flight < ex.slots:
                ex.submit(tasks[queue.pop(0)][2])
                in_flight += 1
            for o in ex.wait(timeout=0.5):
                in_flight -= 1
                cond, row, _ = tasks[o["key"]]
                stored_s = float((row["provenance"] or {}).get("wall_time") or math.nan)
                if o.get("crashed") or not o.get("ok"):
                    rr = Rerun(o["key"], cond, stored_s, math.nan, False, False, error=o.get("error") or "")
                else:
                    same, worst, rel = compare_values(row["observables"]["values"],
                                                      o["observables"]["values"])
                    rr = Rerun(o["key"], cond, stored_s, o["provenance"]["wall_time"], True, same, worst, rel)
                reruns.append(rr)
                if progress:
                    progress(f"  {len(reruns)}/{len(tasks)} {rr.key[:12]} {cond}: "
                             + ("identical" if rr.identical else "DIFFERS" if rr.ok else "FAILED")
                             + (f", {rr.new_s:.1f} s here against {rr.stored_s:.1f} s stored" if rr.ok else ""))
    finally:
        if owned:
            ex.shutdown()
    reruns.sort(key=lambda r: (r.condition, r.key))
    return Verification(reruns, counts, times)
