"""Experiments: a model in, named observables out (``Experiment(...).run(backend=, seed=)``)."""
from refdem.experiments.base import Experiment
from refdem.experiments.binary_impact import BinaryImpact
from refdem.experiments.funnel import FunnelRepose
from refdem.experiments.rolling import RollingSphere

__all__ = ["Experiment", "BinaryImpact", "FunnelRepose", "RollingSphere"]
