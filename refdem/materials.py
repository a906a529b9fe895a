"""Materials and pair properties.

A :class:`Material` holds the intrinsic, per-body constants (paper Table 1): density and the
elastic constants.  Give either the shear modulus G or Young's modulus E with Poisson's
ratio ν; the other follows from E = 2G(1+ν) (isotropic elasticity, e.g. Johnson, *Contact
Mechanics*, 1985, §2).

A :class:`PairProperties` holds what belongs to a *pair* of materials (paper Table 1/2):
coefficient of restitution, sliding (static) friction, rolling friction, rolling damping
(EPSD) and cohesion energy density (SJKR) as fields, and every other sub-model's own
coefficients in ``extra`` (e.g. ``PairProperties(extra={"work_of_adhesion": 0.1})`` for
JKR), validated against what the registered sub-models declare
(:mod:`refdem.contact.coefficients`).  A :class:`PairTable` maps unordered material pairs to
their properties.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterator, Mapping

from refdem.errors import InvalidParameterError


def _check_finite_positive(name: str, value: float, what: str) -> float:
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise InvalidParameterError(f"{what}: {name} must be a positive finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Material:
    """An isotropic elastic material.

    Parameters
    ----------
    name : str
        Label used in pair tables and output.
    density : float
        kg/m³.
    youngs_modulus, shear_modulus : float
        Pa. Give exactly one of them.
    poisson_ratio : float
        Dimensionless, −1 < ν < 0.5.
    """

    name: str
    density: float
    poisson_ratio: float
    youngs_modulus: float | None = None
    shear_modulus: float | None = None

    def __post_init__(self) -> None:
        what = f"Material {self.name!r}"
        _check_finite_positive("density (kg/m³)", self.density, what)
        nu = self.poisson_ratio
        if not isinstance(nu, (int, float)) or not math.isfinite(nu) or not (-1.0 < nu < 0.5):
            raise InvalidParameterError(
                f"{what}: poisson_ratio must lie in (-1, 0.5) for a stable isotropic solid, got {nu!r}; "
                "ν → 0.5 is an incompressible limit that Hertz theory with finite E cannot represent")
        if (self.youngs_modulus is None) == (self.shear_modulus is None):
            raise InvalidParameterError(
                f"{what}: give exactly one of youngs_modulus or shear_modulus (Pa)")
        if self.youngs_modulus is not None:
            E = _check_finite_positive("youngs_modulus (Pa)", self.youngs_modulus, what)
            object.__setattr__(self, "shear_modulus", E / (2.0 * (1.0 + nu)))
        else:
            G = _check_finite_positive("shear_modulus (Pa)", self.shear_modulus, what)
            object.__setattr__(self, "youngs_modulus", 2.0 * G * (1.0 + nu))

    @classmethod
    def rigid(cls, name: str = "rigid", poisson_ratio: float = 0.3) -> "Material":
        """A wall material that does not deform (E = ∞): it drops out of E* and G* (Eq. 3)."""
        m = object.__new__(cls)
        for k, val in dict(name=name, density=math.inf, poisson_ratio=poisson_ratio,
                           youngs_modulus=math.inf, shear_modulus=math.inf).items():
            object.__setattr__(m, k, val)
        return m

    @property
    def is_rigid(self) -> bool:
        return math.isinf(self.youngs_modulus)

    @property
    def E(self) -> float:
        return float(self.youngs_modulus)

    @property
    def G(self) -> float:
        return float(self.shear_modulus)


@dataclass(frozen=True)
class PairProperties:
    """Contact properties of a material pair.

    Parameters
    ----------
    restitution : float
        Normal coefficient of restitution e, 0 < e ≤ 1 (paper Eq. 6).
    friction : float
        Coulomb sliding (static) friction coefficient μ_s ≥ 0 (paper Table 1).
    rolling_friction : float
        Rolling friction coefficient μ_r ≥ 0, dimensionless (paper Eq. 12).
    rolling_damping : float
        Viscous damping ratio η_r of the EPSD rolling model (Ai et al. 2011), 0 ≤ η_r.
    cohesion_energy_density : float
        J/m³, for the SJKR cohesion sub-model (LIGGGHTS ``cohesion sjkr``), ≥ 0.
    extra : mapping
        Coefficients that a sub-model declares as its own (``SubModel.own_coefficients``),
        name → value in SI units, e.g. ``{"work_of_adhesion": 0.1}`` (JKR, J/m²).  Each name
        must be declared by some registered sub-model and lie in its declared range; an
        unknown name is an error that lists the valid ones.  A coefficient the chosen model
        needs but the pair does not give takes its declared default (or, without one, the
        run refuses to start, naming it).
    """

    restitution: float = 0.5
    friction: float = 0.5
    rolling_friction: float = 0.0
    rolling_damping: float = 0.3
    cohesion_energy_density: float = 0.0
    # hash=False: a dict is unhashable; equal properties still hash alike (the fields above)
    extra: Mapping = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        e = self.restitution
        if not isinstance(e, (int, float)) or not math.isfinite(e) or not (0.0 < e <= 1.0):
            raise InvalidParameterError(
                f"PairProperties: restitution must lie in (0, 1], got {e!r}; e = 1 is elastic, "
                "e → 0 would need an infinite dashpot")
        for name in ("friction", "rolling_friction", "rolling_damping", "cohesion_energy_density"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InvalidParameterError(
                    f"PairProperties: {name} must be a finite number ≥ 0, got {v!r}")
        if not isinstance(self.extra, Mapping):
            raise InvalidParameterError(
                f"PairProperties: extra must be a mapping name -> value, got {self.extra!r}")
        declared = declared_coefficients()
        checked = {}
        for name, value in dict(self.extra).items():
            if name in _FIELDS:
                raise InvalidParameterError(
                    f"PairProperties: {name!r} is a field; give it as PairProperties({name}=...), not in extra")
            if name not in declared:
                raise InvalidParameterError(
                    f"PairProperties: unknown coefficient {name!r} in extra; the registered sub-models "
                    f"declare {sorted(declared) or 'none'} (and the fields {sorted(_FIELDS)})")
            checked[name] = declared[name].check(value)
        object.__setattr__(self, "extra", checked)

    def coefficient(self, name: str, needed_by: str = "") -> float:
        """The value of a coefficient, field or extra, or its declared default."""
        if name in _FIELDS:
            return getattr(self, name)
        if name in self.extra:
            return self.extra[name]
        decl = declared_coefficients().get(name)
        if decl is not None and decl.default is not None:
            return decl.default
        valid = f"{decl.unit}, {decl.describe_range()}" if decl else "not declared by any sub-model"
        raise InvalidParameterError(
            f"PairProperties has no {name!r} ({valid}){' needed by ' + needed_by if needed_by else ''}; "
            f"give it as PairProperties(..., extra={{{name!r}: value}})")

    def with_(self, **changes) -> "PairProperties":
        """A copy with some fields or ``extra`` coefficients changed (validated again)."""
        extra = dict(self.extra)
        for name in [k for k in changes if k not in _FIELDS and k != "extra"]:
            extra[name] = changes.pop(name)
        if "extra" in changes:
            extra.update(changes.pop("extra"))
        return replace(self, extra=extra, **changes)


#: the coefficients that are PairProperties fields (the original laws')
_FIELDS = frozenset({"restitution", "friction", "rolling_friction", "rolling_damping",
                     "cohesion_energy_density"})


def declared_coefficients() -> dict:
    """name -> :class:`~refdem.contact.coefficients.Coefficient` over every registered
    sub-model's own coefficients (imported here, late: the contact package needs no materials)."""
    from refdem.contact.submodels import own_coefficient_declarations

    return own_coefficient_declarations()


@dataclass
class PairTable:
    """Pair properties for every unordered pair of material names.

    ``PairTable({("soil", "soil"): p1, ("soil", "steel"): p2})``.  Lookup is symmetric.
    """

    entries: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        norm = {}
        for key, props in dict(self.entries).items():
            a, b = key
            if not isinstance(props, PairProperties):
                raise InvalidParameterError(f"PairTable: value for {key} must be PairProperties")
            norm[tuple(sorted((a, b)))] = props
        self.entries = norm

    def __getitem__(self, key: tuple[str, str]) -> PairProperties:
        k = tuple(sorted(key))
        try:
            return self.entries[k]
        except KeyError:
            raise InvalidParameterError(
                f"no pair properties for materials {key[0]!r}–{key[1]!r}; "
                f"give PairTable an entry {k}") from None

    def __setitem__(self, key: tuple[str, str], props: PairProperties) -> None:
        self.entries[tuple(sorted(key))] = props

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(self.entries)

    def items(self):
        return self.entries.items()

    @classmethod
    def coerce(cls, obj) -> "PairTable":
        if isinstance(obj, PairTable):
            return obj
        if isinstance(obj, Mapping):
            return cls(dict(obj))
        raise InvalidParameterError("pair properties must be a PairTable or a mapping {(a, b): PairProperties}")


# The paper's Table 1 (black soil calibration, shared/paper/000_12c4859ff08eed04.txt): intrinsic parameters.
BLACK_SOIL = Material("black_soil", density=2000.0, shear_modulus=1.0e6, poisson_ratio=0.46)
STAINLESS_STEEL = Material("stainless_steel", density=7800.0, shear_modulus=7.0e10, poisson_ratio=0.30)
