"""Moving walls (refdem.kinematics.WallMotion) against closed forms, on every backend that
declares ``wall:moving``.

Each test states its closed form in its docstring; each tolerance is about ten times the
error measured on the reference (the measured value is written beside it).  The scenes are a
single sphere, so the reference runs each in a few seconds.

Materials: a soft soil sphere (G = 1 MPa, so the time step is large) on stainless steel.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import refdem
from conftest import require
from refdem import Cone, Cylinder, Disc, Plane, WallMotion
from refdem.simulation import Particles, Record, Simulation, StopRule

SOIL, STEEL = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL


def _mass(R):
    return 4.0 / 3.0 * math.pi * R**3 * SOIL.density


def _hertz_overlap(F, R):
    """Overlap of a sphere (radius R) pressed on a flat wall by F: F = 4/3 E* √R δ^{3/2}
    (Hertz; the wall's R = ∞ so R* = R)."""
    comp = (1 - SOIL.poisson_ratio**2) / SOIL.youngs_modulus + (1 - STEEL.poisson_ratio**2) / STEEL.youngs_modulus
    return (3.0 * F * comp / (4.0 * math.sqrt(R))) ** (2.0 / 3.0)


def _sim(model, props, x, R, walls, max_time, v=None, gravity=(0.0, 0.0, -9.81), dt_fraction=0.2,
         every=1):
    return Simulation(
        materials=[SOIL, STEEL],
        pairs=refdem.PairTable({(SOIL.name, STEEL.name): props, (SOIL.name, SOIL.name): props}),
        model=model, particles=Particles(x=[x], radius=R, material=SOIL.name, v=None if v is None else [v]),
        walls=walls, gravity=gravity, dt_fraction=dt_fraction, stop=StopRule(max_time=max_time),
        record=Record(every=every, fields=("x", "v", "omega")))


def _run(backend, sim):
    require(backend, sim)
    return refdem.get_backend(backend).run(sim)


# --------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("make", [
    lambda m: Disc(STEEL, center=(0.01, -0.02, 0.03), normal=(0.2, 0.1, 1.0), radius=0.05, motion=m),
    lambda m: Cylinder(STEEL, base=(0.0, 0.01, -0.02), axis=(1.0, 0.3, 0.2), radius=0.04, height=0.1, motion=m),
    lambda m: Cone(STEEL, base=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), radius_bottom=0.02, radius_top=0.08,
                   height=0.1, motion=m),
    lambda m: Plane(STEEL, point=(0.0, 0.0, 0.01), normal=(0.1, -0.3, 1.0), motion=m),
], ids=["disc", "cylinder", "cone", "plane"])
def test_translating_wall_moves_with_its_window(make):
    """contact(x, r, t) is the contact of the wall at rest displaced by V·clip(t − start, 0,
    stop − start): still before start, moving linearly inside the window, parked after stop."""
    V = np.array([0.3, -0.2, 0.5])
    motion = WallMotion(velocity=tuple(V), start=0.1, stop=0.3)
    moving, still = make(motion), make(None)
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.1, 0.15, (50, 3))
    r = rng.uniform(0.001, 0.01, 50)
    for t, shift in ((0.0, 0.0), (0.1, 0.0), (0.2, 0.1), (0.3, 0.2), (1.7, 0.2)):
        d_m, n_m = moving.contact(x, r, t)
        d_s, n_s = still.contact(x - shift * V, r)   # the same as moving the wall by +shift·V
        np.testing.assert_allclose(d_m, d_s, rtol=0, atol=1e-15)
        np.testing.assert_allclose(n_m, n_s, rtol=0, atol=1e-12)
        d_a, n_a = moving.at_time(t).contact(x, r)
        np.testing.assert_allclose(d_a, d_m, rtol=0, atol=1e-15)
        expect_v = V if 0.1 <= t < 0.3 else np.zeros(3)
        np.testing.assert_array_equal(moving.surface_velocity(x[:3], t), np.tile(expect_v, (3, 1)))
    assert moving.with_motion(None).motion is None and moving.with_motion(motion).motion == motion


def test_spinning_cylinder_surface_velocity_is_rigid_rotation():
    """v(p) = Ω â × (p − a): tangential, |v| = Ω ρ on the shell, ω = Ω â; the spin stops at stop."""
    Om, Rc = 2.5, 0.04
    cyl = Cylinder(STEEL, base=(0.1, 0.0, 0.0), axis=(0, 1, 0), radius=Rc, height=0.2,
                   motion=WallMotion(velocity=(0.0, 0.0, 0.1), angular_velocity=Om, stop=1.0))
    ang = np.linspace(0, 2 * np.pi, 7)
    t = 0.5
    p = np.stack([0.1 + Rc * np.cos(ang), np.full(7, 0.05), 0.05 + Rc * np.sin(ang)], axis=1)
    v = cyl.surface_velocity(p, t) - np.array([0.0, 0.0, 0.1])
    radial = p - np.array([0.1, 0.05, 0.05])
    np.testing.assert_allclose(np.einsum("ij,ij->i", v, radial), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), Om * Rc, rtol=1e-14)
    np.testing.assert_allclose(np.cross(radial, v)[:, 1], Om * Rc**2, rtol=1e-14)  # right-hand rule about +y
    np.testing.assert_array_equal(cyl.angular_velocity_vector(t), [0.0, Om, 0.0])
    np.testing.assert_array_equal(cyl.angular_velocity_vector(1.0), [0.0, 0.0, 0.0])


def test_bad_motion_fails_early():
    for bad in (dict(velocity=(0.0, math.nan, 0.0)), dict(velocity=(1.0, 2.0)), dict(start=-0.1),
                dict(start=0.5, stop=0.5), dict(angular_velocity=math.inf), dict(stop=math.nan)):
        with pytest.raises(refdem.InvalidParameterError):
            WallMotion(**bad)
    with pytest.raises(refdem.InvalidParameterError, match="Plane 'floor': a Plane cannot spin"):
        Plane(STEEL, name="floor", motion=WallMotion(angular_velocity=1.0))
    with pytest.raises(refdem.InvalidParameterError, match="motion must be a refdem.WallMotion"):
        Disc(STEEL, motion=(0.0, 0.0, 1.0))


def test_features_name_moving_walls():
    props = refdem.PairProperties()
    still = _sim(refdem.ContactModel(), props, (0, 0, 0.01), 0.005, [Plane(STEEL)], 0.01)
    moving = _sim(refdem.ContactModel(), props, (0, 0, 0.01), 0.005,
                  [Plane(STEEL, motion=WallMotion(velocity=(1.0, 0, 0)))], 0.01)
    assert "wall:moving" not in still.features() and "wall:moving" in moving.features()


# --------------------------------------------------------------------------- (a) moving plate
def test_sphere_on_translating_plate_reaches_two_sevenths(backend, model_for):
    """A sphere set down at rest on a plate that slides at V (friction μ, no rolling friction).

    Sliding phase: the plate's surface moves at V under the sphere, so kinetic friction μ m g
    points along +V.  It accelerates the centre, v = μ g t, and its torque about the centre,
    of lever arm ℓ (the contact point), spins the sphere backwards, ω = −(μ m g ℓ / I) t with
    I = 2/5 m R².  The contact point of the sphere moves at u = v + |ω| ℓ
    = μ g t (1 + 5/2 ℓ²/R²).  Slip ends when u = V:

        t* = V / (μ g (1 + 5/2 ℓ²/R²)),   v* = μ g t* = V / (1 + 5/2 ℓ²/R²),

    and with ℓ = R (a rigid sphere) the textbook values t* = 2V/(7μg), v* = 2V/7.  Afterwards
    the sphere rolls without slip on the uniformly moving plate: no force, v stays v*.
    The engine's lever arm is ℓ = R − δ/2 (δ: the static Hertz overlap), which changes v* by
    1.4e-3 here, so the exact form is checked, and the textbook form within 1 %.

    The plate's motion starts at t = 0 with the contact sticking (ξ = 0) and a slip speed V,
    so in the paper's/LIGGGHTS' tangential law (the dashpot added after the Coulomb test while
    the spring is below the cap) the first step carries a dashpot force γ_t V ≫ μ F_n: an
    impulse that advances the clock by ≈ 25 steps (measured with e = 0.5).  e = 1 (no
    dashpots) keeps that artefact of an impulsive start out of this check of the kinematics;
    the post-slip tangential oscillation it leaves undamped (±1.5 %) is averaged out.
    """
    R, V, mu, g = 0.005, 0.5, 0.4, 9.81
    props = refdem.PairProperties(restitution=1.0, friction=mu)
    d0 = _hertz_overlap(_mass(R) * g, R)
    t_text = 2.0 * V / (7.0 * mu * g)
    sim = _sim(model_for(), props, (0.0, 0.0, R - d0), R,
               [Plane(STEEL, name="plate", motion=WallMotion(velocity=(V, 0.0, 0.0)))], 2.0 * t_text,
               dt_fraction=0.1)
    res = _run(backend, sim)
    t, v, w = res.times, res.stacked("v")[:, 0], res.stacked("omega")[:, 0]
    lever = R - 0.5 * d0
    slip = v[:, 0] - w[:, 1] * lever - V        # the sphere's contact point relative to the plate
    k = int(np.flatnonzero(slip >= 0.0)[0])
    t_stick = t[k - 1] + (t[k] - t[k - 1]) * (-slip[k - 1]) / (slip[k] - slip[k - 1])
    factor = 1.0 + 2.5 * (lever / R) ** 2
    t_exact, v_exact = V / (mu * g * factor), V / factor
    v_late = float(v[t > 1.5 * t_text, 0].mean())
    assert abs(t_stick / t_exact - 1) < 3e-3, (t_stick, t_exact)      # measured 3.3e-4
    assert abs(v_late / v_exact - 1) < 3e-3, (v_late, v_exact)        # measured −2.9e-4
    assert abs(t_stick / t_text - 1) < 0.01 and abs(v_late / (2 * V / 7) - 1) < 0.01  # the 1 %
    sliding = (t > 0.2 * t_text) & (t < 0.8 * t_text)
    accel = np.polyfit(t[sliding], v[sliding, 0], 1)[0]
    assert abs(accel / (mu * g) - 1) < 1e-9, accel                    # measured 1e-13 (fit rounding)


# --------------------------------------------------------------------------- (b) rotating drum
def test_sphere_in_slowly_turning_drum_rolls_and_settles_at_rolling_friction_angle(backend, model_for):
    """A sphere in a drum (horizontal axis ŷ, radius R_d) turning at Ω, CDT rolling friction μ_r.

    The shell drags the sphere's contact point up the rising side until the sphere sits at an
    angle φ from the bottom (about the drum axis) where it turns in place: its centre at rest,
    its contact point moving with the shell (rolling without slip: ω ℓ = Ω R_d, ℓ = R − δ/2
    the engine's lever arm to the contact point).  The sphere's centre is at rest, so
    Newton's laws for it are statics:

        along the tangent:  F_t = m g sin φ          along the normal:  F_n = m g cos φ
        torques about the centre (ω constant):  F_t ℓ = M_r = μ_r R* F_n   (CDT, R* = R on a wall)

    so tan φ = μ_r R*/ℓ = μ_r R/(R − δ/2), with δ the Hertz overlap under F_n = m g cos φ:
    the rigid-sphere answer tan φ = μ_r up to the small lever-arm correction (here 1.5e-3,
    resolved by the check).  Ω drops out of the balance; it only has to be small enough that
    the sphere does not slip (tan φ < μ) and large enough that the relative rolling rate
    Ω (R_d/ℓ − 1) stays well above the CDT torque's own chatter per step, μ_r g Δt/(0.4 R)
    (≈ 0.15 rad/s here; the CDT torque flips whenever ω_rel does): Ω = 0.5 rad/s.  The
    sphere keeps a small pendulum oscillation about φ, averaged over the second second.
    """
    R, Rd, L, mu, mu_r, g, Om = 0.01, 0.03, 0.04, 0.5, 0.2, 9.81, 0.5
    props = refdem.PairProperties(restitution=0.5, friction=mu, rolling_friction=mu_r)
    m = _mass(R)
    drum = Cylinder(STEEL, base=(0.0, -L / 2, 0.0), axis=(0, 1, 0), radius=Rd, height=L, name="drum",
                    motion=WallMotion(angular_velocity=Om))
    d0 = _hertz_overlap(m * g, R)
    T = 2.0
    sim = _sim(model_for(rolling="cdt"), props, (0.0, 0.0, -(Rd - R + d0)), R, [drum], T, every=10)
    res = _run(backend, sim)
    t, x, v, w = res.times, res.stacked("x")[:, 0], res.stacked("v")[:, 0], res.stacked("omega")[:, 0]
    late = t > T / 2
    phi = np.arctan2(-x[:, 0], -x[:, 2])        # the shell at the bottom moves towards −x̂
    phi_exact = math.atan(mu_r)
    for _ in range(30):                          # fixed point of tan φ = μ_r R/(R − δ(φ)/2)
        delta = _hertz_overlap(m * g * math.cos(phi_exact), R)
        phi_exact = math.atan(mu_r * R / (R - 0.5 * delta))
    phi_mean = float(phi[late].mean())
    assert abs(phi_mean / phi_exact - 1) < 1e-3, (phi_mean, phi_exact)   # measured −1.1e-4
    assert abs(phi_mean / math.atan(mu_r) - 1) < 0.01                     # the tan φ = μ_r
    # rolling without slip: the sphere's contact point moves with the shell
    radial = np.stack([x[:, 0], np.zeros_like(t), x[:, 2]], axis=1)   # from the axis (the y axis)
    rho = np.linalg.norm(radial, axis=1)
    e_rho = radial / rho[:, None]
    delta = R - (Rd - rho)
    point = x + (R - delta)[:, None] * e_rho          # on the shell, where the drum's material is
    c_sphere = v + np.cross(w, (R - 0.5 * delta)[:, None] * e_rho)   # the sphere's contact point
    c_shell = np.cross([0.0, Om, 0.0], point)         # Ω ŷ × (p − a), a on the y axis
    slip = np.linalg.norm((c_sphere - c_shell)[late], axis=1)
    assert slip.max() < 0.01 * Om * Rd, slip.max() / (Om * Rd)         # measured 1e-3
