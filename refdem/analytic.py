"""Closed-form and independent reference solutions for validating a DEM engine.

Everything in this module is *independent* of the DEM engine in the rest of ``refdem``:
it imports only NumPy and SciPy, so a test that compares the engine with a function
here compares two separately written things.  Each function says where its formula
comes from.  All quantities are SI (m, kg, s, N, Pa, rad).

Conventions
-----------
* A contact is between body 1 and body 2; ``None`` for the second body's property
  means a rigid, fixed, flat wall (infinite radius, mass and modulus), in which case
  the wall's term simply drops out of the reduced ("effective") quantities.
* ``delta`` is the normal overlap (> 0 in contact) and ``v`` the *relative normal
  approach speed* at first touch (> 0).  For two spheres moving head-on at +-10 m/s
  the approach speed is 20 m/s.

Main sources
------------
* Johnson K.L. (1985) *Contact Mechanics*, Cambridge University Press, ch. 4 and 11
  (Hertz contact; elastic impact of spheres).
* Chung Y.C., Ooi J.Y. (2011) Benchmark tests for verifying discrete element
  modelling codes at particle impact level. *Granular Matter* 13:643-656.
* Antypov D., Elliott J.A. (2011) On an analytical solution for the damped Hertzian
  spring. *EPL* 94:50004.
* Schwager T., Poeschel T. (2007) Coefficient of restitution and linear-dashpot
  model revisited. *Granular Matter* 9:465-469.
* Thornton C., Cummins S.J., Cleary P.W. (2013) An investigation of the comparative
  behaviour of alternative contact force models during inelastic collisions.
  *Powder Technology* 233:30-46.
* Ai J., Chen J.-F., Rotter J.M., Ooi J.Y. (2011) Assessment of rolling resistance
  models in discrete element simulations. *Powder Technology* 206:269-282.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import integrate, special

__all__ = [
    "effective_modulus",
    "effective_shear_modulus",
    "effective_radius",
    "effective_mass",
    "hertz_time_constant",
    "hertz_impact",
    "beta_from_restitution",
    "damped_hertz_restitution",
    "damped_hertz_restitution_from_ratio",
    "thornton_damping_ratio",
    "rigid_sphere_wall_impact",
    "oblique_impact_gross_sliding",
    "rigid_sphere_sphere_impact",
    "rolling_with_constant_torque",
    "rayleigh_time",
]


# --------------------------------------------------------------------------------------
# Reduced (effective) quantities of a contact pair
# --------------------------------------------------------------------------------------
def _is_wall(x) -> bool:
    return x is None or (np.isscalar(x) and math.isinf(x))


def effective_modulus(E1, nu1, E2=None, nu2=None):
    """Effective Young's modulus E* of a Hertz contact.

    1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2      (Johnson 1985, Eq. 4.22)

    ``E2=None`` means a rigid wall: its compliance (1 - nu2^2)/E2 is zero and drops out,
    so E* = E1/(1 - nu1^2).
    """
    compliance = (1.0 - nu1**2) / E1
    if not _is_wall(E2):
        if nu2 is None:
            raise ValueError("nu2 is required when E2 is given")
        compliance = compliance + (1.0 - nu2**2) / E2
    return 1.0 / compliance


def effective_shear_modulus(E1, nu1, E2=None, nu2=None):
    """Effective shear modulus G* of a Mindlin (no-slip) tangential contact.

    1/G* = 2(2 - nu1)(1 + nu1)/E1 + 2(2 - nu2)(1 + nu2)/E2

    which is the same as (2 - nu1)/G1 + (2 - nu2)/G2 with G = E/(2(1 + nu)) (Mindlin
    1949; the form used in LIGGGHTS ``tangential_model history`` and EDEM, and in the
    project's DESIGN.md).  The tangential stiffness is then S_t = 8 G* sqrt(R* delta).
    ``E2=None`` means a rigid wall: the second term drops out.
    """
    compliance = 2.0 * (2.0 - nu1) * (1.0 + nu1) / E1
    if not _is_wall(E2):
        if nu2 is None:
            raise ValueError("nu2 is required when E2 is given")
        compliance = compliance + 2.0 * (2.0 - nu2) * (1.0 + nu2) / E2
    return 1.0 / compliance


def effective_radius(R1, R2=None):
    """Effective radius R* = R1 R2/(R1 + R2), i.e. 1/R* = 1/R1 + 1/R2.

    ``R2=None`` (or inf) is a flat wall, for which R* = R1.
    """
    if _is_wall(R2):
        return R1
    return R1 * R2 / (R1 + R2)


def effective_mass(m1, m2=None):
    """Effective (reduced) mass m* = m1 m2/(m1 + m2).

    ``m2=None`` (or inf) is an immovable wall, for which m* = m1.
    """
    if _is_wall(m2):
        return m1
    return m1 * m2 / (m1 + m2)


# --------------------------------------------------------------------------------------
# Elastic Hertz impact
# --------------------------------------------------------------------------------------
def hertz_time_constant() -> float:
    """The constant 2 * integral_0^1 (1 - x^{5/2})^{-1/2} dx  (about 2.9433).

    It converts the peak overlap into the contact duration of an elastic Hertz impact,
    t_c = constant * delta_max / v (Johnson 1985, Eq. 11.24).  Derivation for a student:
    energy conservation during the impact gives
        (1/2) m* (d delta/dt)^2 + (8/15) E* sqrt(R*) delta^{5/2} = (1/2) m* v^2,
    so d delta/dt = v sqrt(1 - (delta/delta_max)^{5/2}); the time to reach delta_max is
    (delta_max/v) * integral_0^1 dx / sqrt(1 - x^{5/2}), and the rebound takes as long.

    The integrand is singular (integrably, like (1 - x)^{-1/2}) at x = 1, so it is
    integrated with QUADPACK's algebraic weight (1 - x)^{-1/2} and the smooth remainder
    sqrt((1 - x)/(1 - x^{5/2})).  (Its exact value is 2 sqrt(pi) Gamma(7/5)/Gamma(9/10),
    which the tests check.)
    """
    def smooth(x):
        if x >= 1.0:                      # limit (1-x)/(1-x^{5/2}) -> 2/5 at x = 1
            return math.sqrt(0.4)
        return math.sqrt((1.0 - x) / (1.0 - x**2.5))

    value, _err = integrate.quad(smooth, 0.0, 1.0, weight="alg", wvar=(0.0, -0.5),
                                 epsabs=1e-14, epsrel=1e-13)
    return 2.0 * value


_HERTZ_TC_CONSTANT = hertz_time_constant()


def hertz_impact(E_star, R_star, m_star, v):
    """Peak overlap, peak force and duration of an elastic (e = 1) Hertz impact.

    Johnson (1985) section 11.4; Chung & Ooi (2011) tests 1 and 2:
        delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^{2/5}
        F_max     = (4/3) E* sqrt(R*) delta_max^{3/2}
        t_c       = 2.9433 delta_max / v   (= 2.8683 (m*^2/(R* E*^2 v))^{1/5})
    where v is the relative normal approach speed.  The constant 2.9433 is computed by
    :func:`hertz_time_constant`, not typed in.

    Returns a dict with keys ``max_overlap`` (m), ``max_normal_force`` (N) and
    ``contact_duration`` (s).
    """
    max_overlap = (15.0 * m_star * v**2 / (16.0 * E_star * np.sqrt(R_star))) ** 0.4
    max_force = 4.0 / 3.0 * E_star * np.sqrt(R_star) * max_overlap**1.5
    duration = _HERTZ_TC_CONSTANT * max_overlap / v
    return {"max_overlap": max_overlap, "max_normal_force": max_force,
            "contact_duration": duration}


# --------------------------------------------------------------------------------------
# Damped Hertz contact: restitution
# --------------------------------------------------------------------------------------
def beta_from_restitution(e):
    """Damping parameter beta = ln e / sqrt(ln^2 e + pi^2)  (beta in [-1, 0]).

    This is the damping ratio of a *linear* spring-dashpot whose restitution is e
    (Tsuji et al. 1992; used by LIGGGHTS ``gran_model_hertz``, EDEM and Yade's
    HertzMindlin).  It is negative for e < 1; e = 0 gives -1, e = 1 gives 0.
    """
    e = np.asarray(e, dtype=float)
    if np.any((e < 0.0) | (e > 1.0)):
        raise ValueError("restitution must lie in [0, 1]")
    with np.errstate(divide="ignore", invalid="ignore"):
        ln_e = np.log(e)
        beta = np.where(e == 0.0, -1.0, ln_e / np.sqrt(ln_e**2 + np.pi**2))
    return float(beta) if beta.ndim == 0 else beta


def damped_hertz_restitution_from_ratio(zeta, limit_force, v=1.0, E_star=1e9,
                                        R_star=1e-3, m_star=1e-5, method="DOP853"):
    """Normal restitution of a Hertz spring with the dashpot c_n = 2 zeta sqrt(S_n m*).

    The equation of motion of the overlap delta(t) is integrated in SI units with
    ``scipy.integrate.solve_ivp`` (rtol = 1e-10):

        m* delta'' = -F,   F = (4/3) E* sqrt(R*) delta^{3/2} + c_n(delta) delta',
        c_n = 2 zeta sqrt(S_n m*),   S_n = 2 E* sqrt(R* delta),

    from delta = 0, delta' = v (approach) until the particles separate.  F > 0 is a
    repulsion.  During the rebound delta' < 0, so the dashpot term is negative and the
    total force can become attractive near the end of the contact (the dashpot grows
    like delta^{1/4}, the spring like delta^{3/2}, so close to delta = 0 the dashpot
    always wins).

    ``limit_force=False``: F may turn attractive; the contact ends when delta returns to
    0 (terminal event), and e = -delta'_end / v.

    ``limit_force=True``: the force is clipped, F = max(0, F).  Once the unclipped force
    reaches zero during the rebound (terminal event on F = 0 with delta' < 0) the
    clipped force stays zero: with F = 0 the velocity is constant, delta keeps falling,
    and the ratio spring/dashpot ~ delta^{5/4} only falls further, so the force never
    becomes repulsive again.  The particles therefore fly apart freely from that moment
    and e = -delta'(F = 0) / v.  Ending the integration at the kink of max(0, .) also
    keeps the integrator away from a discontinuous right-hand side.

    Returns the achieved restitution (float).
    """
    k = 4.0 / 3.0 * E_star * math.sqrt(R_star)

    def force(d, dd):
        d = max(d, 0.0)
        s_n = 2.0 * E_star * math.sqrt(R_star * d)
        return k * d**1.5 + 2.0 * zeta * math.sqrt(s_n * m_star) * dd

    def rhs(_t, y):
        return [y[1], -force(y[0], y[1]) / m_star]

    def separated(_t, y):                 # delta back to 0 from above
        return y[0]
    separated.terminal = True
    separated.direction = -1

    def force_zero(_t, y):                # the total force becomes attractive
        return force(y[0], y[1]) if y[1] < 0.0 else 1.0
    force_zero.terminal = True
    force_zero.direction = -1

    scale = hertz_impact(E_star, R_star, m_star, v)
    d_max, t_c = scale["max_overlap"], scale["contact_duration"]
    events = [separated, force_zero] if limit_force else [separated]
    sol = integrate.solve_ivp(rhs, (0.0, 20.0 * t_c), [0.0, float(v)], method=method,
                              rtol=1e-10, atol=[1e-13 * d_max, 1e-13 * v],
                              events=events)
    for y_ev in sol.y_events:
        if len(y_ev):
            return float(-y_ev[0][1] / v)
    # No separation: over-damped to rest inside the contact (only possible for e = 0).
    return 0.0


def damped_hertz_restitution(e, limit_force, v=1.0, E_star=1e9, R_star=1e-3,
                             m_star=1e-5):
    """Achieved normal restitution of the Hertz + beta-dashpot contact of DEM codes.

    The dashpot is the one of LIGGGHTS ``gran_model_hertz``, EDEM and Yade (and of the
    project's DESIGN.md):

        F_d = -gamma_n delta',  gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*) >= 0,
        beta = ln e / sqrt(ln^2 e + pi^2)   (:func:`beta_from_restitution`),

    i.e. damping ratio zeta = -sqrt(5/6) beta in
    :func:`damped_hertz_restitution_from_ratio`, which integrates the motion (see there).
    (Written with the sign of the sources, F_d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n, the
    force opposes the approach velocity because beta <= 0.)

    ``limit_force=False`` (LIGGGHTS's default): the achieved e equals the input e for
    every impact speed -- the damped Hertz oscillator maps exactly onto a linear one
    (Antypov & Elliott 2011).  ``limit_force=True`` (total force clipped to >= 0): the
    achieved e is higher than the input, most for small e (Schwager & Poeschel 2007;
    Thornton et al. 2013).  In both cases dimensional analysis shows the result depends
    on e only: scaling delta by delta_max and t by delta_max/v removes v, E*, R*, m*.
    """
    zeta = -math.sqrt(5.0 / 6.0) * beta_from_restitution(e)
    return damped_hertz_restitution_from_ratio(zeta, limit_force, v=v, E_star=E_star,
                                               R_star=R_star, m_star=m_star)


_THORNTON_H = (-6.918798, -16.41105, 146.8049, -796.4559, 2928.711, -7206.864,
               11494.29, -11342.18, 6276.757, -1489.915)


def thornton_damping_ratio(e):
    """Damping ratio that gives restitution e when the force is clipped to >= 0.

    Thornton, Cummins & Cleary (2013), Powder Technol. 233:30-46, fit for the Hertz
    spring with dashpot c_n = 2 gamma sqrt(m* S_n) and F >= 0:
        alpha = sum_{k=1..10} h_k e^k,  gamma = sqrt(1/(1 - (1+e)^2 exp(alpha)) - 1).
    Use it with :func:`damped_hertz_restitution_from_ratio` (``limit_force=True``).  The
    fit holds to a few 1e-4 for e = 0.1-0.9 and degrades towards e = 1.
    """
    alpha = sum(h * e ** (k + 1) for k, h in enumerate(_THORNTON_H))
    return math.sqrt(1.0 / (1.0 - (1.0 + e) ** 2 * math.exp(alpha)) - 1.0)


# --------------------------------------------------------------------------------------
# Oblique impact of a solid sphere on a rigid wall (rigid-body impulse theory)
# --------------------------------------------------------------------------------------
def rigid_sphere_wall_impact(e, mu, v_n, v_t, omega, R):
    """Rigid-body impulse solution of a solid sphere hitting a fixed flat wall.

    Coulomb friction, normal restitution e, no tangential compliance (Brach 1991; the
    rigid-body theory against which Chung & Ooi 2011 tests 4-6 state their gross-sliding
    results).  Frame: wall normal n points into the sphere; x is the tangential axis.

    Inputs: ``v_n`` > 0 approach speed, ``v_t`` centre tangential velocity, ``omega``
    spin about y = n x x (positive is the rolling sense for positive v_t: a sphere
    rolling without slip has v_t = R omega), ``R`` radius.

    The contact point slips with u = v_t - R omega.  A normal impulse J_n = m(1+e)v_n
    acts; the friction impulse J_t (along x) changes v_t by J_t/m and omega by
    -(5/2) J_t/(m R) (I = (2/5) m R^2), hence u by (7/2) J_t/m.
      * gross sliding, |u| >= (7/2) mu (1+e) v_n: J_t = -sign(u) mu J_n; the contact
        slides during the whole impact;
      * otherwise the slip is stopped (u' = 0, J_t = -(2/7) m u): the rigid-body
        "sticking" limit.  A compliant (Mindlin) contact does not give this; below gross
        sliding there is no closed form (Maw, Barber & Fawcett 1976).

    Returns a dict: ``v_n`` (rebound normal speed, > 0 away from the wall), ``v_t``,
    ``omega``, ``slip`` (u before) and ``slip_after`` (u'), ``sliding`` (bool).
    """
    u = v_t - R * omega
    threshold = 3.5 * mu * (1.0 + e) * v_n
    sliding = abs(u) >= threshold
    if sliding:
        jt = -np.sign(u) * mu * (1.0 + e) * v_n          # J_t / m
    else:
        jt = -u / 3.5
    v_t_after = v_t + jt
    omega_after = omega - 2.5 * jt / R
    return {"v_n": e * v_n, "v_t": v_t_after, "omega": omega_after, "slip": u,
            "slip_after": v_t_after - R * omega_after, "sliding": bool(sliding)}


def oblique_impact_gross_sliding(e, mu, angle_deg, v, R):
    """Chung & Ooi (2011) test 4: oblique impact of a non-spinning sphere on a wall.

    Incident speed |v| at angle theta from the wall normal (tan theta = v_t/v_n,
    v_n = |v| cos theta).  In gross sliding, tan theta >= 3.5 mu (1+e), rigid-body
    impulse theory (:func:`rigid_sphere_wall_impact`) gives
        tangential restitution  e_t = v_t'/v_t = 1 - mu (1+e)/tan theta
        rebound spin            |omega'| = 2.5 mu (1+e) v_n / R   (rolling sense)
        rebound angle           tan theta_r = (tan theta - 3.5 mu (1+e)) / e,
    theta_r measured from the normal, of the *contact-point* rebound velocity (as in
    Chung & Ooi and Kratos' Chung_Ooi_class: (v_t' - R omega') / v_n').

    Returns a dict with ``tangential_restitution``, ``rebound_angular_velocity``
    (rad/s, magnitude), ``rebound_angle_deg`` and ``sliding``.  When not sliding the
    three values are NaN: there is no closed form there (see
    :func:`rigid_sphere_wall_impact` for the rigid sticking limit).
    """
    theta = math.radians(angle_deg)
    tan_t = math.tan(theta)
    sliding = tan_t >= 3.5 * mu * (1.0 + e)
    if not sliding:
        nan = float("nan")
        return {"tangential_restitution": nan, "rebound_angular_velocity": nan,
                "rebound_angle_deg": nan, "sliding": False}
    v_n = v * math.cos(theta)
    return {
        "tangential_restitution": 1.0 - mu * (1.0 + e) / tan_t,
        "rebound_angular_velocity": 2.5 * mu * (1.0 + e) * v_n / R,
        "rebound_angle_deg": math.degrees(math.atan((tan_t - 3.5 * mu * (1.0 + e)) / e)),
        "sliding": True,
    }


def rigid_sphere_sphere_impact(e, mu, v_n, v_t, omega1, omega2, R1, R2, m1, m2):
    """Rigid-body impulse solution of two solid spheres colliding (Chung & Ooi 2011 tests 7, 8).

    The same theory as :func:`rigid_sphere_wall_impact` (Brach 1991), for two free bodies.
    Frame: n = +z points from sphere 2 to sphere 1, x is the tangential axis, spins are
    about y = n × x.  Inputs: ``v_n`` > 0 the relative normal approach speed, ``v_t`` the
    relative centre velocity (1 − 2) along x, ``omega1``, ``omega2`` spins about y (rad/s),
    radii and masses (I_i = (2/5) m_i R_i², solid spheres).

    Derivation.  Sphere 1's contact point is at −R1 n from its centre, sphere 2's at +R2 n,
    so the contact-point slip (1 relative to 2, along x) is u = v_t − (R1 ω1 + R2 ω2).  A
    normal impulse J_n = m*(1+e) v_n (m* = m1 m2/(m1+m2)) and a tangential impulse J_t along
    +x act on sphere 1 (−J_t on sphere 2).  The torque of J_t about each centre is
    (−R1 n) × (J_t x) = −R1 J_t y on sphere 1 and (R2 n) × (−J_t x) = −R2 J_t y on sphere 2:
        Δv_t = J_t/m*,   Δω1 = −R1 J_t/I1 = −(5/2) J_t/(m1 R1),   Δω2 = −(5/2) J_t/(m2 R2),
        Δu  = J_t/m* + (5/2) J_t/m1 + (5/2) J_t/m2 = (7/2) J_t/m*.
    This is the wall result with m replaced by m*: gross sliding when
    |u| ≥ (7/2) μ (1+e) v_n, with J_t = −sign(u) μ J_n; otherwise the rigid "sticking"
    limit u' = 0, J_t = −(2/7) m* u (no closed form for a compliant contact there).
    For m2, R2 → ∞ it is :func:`rigid_sphere_wall_impact`.

    Returns a dict: ``v_n`` (relative rebound normal speed, e v_n), ``v_t`` (relative
    tangential velocity after), ``omega1``, ``omega2``, ``slip`` (u), ``slip_after`` (u'),
    ``sliding`` (bool).
    """
    for name, val in (("R1", R1), ("R2", R2), ("m1", m1), ("m2", m2), ("v_n", v_n)):
        if not val > 0:
            raise ValueError(f"{name} must be > 0, got {val}")
    m_star = m1 * m2 / (m1 + m2)
    u = v_t - (R1 * omega1 + R2 * omega2)
    sliding = abs(u) >= 3.5 * mu * (1.0 + e) * v_n
    jt = -np.sign(u) * mu * m_star * (1.0 + e) * v_n if sliding else -m_star * u / 3.5
    v_t_after = v_t + jt / m_star
    omega1_after = omega1 - 2.5 * jt / (m1 * R1)
    omega2_after = omega2 - 2.5 * jt / (m2 * R2)
    return {"v_n": e * v_n, "v_t": float(v_t_after), "omega1": float(omega1_after),
            "omega2": float(omega2_after), "slip": float(u),
            "slip_after": float(v_t_after - R1 * omega1_after - R2 * omega2_after),
            "sliding": bool(sliding)}


# --------------------------------------------------------------------------------------
# Rolling resistance and time step
# --------------------------------------------------------------------------------------
def rolling_with_constant_torque(mu_r, v0, g=9.81):
    """A solid sphere rolling (no slip) on a level plane under a constant rolling torque.

    Ai, Chen, Rotter & Ooi (2011) model A: M_r = mu_r R F_n against the rolling sense,
    F_n = m g.  With the no-slip constraint v = R omega, the torque M_r and the friction
    force decelerate the sphere at a = M_r R/(I + m R^2) = (5/7) mu_r g
    (I = (2/5) m R^2).  It stops after t = v0/a = 7 v0/(5 mu_r g) having travelled
    s = v0^2/(2a) = 7 v0^2/(10 mu_r g).

    Returns a dict with ``deceleration`` (m/s^2), ``stop_time`` (s), ``stop_distance`` (m).
    """
    a = 5.0 / 7.0 * mu_r * g
    return {"deceleration": a, "stop_time": 7.0 * v0 / (5.0 * mu_r * g),
            "stop_distance": 7.0 * v0**2 / (10.0 * mu_r * g)}


def rayleigh_time(radius, density, shear_modulus, poisson_ratio):
    """Rayleigh-wave time T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766).

    The time a Rayleigh wave takes to travel a distance pi R (the factor
    0.1631 nu + 0.8766 is a fit to the Rayleigh-wave speed in units of the shear-wave
    speed sqrt(G/rho)); as commonly cited from Li, Xu & Thornton (2005) Powder Technol.
    160:219-228.  DEM codes take a fraction of it (often 20-30 %) as the time step; this
    is the form LIGGGHTS checks and the calibration paper uses (22 %).
    """
    return math.pi * radius * math.sqrt(density / shear_modulus) / (
        0.1631 * poisson_ratio + 0.8766)
