"""Factors with low/high levels and the coded <-> actual conversion.

Coding follows the usual response-surface convention (Myers, Montgomery & Anderson-Cook,
*Response Surface Methodology*, 3rd ed., Wiley 2009, §2.1; Design-Expert's "coded
factors"): the low level is -1, the high level +1, the centre 0,

    x_coded = (x_actual - centre) / half_range,   centre = (high + low) / 2,
    half_range = (high - low) / 2.

Axial points of a central composite design (|x_coded| > 1) and steepest-ascent steps lie
outside [-1, 1]; the conversion is linear and holds there too.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Factor:
    """One experimental factor: its name, its low (-1) and high (+1) actual levels, unit."""

    name: str
    low: float
    high: float
    units: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not self.high > self.low:
            raise ValueError(f"factor {self.name!r}: high ({self.high}) must exceed low ({self.low})")

    @classmethod
    def from_centre(cls, name: str, centre: float, step: float, **kw) -> "Factor":
        """The factor whose coded 0 is ``centre`` and whose coded +-1 is ``centre +- step``."""
        return cls(name, centre - step, centre + step, **kw)

    @property
    def centre(self) -> float:
        return 0.5 * (self.high + self.low)

    @property
    def half_range(self) -> float:
        return 0.5 * (self.high - self.low)

    def to_coded(self, actual):
        """Actual level(s) -> coded level(s)."""
        return (np.asarray(actual, dtype=float) - self.centre) / self.half_range

    def to_actual(self, coded):
        """Coded level(s) -> actual level(s)."""
        return self.centre + self.half_range * np.asarray(coded, dtype=float)


def _by_name(factors: Iterable[Factor]) -> dict[str, Factor]:
    out = {f.name: f for f in factors}
    return out


def to_actual(design: pd.DataFrame, factors: Sequence[Factor]) -> pd.DataFrame:
    """A copy of a coded design with every column that names a factor in actual units."""
    out = design.copy()
    for name, f in _by_name(factors).items():
        if name in out:
            out[name] = f.to_actual(out[name].to_numpy(dtype=float))
    return out


def to_coded(design: pd.DataFrame, factors: Sequence[Factor]) -> pd.DataFrame:
    """A copy of an actual-unit design with every column that names a factor coded."""
    out = design.copy()
    for name, f in _by_name(factors).items():
        if name in out:
            out[name] = f.to_coded(out[name].to_numpy(dtype=float))
    return out
