"""JKR adhesion (Johnson, Kendall & Roberts 1971): the cohesion sub-model ``cohesion="jkr"``.

Two elastic spheres whose surfaces attract each other (work of adhesion w, J/m²) touch over
a circle of radius a larger than Hertz's, and stay stuck after the centres have moved apart
past first touch: the contact keeps a *neck* until the pull-off separation.

Equations (Johnson, *Contact Mechanics*, 1985, §5.5, Eqs. 5.79–5.82 in the notation here;
Maugis, *Contact, Adhesion and Rupture of Elastic Solids*, 2000, §4; Marshall 2009,
J. Comput. Phys. 228:1541, §2; LAMMPS ``pair granular`` docs, normal model ``jkr``), with
R* and E* the effective radius and modulus of paper Eqs. (3)–(4):

* overlap as a function of the contact radius: δ(a) = a²/R* − √(2π w a / E*)
* normal force (positive = repulsive):         F(a) = 4 E* a³/(3 R*) − √(8π w E* a³)
* radius at zero load:                        a0³ = 9π w R*²/(2 E*)
* pull-off force (the largest pull a contact can hold, under load control, at
  a_c = a0/4^{1/3}):                          F_po = 3/2 π w R*
* the neck breaks where dδ/da = 0 (displacement control, the rule for colliding
  particles; Johnson 1985 §5.5, Marshall 2009): a_f = a0/6^{2/3},
                                              δ_c = −a0²/(2·6^{1/3} R*)

The convention: ``work_of_adhesion`` is w = Δγ = γ_i + γ_j − γ_ij (JKR's "γ" in their
P_c = −3/2 π γ R is this w).  For two surfaces of one material w = 2γ with γ the surface
energy; LAMMPS's ``jkr`` coefficient is that γ (its F_pulloff = 3π γ R* = 3/2 π w R*).

How it sits in the contract (:mod:`refdem.contact.submodels`): the normal sub-model (Hertz)
gives F_el = 4/3 E* √R* δ^{3/2} (0 for δ ≤ 0); this law adds the attraction
F_cohesion = F_el − F(a(δ)), so that the total normal force is the JKR force plus the
normal dashpot; it declares ``beyond_contact`` with the reach −δ_c, so a contact formed at
δ = 0 lasts (with its history) until δ < δ_c: pull-off hysteresis; and it shifts the
critical normal force of the Coulomb limits to F_ncrit = |F_ne + 2 F_po| with
F_ne = F_el − F_cohesion (LAMMPS GranSubModNormalJKR::set_fncrit); and it gives the Mindlin
spring its contact radius, S_t = 8 G* a (LAMMPS: tangential mindlin with the JKR radius),
so a neck resists sliding.  The normal dashpot and the EPSD rolling spring keep the Hertz
stiffness S_n = 2E*√(R*δ): zero in the neck.

a(δ) in closed form: with x = √a, δ(a) is the quartic x⁴ − R*√c x − R*δ = 0, c = 2πw/E*.
Ferrari's resolvent cubic m³ + R*δ m − R*² c/8 = 0 gives the largest real root
x = (√(2m) + √(2R*√c/√(2m) − 2m))/2, the stable JKR branch; m is its largest real root,
from Cardano's formula when the cubic has one real root, the trigonometric (Viète) form
when it has three (only at δ < 0).

The kernels are written once with :mod:`refdem.contact.scalar` primitives: the reference
evaluates them on arrays, the numba backend compiles them (``scalar_force``/``scalar_reach``).
"""
from __future__ import annotations

import math

import numpy as np

from refdem.contact.coefficients import Coefficient
from refdem.contact.scalar import acos, cbrt, clip_unit, cos, select
from refdem.contact.submodels import ScalarCohesion, register

PI = math.pi
CBRT_4 = 4.0 ** (1.0 / 3.0)
CBRT_6 = 6.0 ** (1.0 / 3.0)


def contact_radius(delta, R_star, E_star, w):
    """JKR contact radius a(δ) on the stable branch (module docstring), m."""
    c = 2.0 * PI * w / E_star                      # √(2π w a/E*) = √(c a)
    P = R_star * delta                             # resolvent cubic m³ + P m + Q = 0
    Q = -0.125 * R_star * R_star * c
    p3 = P / 3.0
    D = 0.25 * Q * Q + p3 * p3 * p3
    # one real root (D ≥ 0): Cardano, m = u + v with v = −P/(3u); for P > 0 written as
    # −Q/(u² − uv + v²), which avoids the cancellation of u + v when δ ≫ the adhesion range
    u = cbrt(-0.5 * Q + np.sqrt(np.maximum(D, 0.0)))
    v = -P / (3.0 * u)
    m_one = select(P > 0.0, -Q / (u * u + P / 3.0 + v * v), u + v)
    # three real roots (D < 0, so P < 0): the largest is 2√(−P/3) cos(⅓ arccos(...))
    Pn = select(P < 0.0, P, -1.0)                  # keeps the unused branch finite
    r = np.sqrt(-Pn / 3.0)
    m_three = 2.0 * r * cos(acos(clip_unit((1.5 * Q / Pn) / r)) / 3.0)
    m = select(D >= 0.0, m_one, m_three)
    s = np.sqrt(2.0 * m)
    x = 0.5 * (s + np.sqrt(np.maximum(2.0 * R_star * np.sqrt(c) / s - 2.0 * m, 0.0)))
    return x * x


def normal_force(a, R_star, E_star, w):
    """F(a) = 4E* a³/(3R*) − √(8π w E* a³), N (positive = repulsive)."""
    a3 = a * a * a
    return (4.0 / 3.0) * E_star * a3 / R_star - np.sqrt(8.0 * PI * w * E_star * a3)


def pulloff_force(R_star, w):
    """F_po = 3/2 π w R*, N (JKR 1971; Johnson 1985 Eq. 5.82)."""
    return 1.5 * PI * w * R_star


def zero_load_radius(R_star, E_star, w):
    """a0 = (9π w R*²/(2E*))^{1/3}, m (Johnson 1985 §5.5)."""
    return cbrt(4.5 * PI * w * R_star * R_star / E_star)


def scalar_force(delta, dist, R_i, R_j, R_star, E_star, is_wall, F_el, w, breakage):
    """(F_cohesion, F_ncrit shift, contact radius) of one contact or of arrays of them.

    F_cohesion = F_el − F(a(δ)) (attractive magnitude); shift = 2 F_po − F_cohesion, so that
    F_el + shift = F_ne + 2 F_po (LAMMPS set_fncrit); a the JKR contact radius, which the
    Mindlin stiffness 8 G* a uses.  ``breakage`` only matters for the reach."""
    a = contact_radius(delta, R_star, E_star, w)
    F_coh = F_el - normal_force(a, R_star, E_star, w)
    return F_coh, 2.0 * pulloff_force(R_star, w) - F_coh, a


def scalar_reach(R_star, E_star, w, breakage):
    """The separation −δ at which a JKR neck breaks, m.

    breakage 0 ("displacement"): −δ_c = a0²/(2·6^{1/3} R*), where dδ/da = 0;
    breakage 1 ("force", LAMMPS GSMNormalJKR::touch): −δ(a_c) with a_c = a0/4^{1/3}, the
    contact radius at the largest pull (the neck breaks earlier)."""
    a0 = zero_load_radius(R_star, E_star, w)
    disp = a0 * a0 / (2.0 * CBRT_6 * R_star)
    a_c = a0 / CBRT_4
    force = np.sqrt(2.0 * PI * w * a_c / E_star) - a_c * a_c / R_star
    return select(breakage > 0.5, force, disp)


@register
class JKRCohesion(ScalarCohesion):
    """JKR adhesion with pull-off hysteresis (see :mod:`refdem.contact.jkr`).

    Coefficient ``work_of_adhesion`` w (J/m², in ``PairProperties.extra``).  Option
    ``breakage``: ``"displacement"`` — the neck breaks at δ_c = −a0²/(2·6^{1/3} R*)
    (Johnson 1985 §5.5; Marshall 2009); ``"force"`` — at the separation of the largest
    pull, a_c = a0/4^{1/3} (LAMMPS ``pair granular`` jkr).
    """

    slot, name = "cohesion", "jkr"
    own_coefficients = {"work_of_adhesion": Coefficient(
        "work_of_adhesion", "J/m²", "JKR work of adhesion w = γ_i + γ_j − γ_ij (2γ for one material)",
        lo=0.0, lo_open=True)}
    requires = {"normal": ("hertz",)}
    options = {"breakage": ("displacement", "force")}
    beyond_contact = True
    scalar_force = staticmethod(scalar_force)
    scalar_reach = staticmethod(scalar_reach)
