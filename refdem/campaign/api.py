"""The experiment API the campaign layer is built on (refdem.experiments, contract item 5).

Everything the campaign layer knows about an experiment goes through these calls, so that any
experiment that follows the contract can be stored, keyed and run in another process:

* ``exp.to_dict()`` -> a JSON-able dict with ``"experiment"`` (the class name) and its arguments;
* :func:`refdem.experiments.from_dict` rebuilds the experiment from that dict, looking the class
  up in :data:`refdem.experiments.EXPERIMENTS` (extended with ``register_experiment``);
* ``exp.key(backend, seed)`` -> hex sha256 of everything that determines the result;
* ``exp.run(backend=, seed=)`` -> :class:`~refdem.observables.Observables` with ``to_dict()``.
"""
from __future__ import annotations

import importlib

from refdem.campaign.errors import SpecError
from refdem.experiments import EXPERIMENTS, register_experiment  # noqa: F401 - re-exported
from refdem.experiments import from_dict as _from_dict


def experiment_class(name: str, modules=()) -> type:
    """The registered experiment class called ``name``, after importing ``modules`` (modules
    that register experiments of their own)."""
    for m in modules:
        try:
            importlib.import_module(m)
        except ImportError as e:
            raise SpecError(f"cannot import module {m!r} named in the spec: {e}") from e
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise SpecError(
            f"unknown experiment {name!r}; registered: {sorted(EXPERIMENTS)} (an experiment of "
            "your own must be registered with refdem.experiments.register_experiment, in a module "
            "listed under `modules` in the spec)") from None


def from_dict(d: dict, modules=()):
    """Rebuild an experiment from ``exp.to_dict()`` (after importing ``modules``)."""
    if not isinstance(d, dict) or "experiment" not in d:
        raise SpecError(f"an experiment dict needs the key 'experiment', got {d!r}")
    experiment_class(d["experiment"], modules)
    return _from_dict(d)


def module_of(exp) -> str:
    """The module that defines (and, for user experiments, registers) ``exp``'s class: a worker
    imports it before rebuilding the experiment."""
    return type(exp).__module__
