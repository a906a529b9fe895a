"""The registry of experiment classes: name -> class, for :func:`from_dict`."""
from __future__ import annotations

import dataclasses

from refdem.errors import InvalidParameterError
from refdem.experiments.base import Experiment

#: class name -> experiment class; extend it with :func:`register_experiment`
EXPERIMENTS: dict[str, type] = {}


def register_experiment(cls: type) -> type:
    """Add an experiment class (a frozen dataclass subclassing :class:`Experiment`) so that
    :func:`from_dict` can rebuild it.  Usable as a decorator; refuses a second, different
    class under a name already taken."""
    if not (isinstance(cls, type) and issubclass(cls, Experiment)):
        raise InvalidParameterError(f"register_experiment needs an Experiment subclass, got {cls!r}")
    params = getattr(cls, "__dataclass_params__", None)
    if not dataclasses.is_dataclass(cls) or params is None or not params.frozen:
        raise InvalidParameterError(
            f"{cls.__name__} must be a @dataclass(frozen=True) of its arguments to be an experiment as data")
    old = EXPERIMENTS.get(cls.__name__)
    if old is not None and old is not cls:
        raise InvalidParameterError(
            f"an experiment named {cls.__name__!r} is already registered ({old.__module__}.{old.__qualname__})")
    EXPERIMENTS[cls.__name__] = cls
    return cls


def from_dict(data: dict) -> Experiment:
    """Rebuild an experiment from :meth:`Experiment.to_dict` (``data["experiment"]`` names
    the class in :data:`EXPERIMENTS`)."""
    if not isinstance(data, dict) or "experiment" not in data:
        raise InvalidParameterError("from_dict needs a dict with an 'experiment' entry (the class name)")
    name = data["experiment"]
    if name not in EXPERIMENTS:
        raise InvalidParameterError(
            f"unknown experiment {name!r}; registered: {sorted(EXPERIMENTS)} "
            "(refdem.experiments.register_experiment adds one)")
    return EXPERIMENTS[name].from_dict(data)
