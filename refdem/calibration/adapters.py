"""``evaluate`` callables for :func:`~refdem.calibration.calibrate_bayes` from DEM experiments.

:func:`calibrate_bayes` takes any ``evaluate(list of {name: value}) -> [(mean, tau, m), ...]``.
Two ways to get one that runs the DEM through the campaign store (refdem.campaign), so that
every run is keyed by its content, stored, and never computed twice — a calibration stopped
and started again, or a second calibration that passes the same points, costs no new runs:

* :class:`ExperimentEvaluator`: registered experiments at fixed conditions (e.g. the funnel at
  10 mm), the free parameters named as dotted experiment arguments (``soil_soil.friction``),
  exactly as a campaign spec's factors are named (:func:`refdem.campaign.spec.set_path`);
* :func:`predictor_evaluator`: a diagnosis ``Predictor`` (``predict_many(list of ModelSpec)``
  returning objects with ``.mean``, ``.std``, ``.seeds``) and the ``ModelSpec`` whose free
  parameters are calibrated; :func:`calibrate_spec` runs the whole calibration of a spec.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import tempfile
import weakref
from pathlib import Path

import numpy as np

from refdem.calibration.bayes import DEFAULT_TOLERANCE, Target, calibrate_bayes
from refdem.errors import InvalidParameterError, RefdemError


class CalibrationRunError(RefdemError):
    """A DEM run the calibration asked for failed (its error is in the store)."""


def _numeric_leaves(d: dict, prefix: str = "") -> list[str]:
    """Dotted names of the numeric arguments of an experiment dict (what can be calibrated)."""
    out = []
    for k, v in d.items():
        if k in ("type", "experiment"):
            continue
        if isinstance(v, dict):
            out += _numeric_leaves(v, f"{prefix}{k}.")
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append(f"{prefix}{k}")
    return out


def _conditions_of(obs) -> tuple[str, dict, str]:
    """(experiment, conditions, observable) from a tuple or a Point-like object."""
    if isinstance(obs, (tuple, list)) and len(obs) == 3:
        name, cond, observable = obs
    else:
        try:
            name, observable = obs.experiment, obs.observable
        except AttributeError:
            raise InvalidParameterError(
                "each observation must be (experiment, conditions dict, observable) or a "
                f"refdem.diagnosis Point, got {obs!r}") from None
        cond = obs.conditions_dict() if hasattr(obs, "conditions_dict") else dict(obs.conditions)
    if not isinstance(cond, dict):
        cond = dict(cond)
    return name, dict(cond), observable


class _TaskBatch:
    """A list of tasks dressed as a campaign spec (what ``run_campaign`` asks of a spec), for
    a refdem without ``refdem.campaign.run_tasks``."""

    def __init__(self, name, tasks):
        self.tasks_ = list(tasks)
        self.sha = hashlib.sha256("".join(t.key for t in self.tasks_).encode()).hexdigest()
        self.name = f"{name}-{self.sha[:12]}"

    def tasks(self):
        return list(self.tasks_)

    def sha256(self):
        return self.sha

    def canonical(self):
        return {"name": self.name, "runs": [t.key for t in self.tasks_]}


class ExperimentEvaluator:
    """``evaluate`` for :func:`calibrate_bayes` from experiments at fixed conditions.

    ``observations`` one per target, in the targets' order: ``(experiment name, conditions
    dict, observable)`` or Point-like objects (``.experiment``, ``.conditions_dict()``,
    ``.observable``).  Observations that share an experiment and conditions share its runs.
    ``names`` the free parameters as dotted experiment arguments (``soil_soil.friction``);
    ``seeds`` the seeds behind each mean (m = len(seeds)); ``store`` a RunStore, a path, or
    None (a temporary store, removed by :meth:`close`, at the end of a ``with`` block, or when
    the evaluator is collected); ``executor`` /
    ``workers`` as for a campaign ("serial", "processes", "dask"); ``backend`` a backend name
    or "auto"; ``fixed`` {dotted argument: value} set in every run (parameters held fixed, e.g.
    the paper's soil–steel restitution).  Attributes ``requested`` and ``computed`` count the
    DEM runs asked for and the ones newly computed.
    """

    def __init__(self, observations, names, *, seeds=(1001, 1002, 1003), store=None, fixed=None,
                 executor="serial", workers=None, scheduler=None, backend="auto", modules=(),
                 name="calibrate", progress=False):
        from refdem.campaign import RunStore
        from refdem.campaign import api
        from refdem.campaign.spec import set_path

        self.observations = [_conditions_of(o) for o in observations]
        if not self.observations:
            raise InvalidParameterError("observations must name at least one (experiment, conditions, observable)")
        self.names = list(names)
        seeds = list(seeds)
        if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds) \
                or len(set(seeds)) != len(seeds):
            raise InvalidParameterError(f"seeds must be distinct integers ≥ 0, got {seeds!r}")
        self.seeds = seeds
        self.modules = tuple(modules)
        self.fixed = dict(fixed or {})
        overlap = set(self.fixed) & set(self.names)
        if overlap:
            raise InvalidParameterError(f"{sorted(overlap)} are both free and fixed")
        self.executor, self.workers, self.scheduler = executor, workers, scheduler
        self.backend, self.name, self.progress = backend, name, progress
        self._tmpdir = None
        if store is None:
            # a private store for this evaluator only: removed when it is closed or collected
            self._tmpdir = tempfile.TemporaryDirectory(prefix="refdem-calibrate-")
            store = Path(self._tmpdir.name) / "runs.sqlite"
        self.store = store if isinstance(store, RunStore) else RunStore(store)
        self._finalizer = weakref.finalize(self, ExperimentEvaluator._release, self.store,
                                           self._tmpdir)
        # one base experiment dict per (experiment, conditions): built once, checked now
        self.groups, self.group_of = [], []
        for exp_name, cond, observable in self.observations:
            cls = api.experiment_class(exp_name, self.modules)
            units = getattr(cls, "UNITS", {})
            if observable not in units:
                raise InvalidParameterError(f"{exp_name} has no observable {observable!r}; "
                                            f"valid: {sorted(units)}")
            gkey = json.dumps([exp_name, cond], sort_keys=True, default=str)
            if gkey not in [g[0] for g in self.groups]:
                try:
                    base = api.from_dict({"experiment": exp_name, **cond}, self.modules).to_dict()
                except (TypeError, ValueError) as e:
                    raise InvalidParameterError(f"{exp_name}({cond}): {e}") from e
                leaves = _numeric_leaves(base)
                unknown = [n for n in [*self.names, *self.fixed] if n not in leaves]
                if unknown:
                    raise InvalidParameterError(
                        f"{exp_name} has no numeric argument {unknown}; valid dotted names: {leaves}")
                for n, v in self.fixed.items():
                    set_path(base, n, float(v))
                self.groups.append((gkey, base))
            self.group_of.append([g[0] for g in self.groups].index(gkey))
        self.requested = 0
        self.computed = 0

    # -- life cycle: only a temporary store is the evaluator's own to close and remove --------
    @staticmethod
    def _release(store, tmpdir) -> None:
        if tmpdir is not None:
            store.close()
            tmpdir.cleanup()

    def close(self) -> None:
        """Remove the temporary store, if this evaluator made one (a given store is left open)."""
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def experiment_dict(self, group: int, point: dict) -> dict:
        """The experiment dict of ``group`` with the parameters of ``point`` set."""
        from refdem.campaign.spec import set_path

        args = copy.deepcopy(self.groups[group][1])
        for n, v in point.items():
            if n not in self.names:
                raise InvalidParameterError(f"point names {n!r}, not one of the free parameters {self.names}")
            set_path(args, n, float(v))
        return args

    def tasks(self, points) -> tuple[list, list]:
        """The campaign tasks of ``points`` and, per point and group, the keys of its seeds."""
        from refdem.campaign import Task
        from refdem.campaign import api

        tasks, keys = [], []
        for p in points:
            per_group = []
            for g in range(len(self.groups)):
                exp = api.from_dict(self.experiment_dict(g, p), self.modules)
                be = self.backend if self.backend != "auto" else exp.resolve_backend("auto").name
                args = exp.to_dict()
                mods = tuple(dict.fromkeys((*self.modules, api.module_of(exp))))
                ks = []
                for s in self.seeds:
                    k = exp.key(be, s)
                    tasks.append(Task(key=k, arguments=args, backend=be, seed=s, modules=mods,
                                      point={**p, "seed": s}))
                    ks.append(k)
                per_group.append(ks)
            keys.append(per_group)
        return tasks, keys

    def _run(self, tasks):
        from refdem.campaign import runner

        before = {k for k, st in self.store.states(t.key for t in tasks).items() if st == "done"}
        if hasattr(runner, "run_tasks"):
            runner.run_tasks(tasks, self.store, self.executor, name=self.name, workers=self.workers,
                             scheduler=self.scheduler, progress=self.progress)
        else:
            runner.run_campaign(_TaskBatch(self.name, tasks), self.store, self.executor,
                                workers=self.workers, scheduler=self.scheduler, progress=self.progress)
        self.requested += len({t.key for t in tasks})
        self.computed += len({t.key for t in tasks} - before)

    def __call__(self, points):
        from refdem.serialize import from_jsonable

        points = list(points)
        tasks, keys = self.tasks(points)
        self._run(tasks)
        out = []
        for per_group in keys:
            runs = np.empty((len(self.seeds), len(self.observations)))
            for t, (g, (_, _, observable)) in enumerate(zip(self.group_of, self.observations)):
                for s, k in enumerate(per_group[g]):
                    row = self.store.get(k)
                    if row["state"] != "done":
                        raise CalibrationRunError(
                            f"the DEM run {k[:12]}… (seed {self.seeds[s]}) is {row['state']}: "
                            f"{row.get('error') or 'not computed'} — see `refdem campaign status`")
                    # from_jsonable: NaN and inf are stored as {"type": "float", "value": "nan"}
                    runs[s, t] = float(from_jsonable(row["observables"]["values"][observable]))
            m = len(self.seeds)
            tau = runs.std(axis=0, ddof=1) if m > 1 else np.zeros(len(self.observations))
            out.append((runs.mean(axis=0), tau, m))
        return out


def predictor_evaluator(predictor, spec, seeds=None):
    """``evaluate`` from a diagnosis ``Predictor`` and the ``ModelSpec`` being calibrated: each
    point {name: value} becomes ``spec.with_values(point)``, one ``predict_many`` batch per call
    (the Predictor runs it through the campaign store)."""
    if not hasattr(predictor, "predict_many"):
        raise InvalidParameterError(f"predictor must have predict_many(specs), got {predictor!r}")

    def evaluate(points):
        specs = [spec.with_values(dict(p)) for p in points]
        preds = predictor.predict_many(specs) if seeds is None else predictor.predict_many(specs, seeds=seeds)
        return [(np.asarray(p.mean, float), np.asarray(p.std, float), len(p.seeds)) for p in preds]
    return evaluate


def targets_from_measurements(measurements, tolerance=None) -> list[Target]:
    """One :class:`Target` per measured point (``.label()``, ``.value``, ``.std``, ``.n``,
    ``.unit``): sigma = std/√n (0 when n = 1), the tolerance ``tolerance`` (a number, or
    {label: number}), else the unit's default (0.5° for angles), else 2 sigma."""
    out = []
    for p in measurements:
        label = p.label() if callable(getattr(p, "label", None)) else str(p.label)
        n = int(p.n)
        sigma = float(p.std) / math.sqrt(n) if n > 1 and math.isfinite(float(p.std)) else 0.0
        if isinstance(tolerance, dict):
            tol = tolerance.get(label)
        else:
            tol = tolerance
        if tol is None:
            tol = DEFAULT_TOLERANCE.get(getattr(p, "unit", None))
        if tol is None:
            if sigma <= 0:
                raise InvalidParameterError(
                    f"{label}: no tolerance given, none known for unit {getattr(p, 'unit', None)!r} "
                    f"(known: {DEFAULT_TOLERANCE}) and no replicate std to derive one from")
            tol = 2 * sigma
        out.append(Target(label, float(p.value), sigma, float(tol)))
    return out


def calibrate_spec(predictor, spec, targets, *, seeds=None, **kwargs):
    """Calibrate the free parameters of ``spec`` (a ModelSpec) with :func:`calibrate_bayes`
    through ``predictor``; the start is the spec's current values.  Returns
    ``(result, calibrated spec)``."""
    names = spec.free_names()
    if not names:
        raise InvalidParameterError("the model has no free parameter to calibrate")
    values = spec.values()
    kwargs.setdefault("start", {n: values[n] for n in names})
    result = calibrate_bayes(predictor_evaluator(predictor, spec, seeds), names, spec.bounds(),
                             targets, **kwargs)
    return result, spec.with_values(result.best)
