"""One run as a task: what a worker receives, computes and sends back.

A task carries the experiment *as data* (``exp.to_dict()``) and the key the coordinator computed;
the worker rebuilds the experiment, checks that its own software gives the same key (a cluster
node with another refdem or backend version would otherwise store its result under a key that
does not describe it), runs it and returns plain data.  Errors in the run are returned, never
raised, so that a failed run is recorded with its traceback and the campaign goes on.
"""
from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass, field

from refdem.campaign import api
from refdem.campaign.provenance import provenance, utc_now

#: environment that keeps a worker's numerical libraries at one thread each (set before the
#: worker process imports NumPy or Numba; a run per core is faster than threads per run)
ONE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                  "MKL_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1"}

#: fields of SimulationResult.final stored with ``save_state``
STATE_FIELDS = ("ids", "x", "v", "omega", "radius", "mass", "material", "force", "torque")


@dataclass(frozen=True)
class Task:
    key: str
    arguments: dict          # exp.to_dict()
    backend: str
    seed: int
    modules: tuple = ()      # modules that register the experiment class
    save_state: bool = False
    one_thread: bool = True  # the backend at one thread (process and dask workers)
    #: run exactly these arguments (Experiment.run_as_given), not as the key rounds them
    #: (Experiment.run): how ``verify`` computes a stored run again at the floats that made it
    as_given: bool = False
    point: dict = field(default_factory=dict, compare=False)


def backend_for(name: str, one_thread: bool):
    """A backend instance, at one thread where ``one_thread`` and the backend has threads."""
    from refdem.backend import get_backend

    be = get_backend(name)
    if one_thread and hasattr(be, "set_workers"):
        be.set_workers(1)
    return be


def final_state(obs) -> dict:
    result = getattr(obs, "result", None)
    final = getattr(result, "final", None) or {}
    return {k: final[k] for k in STATE_FIELDS if k in final}


def execute(task: Task) -> dict:
    """Compute ``task`` here; returns a dict with ``key``, ``ok``, ``observables`` (or ``error``
    and ``traceback``), ``arrays`` (npz bytes or None) and ``provenance``."""
    start, t0 = utc_now(), time.perf_counter()
    out = {"key": task.key, "ok": False, "observables": None, "arrays": None,
           "error": None, "traceback": None}
    try:
        exp = api.from_dict(task.arguments, task.modules)
        key = exp.key(task.backend, task.seed)
        if key != task.key:
            raise RuntimeError(
                f"this worker computes the key {key[:16]}… for the run the coordinator keyed "
                f"{task.key[:16]}…: its software (refdem, backend or their versions) differs from "
                "the coordinator's, so its result would be stored under a key that does not describe it")
        # as given: Experiment.run less its rounding; an experiment with its own run (a user's
        # experiment class, a stand-in) is computed by that run either way
        from refdem.experiments import Experiment

        run = exp.run_as_given if task.as_given and type(exp).run is Experiment.run else exp.run
        obs = run(backend=backend_for(task.backend, task.one_thread), seed=task.seed)
        out["observables"] = obs.to_dict()
        if task.save_state:
            from refdem.campaign.arrays import encode

            out["arrays"] = encode(final_state(obs))
        out["ok"] = True
    except Exception as e:  # noqa: BLE001 - every error of a run is recorded, not raised
        out["error"] = f"{type(e).__name__}: {e}"
        out["traceback"] = traceback.format_exc()
    out["provenance"] = provenance(start, utc_now(), time.perf_counter() - t0)
    out["provenance"]["threads_env"] = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS")}
    return out
