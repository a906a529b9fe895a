"""Experiments: a description (data) in, named observables out
(``Experiment(...).run(backend=, seed=)``).

Every experiment is a frozen dataclass of its arguments: ``exp.to_dict()`` is plain JSON,
:func:`from_dict` rebuilds it from :data:`EXPERIMENTS` (extend with
:func:`register_experiment`), ``exp.key(backend, seed)`` is the content key of one run.
"""
from refdem.experiments.base import NATIVE, Experiment, backend_identity
from refdem.experiments.binary_impact import BinaryImpact
from refdem.experiments.funnel import FunnelRepose
from refdem.experiments.lifted_cylinder import LiftedCylinder
from refdem.experiments.registry import EXPERIMENTS, from_dict, register_experiment
from refdem.experiments.rolling import RollingSphere
from refdem.experiments.rotating_drum import RotatingDrum

for _cls in (BinaryImpact, FunnelRepose, LiftedCylinder, RollingSphere, RotatingDrum):
    register_experiment(_cls)

__all__ = ["Experiment", "BinaryImpact", "FunnelRepose", "LiftedCylinder", "RollingSphere", "RotatingDrum",
           "EXPERIMENTS",
           "from_dict", "register_experiment", "NATIVE", "backend_identity"]
