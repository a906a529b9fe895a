"""Base class of experiments."""
from __future__ import annotations

from refdem.backend import AUTO, choose_backend, get_backend
from refdem.observables import Observables
from refdem.simulation import Simulation, SimulationResult


class Experiment:
    """Builds a :class:`Simulation`, runs it on a backend, and extracts observables.

    Subclasses implement :meth:`simulation` and :meth:`observables`; ``UNITS`` documents the
    unit of every observable.
    """

    UNITS: dict[str, str] = {}
    #: slot choices of the contact model used when none was given; each backend then runs
    #: them in its own conventions (:meth:`refdem.backend.BackendBase.native_model`)
    MODEL_CHOICES: dict = {}
    model = None

    def simulation(self, model=None) -> Simulation:  # pragma: no cover - abstract
        """The description; ``model`` overrides the experiment's contact model."""
        raise NotImplementedError

    def default_model(self):
        """The contact model when none was given: :attr:`MODEL_CHOICES` in the reference's
        conventions."""
        from refdem.contact.model import ContactModel

        return ContactModel(**self.MODEL_CHOICES)

    def model_for(self, backend):
        """The model given to the experiment, or else :attr:`MODEL_CHOICES` in ``backend``'s
        own conventions (LIGGGHTS's caps friction with the total normal force, for instance)."""
        if self.model is not None:
            return self.model
        return type(get_backend(backend)).native_model(**self.MODEL_CHOICES)

    def observables(self, result: SimulationResult) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def simulation_for(self, backend):
        """The simulation, without the optional extras the backend lacks (the contact log,
        which experiments use when they can and do without otherwise)."""
        be = get_backend(backend)
        sim = self.simulation(model=self.model_for(be))
        if "record:contacts" not in be.capabilities().features:
            sim.record.contacts = False
        return sim

    def problems(self, backend) -> list[str]:
        """What keeps ``backend`` from running this experiment (empty: nothing)."""
        be = get_backend(backend)
        return be.supports(self.simulation_for(be))

    def resolve_backend(self, backend="auto"):
        """A backend instance; ``"auto"``: the fastest installed one that can run this
        experiment as described (:func:`refdem.backend.choose_backend`)."""
        if backend == AUTO:
            return choose_backend(self.simulation_for)
        return get_backend(backend)

    def run(self, backend="auto", seed: int = 0, progress=None) -> Observables:
        """Run on ``backend`` (name, class or instance; default ``"auto"``, the fastest
        installed backend that supports the experiment) and return the observables;
        ``info["backend"]`` names the one used."""
        be = self.resolve_backend(backend)
        sim = self.simulation_for(be)
        result = be.run(sim, seed=seed, progress=progress)
        values = self.observables(result)
        info = {"backend": result.backend, "seed": seed, "dt": result.dt, "steps": result.steps,
                "time": result.time, "wall_time": result.wall_time, "stop_reason": result.stop_reason}
        return Observables(values, self.UNITS, info=info, result=result)
