"""Walls as analytic primitives, each with its own material.

Two kinds suffice for the paper's geometry:

* :class:`Plane` — an infinite plane bounding a half-space; particles live on the side the
  normal points to.
* :class:`RevolvedSegment` — a thin, two-sided shell made by spinning a straight segment
  about an axis.  In the meridian plane (ρ = distance from the axis, z = height along it)
  the segment runs from (ρ0, z0) to (ρ1, z1).  With it:

  - :func:`Disc` (a finite flat disc, the pile's base): (0, 0) → (R, 0);
  - :func:`Cylinder` (an open tube): (R, 0) → (R, h);
  - :func:`Cone` (a truncated cone, the funnel): (R_bottom, 0) → (R_top, h).

  The distance from a sphere centre to such a surface is the 2-D distance from its
  meridian point (ρ, z) to the segment, so rims and edges come out right with no special
  case: a sphere rolling off the disc's edge touches the rim circle.

Every wall answers :meth:`Wall.contact`: for particle centres x (N, 3) and radii r (N,),
the overlap δ = r − distance and the unit normal pointing from the wall towards the centre.

A wall is at rest unless it carries a :class:`~refdem.kinematics.WallMotion` (``motion``):
a translation during a time window, and for a surface of revolution a spin about its own
axis.  ``contact(x, r, t)`` then uses the geometry at time t (translated by
``motion.displacement(t)``), :meth:`Wall.surface_velocity` gives the velocity of the wall's
material at points of its surface (the rigid-body field V + Ω â × (p − a(t))) and
:meth:`Wall.angular_velocity_vector` its angular velocity Ω â.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from refdem.errors import InvalidParameterError
from refdem.kinematics import WallMotion
from refdem.materials import Material


def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise InvalidParameterError(f"{what} must be a non-zero finite 3-vector, got {v}")
    return v / n


@dataclass(frozen=True)
class Wall:
    """Base class: a named surface with a material and an optional prescribed motion."""

    material: Material
    name: str = ""
    # keyword-only so that the subclasses' geometry fields keep their positions
    motion: WallMotion | None = field(default=None, kw_only=True)

    def _check_motion(self) -> None:
        if self.motion is not None and not isinstance(self.motion, WallMotion):
            raise InvalidParameterError(
                f"wall {self.name!r}: motion must be a refdem.WallMotion or None, got {self.motion!r}")

    def contact(self, x: np.ndarray, r: np.ndarray, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Return (δ, n) at time t (s): overlap (m, positive in contact) and unit normal towards x."""
        raise NotImplementedError

    def displacement(self, t: float) -> np.ndarray:
        """(3,) how far the wall has moved from its stated position by time t (m)."""
        return np.zeros(3) if self.motion is None else self.motion.displacement(t)

    def surface_velocity(self, points: np.ndarray, t: float) -> np.ndarray:
        """(M, 3) velocity (m/s) of the wall's material at ``points`` (on its surface) at time t."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        v = np.zeros(3) if self.motion is None else self.motion.translation_velocity(t)
        return np.broadcast_to(v, points.shape).copy()

    def angular_velocity_vector(self, t: float) -> np.ndarray:
        """(3,) angular velocity of the wall at time t (rad/s)."""
        return np.zeros(3)

    def at_time(self, t: float) -> "Wall":
        """A copy whose geometry is where this wall is at time t (the motion is kept as it is)."""
        raise NotImplementedError

    def with_motion(self, motion: WallMotion | None) -> "Wall":
        """A copy with another motion (None: at rest)."""
        return replace(self, motion=motion)

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Axis-aligned bounding box (lo, hi) at its stated position, or None when unbounded."""
        return None


@dataclass(frozen=True)
class Plane(Wall):
    """Infinite plane through ``point`` with unit ``normal`` pointing into the particles' side."""

    point: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "point", np.asarray(self.point, dtype=float).reshape(3))
        object.__setattr__(self, "normal", _unit(self.normal, "Plane normal"))
        self._check_motion()
        if self.motion is not None and self.motion.angular_velocity != 0.0:
            raise InvalidParameterError(
                f"Plane {self.name!r}: a Plane cannot spin (angular_velocity = "
                f"{self.motion.angular_velocity} rad/s); it has no axis of its own. Use a Disc for a "
                f"spinning flat wall, or give the Plane a translation only")

    def contact(self, x, r, t=0.0):
        # a moving plane passes through point + displacement(t); its normal never turns
        point = self.point if self.motion is None else self.point + self.motion.displacement(t)
        s = (x - point) @ self.normal
        n = np.broadcast_to(self.normal, x.shape)
        return r - s, n

    def at_time(self, t):
        return replace(self, point=self.point + self.displacement(t))


@dataclass(frozen=True)
class RevolvedSegment(Wall):
    """Surface swept by the meridian segment (rho0, z0)–(rho1, z1) about an axis.

    ``origin`` is the point of the axis at z = 0, ``axis`` its direction (unit after
    normalisation).  Lengths in m.
    """

    origin: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    rho0: float = 0.0
    z0: float = 0.0
    rho1: float = 1.0
    z1: float = 0.0
    _basis: np.ndarray = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=float).reshape(3))
        object.__setattr__(self, "axis", _unit(self.axis, "axis"))
        if min(self.rho0, self.rho1) < 0:
            raise InvalidParameterError(f"{self.name or 'wall'}: radii must be ≥ 0")
        if self.rho0 == self.rho1 and self.z0 == self.z1:
            raise InvalidParameterError(f"{self.name or 'wall'}: the meridian segment has zero length")
        # a fixed vector perpendicular to the axis, for centres exactly on the axis
        a = self.axis
        helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = np.cross(a, helper)
        object.__setattr__(self, "_basis", e1 / np.linalg.norm(e1))
        self._check_motion()

    def origin_at(self, t: float) -> np.ndarray:
        """(3,) the axis point at z = 0 at time t (m)."""
        return self.origin if self.motion is None else self.origin + self.motion.displacement(t)

    def contact(self, x, r, t=0.0):
        rel = x - self.origin_at(t)
        z = rel @ self.axis
        radial = rel - z[:, None] * self.axis
        rho = np.sqrt(np.einsum("ij,ij->i", radial, radial))
        on_axis = rho < 1e-300
        e_rho = np.where(on_axis[:, None], self._basis, radial / np.where(on_axis, 1.0, rho)[:, None])
        # closest point of the meridian segment (2-D point–segment distance)
        dr, dz = self.rho1 - self.rho0, self.z1 - self.z0
        u = ((rho - self.rho0) * dr + (z - self.z0) * dz) / (dr * dr + dz * dz)  # along the segment
        u = np.clip(u, 0.0, 1.0)
        p_rho = rho - (self.rho0 + u * dr)
        p_z = z - (self.z0 + u * dz)
        dist = np.hypot(p_rho, p_z)
        safe = np.where(dist > 0, dist, 1.0)
        n = (p_rho / safe)[:, None] * e_rho + (p_z / safe)[:, None] * self.axis
        return r - dist, n

    def surface_velocity(self, points, t):
        # rigid-body velocity field v = V + Ω â × (p − a(t)) (Goldstein, Poole & Safko,
        # Classical Mechanics, 3rd ed., ch. 4: the kinematics of rigid-body motion)
        v = super().surface_velocity(points, t)
        spin = 0.0 if self.motion is None else self.motion.spin(t)
        if spin != 0.0:
            v += np.cross(spin * self.axis, np.asarray(points, dtype=float).reshape(-1, 3) - self.origin_at(t))
        return v

    def angular_velocity_vector(self, t):
        return (0.0 if self.motion is None else self.motion.spin(t)) * self.axis

    def at_time(self, t):
        return replace(self, origin=self.origin_at(t), _basis=None)

    def bounds(self):
        rmax = max(self.rho0, self.rho1)
        pts = [self.origin + z * self.axis for z in (self.z0, self.z1)]
        lo = np.min(pts, axis=0) - rmax * np.sqrt(1 - self.axis**2)
        hi = np.max(pts, axis=0) + rmax * np.sqrt(1 - self.axis**2)
        return lo, hi


def Disc(material: Material, center=(0, 0, 0), normal=(0, 0, 1), radius: float = 0.065,
         name: str = "disc", motion: WallMotion | None = None) -> RevolvedSegment:
    """A flat disc of ``radius`` (m) centred at ``center``, two-sided, with its rim."""
    if not radius > 0:
        raise InvalidParameterError(f"Disc radius must be > 0 m, got {radius}")
    return RevolvedSegment(material=material, name=name, origin=center, axis=normal,
                           rho0=0.0, z0=0.0, rho1=float(radius), z1=0.0, motion=motion)


def Cylinder(material: Material, base=(0, 0, 0), axis=(0, 0, 1), radius: float = 0.1,
             height: float = 0.1, name: str = "cylinder", motion: WallMotion | None = None) -> RevolvedSegment:
    """An open cylindrical tube of ``radius`` and ``height`` (m) standing on ``base``."""
    if not (radius > 0 and height > 0):
        raise InvalidParameterError(f"Cylinder radius and height must be > 0 m, got {radius}, {height}")
    return RevolvedSegment(material=material, name=name, origin=base, axis=axis,
                           rho0=float(radius), z0=0.0, rho1=float(radius), z1=float(height), motion=motion)


def Cone(material: Material, base=(0, 0, 0), axis=(0, 0, 1), radius_bottom: float = 0.025,
         radius_top: float = 0.1, height: float = 0.1, name: str = "cone",
         motion: WallMotion | None = None) -> RevolvedSegment:
    """A truncated conical shell (the funnel): radius_bottom at ``base``, radius_top at height."""
    if not (radius_bottom >= 0 and radius_top >= 0 and height > 0):
        raise InvalidParameterError("Cone radii must be ≥ 0 m and height > 0 m")
    return RevolvedSegment(material=material, name=name, origin=base, axis=axis,
                           rho0=float(radius_bottom), z0=0.0, rho1=float(radius_top), z1=float(height),
                           motion=motion)


def box_walls(material: Material, lo, hi, name: str = "box") -> list[Plane]:
    """Six inward-facing planes enclosing the box [lo, hi] (m)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    walls = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        walls.append(Plane(material=material, name=f"{name}_lo{k}", point=lo, normal=e))
        walls.append(Plane(material=material, name=f"{name}_hi{k}", point=hi, normal=-e))
    return walls
