"""Array helpers and closed forms of the Hertz–Mindlin law.

The sub-models' arithmetic is stated once, in :mod:`refdem.contact.pointwise` (one contact
or many; the numba backend compiles it).  This module keeps what works on whole arrays only:
row-wise vector products, the effective pair constants (paper Eqs. 3, 4, 8), β from the
restitution (Eq. 6), the elastic energy of a Hertz contact, and array forms of a few
pointwise functions (for tests and for readers) that call them.

Notation (paper §2.2, Eqs. 2–12; DESIGN.md):

* ``delta``  normal overlap δ = R_i + R_j − |x_i − x_j| (> 0 in contact), m
* ``R_star`` effective radius, 1/R* = 1/R_i + 1/R_j (Eq. 4), m
* ``m_star`` effective mass, 1/m* = 1/m_i + 1/m_j (Eq. 8), kg
* ``E_star`` effective Young's modulus (Eq. 3), Pa;  ``G_star`` effective shear modulus, Pa
* ``n``      unit normal pointing from j (or the wall) towards i, shape (M, 3)

Forces returned are those acting on particle i; j receives the opposite.
"""
from __future__ import annotations

import numpy as np

from refdem.contact import pointwise as P

SQRT_5_6 = P.SQRT_5_6


# --------------------------------------------------------------------------- vector helpers
def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of two (M, 3) arrays, summed (a₀b₀ + a₂b₂) + a₁b₁
    (:func:`refdem.contact.pointwise.v_dot`): the order ``numpy.einsum("ij,ij->i")`` uses,
    so the same bits as that einsum, but stated here rather than left to NumPy, and fast on
    column-stored arrays (:mod:`refdem.contact.batch`, "Memory layout") as well."""
    return P.v_dot(P.components(a), P.components(b))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two (M, 3) arrays (faster than np.cross for small rows)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(dot(a, a))


# --------------------------------------------------------------------------- effective pair constants
def effective_modulus(E_i, nu_i, E_j, nu_j):
    """E* from Eq. (3): 1/E* = (1 − ν_i²)/E_i + (1 − ν_j²)/E_j.  A rigid body has E = ∞."""
    return 1.0 / ((1.0 - nu_i**2) / E_i + (1.0 - nu_j**2) / E_j)


def effective_shear_modulus(E_i, nu_i, E_j, nu_j):
    """G* of Mindlin's tangential stiffness (Eq. 10; DESIGN.md):
    1/G* = 2(2 − ν_i)(1 + ν_i)/E_i + 2(2 − ν_j)(1 + ν_j)/E_j.

    This is the form EDEM and LIGGGHTS use; for identical materials it equals
    G/(2(2 − ν)), i.e. (2 − ν)/G per body summed (Mindlin 1949; Di Renzo & Di Maio 2004).
    """
    return 1.0 / (2.0 * (2.0 - nu_i) * (1.0 + nu_i) / E_i + 2.0 * (2.0 - nu_j) * (1.0 + nu_j) / E_j)


def beta_from_restitution(e):
    """Damping ratio β of Eq. (6): β = ln e / √(ln² e + π²).  β ≤ 0; e = 1 gives β = 0."""
    e = np.asarray(e, dtype=float)
    le = np.log(e)
    return le / np.sqrt(le * le + np.pi**2)


# --------------------------------------------------------------------------- array forms of pointwise
def hertz_normal(E_star, R_star, delta):
    """Hertz: (F_n, S_n) with F_n = 4/3 E* √R* δ^{3/2} (paper Eq. 2) and S_n = dF_n/dδ =
    2E*√(R*δ) (Eq. 7, the "k_n" of Eq. 5); zero for δ ≤ 0 (pointwise.hertz)."""
    return P.hertz(E_star, R_star, delta)


def hertz_normal_energy(E_star, R_star, delta):
    """Elastic energy stored in a Hertz contact: ∫F_n dδ = 8/15 E* √R* δ^{5/2}, J (0 for δ ≤ 0)."""
    return (8.0 / 15.0) * E_star * np.sqrt(R_star) * np.maximum(delta, 0.0)**2.5


def dashpot_coefficient(beta, stiffness, m_star):
    """Viscous coefficient c = −2 √(5/6) β √(S m*) of Eqs. (5) and (11), kg/s (c ≥ 0).

    The force is F_d = −c v, with v the normal (Eq. 5) or tangential (Eq. 11) relative
    velocity. With this c the damped Hertz oscillator has restitution e at any impact speed
    (Tsuji et al. 1992; Antypov & Elliott 2011 give the exact mapping).
    """
    return P.dashpot_coefficient(beta, stiffness, m_star)


def mindlin_stiffness(G_star, R_star, delta):
    """Mindlin no-slip tangential stiffness S_t = 8 G* √(R* δ) (paper Eq. 10; 0 for δ ≤ 0).

    The paper's Eq. (9) is labelled "normal damping force" in its text; it is the
    tangential spring F_t = −S_t ξ (a slip of the paper's text, noted in DESIGN.md).
    """
    return P.mindlin_stiffness(G_star, R_star, delta)


def mindlin_stiffness_from_radius(G_star, a):
    """S_t = 8 G* a for a contact circle of radius a given by the normal+adhesion laws
    (Mindlin 1949; for Hertz a = √(R*δ) and this is :func:`mindlin_stiffness`)."""
    return 8.0 * G_star * a


def coulomb_limit(F_t_spring, xi, S_t, mu, F_n_for_limit):
    """Coulomb cap on the tangential spring force (paper Eq. 9 with |F_t| ≤ μ |F_n|;
    pointwise.coulomb_cap).  Where the contact slides, ξ is reset so that −S_t ξ equals the
    capped force (the spring stores no more than friction holds).
    Returns (F_t_spring_capped, xi_new, sliding mask)."""
    F, sliding = P.coulomb_cap(P.components(F_t_spring), mu, F_n_for_limit)
    F = P.stack(F, F_t_spring.shape[0])
    S_safe = np.where(S_t > 0, S_t, 1.0)[:, None]
    return F, np.where(sliding[:, None], -F / S_safe, xi), sliding
