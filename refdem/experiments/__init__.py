"""Experiments: a model in, named observables out (``Experiment(...).run(backend=, seed=)``)."""
from refdem.experiments.base import Experiment
from refdem.experiments.binary_impact import BinaryImpact

__all__ = ["Experiment", "BinaryImpact"]
