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


def test_switching_a_motion_keeps_the_wall_where_it_is():
    """wall.at_time(t0).with_motion(m.shifted(t0)) continues from the position at t0 (the way a
    run phase replaces a motion): no jump at t0, then the new velocity."""
    first = Cone(STEEL, radius_bottom=0.02, radius_top=0.06, height=0.1,
                 motion=WallMotion(velocity=(0.0, 0.0, 0.1), start=0.05))
    t0 = 0.25
    second = first.at_time(t0).with_motion(WallMotion(velocity=(0.2, 0.0, 0.0), stop=0.5).shifted(t0))
    x, r = np.array([[0.03, 0.01, 0.05], [0.0, 0.05, 0.1]]), np.array([0.004, 0.004])
    np.testing.assert_allclose(second.contact(x, r, t0)[0], first.contact(x, r, t0)[0], rtol=0, atol=1e-16)
    moved = x - np.array([0.0, 0.0, 0.1 * (t0 - 0.05)]) - np.array([0.2 * 0.5, 0.0, 0.0])
    np.testing.assert_allclose(second.contact(x, r, 2.0)[0], Cone(STEEL, radius_bottom=0.02, radius_top=0.06,
                                                                  height=0.1).contact(moved, r)[0],
                               rtol=0, atol=1e-16)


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
    assert abs(accel / (mu * g) - 1) < 1e-12, accel                   # measured 7e-14 (fit rounding)


# --------------------------------------------------------------------------- (b) rotating drum
def _oscillation_mean(t, y):
    """(mean a, amplitude A) of y(t) ≈ a + b cos ωt + c sin ωt by least squares, ω from the
    mean interval between upward crossings of the median."""
    c = y - np.median(y)
    up = np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0))
    t_up = t[up] - c[up] * (t[up + 1] - t[up]) / (c[up + 1] - c[up])
    w = 2 * np.pi / np.mean(np.diff(t_up))
    basis = np.stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)], axis=1)
    a, b, cc = np.linalg.lstsq(basis, y, rcond=None)[0]
    return float(a), float(np.hypot(b, cc))


def test_sphere_in_slowly_turning_drum_rolls_and_settles_at_rolling_friction_angle(backend, model_for):
    """A sphere in a drum (horizontal axis ŷ, radius R_d) turning at Ω, CDT rolling friction μ_r.

    The shell drags the sphere's contact point up the rising side until the sphere sits at an
    angle φ from the bottom (about the drum axis) where it turns in place: its centre at rest,
    its contact point moving with the shell (rolling without slip: ω ℓ = Ω R_d, ℓ = R − δ/2
    the engine's lever arm to the contact point).  The centre at rest makes it statics:

        along the tangent:  F_t = m g sin φ          along the normal:  F_n = m g cos φ
        torques about the centre (ω constant):  F_t ℓ = M_r = μ_r R* F_n   (CDT, R* = R on a wall)

    so tan φ = μ_r R*/ℓ = μ_r R/(R − δ/2), with δ the Hertz overlap under F_n = m g cos φ:
    the rigid-sphere answer tan φ = μ_r up to the small lever-arm correction (here 1.5e-3,
    which the check resolves).  Ω drops out of the balance; it only has to be small enough
    that the sphere does not slip (tan φ < μ) and large enough that the relative rolling rate
    Ω (R_d/ℓ − 1) stays well above the CDT torque's own chatter per step, μ_r g Δt/(0.4 R)
    (≈ 0.15 rad/s here; the CDT torque flips whenever ω_rel does): Ω = 0.3 rad/s.

    The sphere, set down at rest at the bottom, overshoots and keeps a pendulum oscillation
    about φ: the CDT torque dissipates only while ω_rel changes sign, so an oscillation with
    |φ̇| ≲ Ω survives (amplitude A ≈ 0.012 rad).  Its mean is fitted (a + b cos ωt + c sin ωt)
    and corrected for the pendulum's anharmonicity: for ε̈ + ω²(ε − tan φ ε²/2) = 0 the mean
    of ε is tan φ A²/4 (first order in A²), 3e-5 of φ here.
    """
    R, Rd, L, mu, mu_r, g, Om = 0.01, 0.03, 0.04, 0.5, 0.2, 9.81, 0.3
    props = refdem.PairProperties(restitution=0.5, friction=mu, rolling_friction=mu_r)
    m = _mass(R)
    drum = Cylinder(STEEL, base=(0.0, -L / 2, 0.0), axis=(0, 1, 0), radius=Rd, height=L, name="drum",
                    motion=WallMotion(angular_velocity=Om))
    d0 = _hertz_overlap(m * g, R)
    T = 1.5
    sim = _sim(model_for(rolling="cdt"), props, (0.0, 0.0, -(Rd - R + d0)), R, [drum], T, every=10)
    res = _run(backend, sim)
    t, x, v, w = res.times, res.stacked("x")[:, 0], res.stacked("v")[:, 0], res.stacked("omega")[:, 0]
    late = t > T / 2
    phi = np.arctan2(-x[:, 0], -x[:, 2])        # the shell at the bottom moves towards −x̂
    phi_exact = math.atan(mu_r)
    for _ in range(30):                          # fixed point of tan φ = μ_r R/(R − δ(φ)/2)
        delta = _hertz_overlap(m * g * math.cos(phi_exact), R)
        phi_exact = math.atan(mu_r * R / (R - 0.5 * delta))
    mean, amp = _oscillation_mean(t[late], phi[late])
    phi_eq = mean - math.tan(mean) * amp**2 / 4
    # measured 7.4e-6 on the analytic shell (numpy, numba); LIGGGHTS's drum is an STL mesh of
    # flat facets (refdem_liggghts.mesh) and settles 1.54e-2 low with the default mesh (472
    # sides; 8.3e-3 with 720): the facets' sagitta modulates the overlap as they pass under the
    # sphere.  That systematic faceting error, not noise, sets LIGGGHTS's bound (2x measured).
    tol = 3e-2 if backend == "liggghts" else 1e-4
    assert abs(phi_eq / phi_exact - 1) < tol, (phi_eq, phi_exact, amp)
    assert abs(phi_eq / math.atan(mu_r) - 1) < max(0.01, tol)             # the tan φ = μ_r
    # rolling without slip: the sphere's contact point moves with the shell
    radial = np.stack([x[:, 0], np.zeros_like(t), x[:, 2]], axis=1)   # from the axis (the y axis)
    rho = np.linalg.norm(radial, axis=1)
    e_rho = radial / rho[:, None]
    delta = R - (Rd - rho)
    point = x + (R - delta)[:, None] * e_rho          # on the shell, where the drum's material is
    c_sphere = v + np.cross(w, (R - 0.5 * delta)[:, None] * e_rho)   # the sphere's contact point
    c_shell = np.cross([0.0, Om, 0.0], point)         # Ω ŷ × (p − a), a on the y axis
    slip = np.linalg.norm((c_sphere - c_shell)[late], axis=1)
    # the contact sticks; what is left is the elastic micro-slip ξ̇ of the tangential spring
    # as the pendulum oscillation changes the friction force (the centre moves 20× faster)
    # (measured max 0.024 on the analytic shell; on LIGGGHTS's facets the contact jumps at each
    # facet edge, max 0.78, so there the median is checked: measured 3.5e-3)
    if backend == "liggghts":
        assert np.median(slip) < 0.035 * Om * Rd, np.median(slip) / (Om * Rd)
    else:
        assert slip.max() < 0.25 * Om * Rd, slip.max() / (Om * Rd)              # measured 0.024
    # and on average it rolls exactly with the shell: ω ℓ = Ω R_d, ℓ = R − δ/2 at φ
    spin, _ = _oscillation_mean(t[late], w[late, 1])
    delta = _hertz_overlap(m * g * math.cos(phi_exact), R)
    spin_exact = Om * Rd / (R - 0.5 * delta)
    # measured −2.3e-5 on the analytic shell; −2.6e-2 on LIGGGHTS's faceted drum (its mean spin is
    # lower: the facet edges' jumps), a systematic error bounded at 2x
    assert abs(spin / spin_exact - 1) < (5e-2 if backend == "liggghts" else 2e-4), (spin, spin_exact)


# --------------------------------------------------------------------------- (c) piston
def _impact(backend, model, V_wall, V_sphere, gap, R, T, e=0.5):
    """A sphere (no gravity) at ``gap`` above a Plane z = 0 moving at V_wall ẑ, itself at V_sphere ẑ."""
    props = refdem.PairProperties(restitution=e, friction=0.5)
    wall = Plane(STEEL, name="piston", motion=None if V_wall == 0 else WallMotion(velocity=(0.0, 0.0, V_wall)))
    sim = _sim(model, props, (0.0, 0.0, R + gap), R, [wall], T, v=(0.0, 0.0, V_sphere),
               gravity=(0.0, 0.0, 0.0), dt_fraction=0.1)
    return _run(backend, sim)


def test_sphere_hit_by_piston_rebounds_as_from_a_wall_at_rest(backend, model_for):
    """Galilean invariance: a piston (a Plane moving along its normal at V) meeting a sphere at
    rest is, in the piston's frame, a sphere arriving at −V on a wall at rest.  So the sphere
    leaves the piston at e_eff V relative to it (lab: V + e_eff V), where e_eff is what the same
    contact law gives on a wall at rest (= e to the accuracy of the β(e) formula for Hertz).

    The sphere starts at rest 4 skins from the piston, so only the rule "rebuild when a wall
    moved more than skin/2" can put the pair on the wall list in time: without it the piston
    would pass through the sphere.
    """
    R, V, e = 0.005, 0.2, 0.5
    gap = 4.0 * 0.3 * R           # 4 × the default skin (0.3 R)
    T = gap / V + 0.01            # the contact lasts ≈ 1 ms
    model = model_for()
    piston = _impact(backend, model, V, 0.0, gap, R, T, e)
    rest = _impact(backend, model, 0.0, -V, gap, R, T, e)
    v_p = piston.stacked("v")[:, 0, 2]
    v_r = rest.stacked("v")[:, 0, 2]
    e_eff = v_r[-1] / V
    assert abs(e_eff - e) < 0.025, e_eff                      # measured 0.4978 (Hertz, β from e)
    assert v_p[-1] > V                                        # the piston did hit it
    # rebound speed relative to the piston = the rebound from the wall at rest
    assert abs((v_p[-1] - V) / v_r[-1] - 1) < 2e-13, (v_p[-1] - V, v_r[-1])  # measured 2.0e-14
    # and the whole relative motion agrees: z_sphere − z_piston(t) against z_sphere on the still wall
    t = piston.times
    np.testing.assert_allclose(piston.stacked("x")[:, 0, 2] - V * t, rest.stacked("x")[:, 0, 2],
                               rtol=0, atol=5e-16)                             # measured 4.7e-17 m


# --------------------------------------------------------------------------- a lifted disc
def test_sphere_on_lifted_disc_is_carried_up_and_stops_with_it(backend, model_for):
    """A Disc lifted at V during [start, stop) carries a resting sphere up by V (stop − start)
    and leaves it there: after settling, the sphere rests at the disc's final height + R − δ₀
    (δ₀ the static Hertz overlap) and the disc no longer moves."""
    R, V, g, start, stop = 0.005, 0.05, 9.81, 0.02, 0.1
    props = refdem.PairProperties(restitution=0.5, friction=0.5)
    d0 = _hertz_overlap(_mass(R) * g, R)
    disc = Disc(STEEL, center=(0.0, 0.0, 0.0), radius=0.02, motion=WallMotion(velocity=(0, 0, V), start=start,
                                                                              stop=stop))
    sim = _sim(model_for(), props, (0.0, 0.0, R - d0), R, [disc], 0.3, every=20)
    res = _run(backend, sim)
    z = res.stacked("x")[:, 0, 2]
    t = res.times
    lift = V * (stop - start)
    mid = (t > start + 0.03) & (t < stop)          # riding on the disc while it rises
    np.testing.assert_allclose(z[mid], R - d0 + V * (t[mid] - start), rtol=0, atol=0.03 * d0)  # measured 2.7e-3 δ₀
    assert abs(z[-1] - (R - d0 + lift)) < 1e-3 * d0, (z[-1], R - d0 + lift)  # measured 0 (below z's rounding)


# --------------------------------------------------------------------------- numba = reference
@pytest.mark.parametrize("skin_set", [True, False], ids=["one skin", "numba's own shares"])
def test_numba_follows_the_reference_with_moving_walls(skin_set):
    """The numba backend computes the moving walls with the reference's arithmetic: the same
    trajectory to the last bit with a lifted, spinning cylinder, a disc sliding sideways and a
    piston plane, through many Verlet rebuilds (measured: identical) — with one skin set for
    both (one rebuild schedule), and with numba's own skin shared out by speed
    (NumbaEngine.skin_shares: another schedule, measured 41 rebuilds against 131, the same bits)."""
    pytest.importorskip("numba")
    pytest.importorskip("refdem_numba")
    soil, steel = SOIL, STEEL
    r, n = 0.003, 80
    rng = np.random.default_rng(11)
    g = np.arange(-0.016, 0.0161, 2.2 * r)
    pts = []
    for zz in np.arange(1.6 * r, 1.0, 2.2 * r):
        pts += [(a, b, zz) for a in g for b in g if a * a + b * b < (0.02 - 1.2 * r) ** 2]
        if len(pts) >= n:
            break
    x = np.array(pts[:n]) + rng.uniform(-0.05 * r, 0.05 * r, (n, 3))
    pp = refdem.PairProperties(restitution=0.5, friction=0.5, rolling_friction=0.1)
    walls = [Disc(steel, radius=0.03, motion=WallMotion(velocity=(0.05, 0.0, 0.0), start=0.002, stop=0.02)),
             Cylinder(steel, radius=0.02, height=0.1,
                      motion=WallMotion(velocity=(0.0, 0.0, 0.2), angular_velocity=30.0, start=0.005)),
             Plane(steel, point=(-0.0195, 0.0, 0.0), normal=(1.0, 0.0, 0.0),
                   motion=WallMotion(velocity=(0.3, 0.0, 0.0), stop=0.01))]
    sim = Simulation(materials=[soil, steel], pairs={(soil.name, soil.name): pp, (soil.name, steel.name): pp},
                     model=refdem.ContactModel(rolling="cdt"),
                     particles=Particles(x=x, radius=r, material=soil.name, v=rng.normal(0, 0.1, (n, 3))),
                     walls=walls, stop=StopRule(max_time=1.0, max_steps=1500),
                     record=Record(every=100, fields=("x", "v", "omega", "force", "torque"), contacts=True),
                     # one skin for both (numba's default is its own), so one rebuild schedule
                     skin=0.3 * r if skin_set else None)
    ref = refdem.get_backend("numpy").run(sim)
    got = refdem.get_backend("numba").run(sim)
    assert ref.steps == got.steps == 1500 and ref.info["neighbour_builds"] > 5
    if skin_set:
        assert got.info["neighbour_builds"] == ref.info["neighbour_builds"]
    else:
        assert 0 < got.info["neighbour_builds"] < ref.info["neighbour_builds"]
    touched = set(np.concatenate([f["contacts"]["j"] for f in ref.frames]).tolist())
    assert {-1, -2, -3} <= touched                 # every moving wall was hit
    for fr, fg in zip(ref.frames, got.frames):
        for k in ("x", "v", "omega", "force", "torque"):
            np.testing.assert_array_equal(fg[k], fr[k], err_msg=f"{k} at t = {fr['t']}")
        np.testing.assert_array_equal(fg["contacts"]["j"], fr["contacts"]["j"])
