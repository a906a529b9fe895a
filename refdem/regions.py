"""Regions of space: where particles are inserted, and outside which they are removed."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refdem.errors import InvalidParameterError


@dataclass(frozen=True)
class Box:
    """Axis-aligned box [lo, hi], m."""

    lo: tuple
    hi: tuple

    def __post_init__(self):
        lo = np.asarray(self.lo, float).reshape(3)
        hi = np.asarray(self.hi, float).reshape(3)
        if not np.all(hi > lo):
            raise InvalidParameterError(f"Box needs hi > lo in every axis, got lo={lo}, hi={hi}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def contains(self, x: np.ndarray) -> np.ndarray:
        return np.all((x >= self.lo) & (x <= self.hi), axis=1)

    def sample(self, rng: np.random.Generator, n: int, margin: float = 0.0) -> np.ndarray:
        lo, hi = self.lo + margin, self.hi - margin
        if np.any(hi <= lo):
            raise InvalidParameterError(f"Box {self.lo}–{self.hi} is too small for particles of radius {margin}")
        return lo + (hi - lo) * rng.random((n, 3))

    @property
    def volume(self) -> float:
        return float(np.prod(self.hi - self.lo))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lo, hi), m."""
        return self.lo.copy(), self.hi.copy()


@dataclass(frozen=True)
class CylinderRegion:
    """Vertical (z-axis) cylinder of ``radius`` about (cx, cy), from z_lo to z_hi, m."""

    center: tuple
    radius: float
    z_lo: float
    z_hi: float

    def __post_init__(self):
        c = np.asarray(self.center, float).reshape(-1)[:2]
        object.__setattr__(self, "center", c)
        if not (self.radius > 0 and self.z_hi > self.z_lo):
            raise InvalidParameterError("CylinderRegion needs radius > 0 and z_hi > z_lo")

    def contains(self, x: np.ndarray) -> np.ndarray:
        d2 = (x[:, 0] - self.center[0]) ** 2 + (x[:, 1] - self.center[1]) ** 2
        return (d2 <= self.radius**2) & (x[:, 2] >= self.z_lo) & (x[:, 2] <= self.z_hi)

    def sample(self, rng: np.random.Generator, n: int, margin: float = 0.0) -> np.ndarray:
        R = self.radius - margin
        zlo, zhi = self.z_lo + margin, self.z_hi - margin
        if R <= 0 or zhi <= zlo:
            raise InvalidParameterError(f"CylinderRegion is too small for particles of radius {margin}")
        r = R * np.sqrt(rng.random(n))  # uniform over the disc's area
        phi = 2.0 * np.pi * rng.random(n)
        z = zlo + (zhi - zlo) * rng.random(n)
        return np.column_stack([self.center[0] + r * np.cos(phi), self.center[1] + r * np.sin(phi), z])

    @property
    def volume(self) -> float:
        return float(np.pi * self.radius**2 * (self.z_hi - self.z_lo))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lo, hi), m."""
        c, R = self.center, self.radius
        return np.array([c[0] - R, c[1] - R, self.z_lo]), np.array([c[0] + R, c[1] + R, self.z_hi])
