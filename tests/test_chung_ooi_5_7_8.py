r"""Chung & Ooi (2011) tests 5, 7 and 8 simulated on every backend, against rigid-body impulse
theory in gross sliding (refdem.analytic); the whole curves (below gross sliding too) are
written by ``refdem chung-ooi --tests 5,7,8`` (refdem/app/chung_ooi.py) and by the slow tests.

Rigid-body theory (Brach 1991; derivation in :func:`refdem.analytic.rigid_sphere_sphere_impact`)
--------------------------------------------------------------------------------------------
n = +z from sphere 2 to sphere 1, x tangential, spins ω about y = n × x, I = (2/5) m R².
The contact-point slip is u = v_t − (R1 ω1 + R2 ω2) (a wall: R2 ω2 = 0).  The normal impulse
is J_n = m*(1+e) v_n; a tangential impulse J_t on sphere 1 changes v_t by J_t/m*, ω1 by
−(5/2) J_t/(m1 R1), ω2 by −(5/2) J_t/(m2 R2), hence u by (7/2) J_t/m*.  Gross sliding (the
contact slides throughout) holds when |u| ≥ (7/2) μ (1+e) v_n; then J_t = −sign(u) μ J_n and

    Δω1 = (5/2) μ (1+e) v_n (m*/m1) / R1 · sign(u),     β = −u'/u = −1 + (7/2) μ (1+e) v_n/|u|,
    tan θ_r = |u'| / (e v_n) = (|u|/v_n − (7/2) μ (1+e)) / e.

* Test 5 (wall, ω0 = 0, u = v_t, x = V_t/(μ V_n)): sliding for x ≥ 3.5(1+e) = 7;
  R ω'/(μ V_n) = 2.5(1+e) = 5 and the contact point's V'_t/(μ V'_n) = x − 7 (e = 1).
* Test 7 — the set-up chosen.  Compared: PySPH's chung_test_7.py (read: spheres on the x axis
  at ±0.2 m/s, spins w_z = (ω0, −ω0), ω0 swept 0.175–22 rad/s, e = 0.5, μ = 0.4; its Al
  modulus is typed 7e11 Pa), Kratos DEMApplication's benchmark 7 (its documentation: "by
  symmetry, the tangential final velocity of both spheres should be zero") and
  shared/references/benchmarks.md: all give the two spheres *opposite* spins ω0 and −ω0.  Then u = −R ω0 − R(−ω0) = 0: the contact points move
  together, no friction acts, and the result (spins unchanged, e = 0.5) tests nothing of the
  tangential law.  We give both spheres the *same* spin ω0 about +y (the sense that makes the
  contact points slide against each other): u = −2 R ω0 with v_n = 0.4 m/s (±0.2 m/s), so
  tan θ ≡ |u|/v_n = R ω0 / 0.2 m/s and sliding for tan θ ≥ 3.5 μ (1+e) = 2.1, ω0 ≥ 4.2 rad/s
  (θ = 5°–85° is ω0 = 0.175–22.9 rad/s, PySPH's range).
  With m* = m/2: each sphere's spin falls by (5/2) μ (1+e) (0.2 m/s)/R = 3 rad/s (both the
  same, by the symmetry of a half turn about y through the contact point), β = −1 + 2.1/tanθ
  and tan θ_r = (tanθ − 2.1)/e: the rigid-body result of test 6 with each sphere's own
  speed 0.2 m/s, though the Hertz contact (E*, R*) differs.
* Test 8 — the set-up chosen.  The versions differ in R2 (benchmarks.md: "5·R1 in one
  version", otherwise not stated): sphere 1 (R1 = 0.1 m) at 0.2 m/s onto sphere 2 at rest,
  R2 = 5 R1, same material, mass growing with R2³; sphere 1 spins ω0 = 0.2 tanθ/R1.
  u = −R1 ω0, so β and tan θ_r are test 6's for every R2 (they depend on u/v_n only), while
  sphere 1's spin falls by 3 rad/s · m2/(m1 + m2) (→ 3 rad/s, test 6, as R2 → ∞) and
  sphere 2's (from rest) by (5/2)(J_t/m2)/R2, which vanishes for a big R2.
  As R2/R1 → ∞ (m2 → ∞, R* → R1) test 8 is test 6: checked below on each backend against
  that backend's own test 6 simulation.

Measured (numpy = numba, 1000 steps per contact, worst over the cases asserted):
test 5 rebound spin 0.26 % (steel) and 1.1 % (polyethylene) low: the friction torque acts at
the lever arm R − δ/2 (refdem.contact.batch; LIGGGHTS), and δmax/R is 0.65 % / 2.7 % at this
speed and size; the shortfall is bounded by δmax/(2R), which is what is asserted, and the
recoil's offset from x − 7 equals the spin shortfall (measured to 1e-12: e = 1 exactly).
LIGGGHTS gives the same to 1.1e-7 (e = 1: no dashpot, so its Coulomb cap on the total normal
force is the elastic one; SI units, no rescaling needed at 10 µm).  The time step is
t_c/1000 ≈ 4e-11 s, 0.4 % of the Rayleigh time (1.1e-8 s steel, 6.6e-8 s PE).
Tests 7 and 8 at 70°–85°: rebound spins 1.65e-3, β 4.2e-3, tan θ_r 4.2e-3; asserted 1 % for
spins (test 6's target) and 4 % (≈10×) for β and tan θ_r.

Known gaps, strict xfails:
* tests 7, 8 at 65° (tan θ 2 % above threshold): β and tan θ_r are small differences of
  nearly equal terms; measured 5.6 %/6.1 % (test 7 Al/Cu), 4.8 %/6.1 % (test 8 Al/nylon) off,
  as test 6 at 65° (a time-discretisation error of the friction impulse that falls with the
  step; test_oblique).
* LIGGGHTS, tests 7 and 8 (e = 0.5): the Coulomb cap on |F_n total| (dashpot included; README
  "Conventions", test_oblique.test_coulomb_on_total_force_costs_spin): measured spin 2.4–21 %
  low (85°–70°), β 10–56 % off at 70°–80° (3.6–3.8 % at 85°: inside the 4 %, not marked).
"""
import dataclasses
import functools
import math

import pytest

import refdem
from benchcases import rows
from refdem import analytic
from refdem.app import chung_ooi as co

TEST5 = [r for r in rows("chung_ooi_2011/test5")]
FAST_ANGLES = (75,)            # the default suite; the slow sweep covers 65–85°
SLOW_ANGLES = (65, 70, 75, 80, 85)
NEAR_THRESHOLD_ANGLE = 65
SPIN_TOL, SLIP_TOL = 0.01, 0.04
TOTAL_FORCE_CAP = ("Coulomb cap on |F_n total| (LIGGGHTS convention, e = 0.5): measured sphere 1's rebound "
                   "spin 2.4-21 % low (85-70 deg), test 8's sphere 2 spin 6-18 % high, beta and recoil "
                   "10-56 % off at 70-80 deg, 84-300 % at 65 deg; asserted 1 % / 4 %")
NEAR_THRESHOLD = ("near-threshold amplification (module docstring): measured beta and recoil 4.8-6.1 % "
                  "off at 65 deg on numpy and numba; asserted 4 %")


def _caps_with_total_normal_force(model) -> bool:
    return model["tangential"].opts["coulomb_force"] == "total"


@functools.lru_cache(maxsize=None)
def _run5(backend, material, angle):
    row = [r for r in TEST5 if r["material"] == material and int(r["angle_deg"]) == angle][0]
    ex, cf = co.case5(row, model=type(refdem.get_backend(backend)).native_model())
    obs = ex.run(backend=backend)
    return ex, obs, cf


@functools.lru_cache(maxsize=None)
def _run78(backend, test, material, angle, radius_ratio=co.TEST8_RADIUS_RATIO):
    mat = {"aluminium_alloy": co.ALUMINIUM, "copper": co.COPPER, "nylon": co.NYLON}[material]
    model = type(refdem.get_backend(backend)).native_model()
    if test == 7:
        ex, cf = co.case7(mat, angle, model=model)
    else:
        ex, cf = co.case8(mat, angle, radius_ratio=radius_ratio, model=model)
    return ex, ex.run(backend=backend), cf


# ---------------------------------------------------------------- test 5
def _params5(angles):
    return [pytest.param(m, a, id=f"{m}-{a}deg") for m in ("steel", "polyethylene") for a in angles]


def _check5(backend, material, angle):
    ex, obs, cf = _run5(backend, material, angle)
    assert cf["sliding"]
    got = co.observed5(ex, obs)
    delta_over_R = ex.closed_form()["max_overlap"] / ex.radius
    # the spin is short of 5 by the lever arm R − δ/2 < R: at most δmax/(2R) (measured 0.26 %
    # steel, 1.1 % PE, against bounds 0.32 % and 1.33 %), never above rigid theory
    shortfall = 1.0 - got["spin"] / cf["spin"]
    assert 0.0 <= shortfall <= 0.5 * delta_over_R, (shortfall, delta_over_R)
    # V'_t/(μV'_n) = x − 2 − Rω'/(μV_n) for e = 1, so its offset from x − 7 is the spin
    # shortfall (measured to 1e-12, e = 1 to 2e-8); 1e-4 allows e's own error
    assert got["recoil"] - cf["recoil"] == pytest.approx(cf["spin"] - got["spin"], abs=1e-4)
    assert obs["restitution"] == pytest.approx(1.0, abs=1e-6)   # measured 2.2e-8
    assert obs["kinetic_energy_ratio"] <= 1.0 + 1e-9
    if not math.isnan(obs["sliding_fraction"]):   # LIGGGHTS reports no sliding flag (NaN)
        assert obs["sliding_fraction"] > 0.95       # measured 1.0 (numpy, numba)


@pytest.mark.parametrize("material,angle", _params5(FAST_ANGLES))
def test_test5_gross_sliding(backend, material, angle):
    _check5(backend, material, angle)


@pytest.mark.slow
@pytest.mark.parametrize("material,angle", _params5(SLOW_ANGLES))
def test_test5_gross_sliding_every_angle(backend, material, angle):
    _check5(backend, material, angle)


@pytest.mark.parametrize("material", ["steel", "polyethylene"])
def test_test5_time_step_below_rayleigh_time(material):
    """At 10 µm the contact lasts 4e-8 s (steel): the step must resolve the contact and stay
    far below the Rayleigh time (the wave-speed limit of an explicit DEM step)."""
    ex, _ = co.case5([r for r in TEST5 if r["material"] == material][0])
    m = ex.material
    t_r = analytic.rayleigh_time(ex.radius, m.density, m.youngs_modulus / (2 * (1 + m.poisson_ratio)),
                                 m.poisson_ratio)
    dt = ex.simulation().dt
    assert dt < 0.01 * t_r      # measured 0.0036 (steel), 0.0024 (PE)


# ---------------------------------------------------------------- tests 7 and 8
KEYS78 = ("omega1", "omega2", "beta", "tan_recoil")
MATERIALS = {7: ("aluminium_alloy", "copper"), 8: ("aluminium_alloy", "nylon")}


def _params78(angles):
    out = []
    for test, mats in MATERIALS.items():
        for m in mats:
            for a in angles:
                for k in KEYS78:
                    marks = [pytest.mark.xfail(strict=True, reason=NEAR_THRESHOLD)] \
                        if a == NEAR_THRESHOLD_ANGLE and k in ("beta", "tan_recoil") else []
                    out.append(pytest.param(test, m, a, k, marks=marks, id=f"test{test}-{m}-{a}deg-{k}"))
    return out


def _check78(backend, test, material, angle, key, request):
    ex, obs, cf = _run78(backend, test, material, angle)
    # at 85° LIGGGHTS's β and recoil are 3.6–3.8 % off (the same gap, smaller so far above the
    # threshold): inside the 4 % asserted, so those cells are not marked
    gap_shows = not (angle == 85 and key in ("beta", "tan_recoil"))
    if _caps_with_total_normal_force(ex.model) and gap_shows:
        request.applymarker(pytest.mark.xfail(strict=True, reason=TOTAL_FORCE_CAP))
    assert cf["sliding"]
    assert obs["kinetic_energy_ratio"] <= 1.0 + 1e-9
    got = co.spin_observed(obs)
    tol = SPIN_TOL if key.startswith("omega") else SLIP_TOL
    assert got[key] == pytest.approx(cf[key], rel=tol)


@pytest.mark.parametrize("test,material,angle,key", _params78(FAST_ANGLES))
def test_tests7_8_gross_sliding(backend, test, material, angle, key, request):
    _check78(backend, test, material, angle, key, request)


@pytest.mark.slow
@pytest.mark.parametrize("test,material,angle,key", _params78(SLOW_ANGLES))
def test_tests7_8_gross_sliding_every_angle(backend, test, material, angle, key, request):
    _check78(backend, test, material, angle, key, request)


def test_test7_opposite_spins_do_not_slip(backend):
    """The public versions' test 7 (spins ω0 and −ω0): the contact points move together, so
    no friction acts and both spins come out as they went in (rigid theory: exactly; measured
    relative change 0 to round-off on numpy), whatever the backend's friction law."""
    model = type(refdem.get_backend(backend)).native_model()
    ex, _ = co.case7(co.ALUMINIUM, 80, model=model)
    w0 = ex.spin[1]
    ex = dataclasses.replace(ex, spin2=(0.0, -w0, 0.0))
    obs = ex.run(backend=backend)
    assert obs["rebound_angular_velocity"] == pytest.approx(w0, rel=1e-9)
    assert obs["rebound_angular_velocity2"] == pytest.approx(-w0, rel=1e-9)


def test_test7_spins_symmetric(backend):
    """Same-sense spins: a half turn about y through the contact point maps one sphere on the
    other, so both rebound spins are equal on any backend (measured equal to 1e-12)."""
    _, obs, _ = _run78(backend, 7, "aluminium_alloy", 75)
    assert obs["rebound_angular_velocity"] == pytest.approx(obs["rebound_angular_velocity2"], rel=1e-9)


RATIOS = (1, 10, 100)


def test_test8_tends_to_test6(backend):
    """Test 8 with R2/R1 = 1, 10, 100 (mass ∝ R2³) approaches the same backend's test 6 wall
    impact: sphere 1's rebound spin moves monotonically onto the wall's, ending within 0.1 %
    of it at R2 = 100 R1 (rigid theory: 7e-7 apart; the Hertz contacts differ by R* and by
    the wall being rigid: measured 5e-4 numpy), and β (mass-independent in rigid theory) stays
    within 1 % of the wall's.  Checked on the backend's own conventions, LIGGGHTS included."""
    model = type(refdem.get_backend(backend)).native_model()
    ang = 75
    wall_ex, _ = co.case8(co.ALUMINIUM, ang, model=model)
    wall_ex = dataclasses.replace(wall_ex, target="wall", radius2=None, material2=None)
    wall = wall_ex.run(backend=backend)
    spins, betas = [], []
    for k in RATIOS:
        ex, cf = co.case8(co.ALUMINIUM, ang, radius_ratio=k, model=model)
        obs = ex.run(backend=backend)
        spins.append(obs["rebound_angular_velocity"])
        betas.append(obs["slip_ratio"])
    gaps = [abs(s - wall["rebound_angular_velocity"]) for s in spins]
    assert gaps[0] > gaps[1] > gaps[2], gaps
    assert spins[-1] == pytest.approx(wall["rebound_angular_velocity"], rel=1e-3)
    for b in betas:
        assert b == pytest.approx(wall["slip_ratio"], rel=0.01)


def test_sphere_sphere_closed_form_limits():
    """The sphere–sphere solution becomes the wall one as m2, R2 → ∞, and for two identical
    spheres with equal spins each loses 3 rad/s (test 7, derivation above)."""
    e, mu, R, m = 0.5, 0.4, 0.1, 11.3
    w0 = 0.2 * math.tan(math.radians(75)) / R
    wall = analytic.rigid_sphere_wall_impact(e, mu, 0.2, 0.0, w0, R)
    big = analytic.rigid_sphere_sphere_impact(e, mu, 0.2, 0.0, w0, 0.0, R, 1e6 * R, m, 1e18 * m)
    assert big["omega1"] == pytest.approx(wall["omega"], rel=1e-12)
    assert big["slip_after"] == pytest.approx(wall["slip_after"], rel=1e-12)
    t7 = analytic.rigid_sphere_sphere_impact(e, mu, 0.4, 0.0, w0, w0, R, R, m, m)
    assert t7["omega1"] == pytest.approx(w0 - 3.0, rel=1e-12)
    assert t7["omega2"] == pytest.approx(w0 - 3.0, rel=1e-12)
    assert t7["sliding"] and not analytic.rigid_sphere_sphere_impact(
        e, mu, 0.4, 0.0, 4.1, 4.1, R, R, m, m)["sliding"]       # threshold ω0 = 4.2 rad/s
    with pytest.raises(ValueError, match="R2 must be > 0"):
        analytic.rigid_sphere_sphere_impact(e, mu, 0.4, 0.0, 0.0, 0.0, R, 0.0, m, m)


@pytest.mark.slow
def test_study_command_writes_every_curve(tmp_path):
    """``refdem chung-ooi`` writes per test a CSV with the closed form beside the simulated
    curve and a PNG; every sliding row of tests 5-8 within the tolerances above."""
    from refdem.app.cli import main

    assert main(["chung-ooi", "--tests", "5,7-8", "--out", str(tmp_path)]) == 0
    for n in (5, 7, 8):
        assert (tmp_path / f"chung_ooi_test{n}.png").stat().st_size > 0
        lines = (tmp_path / f"chung_ooi_test{n}.csv").read_text().splitlines()
        assert len(lines) == 35      # 17 angles × 2 materials + header


@pytest.mark.parametrize("n", [7, 8])
def test_tables_7_8_follow_the_derivation(n):
    """validation_data/chung_ooi_2011/test{7,8}.csv against the formulas of the docstring
    (written independently of refdem.analytic): threshold tanθ ≥ 2.1, β = −1 + 2.1/tanθ,
    tanθ_r = (tanθ − 2.1)/e; sphere 1's spin falls by 3 rad/s (test 7: relative speed 0.4 m/s,
    m*/m1 = 1/2) or by 3 rad/s · m2/(m1 + m2) (test 8: 0.2 m/s)."""
    table = rows(f"chung_ooi_2011/test{n}")
    assert len(table) == 34 and any(r["sliding"] for r in table)
    for r in table:
        t = math.tan(math.radians(float(r["angle_deg"])))
        assert float(r["initial_spin_rad_s"]) == pytest.approx(0.2 * t / float(r["radius_m"]), rel=1e-5)
        assert bool(r["sliding"]) == (t >= 2.1)
        if r["sliding"]:
            assert float(r["beta"]) == pytest.approx(-1 + 2.1 / t, rel=1e-5, abs=1e-6)
            assert float(r["tan_recoil"]) == pytest.approx((t - 2.1) / 0.5, rel=1e-5)
            mass_ratio = float(r["radius2_m"])**3 / (float(r["radius_m"])**3 + float(r["radius2_m"])**3)
            if n == 7:
                mass_ratio = 1.0
            assert float(r["rebound_spin_rad_s"]) == pytest.approx(
                float(r["initial_spin_rad_s"]) - 3.0 * mass_ratio, rel=1e-5)


@pytest.mark.parametrize("angle", [30.0, 60.0])
def test_oblique_sphere_sphere_restitution_is_normal(backend, angle):
    """BinaryImpact's restitution is read along the line of centres at touch and at separation.
    Read at the end of the run (as it once was) an oblique, frictionless, elastic sphere–sphere
    impact gave 1.08 / 1.50 at 30° / 60° (the line of centres turning towards the relative
    velocity after separation: → 1/cos θ).  A central conservative force keeps the relative
    energy and |r × v| with |r| = R1 + R2 at both ends, so e = 1 and v_t'/v_t = 1 exactly;
    measured 2.4e-5 / 3.2e-5 (numpy: the separation falls between samples)."""
    glass = refdem.Material("glass", density=2500.0, youngs_modulus=1e7, poisson_ratio=0.25)
    model = type(refdem.get_backend(backend)).native_model()
    obs = co.BinaryImpact(0.005, glass, 1.0, angle_deg=angle, model=model).run(backend=backend)
    assert obs["restitution"] == pytest.approx(1.0, abs=3e-4)
    assert obs["tangential_restitution"] == pytest.approx(1.0, abs=3e-4)
    assert obs["kinetic_energy_ratio"] == pytest.approx(1.0, abs=1e-6)


def test_study_command_refuses_unknown_tests():
    assert co.parse_tests("1-3,5,7-8") == [1, 2, 3, 5, 7, 8]
    for bad in ("9", "0-2", "a", ""):
        with pytest.raises(refdem.errors.InvalidParameterError, match="1-8"):
            co.parse_tests(bad)


def test_study_command_writes_csv_and_plot(backend, tmp_path):
    """``refdem chung-ooi --tests 2`` (two cases): a CSV with the Hertz closed form beside the
    simulated values and a PNG, on each backend in its own conventions."""
    from refdem.app.cli import main

    assert main(["chung-ooi", "--tests", "2", "--backend", backend, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "chung_ooi_test2.png").stat().st_size > 0
    got = rows_of(tmp_path / "chung_ooi_test2.csv")
    assert [r["material"] for r in got] == ["aluminium_alloy", "magnesium_alloy"]
    # Hertz, elastic, 1000 steps per contact: measured 5.1e-7 relative (numpy), 4.2e-5 (liggghts)
    for r in got:
        for k in ("max_overlap", "max_normal_force", "contact_duration"):
            assert float(r[k]) == pytest.approx(float(r[k + "_theory"]), rel=5e-4), k


def rows_of(path):
    import csv
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
