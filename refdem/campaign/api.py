"""The experiment API the campaign layer is built on (contract item 5, helper ``expdata``).

Everything the campaign layer knows about an experiment goes through these four calls, so that
any experiment that follows the contract can be stored, keyed and run in another process:

* ``exp.to_dict()`` -> a JSON-able dict with ``"experiment"`` (the class name) and its arguments;
* :func:`from_dict` rebuilds the experiment from that dict (``refdem.experiments.from_dict``);
* ``exp.key(backend, seed)`` -> hex sha256 of everything that determines the result;
* ``exp.run(backend=, seed=)`` -> Observables with ``to_dict()``.

Until ``refdem.experiments`` provides the registry, a local one stands in (same names, same
behaviour) so that experiments registered by users or tests work either way.
"""
from __future__ import annotations

import importlib

from refdem.errors import InvalidParameterError

try:  # the contract's registry (refdem.experiments, helper expdata)
    from refdem.experiments import EXPERIMENTS, register_experiment
    from refdem.experiments import from_dict as _from_dict
except ImportError:  # pragma: no cover - only before the experiments-as-data API is merged
    EXPERIMENTS: dict = {}
    _from_dict = None

    def register_experiment(cls):
        """Make ``cls`` known by its class name to :func:`from_dict`; returns ``cls``."""
        EXPERIMENTS[cls.__name__] = cls
        return cls


def experiment_class(name: str, modules=()) -> type:
    """The registered experiment class called ``name``, after importing ``modules`` (modules
    that register experiments of their own)."""
    for m in modules:
        importlib.import_module(m)
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise InvalidParameterError(
            f"unknown experiment {name!r}; registered: {sorted(EXPERIMENTS)} (an experiment of "
            "your own must be registered with refdem.experiments.register_experiment, in a module "
            "named under `modules` in the spec)") from None


def from_dict(d: dict, modules=()):
    """Rebuild an experiment from ``exp.to_dict()``."""
    if not isinstance(d, dict) or "experiment" not in d:
        raise InvalidParameterError(f"an experiment dict needs the key 'experiment', got {d!r}")
    cls = experiment_class(d["experiment"], modules)
    if _from_dict is not None:
        return _from_dict(d)
    return cls.from_dict(d)


def module_of(exp) -> str:
    """The module that defines (and, for user experiments, registers) ``exp``'s class: a worker
    imports it before rebuilding the experiment."""
    return type(exp).__module__
