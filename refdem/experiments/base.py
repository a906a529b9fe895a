"""Base class of experiments."""
from __future__ import annotations

from refdem.backend import get_backend
from refdem.observables import Observables
from refdem.simulation import Simulation, SimulationResult


class Experiment:
    """Builds a :class:`Simulation`, runs it on a backend, and extracts observables.

    Subclasses implement :meth:`simulation` and :meth:`observables`; ``UNITS`` documents the
    unit of every observable.
    """

    UNITS: dict[str, str] = {}

    def simulation(self) -> Simulation:  # pragma: no cover - abstract
        raise NotImplementedError

    def observables(self, result: SimulationResult) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def simulation_for(self, backend):
        """The simulation, without the optional extras the backend lacks (the contact log,
        which experiments use when they can and do without otherwise)."""
        be = get_backend(backend)
        sim = self.simulation()
        if "record:contacts" not in be.capabilities().features:
            sim.record.contacts = False
        return sim

    def problems(self, backend) -> list[str]:
        """What keeps ``backend`` from running this experiment (empty: nothing)."""
        be = get_backend(backend)
        return be.supports(self.simulation_for(be))

    def run(self, backend="numpy", seed: int = 0, progress=None) -> Observables:
        """Run on ``backend`` (name, class or instance) and return the observables."""
        be = get_backend(backend)
        sim = self.simulation_for(be)
        result = be.run(sim, seed=seed, progress=progress)
        values = self.observables(result)
        info = {"backend": result.backend, "seed": seed, "dt": result.dt, "steps": result.steps,
                "time": result.time, "wall_time": result.wall_time, "stop_reason": result.stop_reason}
        return Observables(values, self.UNITS, info=info, result=result)
