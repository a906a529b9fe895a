"""Triangulated surfaces (ASCII STL) for walls LIGGGHTS has no primitive for.

A :class:`~refdem.walls.RevolvedSegment` (disc, cylinder, cone) is the surface swept by a
straight meridian segment (ρ0, z0)–(ρ1, z1) about an axis.  Cut into ``n`` equal sectors,
each sector of it is a planar quadrilateral between the two rings (two triangles), or a
single triangle where a ring has radius 0 (the disc's centre, a cone's apex).

The polygon is inscribed in the true circle: a facet's middle lies inside the true surface
by the sagitta ρ (1 − cos(π/n)).  :func:`facets_for` picks ``n`` so that this error stays
below a tolerance (by default 1 % of the smallest particle radius), which keeps the
faceting far below the contact overlaps that matter.  Vertices lie at φ_k = 2π(k + ½)/n
from the wall's reference direction (``RevolvedSegment._basis``), so that direction runs
through the middle of a facet, where the facet's normal is exactly the true surface's (a
test can aim there whatever n is).
"""
from __future__ import annotations

import math

import numpy as np

from refdem.walls import RevolvedSegment


#: default sector width at a curved wall's narrow end, as a fraction of the smallest radius
SECTOR_WIDTH = 0.04
#: most sectors a wall is cut into (:func:`facets_for`'s default cap; a study of the faceting
#: may raise it, scripts/mesh_faceting.py)
MAX_SECTORS = 720


def facets_for(wall: RevolvedSegment, r_min: float, sector_width: float = SECTOR_WIDTH,
               n_min: int = 24, n_max: int | None = None) -> int:
    """Sectors for a wall met by spheres of radius ≥ ``r_min`` (m).

    * Every wall: the sagitta ρ_max (1 − cos(π/n)) at most 1 % of ``r_min``.
    * A curved wall (a cone or cylinder, not a flat disc): sectors at most ``sector_width`` ×
      ``r_min`` wide at the narrow end (at most ``n_max`` sectors; default :data:`MAX_SECTORS`).  Measured on the funnel's
      cone, 10 mm spheres thrown at it at nine heights (one of them is
      ``tests/test_cross_backend.py::test_revolved_wall_bounce_matches_reference``), the worst rebound error against the smooth cone as a
      fraction of the impact speed: 0.24 % with 158 sectors (0.2 R wide at the 50 mm
      outlet), 2.5e-4 with 315 (0.1 R), 3.7e-5 with 720 (0.044 R, the default's choice).
      LIGGGHTS's contact goes wrong where the contact patch, √(2Rδ) ≈ 1 mm across, meets
      facet and band edges; the narrower the facets (merged into one surface by
      :func:`curvature_deg`), the smaller the error.  Finer costs LIGGGHTS time: 4 s of a
      10 mm funnel pour took 28 s with 160 sectors and 69 s with 720.
      ``LiggghtsBackend(mesh_sector_width=0.2)`` trades the accuracy for speed.
    """
    rho_max = max(wall.rho0, wall.rho1)
    n = n_min
    tol = 0.01 * r_min
    if rho_max > tol:
        n = max(n, math.ceil(math.pi / math.acos(1.0 - tol / rho_max)))
    if wall.z1 != wall.z0:  # curved
        rho_small = min(r for r in (wall.rho0, wall.rho1) if r > 0)
        n = max(n, math.ceil(2.0 * math.pi * rho_small / (sector_width * r_min)))
    return int(min(max(n, n_min), MAX_SECTORS if n_max is None else n_max))


def _dihedral_deg(wall: RevolvedSegment, n: int) -> float:
    """Angle between neighbouring sectors' facets: cos(α)·360°/n, α between meridian and axis."""
    dz, dr = wall.z1 - wall.z0, wall.rho1 - wall.rho0
    return abs(dz) / math.hypot(dz, dr) * 360.0 / n


def rings_for(wall: RevolvedSegment, n: int) -> int:
    """Bands along the meridian, so that no triangle is a needle.

    One band from end to end makes each triangle as long as the wall (a funnel's 100 mm)
    and one sector wide; its sharpest angle must still exceed the ``curvature`` that merges
    the sectors into one surface (:func:`curvature_deg`; LIGGGHTS refuses a larger one), so
    bands are cut short enough for a sharpest angle of 1.5 × that (at least 1°).
    """
    if wall.z1 == wall.z0:  # flat: the sectors are coplanar, nothing to merge
        return 1
    length = math.hypot(wall.rho1 - wall.rho0, wall.z1 - wall.z0)
    rho_small = min(r for r in (wall.rho0, wall.rho1) if r > 0)
    width = 2.0 * math.pi * rho_small / n
    sharpest = math.radians(max(1.5 * 2.0 * _dihedral_deg(wall, n), 1.0))
    return max(1, math.ceil(length / (width / math.tan(sharpest))))


def revolved_triangles(wall: RevolvedSegment, n: int, m: int | None = None) -> np.ndarray:
    """Triangles (K, 3, 3), m, approximating ``wall`` with ``n`` sectors and ``m`` bands
    (default :func:`rings_for`)."""
    if m is None:
        m = rings_for(wall, n)
    a = np.asarray(wall.axis, float)
    e1 = np.asarray(wall._basis, float)
    e2 = np.cross(a, e1)
    phi = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2  # (n, 3)
    nxt = np.roll(np.arange(n), -1)
    tris = []
    for b in range(m):
        s0, s1 = b / m, (b + 1) / m
        rho_lo, z_lo = wall.rho0 + s0 * (wall.rho1 - wall.rho0), wall.z0 + s0 * (wall.z1 - wall.z0)
        rho_hi, z_hi = wall.rho0 + s1 * (wall.rho1 - wall.rho0), wall.z0 + s1 * (wall.z1 - wall.z0)
        r0 = wall.origin + rho_lo * radial + z_lo * a
        r1 = wall.origin + rho_hi * radial + z_hi * a
        if rho_lo > 0:
            tris.append(np.stack([r0, r0[nxt], r1], axis=1))
        if rho_hi > 0:
            tris.append(np.stack([r0[nxt], r1[nxt], r1], axis=1))
    return np.concatenate(tris)


#: LIGGGHTS's default ``curvature`` (degrees), fix mesh/surface documentation
DEFAULT_CURVATURE_DEG = 0.256235


def curvature_deg(wall: RevolvedSegment, n: int, triangles: np.ndarray) -> float:
    """The ``curvature`` keyword for this mesh: the angle (degrees) up to which LIGGGHTS
    treats neighbouring triangles as one smooth surface.

    Why it matters: a sphere's contact patch, of radius √(2Rδ), can be wider than a narrow
    facet.  Where LIGGGHTS sees the neighbouring facets as separate surfaces (the angle
    between them above ``curvature``, by default 0.256°), it adds a second contact with the
    neighbour's edge, and the sphere gets a sideways push the smooth cone would never give
    (measured: 5 % of the impact speed sideways, and spin about the wrong axes, on the
    funnel's cone cut into 87 sectors).
    Facets of one sector are coplanar; neighbouring sectors meet at cos(α)·360°/n, where α is
    the angle between the meridian and the axis.  Twice that makes the whole wall one
    surface, so only the facet under the sphere's centre pushes; LIGGGHTS refuses a
    ``curvature`` above the smallest angle of any triangle, so it is kept below that.
    """
    dihedral = _dihedral_deg(wall, n)
    e = np.stack([triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 1],
                  triangles[:, 0] - triangles[:, 2]], axis=1)
    angles = []
    for k in range(3):
        a, b = -e[:, k - 1], e[:, k]
        c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    min_angle = float(np.min(angles))
    return max(DEFAULT_CURVATURE_DEG, min(2.0 * dihedral, 0.9 * min_angle))


def stl_text(name: str, triangles: np.ndarray) -> str:
    """ASCII STL of ``triangles`` (K, 3, 3) with full float precision."""
    def f(v):
        return " ".join(repr(float(c)) for c in v)

    lines = [f"solid {name}"]
    for t in triangles:
        nrm = np.cross(t[1] - t[0], t[2] - t[0])
        nrm = nrm / np.linalg.norm(nrm)
        lines += [f"facet normal {f(nrm)}", "outer loop",
                  f"vertex {f(t[0])}", f"vertex {f(t[1])}", f"vertex {f(t[2])}",
                  "endloop", "endfacet"]
    lines.append(f"endsolid {name}")
    return "\n".join(lines) + "\n"
