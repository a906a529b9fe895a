"""Base class of experiments: a description (data) in, named observables out.

An experiment is a frozen dataclass of exactly the arguments it was given (SI units, the
names the user typed); what follows from them (a contact time, a resolved insertion rate) is
a property.  Arguments whose default depends on the others (``None`` = "work it out") are
filled in once, in ``__post_init__``, so the dataclass always holds the values that
determine the run: ``FunnelRepose(0.010).rate == 40.0``, and two spellings of one run give
one :meth:`~Experiment.key`.

* :meth:`Experiment.to_dict` / :func:`refdem.experiments.from_dict`: plain JSON and back
  (``{"experiment": class name, argument: value, …}``; objects as in :mod:`refdem.serialize`).
* :meth:`Experiment.key`: the content key of one run — hex SHA-256 of the canonical JSON of
  the class, the arguments, the resolved contact model with every option, the seed, and the
  backend's name and version.  It changes with everything that determines the observables
  and with nothing else (not with ``progress``, nor with arguments listed in ``NOT_IN_KEY``,
  which only say what extra is recorded).

The contact model (issue 15 item 6: physics never depends on what is installed): ``model``
is a :class:`~refdem.contact.ContactModel`, ``None`` (the default: :attr:`MODEL_CHOICES` in
the *reference's* conventions, on every backend) or ``"native"`` (:attr:`MODEL_CHOICES` in
the conventions of the backend that runs it, e.g. LIGGGHTS's Coulomb cap on the total normal
force — asked for by name, never substituted).  ``backend="auto"`` picks the fastest
installed backend that runs the model *as resolved*; one that cannot is skipped.
"""
from __future__ import annotations

import dataclasses
import functools

from refdem.backend import AUTO, choose_backend, get_backend
from refdem.errors import InvalidParameterError
from refdem.observables import Observables
from refdem.simulation import Simulation, SimulationResult

#: the value of ``model`` that asks for the running backend's own conventions
NATIVE = "native"


class Experiment:
    """Builds a :class:`Simulation`, runs it on a backend, and extracts observables.

    Subclasses are ``@dataclass(frozen=True)`` and implement :meth:`simulation` and
    :meth:`observables`; ``UNITS`` documents the unit of every observable.
    """

    UNITS: dict[str, str] = {}
    #: slot choices of the contact model used when none was given (the reference's conventions)
    MODEL_CHOICES: dict = {}
    #: arguments that change only what is recorded for pictures, not the observables
    NOT_IN_KEY: tuple[str, ...] = ()
    #: arguments added after runs were stored: left out of the key while at their default,
    #: whose runs are those of the experiment before the argument existed (the stored keys stay valid)
    KEY_OMIT_DEFAULTS: tuple[str, ...] = ()
    model = None

    def __post_init__(self) -> None:
        # ints typed where a float is meant become floats, sequences become tuples: equal
        # runs then have equal dataclasses and equal canonical JSON (1 and 1.0 differ there)
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            ann = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
            if "float" in ann and isinstance(v, int) and not isinstance(v, bool):
                object.__setattr__(self, f.name, float(v))
            elif isinstance(v, list) or type(v).__name__ == "ndarray":
                object.__setattr__(self, f.name, _as_tuple(v))
        m = self.model
        if not (m is None or m == NATIVE or _is_contact_model(m)):
            raise InvalidParameterError(
                f"{type(self).__name__}: model must be a ContactModel, None (the reference's "
                f"conventions) or {NATIVE!r} (the running backend's own), got {m!r}")

    # ------------------------------------------------------------------ as data
    def arguments(self) -> dict:
        """Argument name -> value, as held (defaults that follow from others filled in)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}

    def to_dict(self) -> dict:
        """Plain JSON: ``{"experiment": class name, argument: value, …}``."""
        from refdem.serialize import to_jsonable

        return {"experiment": type(self).__name__,
                **{k: to_jsonable(v) for k, v in self.arguments().items()}}

    to_jsonable = to_dict

    @classmethod
    def from_dict(cls, data: dict) -> "Experiment":
        """Rebuild from :meth:`to_dict` (the ``"experiment"`` entry, if any, must name this class)."""
        from refdem.serialize import from_jsonable

        data = dict(data)
        name = data.pop("experiment", cls.__name__)
        if name != cls.__name__:
            raise InvalidParameterError(f"{cls.__name__}.from_dict got a {name!r} description")
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InvalidParameterError(f"{cls.__name__} has no argument {unknown}; valid: {sorted(names)}")
        return cls(**{k: from_jsonable(v) for k, v in data.items()})

    # ------------------------------------------------------------------ the contact model
    def default_model(self):
        """The contact model when none was given: :attr:`MODEL_CHOICES` in the reference's
        conventions (the same on every backend)."""
        from refdem.contact.model import ContactModel

        return ContactModel(**self.MODEL_CHOICES)

    def model_for(self, backend):
        """The contact model this experiment runs on ``backend``: the one given, else
        :meth:`default_model`, or with ``model="native"`` :attr:`MODEL_CHOICES` in that
        backend's own conventions (:meth:`refdem.backend.BackendBase.native_model`)."""
        if self.model is None:
            return self.default_model()
        if self.model == NATIVE:
            return type(get_backend(backend)).native_model(**self.MODEL_CHOICES)
        return self.model

    def chosen_model(self, model=None):
        """``model`` if given, else the model this experiment runs on the reference backend
        (what :meth:`simulation` uses when called on its own)."""
        return model if model is not None else self.model_for("numpy")

    # ------------------------------------------------------------------ running
    def simulation(self, model=None) -> Simulation:  # pragma: no cover - abstract
        """The description; ``model`` overrides the experiment's contact model."""
        raise NotImplementedError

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
        experiment with its model as resolved (:func:`refdem.backend.choose_backend`)."""
        if backend == AUTO:
            return choose_backend(self.simulation_for)
        return get_backend(backend)

    def key(self, backend="auto", seed: int = 0) -> str:
        """Content key of ``run(backend=backend, seed=seed)`` (see the module docstring)."""
        from refdem.serialize import content_key

        be = self.resolve_backend(backend)
        defaults = {f.name: f.default for f in dataclasses.fields(self) if f.name in self.KEY_OMIT_DEFAULTS}
        args = {k: v for k, v in self.arguments().items()
                if k != "model" and k not in self.NOT_IN_KEY and not (k in defaults and v == defaults[k])}
        return content_key({"experiment": type(self).__name__, "arguments": args,
                            "model": self.model_for(be), "seed": int(seed),
                            "backend": backend_identity(be)})

    def as_keyed(self) -> "Experiment":
        """This experiment with every float among its arguments rounded as its :meth:`key`
        rounds them (:func:`refdem.serialize.key_rounded`, 10 significant digits): the one
        experiment that all the spellings sharing its key name.  :meth:`run` computes this
        one, because a DEM run is chaotic in the last bits of its inputs — the lifted cylinder
        at d = 10 mm, Dc = 50 mm, seed 1001 gave a heap angle of 25.9° at soil–soil
        μ_s = 1.045 and 30.9° at 1.0450000000000002, one key — so the result stored under a
        key is the key's, whichever float asked for it first and on whichever machine.
        Returns ``self`` when nothing rounds.  A class whose rebuilt description is not the
        rounded one (a field it derives again from the rounded others, which rounds elsewhere:
        another key) is computed at its arguments as given, with a warning."""
        import warnings

        from refdem.serialize import key_rounded

        d = self.to_dict()
        r = key_rounded(d)
        if r == d:
            return self
        keyed = type(self).from_dict(r)
        again = key_rounded(keyed.to_dict())
        if again != r:
            moved = sorted(k for k in r if again.get(k) != r[k])
            warnings.warn(f"{type(self).__name__}: its arguments rounded to the key's digits rebuild another "
                          f"description ({', '.join(moved)} derived again), so this run is computed at its "
                          "arguments as given, and a store may hold another spelling's run under its key",
                          stacklevel=3)
            return self
        return keyed

    def run(self, backend="auto", seed: int = 0, progress=None) -> Observables:
        """Run on ``backend`` (name, class or instance; default ``"auto"``, the fastest
        installed backend that runs the experiment's model as resolved) and return the
        observables; ``info`` names the backend (``backend``, ``backend_version``), the
        resolved contact model (``model``, as :func:`refdem.serialize.to_jsonable`), the
        experiment (``experiment``) and the content ``key``.  What runs is :meth:`as_keyed`:
        the arguments as the key rounds them (``info["experiment"]`` holds them)."""
        return self.as_keyed().run_as_given(backend, seed, progress)

    def run_as_given(self, backend="auto", seed: int = 0, progress=None) -> Observables:
        """:meth:`run` at exactly these floats, not rounded as the key rounds them.  For
        computing a stored run again at the floats that made it (``refdem campaign verify``:
        stores made before 25 Dec 2026 hold runs computed at the floats a calibration
        proposed) and for looking at the chaos itself; every new run goes through :meth:`run`.
        An experiment whose initial state depends on the seed (the drum's seeded fill)
        overrides :meth:`seeded_simulation_for`, not this method."""
        from refdem.serialize import to_jsonable

        be = self.resolve_backend(backend)
        model = self.model_for(be)
        sim = self.seeded_simulation_for(be, seed)
        result = be.run(sim, seed=seed, progress=progress)
        values = self.observables(result)
        info = {"backend": result.backend, "backend_version": backend_identity(be),
                "model": to_jsonable(model), "experiment": self.to_dict(),
                "key": self.key(be, seed), "seed": int(seed), "dt": result.dt,
                "steps": result.steps, "time": result.time, "wall_time": result.wall_time,
                "stop_reason": result.stop_reason}
        extra = self.run_info(result)
        clash = sorted(set(extra) & set(info))
        if clash:   # an experiment's extras must not overwrite what every run records
            raise TypeError(f"{type(self).__name__}.run_info returns {clash}, which every run's "
                            "info already holds; name them otherwise")
        info.update(extra)
        return Observables(values, self.UNITS, info=info, result=result)

    def seeded_simulation_for(self, backend, seed: int):
        """The simulation a run at ``seed`` starts from.  Most experiments build one that does
        not depend on the seed (the backend's insertion draws from it as it runs); one whose
        initial state is drawn before the run (the drum's fill) overrides this."""
        return self.simulation_for(backend)

    def run_info(self, result) -> dict:
        """What this experiment adds to a run's ``info`` beyond the entries every run has
        (none here; the drum adds its phase log)."""
        return {}


def _is_contact_model(m) -> bool:
    from refdem.contact.model import ContactModel

    return isinstance(m, ContactModel)


def _as_tuple(v):
    if isinstance(v, (list, tuple)) or type(v).__name__ == "ndarray":
        return tuple(_as_tuple(x) for x in list(v))
    if isinstance(v, float) or type(v).__name__.startswith("float"):
        return float(v)
    return v


def backend_identity(backend) -> dict:
    """``{"name", "package", "version"}`` of a backend (its distribution's version), plus
    ``"program"``: the external program's own version where the backend reports one
    (a classmethod ``program_version()``, e.g. LIGGGHTS's banner line)."""
    be = get_backend(backend)
    cls = type(be)
    package, version = _package_version(cls.__module__.split(".")[0])
    out = {"name": be.name, "package": package, "version": version}
    program = getattr(cls, "program_version", None)
    if callable(program):
        out["program"] = program()
    return out


@functools.lru_cache(maxsize=None)
def _package_version(module: str) -> tuple[str, str]:
    import importlib
    import importlib.metadata as md

    dists = md.packages_distributions().get(module) or []
    for dist in dists:
        try:
            return dist, md.version(dist)
        except md.PackageNotFoundError:  # pragma: no cover - metadata without a version
            continue
    mod = importlib.import_module(module)  # a source tree that was never installed
    return module, str(getattr(mod, "__version__", "unknown"))


__all__ = ["Experiment", "NATIVE", "backend_identity"]
