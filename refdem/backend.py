"""The backend protocol, the pluggy hook specifications, and the registry.

A backend is a solver that runs a :class:`refdem.simulation.Simulation`.  It plugs in like a
pytest plugin: a plain module with a hook implementation, named by one entry point in the
``refdem`` group of its distribution's ``pyproject.toml``::

    [project.entry-points.refdem]
    mysolver = "my_package.plugin"

    # my_package/plugin.py
    import refdem
    @refdem.hookimpl
    def refdem_register_backends():
        return [MySolverBackend]

The built-in NumPy reference registers itself in exactly this way.

Like scipy's ``solve_ivp``, the public :meth:`BackendBase.run` owns the bookkeeping and the
checks (is every sub-model supported? is the description valid?), and each backend fills
the private :meth:`BackendBase._run`.
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import pluggy

from refdem.errors import BackendNotFoundError, UnsupportedModelError
from refdem.simulation import Simulation, SimulationResult

PROJECT = "refdem"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


class HookSpecs:
    """Hook specifications (the docstrings are the contract)."""

    @hookspec
    def refdem_register_backends(self):
        """Return a list of backend classes this plugin provides.

        Each class must satisfy :class:`Backend`: a class attribute ``name`` (str, unique),
        a classmethod ``available() -> tuple[bool, str]`` telling whether it can run on this
        machine (and if not, what to install), a classmethod ``capabilities() ->
        Capabilities``, and an instance method ``run(simulation, *, seed, progress) ->
        SimulationResult``.  Subclassing :class:`BackendBase` gives the checks for free.
        Listing a backend here must not import heavy dependencies or start programs.
        """


@dataclass(frozen=True)
class Capabilities:
    """What a backend can do.

    ``submodels``: slot -> set of choice names.  ``options``: (slot, name) -> {option:
    set of values} where a backend supports only some values of a sub-model's option
    (absent = all).  ``features``: names as produced by :meth:`Simulation.features`.
    """

    submodels: dict
    features: frozenset = frozenset()
    options: dict = field(default_factory=dict)
    notes: str = ""

    def problems(self, sim: Simulation) -> list[str]:
        """Everything in ``sim`` this backend cannot do, in words."""
        out = []
        for slot, sm in sim.model.submodels.items():
            if sm.name not in self.submodels.get(slot, set()):
                out.append(f"{slot} model {sm.name!r} (supported: {sorted(self.submodels.get(slot, ()))})")
                continue
            for opt, allowed in self.options.get((slot, sm.name), {}).items():
                if sm.opts.get(opt) not in allowed:
                    out.append(f"{slot} model {sm.name!r} option {opt}={sm.opts.get(opt)!r} "
                               f"(supported: {sorted(map(str, allowed))})")
        for feat in sorted(sim.features() - set(self.features)):
            out.append(f"feature {feat!r}")
        return out


@runtime_checkable
class Backend(Protocol):
    """What every backend provides (see :meth:`HookSpecs.refdem_register_backends`)."""

    name: str

    @classmethod
    def available(cls) -> tuple[bool, str]: ...

    @classmethod
    def capabilities(cls) -> Capabilities: ...

    def run(self, simulation: Simulation, *, seed: int = 0, progress=None) -> SimulationResult: ...


class BackendBase:
    """Shared bookkeeping: capability checks, timing, the result's backend name."""

    name: str = "base"
    #: particle-steps per second on one core on the dense 10,000-sphere bed of
    #: ``refdem bench`` (measured on the 2-core development machine); ranks backends for
    #: the "auto" choice (:func:`choose_backend`)
    typical_speed: float = 0.0

    @classmethod
    def available(cls) -> tuple[bool, str]:
        return True, ""

    @classmethod
    def capabilities(cls) -> Capabilities:  # pragma: no cover - abstract
        raise NotImplementedError

    @classmethod
    def native_model(cls, **choices):
        """The contact model with these slot choices in this backend's own conventions
        (the reference: :class:`~refdem.contact.ContactModel` defaults)."""
        from refdem.contact.model import ContactModel

        return ContactModel(**choices)

    def supports(self, simulation: Simulation) -> list[str]:
        """What in ``simulation`` this backend cannot do (empty: it can run it)."""
        return self.capabilities().problems(simulation) + self._extra_problems(simulation)

    def _extra_problems(self, simulation: Simulation) -> list[str]:
        """Backend-specific limits beyond the capability table (e.g. parameter ranges)."""
        return []

    def run(self, simulation: Simulation, *, seed: int = 0, progress=None) -> SimulationResult:
        """Run ``simulation`` with random ``seed``; ``progress`` True prints, or a callable."""
        if not isinstance(simulation, Simulation):
            raise TypeError("run() needs a refdem.Simulation")
        simulation.check_initial_state()
        problems = self.supports(simulation)
        if problems:
            raise UnsupportedModelError(
                f"backend {self.name!r} cannot run this simulation: it lacks " + "; ".join(problems))
        t0 = time.perf_counter()
        result = self._run(simulation, seed=int(seed), progress=progress)
        result.backend = self.name
        result.wall_time = time.perf_counter() - t0
        split = result.info.get("time_split_s")
        if split is not None:   # what the backend's own split did not see (building its engine, ...)
            result.info["time_outside_split_s"] = result.wall_time - sum(split.values())
        return result

    def _run(self, simulation: Simulation, *, seed: int, progress) -> SimulationResult:  # pragma: no cover
        raise NotImplementedError


# --------------------------------------------------------------------------- registry
_manager: pluggy.PluginManager | None = None


def plugin_manager() -> pluggy.PluginManager:
    """The process-wide plugin manager, loaded from the ``refdem`` entry-point group."""
    global _manager
    if _manager is None:
        pm = pluggy.PluginManager(PROJECT)
        pm.add_hookspecs(HookSpecs)
        pm.load_setuptools_entrypoints(PROJECT)
        if not any(getattr(p, "__name__", "") == "refdem.reference.plugin" for p in pm.get_plugins()):
            # refdem imported from a source tree that was never installed: its entry point
            # is not in any metadata, so register the built-in plugin module directly.
            pm.register(importlib.import_module("refdem.reference.plugin"))
        _manager = pm
    return _manager


def register_plugin(module) -> None:
    """Register a plugin module at run time (as an entry point would)."""
    pm = plugin_manager()
    if not pm.is_registered(module):
        pm.register(module)


def _all_backend_classes() -> dict[str, type]:
    classes: dict[str, type] = {}
    for batch in plugin_manager().hook.refdem_register_backends():
        for cls in batch or ():
            classes.setdefault(cls.name, cls)
    return classes


@dataclass(frozen=True)
class BackendInfo:
    name: str
    available: bool
    reason: str
    capabilities: Capabilities | None


def backend_info() -> list[BackendInfo]:
    """Every registered backend, usable or not, with the reason and what it supports."""
    out = []
    for name, cls in sorted(_all_backend_classes().items()):
        ok, why = cls.available()
        out.append(BackendInfo(name, ok, why, cls.capabilities() if ok else None))
    return out


def list_backends(detail: bool = False):
    """Names of the installed and usable backends (``detail=True``: BackendInfo records)."""
    infos = [i for i in backend_info() if i.available]
    return infos if detail else [i.name for i in infos]


AUTO = "auto"


def choose_backend(simulation_for=None) -> BackendBase:
    """The fastest installed backend (by ``typical_speed``) that can run the simulation
    exactly as described.

    ``simulation_for``: a :class:`Simulation`, or a callable ``backend -> Simulation`` (an
    experiment builds its description for each candidate: the same contact model on every
    one, unless the user asked for each backend's own conventions by name, ``model="native"``);
    None: the fastest usable backend outright.  A backend that cannot run the model as given
    is skipped — never handed another model — so the physics does not depend on what is
    installed (issue 15 item 6).  Raises :class:`UnsupportedModelError` listing every
    backend's reason when none can run it.
    """
    classes = [c for c in _all_backend_classes().values() if c.available()[0]]
    classes.sort(key=lambda c: -getattr(c, "typical_speed", 0.0))
    reasons = []
    for cls in classes:
        be = cls()
        if simulation_for is None:
            return be
        sim = simulation_for(be) if callable(simulation_for) else simulation_for
        missing = be.supports(sim)
        if not missing:
            return be
        reasons.append(f"{cls.name}: lacks " + "; ".join(missing))
    raise UnsupportedModelError("no installed backend can run this simulation — " + " | ".join(reasons))


def get_backend(backend="numpy") -> BackendBase:
    """A backend instance from a name, a class or an instance; ``"auto"``: the fastest
    usable one (:func:`choose_backend` without a simulation: the model is not checked —
    experiments choose with their description, :meth:`Experiment.resolve_backend`)."""
    if backend == AUTO:
        return choose_backend()
    if isinstance(backend, str):
        classes = _all_backend_classes()
        if backend not in classes:
            raise BackendNotFoundError(
                f"no backend {backend!r}; installed: {sorted(classes)} (usable: {list_backends()})")
        cls = classes[backend]
        ok, why = cls.available()
        if not ok:
            raise BackendNotFoundError(f"backend {backend!r} is installed but not usable: {why}")
        return cls()
    if isinstance(backend, type):
        return backend()
    if isinstance(backend, Backend):
        return backend
    raise TypeError(f"backend must be a name, a backend class or instance, got {backend!r}")
