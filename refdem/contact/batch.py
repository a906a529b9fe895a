"""The arrays a contact law needs, for a batch of M contacts, and what it produces.

A backend's neighbour search and wall geometry fill a :class:`ContactBatch`; the sub-models
(``refdem.contact.submodels``) read it and fill a :class:`ContactForces`.  Particle–particle
and particle–wall contacts travel in the same batch: a wall is a body with R_j = ∞,
m_j = ∞ and no spin, so the same formulas apply (DESIGN.md).

Memory layout.  The reference stores the (M, 3) vector arrays of a batch column by column
(NumPy's Fortran order: the x components of all M contacts, then the y, then the z; see
:func:`vectors`).  The contact law works on one component at a time
(:func:`refdem.contact.pointwise.components`), and NumPy's element-wise loops run about four
times faster on a contiguous column than on every third number of a row-stored array
(measured on 50,000 contacts).  Only where the numbers sit in memory differs, never an
operation, so the results are the same bits; any (M, 3) array, however stored, is accepted.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from refdem.contact import kernels as K
from refdem.contact import pointwise as P


def vectors(M: int, fill: float | None = None) -> np.ndarray:
    """An (M, 3) array stored column by column (module docstring), uninitialised or ``fill``."""
    out = np.empty((3, M)).T
    if fill is not None:
        out[...] = fill
    return out


def stack_vectors(t, M: int) -> np.ndarray:
    """A 3-tuple of component arrays (or scalars) as a column-stored (M, 3) array (the layout
    of :func:`vectors`; :func:`refdem.contact.pointwise.stack` gives a row-stored one)."""
    out = vectors(M)
    out[:, 0], out[:, 1], out[:, 2] = t
    return out


@dataclass
class ContactBatch:
    """Geometry, kinematics and constants of M contacts; arrays of length M (or (M, 3))."""

    n: np.ndarray            # unit normal from j (or wall) towards i
    delta: np.ndarray        # normal overlap δ > 0, m
    dist: np.ndarray         # centre distance |x_i − x_j| (wall: R_i − δ), m
    R_i: np.ndarray          # radius of i, m
    R_j: np.ndarray          # radius of j (∞ for a wall), m
    m_i: np.ndarray          # mass of i, kg
    m_j: np.ndarray          # mass of j (∞ for a wall), kg
    I_i: np.ndarray          # moment of inertia of i, kg m²
    I_j: np.ndarray          # moment of inertia of j (∞ for a wall), kg m²
    v_rel: np.ndarray        # velocity of i's contact point relative to j's, m/s
    omega_i: np.ndarray      # angular velocity of i, rad/s
    omega_j: np.ndarray      # angular velocity of j (0 for a wall), rad/s
    E_star: np.ndarray       # Eq. (3), Pa
    G_star: np.ndarray       # effective shear modulus, Pa
    coef: dict               # PairProperties field name -> (M,) array
    history: dict            # history name -> (M, width) array, updated in place
    dt: float                # time step, s (0 on the force evaluation before the first step)
    is_wall: np.ndarray      # (M,) bool

    @property
    def size(self) -> int:
        return self.delta.shape[0]

    @cached_property
    def R_star(self) -> np.ndarray:
        """Eq. (4): 1/R* = 1/R_i + 1/R_j (wall: R_i)."""
        return 1.0 / (1.0 / self.R_i + 1.0 / self.R_j)

    @cached_property
    def m_star(self) -> np.ndarray:
        """Eq. (8): m* = m_i m_j /(m_i + m_j) (wall: m_i)."""
        return 1.0 / (1.0 / self.m_i + 1.0 / self.m_j)

    @cached_property
    def v_n(self) -> np.ndarray:
        """Normal relative velocity v_rel · n, m/s (< 0 while approaching): read by the normal
        dashpot (Eq. 5) and the tangential law (v_t = v_rel − v_n n), computed once."""
        return P.v_dot(P.components(self.v_rel), P.components(self.n))

    @cached_property
    def beta(self) -> np.ndarray:
        """Damping ratio β of Eq. (6) from the restitution coefficient (β depends on the
        material pair only, so an engine may supply it from a per-pair table instead)."""
        return K.beta_from_restitution(self.coef["restitution"])

    @cached_property
    def arm_i(self) -> np.ndarray:
        """Lever arm from i's centre to the contact point, R_i − δ/2 (LIGGGHTS convention).

        With arm_i + arm_j = |x_i − x_j| the contact torques conserve angular momentum.
        """
        return self.R_i - 0.5 * self.delta

    @cached_property
    def arm_j(self) -> np.ndarray:
        """Lever arm of j (0 for a wall, which takes no torque)."""
        return np.where(self.is_wall, 0.0, self.R_j - 0.5 * self.delta)


@dataclass
class ContactForces:
    """What the sub-models produce for a batch (all acting on i; j gets the reaction)."""

    size: int
    F_n_elastic: np.ndarray = None   # elastic normal force magnitude, N (positive = repulsive)
    S_n: np.ndarray = None           # normal contact stiffness dF/dδ, N/m
    F_n: np.ndarray = None           # total normal force along n (elastic + damping), N
    F_cohesion: np.ndarray = None    # cohesive (attractive) force magnitude, N
    F_t: np.ndarray = None           # tangential force on i, N, (M, 3)
    T_i: np.ndarray = None           # extra torque on i (rolling), N m, (M, 3)
    T_j: np.ndarray = None           # extra torque on j (rolling), N m, (M, 3); ignored for walls
    sliding: np.ndarray = None       # (M,) bool, tangential Coulomb limit reached
    # F_ncrit − F_n,repulsive: what a cohesion law adds to the repulsive normal force to give
    # the critical normal force of the Coulomb limits (2 F_pulloff − F_cohesion for JKR,
    # LAMMPS set_fncrit); None: F_ncrit is the repulsive normal force itself (Hertz, SJKR)
    F_ncrit_shift: np.ndarray = None
    # contact radius a, m, from an adhesion law whose contact circle is not Hertz's (JKR);
    # None: a = √(R*δ).  The Mindlin stiffness is 8 G* a (LAMMPS tangential mindlin uses the
    # normal model's contact radius)
    contact_radius: np.ndarray = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        M = self.size
        z = np.zeros(M)
        for name in ("F_n_elastic", "S_n", "F_n", "F_cohesion"):
            if getattr(self, name) is None:
                setattr(self, name, z.copy())
        for name in ("F_t", "T_i", "T_j"):
            if getattr(self, name) is None:
                setattr(self, name, vectors(M, 0.0))  # column-stored (module docstring)
        if self.sliding is None:
            self.sliding = np.zeros(M, dtype=bool)

    def critical_force(self, kind: str) -> np.ndarray:
        """Critical normal force F_ncrit that the tangential Coulomb limit and the rolling
        torque scale with (LAMMPS GranularModel: Fncrit).  ``kind`` "elastic": from the
        elastic normal force; "total": with the normal dashpot.  Without a cohesion law that
        shifts it, exactly F_n_elastic or F_n (the same arrays, so the same numbers)."""
        F = self.F_n_elastic if kind == "elastic" else self.F_n
        if self.F_ncrit_shift is not None:
            F = F + self.F_ncrit_shift
        return F

    def force_on_i(self, n: np.ndarray) -> np.ndarray:
        """Total contact force on i: (F_n − F_cohesion) n + F_t."""
        return (self.F_n - self.F_cohesion)[:, None] * n + self.F_t
