"""Pure force kernels of the Hertz–Mindlin contact law and its companions.

Every function here takes plain NumPy arrays (one entry per contact) and returns arrays;
none of them keeps state or knows about particles, lists or backends.  They are the
single statement of the physics: the reference backend calls them, and other backends
either call them too or prove that they give the same numbers.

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

SQRT_5_6 = np.sqrt(5.0 / 6.0)


# --------------------------------------------------------------------------- vector helpers
def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of two (M, 3) arrays."""
    return np.einsum("ij,ij->i", a, b)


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


# --------------------------------------------------------------------------- normal
def hertz_normal(E_star, R_star, delta):
    """Hertz normal force and stiffness.

    F_n = 4/3 E* √R* δ^{3/2}                   (paper Eq. 2)
    S_n = dF_n/dδ = 2 E* √(R* δ)              (paper Eq. 7, the "k_n" of Eq. 5)

    Returns (F_n, S_n); F_n is the repulsive magnitude (≥ 0) along n.  Outside contact
    (δ < 0: a neck kept by an adhesion law) both are those of δ = 0, zero.
    """
    delta = np.maximum(delta, 0.0)  # the same δ wherever δ > 0
    root = np.sqrt(R_star * delta)
    S_n = 2.0 * E_star * root
    F_n = (2.0 / 3.0) * S_n * delta  # = 4/3 E* √R* δ^{3/2}
    return F_n, S_n


def hertz_normal_energy(E_star, R_star, delta):
    """Elastic energy stored in a Hertz contact: ∫F_n dδ = 8/15 E* √R* δ^{5/2}, J."""
    return (8.0 / 15.0) * E_star * np.sqrt(R_star) * np.maximum(delta, 0.0)**2.5


def dashpot_coefficient(beta, stiffness, m_star):
    """Viscous coefficient c = −2 √(5/6) β √(S m*) of Eqs. (5) and (11), kg/s (c ≥ 0).

    The force is F_d = −c v, with v the normal (Eq. 5) or tangential (Eq. 11) relative
    velocity. With this c the damped Hertz oscillator has restitution e at any impact speed
    (Tsuji et al. 1992; Antypov & Elliott 2011 give the exact mapping).
    """
    return -2.0 * SQRT_5_6 * beta * np.sqrt(stiffness * m_star)


# --------------------------------------------------------------------------- tangential
def mindlin_stiffness(G_star, R_star, delta):
    """Mindlin no-slip tangential stiffness S_t = 8 G* √(R* δ) (paper Eq. 10).

    The paper's Eq. (9) is labelled "normal damping force" in its text; it is the
    tangential spring F_t = −S_t ξ (a slip of the paper's text, noted in DESIGN.md).
    """
    return 8.0 * G_star * np.sqrt(R_star * np.maximum(delta, 0.0))  # 0 outside contact


def mindlin_stiffness_from_radius(G_star, a):
    """S_t = 8 G* a for a contact circle of radius a given by the normal+adhesion laws
    (Mindlin 1949; for Hertz a = √(R*δ) and this is :func:`mindlin_stiffness`)."""
    return 8.0 * G_star * a


def project_shear(xi, n, restore_length: bool):
    """Rotate the stored tangential displacement ξ into the current tangent plane.

    The contact normal turns while the particles roll; ξ must stay perpendicular to it.
    LIGGGHTS (``tangential history``) only removes the normal component (the length shrinks
    slightly); ``restore_length=True`` rescales to the old length (Luding 2008, §2.4).
    """
    xn = dot(xi, n)
    out = xi - xn[:, None] * n
    if restore_length:
        old = norm(xi)
        new = norm(out)
        scale = np.divide(old, new, out=np.ones_like(old), where=new > 0)
        out *= scale[:, None]
    return out


def coulomb_limit(F_t_spring, xi, S_t, mu, F_n_for_limit):
    """Coulomb cap on the tangential spring force (paper Eq. 9 with |F_t| ≤ μ F_n).

    If |F_t_spring| > μ |F_n|, the contact slides: the spring force is truncated to the cap
    and ξ is reset so that −S_t ξ equals the truncated force (so the spring does not store
    more than the friction can hold).  Returns (F_t_spring_capped, xi_new, sliding mask).
    """
    cap = mu * np.abs(F_n_for_limit)
    mag2 = dot(F_t_spring, F_t_spring)
    sliding = mag2 > cap * cap
    F, xi_new = F_t_spring.copy(), xi.copy()
    k = np.flatnonzero(sliding)  # only the sliding contacts change (mag > cap ≥ 0 there)
    if k.size:
        F[k] *= (cap[k] / np.sqrt(mag2[k]))[:, None]
        S = S_t[k]
        xi_new[k] = -F[k] / np.where(S > 0, S, 1.0)[:, None]
    return F, xi_new, sliding


# --------------------------------------------------------------------------- rolling
def unit_or_zero(w):
    """w/|w|, or 0 where |w| = 0 (a non-rotating contact gets no directional torque)."""
    mag = norm(w)
    inv = np.divide(1.0, mag, out=np.zeros_like(mag), where=mag > 0)
    return w * inv[:, None]


def cdt_torque(mu_r, F_n, R_roll, omega_dir):
    """Constant directional torque (rolling model A; paper Eq. 12; Ai et al. 2011 §2.1).

    T = −μ_r F_n R ω̂, acting on particle i (j gets −T).  ``omega_dir`` is the angular
    velocity the torque opposes (the particle's own, or the relative one; see
    :class:`refdem.contact.submodels.CDTRolling`), ``R_roll`` the lever arm.
    """
    return -(mu_r * F_n * R_roll)[:, None] * unit_or_zero(omega_dir)


def epsd_stiffness(S_n, mu_r, R_star):
    """EPSD rolling stiffness k_r = 2.25 k_n μ_r² R*² (Ai et al. 2011, §2.3, model C).

    k_n is the normal contact stiffness: for the Hertz law its tangent S_n (Eq. 7) or its
    secant F_n/δ, which LIGGGHTS ``rolling_friction epsd`` uses (see EPSDRolling's options).
    """
    return 2.25 * S_n * mu_r**2 * R_star**2


def epsd_torque(M_spring, dtheta, k_r, mu_r, R_star, F_n, I_r, eta_r, omega_roll):
    """Elastic–plastic spring–dashpot rolling resistance (Ai et al. 2011, §2.3, model C).

    M_spring : (M, 3) stored spring torque, updated here by ΔM = −k_r Δθ_r.
    dtheta   : (M, 3) relative rolling rotation this step, ω_r Δt, torsion removed.
    |M_spring| ≤ M_max = μ_r R* F_n: beyond that the spring is truncated (full
    mobilisation, plastic rolling).
    Damping M_d = −C_r ω_r with C_r = 2 η_r √(I_r k_r), switched off at full mobilisation
    (their choice f = 0).

    Returns (total torque on i, new stored spring torque).
    """
    M_new = M_spring - k_r[:, None] * dtheta
    M_max = mu_r * R_star * np.abs(F_n)
    mag = norm(M_new)
    full = mag > M_max
    scale = np.where(full, M_max / np.where(mag > 0, mag, 1.0), 1.0)
    M_new = M_new * scale[:, None]
    C_r = 2.0 * eta_r * np.sqrt(I_r * k_r)
    M_damp = np.where(full[:, None], 0.0, -C_r[:, None] * omega_roll)
    return M_new + M_damp, M_new


# --------------------------------------------------------------------------- cohesion
def contact_area_pair(R_i, R_j, d):
    """Area π a² of the circle where two overlapping spheres intersect (exact lens geometry)."""
    x = (d * d + R_i * R_i - R_j * R_j) / (2.0 * d)
    return np.pi * np.maximum(R_i * R_i - x * x, 0.0)


def contact_area_wall(R_i, delta):
    """Area π a² of the circle where a sphere cuts a plane at overlap δ: π(R² − (R − δ)²)."""
    return np.pi * np.maximum(R_i * R_i - (R_i - delta) ** 2, 0.0)


def sjkr_force(cohesion_energy_density, area):
    """Simplified JKR cohesion F_c = k_c A, attractive (LIGGGHTS ``cohesion sjkr``)."""
    return cohesion_energy_density * area
