"""The model under test: contact-model choices + named parameters, each fixed or free
(issue 11 item 2; the ``MODEL.toml`` of ``refdem compare/diagnose/investigate``).

A :class:`ModelSpec` is data: two slot choices of the contact model (``model.rolling``,
``model.cohesion``; the other slots are the reference's defaults, Hertz normal, restitution
dashpot, Mindlin tangential) and the values of the parameters below, each either *fixed* or
*free* within bounds (what a calibration may change).  :meth:`ModelSpec.experiment` turns it,
with a measurement's conditions, into a runnable experiment.

Parameter names (the only ones accepted)::

    soil_soil.friction            μ_s, soil–soil Coulomb friction           (-)
    soil_soil.rolling_friction    μ_r, soil–soil rolling friction            (-)
    soil_soil.restitution         e, soil–soil normal restitution, (0, 1]    (-)
    soil_soil.rolling_damping     η_r, EPSD rolling damping ratio            (-)
    soil_soil.cohesion_energy_density   k_c of SJKR                          (J/m³)
    soil_wall.<the same five>     the soil–steel pair
    soil_soil.work_of_adhesion    w of JKR (PairProperties.extra)            (J/m²)
    size.relative_spread          s: radius uniform in r(1 ± s); 0 = one size (-)
    size.sieve_scale              w: the measured sieve curve's spread scaled by w about the
                                  nominal size; 0 = one size, 1 = the curve as measured (-)

A measured sieve curve (``sieve``: cumulative mass fraction passing each sieve, the sieve
apertures given *relative* to each condition's ``particle_diameter`` d, so that one curve
serves every size the measurements use) is part of the spec: with w > 0 each experiment's
particle_diameter becomes :class:`~refdem.distributions.SieveCurve` with apertures
d·(1 + w·(x − 1)) and the measured passing fractions.  At most one of s and w may be > 0.

JKR at walls: the spec has one work of adhesion, used for soil–soil and soil–wall contacts
alike (the soil's surface energy; no measurement separates the two).

The TOML format (``examples/model.toml``; :meth:`ModelSpec.to_toml` writes it)::

    [model]
    rolling = "cdt"            # none | cdt | epsd
    cohesion = "none"          # none | sjkr | jkr

    [soil_soil]
    friction = { value = 1.045, free = true, bounds = [0.2, 1.6] }
    restitution = 0.6          # a bare number: fixed

    [size]
    relative_spread = 0.0
    sieve_scale = 0.0          # > 0 needs the curve:
    sieve = { relative_sizes = [0.6, 0.8, 1.0, 1.2, 1.4], passing = [0.0, 0.15, 0.5, 0.85, 1.0] }

A parameter the file does not name takes its value in :meth:`ModelSpec.default`, fixed.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from refdem import paper
from refdem.errors import InvalidParameterError, UnknownChoiceError


class ModelSpecError(InvalidParameterError):
    """A model specification that cannot be used; the message says what is valid."""


class UnknownParameterError(ModelSpecError):
    """A parameter name outside :data:`PARAMETER_NAMES`."""


class UnknownModelChoiceError(ModelSpecError, UnknownChoiceError):
    """A slot or choice outside :data:`CHOICES`."""


PAIR_FIELDS = ("friction", "rolling_friction", "restitution", "rolling_damping", "cohesion_energy_density")
PAIRS = ("soil_soil", "soil_wall")
#: every parameter name a spec accepts, in the order specs hold and write them
PARAMETER_NAMES = tuple(f"{pair}.{f}" for pair in PAIRS for f in PAIR_FIELDS) + \
    ("soil_soil.work_of_adhesion", "size.relative_spread", "size.sieve_scale")

#: the physically valid range of each kind of parameter: (lo, hi, lo_open, hi_open)
_RANGES = {
    "friction": (0.0, math.inf, False, True), "rolling_friction": (0.0, math.inf, False, True),
    "restitution": (0.0, 1.0, True, False), "rolling_damping": (0.0, math.inf, False, True),
    "cohesion_energy_density": (0.0, math.inf, False, True),
    "work_of_adhesion": (0.0, math.inf, False, True),   # 0 = no adhesion (JKR built as none)
    "relative_spread": (0.0, 1.0, False, True),          # r(1 - s) must stay > 0
    "sieve_scale": (0.0, math.inf, False, True),         # the smallest aperture must stay > 0
}

#: the slots a spec chooses and the valid choices (Experiment.default_model's conventions)
CHOICES = {"rolling": ("none", "cdt", "epsd"), "cohesion": ("none", "sjkr", "jkr")}
_UNITS = {"cohesion_energy_density": "J/m³", "work_of_adhesion": "J/m²"}


def _kind(name: str) -> str:
    return name.split(".", 1)[1]


def _range_text(name: str) -> str:
    lo, hi, lo_open, hi_open = _RANGES[_kind(name)]
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open or math.isinf(hi) else ']'}"


def _in_range(name: str, v: float) -> bool:
    lo, hi, lo_open, hi_open = _RANGES[_kind(name)]
    return (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)


def check_name(name: str) -> str:
    if name not in PARAMETER_NAMES:
        raise UnknownParameterError(f"unknown model parameter {name!r}; valid: {list(PARAMETER_NAMES)}")
    return name


def _number(name: str, v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise ModelSpecError(f"{name}: {what} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Parameter:
    """One named model parameter: its ``value`` (the start when free), whether a calibration
    may change it (``free``), and then within which ``bounds`` (required when free)."""

    name: str
    value: float
    free: bool = False
    bounds: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_name(self.name)
        v = _number(self.name, self.value, "value")
        if not _in_range(self.name, v):
            raise ModelSpecError(f"{self.name} must lie in {_range_text(self.name)}, got {v}")
        object.__setattr__(self, "value", v)
        object.__setattr__(self, "free", bool(self.free))
        if self.bounds is not None:
            b = tuple(self.bounds)
            if len(b) != 2:
                raise ModelSpecError(f"{self.name}: bounds must be (low, high), got {self.bounds!r}")
            lo, hi = (_number(self.name, x, "each bound") for x in b)
            if not lo < hi:
                raise ModelSpecError(f"{self.name}: bounds need low < high, got ({lo}, {hi})")
            if not (_in_range(self.name, lo) and _in_range(self.name, hi)):
                raise ModelSpecError(
                    f"{self.name}: bounds ({lo}, {hi}) leave the valid range {_range_text(self.name)}")
            object.__setattr__(self, "bounds", (lo, hi))
        if self.free and self.bounds is None:
            raise ModelSpecError(f"{self.name} is free: give its bounds (low, high)")


def _default_parameters() -> dict[str, Parameter]:
    """The paper's calibrated model (refdem.paper), frictions free over Table 5's range."""
    P = Parameter
    # Free: the paper's three significant factors (§3.1, Table 4: B, C, F), started at the
    # §3.3.3 optimum, bounded by the steepest-climb path of Table 5 (levels 1 and 5:
    # B 0.2 → 1.6, C 0.01 → 0.49, F 0.05 → 0.37; validation_data/paper/table5.csv, which
    # tests/test_model_spec.py reads to check these numbers).
    return {p.name: p for p in (
        P("soil_soil.friction", paper.SOIL_SOIL_STATIC_FRICTION, True, (0.2, 1.6)),
        P("soil_soil.rolling_friction", paper.SOIL_SOIL_ROLLING_FRICTION, True, (0.01, 0.49)),
        P("soil_soil.restitution", paper.SOIL_SOIL_RESTITUTION),             # §3.1, refs 25–26
        P("soil_soil.rolling_damping", 0.3),     # PairProperties' default; read by EPSD only
        P("soil_soil.cohesion_energy_density", 0.0),   # §2.2: Hertz–Mindlin, no cohesion
        P("soil_wall.friction", paper.SOIL_STEEL_STATIC_FRICTION),           # §3.1
        P("soil_wall.rolling_friction", paper.SOIL_STEEL_ROLLING_FRICTION, True, (0.05, 0.37)),
        P("soil_wall.restitution", paper.SOIL_STEEL_RESTITUTION),            # §3.1
        P("soil_wall.rolling_damping", 0.3),
        P("soil_wall.cohesion_energy_density", 0.0),
        P("soil_soil.work_of_adhesion", 0.0),
        P("size.relative_spread", 0.0),          # the paper's DEM particles are one size
        P("size.sieve_scale", 0.0),
    )}


_DEFAULT_CHOICES = (("cohesion", "none"), ("rolling", "cdt"))


def _canonical_choices(choices) -> tuple:
    items = dict(choices.items() if isinstance(choices, dict) else choices)
    out = dict(_DEFAULT_CHOICES)
    for slot, choice in items.items():
        _check_choice(slot, choice)
        out[slot] = choice
    return tuple(sorted(out.items()))


def _check_choice(slot, choice) -> None:
    if slot not in CHOICES:
        raise UnknownModelChoiceError(f"a model spec chooses the slots {sorted(CHOICES)}, not {slot!r}")
    if choice not in CHOICES[slot]:
        raise UnknownModelChoiceError(f"model.{slot} must be one of {list(CHOICES[slot])}, got {choice!r}")


@dataclass(frozen=True)
class ModelSpec:
    """Contact-model slot choices + every parameter's value, fixed or free.

    ``choices``: (slot, choice) pairs (a dict is accepted); slots not given keep the default
    (cohesion none, rolling cdt).  ``parameters``: :class:`Parameter` objects; names not given
    take :meth:`default`'s value, fixed.  Held canonically (sorted choices, parameters in
    :data:`PARAMETER_NAMES` order), so equal models compare and hash equal.
    """

    choices: tuple = _DEFAULT_CHOICES
    parameters: tuple = ()
    sieve: tuple | None = None    # ((relative apertures x...), (passing P...)) or None

    def __post_init__(self) -> None:
        object.__setattr__(self, "choices", _canonical_choices(self.choices))
        object.__setattr__(self, "sieve", _canonical_sieve(self.sieve))
        given: dict[str, Parameter] = {}
        for p in self.parameters:
            if not isinstance(p, Parameter):
                raise ModelSpecError(f"parameters must be Parameter objects, got {p!r}")
            if p.name in given:
                raise ModelSpecError(f"parameter {p.name!r} is given twice")
            given[p.name] = p
        base = _default_parameters()
        full = tuple(given.get(n) or Parameter(n, base[n].value) for n in PARAMETER_NAMES)
        object.__setattr__(self, "parameters", full)

    # ------------------------------------------------------------------ views
    @classmethod
    def default(cls) -> "ModelSpec":
        """The paper's calibrated model: Hertz–Mindlin + CDT rolling (reference conventions),
        soil–soil μ_s 1.045, μ_r 0.464 and soil–steel μ_r 0.215 free over Table 5's
        steepest-climb ranges, the §3.1 values fixed (e 0.6 / 0.38, soil–steel μ_s 0.8), no
        cohesion, one size."""
        return cls(_DEFAULT_CHOICES, tuple(_default_parameters().values()))

    def parameter(self, name: str) -> Parameter:
        check_name(name)
        return self.parameters[PARAMETER_NAMES.index(name)]

    def choice(self, slot: str) -> str:
        if slot not in CHOICES:
            raise UnknownModelChoiceError(f"a model spec chooses the slots {sorted(CHOICES)}, not {slot!r}")
        return dict(self.choices)[slot]

    def free_names(self) -> list[str]:
        return [p.name for p in self.parameters if p.free]

    def bounds(self) -> np.ndarray:
        """(k, 2): low and high of each free parameter, in :meth:`free_names` order."""
        return np.array([p.bounds for p in self.parameters if p.free], float).reshape(-1, 2)

    def values(self) -> dict[str, float]:
        return {p.name: p.value for p in self.parameters}

    def free_values(self) -> dict[str, float]:
        return {p.name: p.value for p in self.parameters if p.free}

    # ------------------------------------------------------------------ changes
    def _replace(self, changed: dict[str, Parameter]) -> "ModelSpec":
        return ModelSpec(self.choices, tuple(changed.get(p.name, p) for p in self.parameters), self.sieve)

    def with_values(self, values: dict[str, float]) -> "ModelSpec":
        """The values replaced (free parameters stay free with their bounds; a value may lie
        outside the bounds, e.g. a finite-difference step, but not outside the physical range)."""
        changed = {}
        for name, v in dict(values).items():
            p = self.parameter(name)
            changed[name] = Parameter(name, v, p.free, p.bounds)
        return self._replace(changed)

    def with_choice(self, slot: str, choice: str) -> "ModelSpec":
        _check_choice(slot, choice)
        return ModelSpec({**dict(self.choices), slot: choice}, self.parameters, self.sieve)

    def with_sieve(self, relative_sizes, passing) -> "ModelSpec":
        """This spec with a measured sieve curve (apertures relative to each condition's
        particle_diameter, cumulative mass fractions passing; module docstring)."""
        return ModelSpec(self.choices, self.parameters, (tuple(relative_sizes), tuple(passing)))

    def freed(self, name: str, bounds, value: float | None = None) -> "ModelSpec":
        """``name`` free within ``bounds``, starting at ``value`` (default: its current value,
        moved into the bounds if outside)."""
        p = self.parameter(name)
        lo, hi = (float(x) for x in bounds)
        start = float(np.clip(p.value, lo, hi)) if value is None else value
        if not lo <= start <= hi:
            raise ModelSpecError(f"{name}: the start value {start} lies outside the bounds ({lo}, {hi})")
        return self._replace({name: Parameter(name, start, True, (lo, hi))})

    def fixed(self, name: str) -> "ModelSpec":
        """``name`` fixed at its current value."""
        p = self.parameter(name)
        return self._replace({name: Parameter(name, p.value)})

    # ------------------------------------------------------------------ building
    def contact_model(self):
        """The :class:`~refdem.contact.ContactModel`, built as ``Experiment.default_model``
        does (``ContactModel(**choices)``, the reference's conventions).  A cohesion law at
        zero strength (SJKR with both energy densities 0, JKR with w = 0) is built as no
        cohesion: it exerts no force (SJKR: F = k_c A = 0; JKR tends to Hertz as w → 0, and
        PairProperties refuses w = 0), and a run of it is then the same run, with the same
        content key, as the model without it — so an effect at its null value shares the
        baseline's runs."""
        from refdem.contact.model import ContactModel

        ch = dict(self.choices)
        v = self.values()
        if ch["cohesion"] == "sjkr" and v["soil_soil.cohesion_energy_density"] == 0.0 \
                and v["soil_wall.cohesion_energy_density"] == 0.0:
            ch["cohesion"] = "none"
        if ch["cohesion"] == "jkr" and v["soil_soil.work_of_adhesion"] == 0.0:
            ch["cohesion"] = "none"
        return ContactModel(**ch)

    def pair_properties(self):
        """(soil_soil, soil_wall) :class:`~refdem.materials.PairProperties`."""
        from refdem.materials import PairProperties

        v = self.values()
        model = self.contact_model()
        out = []
        for pair in PAIRS:
            kw = {f: v[f"{pair}.{f}"] for f in PAIR_FIELDS}
            extra = {}
            if model.choices["cohesion"] == "jkr":
                # one work of adhesion for soil–soil and soil–wall contacts (module docstring)
                extra["work_of_adhesion"] = v["soil_soil.work_of_adhesion"]
            out.append(PairProperties(**kw, extra=extra))
        return tuple(out)

    def experiment(self, name: str, conditions: dict | None = None):
        """The registered experiment ``name`` with ``conditions`` (argument -> value, SI) as
        arguments, this spec's soil_soil/soil_wall pair properties and contact model, and —
        when ``size.relative_spread`` s > 0 — ``particle_diameter`` d replaced by
        :class:`~refdem.distributions.UniformRadius` (r(1 − s), r(1 + s)), r = d/2 (uniform in
        radius by number; the mean radius stays r)."""
        from refdem.experiments import EXPERIMENTS

        if name not in EXPERIMENTS:
            raise ModelSpecError(f"unknown experiment {name!r}; registered: {sorted(EXPERIMENTS)}")
        cls = EXPERIMENTS[name]
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        lacking = [a for a in ("soil_soil", "soil_wall", "model") if a not in fields]
        if lacking:
            raise ModelSpecError(
                f"{name} has no argument {lacking}: a ModelSpec sets soil_soil and soil_wall "
                f"PairProperties and the model of an experiment, so it builds only experiments "
                f"that take all three ({sorted(n for n, c in EXPERIMENTS.items() if _takes_spec(c))})")
        args = dict(conditions or {})
        unknown = sorted(set(args) - set(fields))
        if unknown:
            raise ModelSpecError(f"{name} has no argument {unknown}; valid: {sorted(fields)}")
        owned = sorted(set(args) & {"soil_soil", "soil_wall", "model"})
        if owned:
            raise ModelSpecError(f"{owned} of {name} are set by the model spec, not by the conditions")
        for k, f in fields.items():   # whole-number arguments typed int come back as floats from a table
            if k in args and _annotation(f) == "int" and isinstance(args[k], float) and args[k].is_integer():
                args[k] = int(args[k])
        s = self.values()["size.relative_spread"]
        w = self.values()["size.sieve_scale"]
        if s > 0 and w > 0:
            raise ModelSpecError(f"size.relative_spread = {s} and size.sieve_scale = {w}: one size "
                                 "distribution at a time (set one of them to 0)")
        if s > 0:
            args["particle_diameter"] = self._spread_sizes(name, fields, args, s)
        if w > 0:
            args["particle_diameter"] = self._sieve_sizes(name, fields, args, w)
        soil_soil, soil_wall = self.pair_properties()
        return cls(**args, soil_soil=soil_soil, soil_wall=soil_wall, model=self.contact_model())

    @staticmethod
    def _spread_sizes(name, fields, args, s):
        from refdem.distributions import UniformRadius

        r = 0.5 * _nominal_diameter(name, fields, args, f"size.relative_spread = {s}")
        return UniformRadius(r * (1.0 - s), r * (1.0 + s))

    def _sieve_sizes(self, name, fields, args, w):
        from refdem.distributions import SieveCurve

        if self.sieve is None:
            raise ModelSpecError(f"size.sieve_scale = {w} > 0, but the spec has no sieve curve: "
                                 "give [size] sieve = { relative_sizes = [...], passing = [...] }")
        d = _nominal_diameter(name, fields, args, f"size.sieve_scale = {w}")
        x, passing = (np.asarray(v, float) for v in self.sieve)
        sizes = d * (1.0 + w * (x - 1.0))
        if sizes[0] <= 0:
            raise ModelSpecError(f"size.sieve_scale = {w} makes the smallest aperture {sizes[0]:g} m; "
                                 f"with this curve w must stay below {1.0 / (1.0 - x[0]):g}")
        return SieveCurve(tuple(sizes), tuple(passing))

    # ------------------------------------------------------------------ as data
    def to_dict(self) -> dict:
        """Nested plain data, as the TOML file: ``{"model": {slot: choice}, "soil_soil":
        {field: value or {"value", "free", "bounds"}}, "soil_wall": {...}, "size": {...}}``."""
        out: dict = {"model": dict(self.choices)}
        for p in self.parameters:
            group, field = p.name.split(".", 1)
            entry = {"value": p.value, "free": True, "bounds": list(p.bounds)} if p.free else p.value
            out.setdefault(group, {})[field] = entry
        if self.sieve is not None:
            out["size"]["sieve"] = {"relative_sizes": list(self.sieve[0]), "passing": list(self.sieve[1])}
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "ModelSpec":
        """Read :meth:`to_dict`'s form (also flat dotted keys ``"soil_soil.friction"``); a
        fixed parameter is a number or ``{"value": v}``, a free one ``{"value": v, "free":
        true, "bounds": [lo, hi]}`` (value inside the bounds).  Missing parameters: the
        default's value, fixed."""
        if not isinstance(d, dict):
            raise ModelSpecError(f"a model spec is a table (dict), got {type(d).__name__}")
        groups = {"model", *PAIRS, "size"}
        choices = {}
        entries: dict[str, object] = {}
        sieve = None
        for key, val in d.items():
            if "." in key:          # flat dotted key
                entries[check_name(key)] = val
                continue
            if key not in groups:
                raise ModelSpecError(
                    f"unknown table {key!r} in the model spec; valid: {sorted(groups)} "
                    f"(parameters: {list(PARAMETER_NAMES)})")
            if not isinstance(val, dict):
                raise ModelSpecError(f"[{key}] must be a table, got {val!r}")
            if key == "model":
                for slot, choice in val.items():
                    _check_choice(slot, choice)
                    choices[slot] = choice
            else:
                for field, entry in val.items():
                    if key == "size" and field == "sieve":
                        if not isinstance(entry, dict) or set(entry) != {"relative_sizes", "passing"}:
                            raise ModelSpecError("[size] sieve must be { relative_sizes = [...], "
                                                 f"passing = [...] }}, got {entry!r}")
                        sieve = (entry["relative_sizes"], entry["passing"])
                        continue
                    entries[check_name(f"{key}.{field}")] = entry
        params = []
        for name, entry in entries.items():
            if isinstance(entry, dict):
                unknown = sorted(set(entry) - {"value", "free", "bounds"})
                if unknown:
                    raise ModelSpecError(f"{name}: unknown key(s) {unknown}; valid: value, free, bounds")
                if "value" not in entry:
                    raise ModelSpecError(f"{name}: give its value (the start when free)")
                free = entry.get("free", False)
                if not isinstance(free, bool):
                    raise ModelSpecError(f"{name}: free must be true or false, got {free!r}")
                b = entry.get("bounds")
                p = Parameter(name, entry["value"], free, tuple(b) if b is not None else None)
                if p.free and not (p.bounds[0] <= p.value <= p.bounds[1]):
                    raise ModelSpecError(f"{name}: the start value {p.value} lies outside its bounds {p.bounds}")
                params.append(p)
            else:
                params.append(Parameter(name, entry))
        return cls(choices, tuple(params), sieve)

    def to_toml(self, path, comment: str | None = None) -> Path:
        """Write the TOML file (``comment``: lines written as ``#`` comments at the top)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.toml_text(comment), encoding="utf-8")
        return path

    def toml_text(self, comment: str | None = None) -> str:
        lines = [f"# {c}".rstrip() for c in (comment or "").splitlines()]
        lines += ["# refdem model specification (refdem.diagnosis.ModelSpec); SI units.",
                  "# A bare number is fixed; { value, free = true, bounds = [lo, hi] } is free.", ""]
        d = self.to_dict()
        lines.append("[model]")
        lines += [f"{slot} = {_toml_str(choice)}   # {' | '.join(CHOICES[slot])}"
                  for slot, choice in d["model"].items()]
        for group in (*PAIRS, "size"):
            lines += ["", f"[{group}]"]
            for field, entry in d[group].items():
                if group == "size" and field == "sieve":
                    lines.append("sieve = { relative_sizes = [" + ", ".join(_toml_float(x) for x in entry["relative_sizes"])
                                 + "], passing = [" + ", ".join(_toml_float(x) for x in entry["passing"]) + "] }")
                    continue
                unit = _UNITS.get(field)
                note = f"   # {unit}" if unit else ""
                if isinstance(entry, dict):
                    lo, hi = entry["bounds"]
                    lines.append(f"{field} = {{ value = {_toml_float(entry['value'])}, free = true, "
                                 f"bounds = [{_toml_float(lo)}, {_toml_float(hi)}] }}{note}")
                else:
                    lines.append(f"{field} = {_toml_float(entry)}{note}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, path) -> "ModelSpec":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no model file {str(path)!r}")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as e:
            raise ModelSpecError(f"{path.name} is not valid TOML: {e}") from None
        try:
            return cls.from_dict(data)
        except ModelSpecError as e:
            raise type(e)(f"{path.name}: {e}") from None

    def describe(self) -> str:
        """One line: the choices and the non-default or free values."""
        base = ModelSpec.default()
        parts = [f"{s}={c}" for s, c in self.choices]
        for p, b in zip(self.parameters, base.parameters):
            if p != b:
                parts.append(f"{p.name}={p.value:g}" + (f" free{list(p.bounds)}" if p.free else ""))
        if self.sieve is not None:
            parts.append(f"sieve curve over {self.sieve[0][0]:g}–{self.sieve[0][-1]:g} × d")
        return ", ".join(parts)


def _canonical_sieve(sieve):
    """((x...), (P...)) as float tuples, checked as a sieve curve (SieveCurve's rules), or None."""
    if sieve is None:
        return None
    from refdem.distributions import SieveCurve

    try:
        x, passing = sieve
    except (TypeError, ValueError):
        raise ModelSpecError(f"sieve must be (relative_sizes, passing), got {sieve!r}") from None
    try:
        curve = SieveCurve(tuple(x), tuple(passing))
    except InvalidParameterError as e:
        raise ModelSpecError(f"the sieve curve (apertures relative to particle_diameter): {e}") from None
    return (tuple(curve.sizes), tuple(curve.passing))


def _nominal_diameter(name, fields, args, what: str) -> float:
    """The one ``particle_diameter`` (m) of experiment ``name`` that a size spread (``what``,
    e.g. "size.relative_spread = 0.2") replaces by a distribution; refused, saying which
    experiments can, when the experiment takes no distribution or already has one."""
    from refdem.distributions import SizeDistribution
    from refdem.experiments import EXPERIMENTS

    f = fields.get("particle_diameter")
    if f is None:
        raise ModelSpecError(f"{what} > 0, but {name} has no particle_diameter")
    if "SizeDistribution" not in _annotation(f):
        able = sorted(n for n, c in EXPERIMENTS.items() if _takes_spec(c) and "SizeDistribution" in
                      _annotation({f.name: f for f in dataclasses.fields(c)}.get("particle_diameter")))
        raise ModelSpecError(
            f"{what} > 0, but {name} takes one particle_diameter (a float), "
            f"not a SizeDistribution; experiments that can run a size spread: {able}")
    d = args.get("particle_diameter", f.default)
    if isinstance(d, (SizeDistribution, bool)) or not isinstance(d, (int, float)):
        raise ModelSpecError(f"{what} needs particle_diameter as one diameter (m), got {d!r}")
    return float(d)


def _annotation(f) -> str:
    if f is None:
        return ""
    t = f.type
    return t if isinstance(t, str) else getattr(t, "__name__", str(t))


def _takes_spec(cls) -> bool:
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    return {"soil_soil", "soil_wall", "model"} <= names


def _toml_float(x: float) -> str:
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)   # shortest round-trip form; valid TOML (1.045, 15000.0, 1e-05)


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


__all__ = ["Parameter", "ModelSpec", "ModelSpecError", "UnknownParameterError", "UnknownModelChoiceError", "PARAMETER_NAMES",
           "CHOICES", "check_name"]
