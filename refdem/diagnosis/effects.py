"""Effects: physics the calibrated model may be missing, as data (issue 11 item 4).

An :class:`Effect` says what it changes in the model under test (a
:class:`~refdem.diagnosis.model_spec.ModelSpec`): a contact sub-model (``choice``, e.g. SJKR
cohesion or the EPSD rolling law), parameters (:class:`EffectParameter`: a spec parameter with
its *null value*, where the effect vanishes, its bounds, its physical sign and the
finite-difference step of its sensitivity), or the insertion's size distribution (the
``size.relative_spread`` parameter) — and one sentence of physics.  The diagnosis switches each
effect on a little at its null value (:meth:`Effect.apply`), asks whether the measurements move
that way, and refits with its parameters free (:meth:`Effect.add_to`).

The registry :data:`EFFECTS` (name -> Effect) holds the built-ins
(:mod:`refdem.diagnosis.builtin_effects`) and the plugins.  A plugin is an entry point in the
group ``refdem.effects`` of its distribution, loaded like the backends' (``refdem`` group,
:mod:`refdem.backend`), and the built-ins register through the same entry point
(``builtin``), with the same fallback when refdem runs from a source tree that was never
installed.  The entry point's value is any of::

    [project.entry-points."refdem.effects"]
    humidity = "my_package.effects:HUMIDITY"          # an Effect
    mine = "my_package.effects:effects"               # a callable returning Effects
    more = "my_package.effect_plugin"                 # a module with a pluggy hook:

    # my_package/effect_plugin.py
    import refdem
    @refdem.hookimpl
    def refdem_register_effects():
        return [Effect(...), ...]

:func:`register_effect` adds one at run time.  The entry points are loaded when
:data:`EFFECTS` (or :func:`get_effect`) is first used, not at import.
"""
from __future__ import annotations

import importlib
import importlib.metadata
import math
import warnings
from dataclasses import dataclass

import pluggy

from refdem.diagnosis.model_spec import CHOICES, ModelSpec, check_name
from refdem.errors import InvalidParameterError

#: the entry-point group of effect plugins
ENTRY_POINT_GROUP = "refdem.effects"
#: the module that provides the built-in effects (entry point ``builtin`` of refdem)
BUILTIN_MODULE = "refdem.diagnosis.builtin_effects"

hookspec = pluggy.HookspecMarker("refdem")


class EffectError(InvalidParameterError):
    """An effect that cannot be registered or applied; the message says what is valid."""


class UnknownEffectError(EffectError, LookupError):
    """No registered effect has that name."""


@dataclass(frozen=True)
class EffectParameter:
    """One parameter of an effect.

    ``name``: a ModelSpec parameter name; ``null``: the value where the effect vanishes
    (``None``: the baseline spec's current value — the effect is a *change* of it);
    ``bounds``: where a refit may take it; ``sign``: +1 only values ≥ null are physical, −1
    only ≤, 0 either; ``step``: the finite-difference step of the sensitivity (parameter
    units, > 0; taken towards the physical side, see :meth:`Effect.step_values`).
    """

    name: str
    null: float | None
    bounds: tuple[float, float]
    sign: int = 0
    step: float | None = None

    def __post_init__(self) -> None:
        check_name(self.name)
        lo, hi = (float(x) for x in self.bounds)
        if not lo < hi:
            raise EffectError(f"{self.name}: bounds need low < high, got {self.bounds!r}")
        object.__setattr__(self, "bounds", (lo, hi))
        if self.sign not in (-1, 0, 1):
            raise EffectError(f"{self.name}: sign must be +1, -1 or 0, got {self.sign!r}")
        if self.step is None or not (isinstance(self.step, (int, float)) and math.isfinite(self.step)
                                     and self.step > 0):
            raise EffectError(f"{self.name}: give a finite-difference step > 0 (parameter units), got {self.step!r}")
        object.__setattr__(self, "step", float(self.step))
        if self.null is not None:
            n = float(self.null)
            if not lo <= n <= hi:
                raise EffectError(f"{self.name}: the null value {n} lies outside the bounds ({lo}, {hi})")
            object.__setattr__(self, "null", n)


@dataclass(frozen=True)
class Effect:
    """A physical effect the model may lack: its registry ``name``, one sentence of
    ``physics``, its ``parameters`` and, for a sub-model it needs, ``choice`` = (slot,
    choice).  With no parameters it is a *discrete* alternative (judged by refitting)."""

    name: str
    physics: str
    parameters: tuple[EffectParameter, ...] = ()
    choice: tuple | None = None
    #: ``requires(spec)`` -> None when the effect can be applied to ``spec``, else the reason
    #: (e.g. the sieve-curve polydispersity needs a measured curve in the spec); the diagnosis
    #: skips an effect that does not apply and says why
    requires: object = None
    #: the physical effect this is one form of (default: the sub-model slot it chooses in,
    #: else its name): SJKR and JKR are two forms of cohesion, and data that prefer one form
    #: by less than ΔAIC 2 still say "cohesion" (investigate adds the better form and says
    #: the form cannot be told); two different families that close are "cannot tell"
    family: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise EffectError(f"an effect's name must be an identifier (e.g. 'cohesion'), got {self.name!r}")
        if not isinstance(self.physics, str) or not self.physics.strip():
            raise EffectError(f"effect {self.name!r}: give one sentence of physics")
        params = tuple(self.parameters)
        for p in params:
            if not isinstance(p, EffectParameter):
                raise EffectError(f"effect {self.name!r}: parameters must be EffectParameter, got {p!r}")
        names = [p.name for p in params]
        if len(set(names)) != len(names):
            raise EffectError(f"effect {self.name!r}: a parameter is listed twice: {names}")
        object.__setattr__(self, "parameters", params)
        if self.choice is not None:
            ch = tuple(self.choice)
            if len(ch) != 2 or ch[0] not in CHOICES or ch[1] not in CHOICES[ch[0]]:
                raise EffectError(f"effect {self.name!r}: choice must be (slot, choice) with "
                                  f"{ {s: list(c) for s, c in CHOICES.items()} }, got {self.choice!r}")
            object.__setattr__(self, "choice", ch)
        if not params and self.choice is None:
            raise EffectError(f"effect {self.name!r} changes nothing: give parameters or a choice")

    @property
    def discrete(self) -> bool:
        return not self.parameters

    @property
    def kind(self) -> str:
        """The physical effect this is a form of (:attr:`family`)."""
        if self.family:
            return self.family
        return self.choice[0] if self.choice is not None else self.name

    def not_applicable(self, spec: ModelSpec) -> str | None:
        """None when the effect can be switched on in ``spec``; else why not."""
        return None if self.requires is None else self.requires(spec)

    @property
    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def changes(self) -> str:
        """What the effect changes in the simulation, in words."""
        parts = [f"model.{self.choice[0]} → {self.choice[1]}"] if self.choice else []
        parts += [p.name for p in self.parameters]
        return "; ".join(parts)

    def to_dict(self) -> dict:
        """Plain JSON: name, physics, what it changes, the choice and each parameter's null,
        bounds, sign and step (for reports and provenance)."""
        return {"name": self.name, "physics": self.physics, "changes": self.changes(),
                "choice": list(self.choice) if self.choice else None,
                "parameters": [{"name": p.name, "null": p.null, "bounds": list(p.bounds),
                                "sign": p.sign, "step": p.step} for p in self.parameters]}

    def null_values(self, spec: ModelSpec) -> dict[str, float]:
        current = spec.values()
        return {p.name: (current[p.name] if p.null is None else p.null) for p in self.parameters}

    def _checked(self, spec: ModelSpec, values) -> dict[str, float]:
        null = self.null_values(spec)
        if values is None:
            return null
        values = dict(values)
        unknown = sorted(set(values) - set(null))
        if unknown:
            raise EffectError(f"effect {self.name!r} has no parameter {unknown}; its parameters: {list(null)}")
        out = {**null, **{k: float(v) for k, v in values.items()}}
        for p in self.parameters:
            d = out[p.name] - null[p.name]
            if p.sign * d < 0:
                raise EffectError(
                    f"effect {self.name!r}: {p.name} = {out[p.name]} is on the unphysical side of its "
                    f"null value {null[p.name]} (only values {'≥' if p.sign > 0 else '≤'} null are physical)")
        return out

    def apply(self, spec: ModelSpec, values: dict[str, float] | None = None) -> ModelSpec:
        """``spec`` with the effect switched on at ``values`` (parameter -> value; the ones not
        given, or all with ``None``, at their null values).  At the null values the result runs
        exactly the baseline's simulations, with the same content keys (a cohesion law at zero
        strength is built as none: :meth:`ModelSpec.contact_model`).  A discrete effect's choice
        is applied whatever the values.  The bounds are the refit's (:meth:`add_to`); here any
        value on the physical side of the null value (``sign``) is taken."""
        vals = self._checked(spec, values)
        out = spec.with_choice(*self.choice) if self.choice else spec
        return out.with_values(vals) if vals else out

    def step_values(self, spec: ModelSpec, name: str) -> tuple[dict[str, float], float]:
        """The values of a one-parameter finite difference of ``name`` from the null values,
        and the signed step h taken: +step (or −step for sign −1; for sign 0, −step when
        +step would leave the bounds)."""
        null = self.null_values(spec)
        if name not in null:
            raise EffectError(f"effect {self.name!r} has no parameter {name!r}; its parameters: {list(null)}")
        p = self.parameters[self.parameter_names.index(name)]
        h = -p.step if p.sign < 0 else p.step
        if p.sign == 0 and null[name] + h > p.bounds[1]:
            h = -p.step
        return {**null, name: null[name] + h}, h

    def add_to(self, spec: ModelSpec) -> ModelSpec:
        """``spec`` with the effect's choice applied and its parameters freed within their
        bounds, started at the null values (for the refit).  A parameter already free in the
        spec keeps the spec's bounds and value."""
        out = spec.with_choice(*self.choice) if self.choice else spec
        null = self.null_values(spec)
        for p in self.parameters:
            if out.parameter(p.name).free:
                continue
            out = out.freed(p.name, p.bounds, value=min(max(null[p.name], p.bounds[0]), p.bounds[1]))
        return out


# --------------------------------------------------------------------------- registry
class _EffectRegistry(dict):
    """A dict that loads the entry points on first use (not at import: a plugin module that
    imports :class:`Effect` from here is then fully imported before it is loaded)."""

    _loaded = False

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True          # first: loading registers into this dict
            load_entry_points()

    def __getitem__(self, key):
        self._load()
        return super().__getitem__(key)

    def __contains__(self, key) -> bool:
        self._load()
        return super().__contains__(key)

    def __iter__(self):
        self._load()
        return super().__iter__()

    def __len__(self) -> int:
        self._load()
        return super().__len__()

    def __repr__(self) -> str:
        self._load()
        return super().__repr__()

    def __eq__(self, other) -> bool:
        self._load()
        return super().__eq__(other)

    __hash__ = None

    def get(self, key, default=None):
        self._load()
        return super().get(key, default)

    def keys(self):
        self._load()
        return super().keys()

    def values(self):
        self._load()
        return super().values()

    def items(self):
        self._load()
        return super().items()

    def copy(self) -> dict:
        self._load()
        return dict(super().items())


#: effect name -> Effect: the built-ins, the entry-point plugins, and run-time registrations
#: (the entry points are loaded on first use)
EFFECTS: dict[str, Effect] = _EffectRegistry()


def register_effect(effect: Effect) -> Effect:
    """Add an effect to :data:`EFFECTS`.  Refuses a second, different effect under a name
    already taken (the same one again is a no-op)."""
    if not isinstance(effect, Effect):
        raise EffectError(f"register_effect needs an Effect, got {effect!r}")
    old = EFFECTS.get(effect.name)
    if old is not None and old != effect:
        raise EffectError(f"an effect named {effect.name!r} is already registered ({old.changes()})")
    if old is None:
        EFFECTS[effect.name] = effect
    return EFFECTS[effect.name]


def get_effect(name: str) -> Effect:
    if name not in EFFECTS:
        raise UnknownEffectError(
            f"unknown effect {name!r}; registered: {sorted(EFFECTS)} (a plugin adds one through the "
            f"{ENTRY_POINT_GROUP!r} entry-point group, or refdem.diagnosis.effects.register_effect)")
    return EFFECTS[name]


class HookSpecs:
    """The hook an effect plugin module implements (marker :data:`refdem.hookimpl`)."""

    @hookspec
    def refdem_register_effects(self):
        """Return a list of :class:`Effect` objects this plugin provides."""


def _plugin_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager("refdem")
    pm.add_hookspecs(HookSpecs)
    return pm


def _effects_of(obj, where: str) -> list[Effect]:
    """The effects an entry point's object provides (an Effect, a hook module, a callable)."""
    if isinstance(obj, Effect):
        return [obj]
    if hasattr(obj, "refdem_register_effects"):
        pm = _plugin_manager()
        pm.register(obj)
        found = [e for batch in pm.hook.refdem_register_effects() for e in (batch or ())]
    elif callable(obj):
        got = obj()
        found = [got] if isinstance(got, Effect) else list(got or ())
    else:
        raise EffectError(f"{where}: an effect entry point must name an Effect, a callable returning "
                          f"Effects or a module with refdem_register_effects, got {obj!r}")
    bad = [e for e in found if not isinstance(e, Effect)]
    if bad:
        raise EffectError(f"{where} returned non-Effect objects {bad!r}")
    return found


def load_entry_points() -> list[str]:
    """Register the effects of every entry point in :data:`ENTRY_POINT_GROUP` (and the
    built-ins, directly, when refdem's own entry point is not in the installed metadata).
    A plugin that fails to load is reported as a warning naming it; the others still load.
    Returns the names registered."""
    names = []
    eps = list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))
    if not any(ep.value.split(":")[0] == BUILTIN_MODULE for ep in eps):
        # a source tree that was never installed: register the built-ins as the entry point would
        eps.insert(0, importlib.metadata.EntryPoint("builtin", f"{BUILTIN_MODULE}:effects", ENTRY_POINT_GROUP))
    for ep in eps:
        where = f"effect entry point {ep.name!r} ({ep.value})"
        try:
            for e in _effects_of(ep.load(), where):
                names.append(register_effect(e).name)
        except Exception as exc:  # noqa: BLE001 - one broken plugin must not hide the others
            if ep.value.split(":")[0] == BUILTIN_MODULE:
                raise
            warnings.warn(f"{where} was not loaded: {type(exc).__name__}: {exc}", RuntimeWarning, stacklevel=2)
    return names


__all__ = ["EffectParameter", "Effect", "EFFECTS", "register_effect", "get_effect", "load_entry_points",
           "EffectError", "UnknownEffectError", "ENTRY_POINT_GROUP"]
