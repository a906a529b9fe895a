"""The model's predictions at measured points: the mean and seed-to-seed spread over seeds.

A *point* (:class:`refdem.diagnosis.measurements.Point`) is an experiment, its conditions and one
observable.  The model's value there is the observable of
``spec.experiment(point.experiment, point.conditions_dict())`` run with the chosen backend at
each of the seeds; its mean over the seeds is the prediction, the sample standard deviation of
the seeds (ddof = 1) is τ, the seed-to-seed spread that issue 11 item 3 puts beside the
measurement's own uncertainty (z = residual / √(std²/n + τ²/m)).

Runs go through the campaign layer (:func:`refdem.campaign.run_tasks`), so

* one DEM run per (experiment, conditions, seed) serves every observable measured there;
* every run is stored by its content key (:meth:`Experiment.key`): nothing is computed twice,
  neither within one batch (two models that differ only in a parameter the experiment does not
  see give the same runs) nor across calls (a second ``predict`` of one model computes 0 runs),
  and a stopped calibration resumes where it was;
* the runs of several models (:meth:`Predictor.predict_many`: the finite-difference steps of a
  sensitivity) go to the workers as one batch, of any mix of experiments;
* every model is run at the *same* seeds (common random numbers): the difference between two
  predictions is then free of most of the seed noise (each seed fixes the insertion stream), which
  is what a finite-difference sensitivity needs.

:attr:`Predictor.runs_used` counts the runs *computed* (not found in the store) under each label
(``predictor.label = "sensitivities"`` before those calls, or ``predict(..., label=...)``), which
is where issue 11 item 10 asks the runs of one ``investigate`` loop to be accounted for;
:attr:`Predictor.runs_needed` counts the distinct runs asked for, computed now or found in the
store — what a loop costs, the same whether it ran fresh, resumed, or replayed a store.  The
loop's own accounting (``FitResult.runs``, ``Diagnosis.runs``, ``history.csv``'s ``dem_runs``)
uses the second.
"""
from __future__ import annotations

import math
import tempfile
import time
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from refdem.campaign import RunStore, Task, run_tasks
from refdem.campaign import api as campaign_api
from refdem.campaign.errors import SpecError
from refdem.campaign.executors import EXECUTORS, Executor, check_executor, make_executor
from refdem.errors import InvalidParameterError

#: seeds of the model's runs by default: none of the seeds the shipped measurements or the
#: paper's campaigns use (issue 11 item 3: "seeds the measurements did not use")
DEFAULT_SEEDS = (1001, 1002, 1003)


class RunFailedError(RuntimeError):
    """A DEM run behind a prediction failed; the message names the point(s), the seed, the
    backend and the run's key, and carries the traceback the store kept."""

    def __init__(self, message: str, *, key: str, seed: int, points: tuple, traceback: str = ""):
        super().__init__(message)
        self.key, self.seed, self.points, self.traceback = key, seed, points, traceback


class RunsMissingError(InvalidParameterError):
    """A ``store_only`` Predictor was asked for runs its store does not hold."""

    def __init__(self, message: str, *, missing):
        super().__init__(message)
        self.missing = list(missing)


@dataclass
class Prediction:
    """The model at ``points``: one row of ``per_seed`` per seed, one column per point."""

    points: tuple            # the Points, in the order given to the Predictor
    seeds: tuple             # the seeds, in the order of per_seed's rows
    per_seed: np.ndarray     # (m, n_points) the observable at each seed
    mean: np.ndarray         # (n_points,) mean over the seeds
    std: np.ndarray          # (n_points,) seed-to-seed sample std τ (ddof = 1; 0 if m == 1)
    computed: int            # DEM runs newly computed for it (0 when all were in the store)

    @property
    def m(self) -> int:
        """Seeds behind each mean."""
        return len(self.seeds)

    @property
    def std_of_mean(self) -> np.ndarray:
        """τ/√m: the standard error of the predicted mean."""
        return self.std / math.sqrt(self.m)

    def to_frame(self):
        """A DataFrame, one row per point: label, experiment, the conditions (one column each),
        observable, mean, std, m."""
        import pandas as pd

        rows = []
        for i, p in enumerate(self.points):
            rows.append({"label": _label(p), "experiment": p.experiment, **dict(p.conditions),
                         "observable": p.observable, "mean": float(self.mean[i]),
                         "std": float(self.std[i]), "m": self.m})
        return pd.DataFrame.from_records(rows)


def _label(p) -> str:
    lab = getattr(p, "label", None)
    if callable(lab):
        return lab()
    return f"{p.experiment} {dict(p.conditions)}: {p.observable}"


def _check_seeds(seeds) -> tuple[int, ...]:
    try:
        seeds = tuple(seeds)
    except TypeError:
        raise InvalidParameterError(f"seeds must be a sequence of integers >= 0, got {seeds!r}") from None
    if not seeds or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0
                            for s in seeds):
        raise InvalidParameterError(f"seeds must be a non-empty sequence of integers >= 0, got {seeds!r}")
    seeds = tuple(int(s) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise InvalidParameterError(f"seeds repeat: {seeds}")
    return seeds


def _check_points(points) -> tuple:
    points = tuple(points)  # a Measurements iterates over its MeasuredPoints
    if not points:
        raise InvalidParameterError("a Predictor needs at least one point (experiment, conditions, observable)")
    for p in points:
        missing = [a for a in ("experiment", "conditions", "observable") if not hasattr(p, a)]
        if missing:
            raise InvalidParameterError(f"{p!r} is not a Point (it lacks {', '.join(missing)}); give "
                                        "refdem.diagnosis.measurements.Point or MeasuredPoint objects")
        cls = campaign_api.EXPERIMENTS.get(p.experiment)
        if cls is None:
            raise InvalidParameterError(f"{_label(p)}: unknown experiment {p.experiment!r}; "
                                        f"registered: {sorted(campaign_api.EXPERIMENTS)}")
        if cls.UNITS and p.observable not in cls.UNITS:
            raise InvalidParameterError(f"{_label(p)}: {p.experiment} has no observable "
                                        f"{p.observable!r}; valid: {sorted(cls.UNITS)}")
    return points


class Predictor:
    """Evaluates models at a fixed set of points (see the module docstring).

    ``points``: a :class:`~refdem.diagnosis.measurements.Measurements` or any sequence of
    Points.  ``backend``: a backend name (``"auto"`` is resolved once, at the first run, so that
    every run of this predictor uses the same engine).  ``seeds``: the seeds of every run
    (common to every model).  ``store``: a :class:`~refdem.campaign.RunStore`, a path (created
    when missing), or None for a temporary store that lives as long as this object.
    ``executor``: "serial", "processes" or "dask" (``workers``, ``scheduler`` as in
    ``refdem campaign run``), or an :class:`~refdem.campaign.executors.Executor` instance; a
    parallel executor is started at the first batch and kept (its workers have imported and
    compiled the backend by then) until :meth:`close`.  ``label``: the :attr:`runs_used` entry
    that runs are counted under until it is changed.  ``name``: the campaign the runs are
    registered under in the store (default ``"predict:<label>"``).  ``retry_failed``: compute
    runs that failed earlier again (otherwise their stored error is raised).  ``store_only``:
    compute nothing — every run must already be in the store (a shipped store replayed, e.g.
    docs/diagnosis/dem_tutorial.py), else :class:`RunsMissingError` says how many are not.
    """

    def __init__(self, points, *, backend: str = "numba", seeds=DEFAULT_SEEDS, store=None,
                 executor="serial", workers: int | None = None, progress: bool = True,
                 label: str = "predict", name: str | None = None, scheduler: str | None = None,
                 retry_failed: bool = False, stream=None, store_only: bool = False) -> None:
        self.points = _check_points(points)
        self.seeds = _check_seeds(seeds)
        if not isinstance(backend, str) or not backend:
            raise InvalidParameterError(f"backend must be a backend name (or 'auto'), got {backend!r}")
        self.backend = backend
        if isinstance(executor, Executor):
            self._executor, self._owned = executor, False
        else:
            if executor not in EXECUTORS:
                raise InvalidParameterError(f"unknown executor {executor!r}; choose one of "
                                            f"{', '.join(EXECUTORS)}")
            try:
                check_executor(executor, workers, scheduler)
            except SpecError as e:
                raise InvalidParameterError(str(e)) from e
            self._executor, self._owned = None, True
        self._executor_name, self._workers, self._scheduler = executor, workers, scheduler
        self.progress, self.stream, self.retry_failed = progress, stream, retry_failed
        self.store_only = bool(store_only)
        self.label, self.name = label, name
        self.runs_used: dict[str, int] = {}     # label -> runs computed (not found in the store)
        self.runs_needed: dict[str, int] = {}   # label -> distinct runs asked for the first time
        self.wall_used: dict[str, float] = {}   # label -> seconds spent in predict calls
        self.keys_used: set[str] = set()        # every run key asked for (to export a store's subset)
        self.failures: dict[str, tuple] = {}    # key -> (point indices, seed, error) of runs taken as nan
        self._tmpdir = None
        if store is None:
            self._tmpdir = tempfile.TemporaryDirectory(prefix="refdem-predict-")
            store = Path(self._tmpdir.name) / "runs.sqlite"
        self.store = store if isinstance(store, RunStore) else RunStore(store)
        self._own_store = not isinstance(store, RunStore)
        # groups: (experiment, conditions) -> indices of the points one run serves
        self.groups: dict[tuple, list[int]] = {}
        for i, p in enumerate(self.points):
            self.groups.setdefault((p.experiment, tuple(p.conditions)), []).append(i)
        self._finalizer = weakref.finalize(self, Predictor._release, None)

    # -- life cycle ---------------------------------------------------------------------------
    @staticmethod
    def _release(executor) -> None:
        if executor is not None:
            executor.shutdown()

    def _get_executor(self):
        if self._executor is None:
            self._executor = make_executor(self._executor_name, self._workers, self._scheduler)
            # shut the workers down when this predictor goes away, even without close()
            self._finalizer.detach()
            self._finalizer = weakref.finalize(self, Predictor._release, self._executor)
        return self._executor

    def close(self) -> None:
        """Stop the parallel workers (if this predictor started them) and close the store it
        opened; a temporary store is deleted."""
        if self._owned and self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        self._finalizer.detach()
        if self._own_store:
            self.store.close()
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the runs -----------------------------------------------------------------------------
    def _backend_name(self, exp) -> str:
        if self.backend == "auto":
            self.backend = exp.resolve_backend("auto").name
        return self.backend

    def experiments(self, spec) -> dict:
        """(experiment, conditions) -> the Experiment ``spec`` builds there."""
        out = {}
        for (name, conditions), idx in self.groups.items():
            try:
                out[(name, conditions)] = spec.experiment(name, dict(conditions))
            except Exception as e:
                e.add_note(f"(while building the run for {_label(self.points[idx[0]])})")
                raise
        return out

    def tasks(self, spec, seeds) -> dict:
        """(experiment, conditions, seed) -> the Task of that run under ``spec``."""
        out = {}
        for g, exp in self.experiments(spec).items():
            backend = self._backend_name(exp)
            args = exp.to_dict()
            modules = (campaign_api.module_of(exp),)
            for seed in seeds:
                out[(*g, seed)] = Task(key=exp.key(backend, seed), arguments=args, backend=backend,
                                       seed=seed, modules=modules,
                                       point={"experiment": g[0], **dict(g[1]), "seed": seed})
        return out

    def predict(self, spec, seeds=None, *, label: str | None = None) -> Prediction:
        """The model ``spec`` at every point (its runs computed where the store lacks them)."""
        return self.predict_many([spec], seeds, label=label)[0]

    def runs_needed_total(self) -> int:
        """Distinct runs asked for so far (:attr:`runs_needed` summed, i.e. the keys in
        :attr:`keys_used`): a cost counter whose differences are a call's runs, the same on a
        replay of a store."""
        return len(self.keys_used)

    def predict_many(self, specs, seeds=None, *, label: str | None = None,
                     failed: str = "raise") -> list[Prediction]:
        """Every model of ``specs`` at every point, their runs computed as one batch.  A run
        shared by several models (equal keys) is computed once and counted for the first
        model that needs it.  ``failed="nan"``: a failed run gives nan at its points (and is
        listed in :attr:`failures`) instead of raising :class:`RunFailedError` — for callers
        that judge each model apart (the diagnosis's probes: one effect whose runs cannot be
        set up must not stop the others)."""
        if failed not in ("raise", "nan"):
            raise InvalidParameterError(f"failed must be 'raise' or 'nan', got {failed!r}")
        specs = list(specs)
        seeds = self.seeds if seeds is None else _check_seeds(seeds)
        label = self.label if label is None else label
        t0 = time.perf_counter()
        per_spec = [self.tasks(s, seeds) for s in specs]
        keys_before = {t.key for ts in per_spec for t in ts.values()}
        self.runs_needed[label] = self.runs_needed.get(label, 0) + len(keys_before - self.keys_used)
        self.keys_used |= keys_before
        states = self.store.states(keys_before)
        done_before = {k for k, s in states.items() if s == "done"}
        name = self.name or f"predict:{label}"
        all_tasks = [t for ts in per_spec for t in ts.values()]
        # a failed run is a stored outcome too (raised, or nan with failed="nan")
        stored = {k for k, st in states.items() if st == "done" or (st == "failed" and not self.retry_failed)}
        if self.store_only and len(stored) < len(keys_before):
            missing = sorted(keys_before - stored)
            raise RunsMissingError(
                f"{len(missing)} of the {len(keys_before)} DEM runs this prediction needs are not "
                f"in the store {self.store.path} (store_only: nothing is computed); first "
                f"missing key {missing[0][:16]}… — the code or the inputs changed since the "
                "store was made: make it again, or predict without store_only",
                missing=missing)
        report = run_tasks(all_tasks, self.store, self._get_executor(), name=name,
                           retry_failed=self.retry_failed, progress=self.progress, stream=self.stream)
        if report.stopped_by:
            from refdem.campaign.errors import CampaignStopped

            raise CampaignStopped(f"prediction stopped by {report.stopped_by}; the runs done are "
                                  f"in {self.store.path}, the others pending (predict again to resume)")
        self.runs_used[label] = self.runs_used.get(label, 0) + report.computed
        rows = self._rows(keys_before)
        out, counted = [], set(done_before)
        for tasks in per_spec:
            out.append(self._prediction(tasks, seeds, rows, counted, failed))
        self.wall_used[label] = self.wall_used.get(label, 0.0) + time.perf_counter() - t0
        return out

    def _rows(self, keys) -> dict:
        rows = {}
        for k in keys:
            rows[k] = self.store.get(k)
        return rows

    def _prediction(self, tasks, seeds, rows, counted: set, failed: str = "raise") -> Prediction:
        from refdem.serialize import from_jsonable

        per_seed = np.full((len(seeds), len(self.points)), np.nan)
        computed = 0
        for (name, conditions, seed), task in tasks.items():
            row = rows[task.key]
            idx = self.groups[(name, conditions)]
            if row["state"] != "done" and failed == "nan":
                self.failures[task.key] = (tuple(idx), seed,
                                           row.get("error") or f"the run is {row['state']}")
                continue
            if row["state"] != "done":
                labels = "; ".join(_label(self.points[i]) for i in idx)
                why = row.get("error") or f"the run is {row['state']}"
                raise RunFailedError(
                    f"the DEM run for {labels} at seed {seed} (backend {task.backend}, key "
                    f"{task.key[:16]}…) failed: {why}\n"
                    + (f"its traceback, as the store {self.store.path} keeps it:\n{row['traceback']}"
                       if row.get("traceback") else "")
                    + ("" if self.retry_failed else
                       "\n(a failed run is not computed again unless the Predictor has retry_failed=True)"),
                    key=task.key, seed=seed, points=tuple(self.points[i] for i in idx),
                    traceback=row.get("traceback") or "")
            if task.key not in counted:
                counted.add(task.key)
                computed += 1
            values = from_jsonable((row["observables"] or {}).get("values") or {})
            j = seeds.index(seed)
            for i in idx:
                obs = self.points[i].observable
                if obs not in values:
                    raise InvalidParameterError(f"{_label(self.points[i])}: the run has no observable "
                                                f"{obs!r}; it gives {sorted(values)}")
                per_seed[j, i] = float(values[obs])
        mean = per_seed.mean(axis=0)
        std = per_seed.std(axis=0, ddof=1) if len(seeds) > 1 else np.zeros(len(self.points))
        return Prediction(points=self.points, seeds=tuple(seeds), per_seed=per_seed, mean=mean,
                          std=std, computed=computed)


__all__ = ["DEFAULT_SEEDS", "Prediction", "Predictor", "RunFailedError", "RunsMissingError"]
