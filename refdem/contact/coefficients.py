"""Declarations of the per-pair coefficients a contact sub-model reads.

A sub-model owns its coefficients: it declares each one's name, unit, valid range and
default (:class:`Coefficient`), and a :class:`~refdem.materials.PairProperties` carries the
values.  The five coefficients of the original laws (restitution, friction, rolling
friction, rolling damping, cohesion energy density) stay ordinary ``PairProperties`` fields;
every newer law's coefficients travel in ``PairProperties.extra`` (a name → value mapping)
and are checked against the declarations of the registered sub-models, so adding a law never
adds a field to ``PairProperties`` (LAMMPS ``pair granular`` does the same: each sub-model
reads its own ``coeffs``, GranSubMod::num_coeffs).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from refdem.errors import InvalidParameterError


@dataclass(frozen=True)
class Coefficient:
    """One coefficient a sub-model reads from the pair properties.

    ``lo``/``hi`` bound the valid values (``lo_open``/``hi_open``: the bound itself is not
    allowed); ``default`` is used when a pair does not give the value (``None``: required).
    """

    name: str
    unit: str
    doc: str
    lo: float = 0.0
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    default: float | None = None

    def describe_range(self) -> str:
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open or math.isinf(self.hi) else "]"
        return f"{left}{self.lo:g}, {self.hi:g}{right}"

    def check(self, value, what: str = "PairProperties") -> float:
        """The value as a float, or an error that names the valid range and the unit."""
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if ok:
            v = float(value)
            ok = (v > self.lo if self.lo_open else v >= self.lo) and \
                 (v < self.hi if self.hi_open else v <= self.hi)
        if not ok:
            raise InvalidParameterError(
                f"{what}: {self.name} ({self.unit}; {self.doc}) must be a finite number in "
                f"{self.describe_range()}, got {value!r}")
        return float(value)
