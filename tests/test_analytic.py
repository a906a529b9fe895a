"""Tests of refdem.analytic (closed-form references) and of the published tables in
validation_data/chung_ooi_2011 and validation_data/analytic.

These test the *references*, not the DEM engine: closed forms against published numbers,
the independent restitution integration against exact results and published tables,
and physical bounds (no energy gain).  The whole file runs in a few seconds.
"""
from __future__ import annotations

import csv
import importlib.util
import json
import math
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from scipy import optimize, special

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "validation_data"

try:  # the normal way; refdem.analytic depends on nothing else in refdem
    from refdem import analytic as A
except Exception:  # refdem/__init__ under construction: load the file on its own
    _spec = importlib.util.spec_from_file_location("refdem_analytic_standalone",
                                                   ROOT / "refdem" / "analytic.py")
    A = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(A)


def read_rows(name):
    with open(DATA / f"{name}.csv", newline="") as f:
        return list(csv.DictReader(f))


def half_unit(text):
    """Half a unit of the last printed digit of a number written as text."""
    return Decimal(1).scaleb(Decimal(text).as_tuple().exponent) / 2


def sphere_mass(rho, R):
    return rho * 4.0 / 3.0 * math.pi * R**3


TABLES = ["chung_ooi_2011/test1", "chung_ooi_2011/test2", "chung_ooi_2011/test3",
          "chung_ooi_2011/test4", "chung_ooi_2011/test5", "chung_ooi_2011/test6",
          "chung_ooi_2011/test7", "chung_ooi_2011/test8",
          "analytic/restitution_clipped"]


# --------------------------------------------------------------------------------------
# the tables themselves
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", TABLES)
def test_table_metadata(name):
    meta = json.loads((DATA / f"{name}.meta.json").read_text())
    for key in ("source", "table", "units", "notes"):
        assert key in meta and meta[key], key
    header = read_rows(name)[0].keys()
    assert set(header) == set(meta["units"]), "units must name every column"
    if name.startswith("chung_ooi_2011"):
        assert "Granular Matter 13:643" in meta["source"]


@pytest.mark.parametrize("name", TABLES)
def test_tables_load_with_the_project_loader(name):
    pytest.importorskip("pandas")
    import sys
    sys.path.insert(0, str(ROOT / "doe"))
    from refdem.validation_data import load_table
    table = load_table(name)
    assert len(table.data) == len(read_rows(name))


# --------------------------------------------------------------------------------------
# effective quantities and the Hertz constant
# --------------------------------------------------------------------------------------
def test_effective_quantities():
    E, nu = 7e10, 0.3
    assert A.effective_modulus(E, nu) == pytest.approx(E / (1 - nu**2), rel=1e-15)
    assert A.effective_modulus(E, nu, E, nu) == pytest.approx(E / (2 * (1 - nu**2)), rel=1e-15)
    G = E / (2 * (1 + nu))
    assert A.effective_shear_modulus(E, nu) == pytest.approx(G / (2 - nu), rel=1e-14)
    assert A.effective_shear_modulus(E, nu, 2e11, 0.25) == pytest.approx(
        1 / ((2 - nu) / G + (2 - 0.25) / (2e11 / 2.5)), rel=1e-14)
    assert A.effective_radius(0.1) == 0.1 and A.effective_radius(0.1, math.inf) == 0.1
    assert A.effective_radius(0.1, 0.1) == pytest.approx(0.05)
    assert A.effective_mass(2.0) == 2.0 and A.effective_mass(2.0, 2.0) == pytest.approx(1.0)


def test_hertz_time_constant():
    c = A.hertz_time_constant()
    exact = 2 * math.sqrt(math.pi) * special.gamma(1.4) / special.gamma(0.9)
    assert c == pytest.approx(exact, rel=1e-12)
    assert round(c, 4) == 2.9433
    # the second form quoted in benchmarks.md: tc = 2.8683 (m*^2/(R* E*^2 v))^{1/5}
    assert round(c * (15 / 16) ** 0.4, 4) == 2.8683


def test_hertz_impact_energy_and_scaling():
    Es, Rs, ms, v = 1e10, 5e-3, 1e-2, 3.0
    r = A.hertz_impact(Es, Rs, ms, v)
    # all kinetic energy stored at peak overlap: (8/15) E* sqrt(R*) d^{5/2} = m* v^2/2
    assert 8 / 15 * Es * math.sqrt(Rs) * r["max_overlap"] ** 2.5 == pytest.approx(
        0.5 * ms * v**2, rel=1e-13)
    assert r["contact_duration"] == pytest.approx(
        # the constant is written to 11 digits (<= 1.7e-11 relative); measured 1.6e-12
        2.8682656992 * (ms**2 / (Rs * Es**2 * v)) ** 0.2, rel=5e-11)


# --------------------------------------------------------------------------------------
# Chung & Ooi tests 1 and 2: closed form vs published values
# --------------------------------------------------------------------------------------
KEYS = ("max_overlap", "max_normal_force", "contact_duration")
COLUMNS = {"max_overlap": "max_overlap_m", "max_normal_force": "max_normal_force_N",
           "contact_duration": "contact_duration_s"}


def _closed_form(test, row):
    E, nu = float(row["youngs_modulus_Pa"]), float(row["poisson_ratio"])
    R, m = float(row["radius_m"]), sphere_mass(float(row["density_kg_m3"]), float(row["radius_m"]))
    if test == "test1":   # two identical spheres, relative approach speed
        return A.hertz_impact(A.effective_modulus(E, nu, E, nu), A.effective_radius(R, R),
                              A.effective_mass(m, m), float(row["relative_speed_m_s"]))
    return A.hertz_impact(A.effective_modulus(E, nu), A.effective_radius(R),
                          A.effective_mass(m), float(row["speed_m_s"]))


# Test 2 contact durations: the closed form gives 731.66 us and 767.07 us, the
# published values are 731.8 and 767.2 -- 0.14 us (0.02 %) above, more than the printed
# rounding allows (recorded in validation_data/chung_ooi_2011/test2.meta.json).  Kept
# as a strict xfail so that a correction of either side shows up.
_KNOWN_OFF = {("test2", "aluminium_alloy", "contact_duration"),
              ("test2", "magnesium_alloy", "contact_duration")}


def _cases():
    for test in ("test1", "test2"):
        for row in read_rows(f"chung_ooi_2011/{test}"):
            for key in KEYS:
                marks = ()
                if (test, row["material"], key) in _KNOWN_OFF:
                    marks = pytest.mark.xfail(strict=True, reason="published tc is 0.14 us "
                                              "(0.02 %) above the closed form")
                yield pytest.param(test, row, key, marks=marks,
                                   id=f"{test}-{row['material']}-{key}")


@pytest.mark.parametrize("test,row,key", list(_cases()))
def test_hertz_closed_form_matches_chung_ooi_to_printed_precision(test, row, key):
    published = row[COLUMNS[key]]
    computed = _closed_form(test, row)[key]
    assert abs(Decimal(repr(float(computed))) - Decimal(published)) <= half_unit(published)


@pytest.mark.parametrize("material", ["aluminium_alloy", "magnesium_alloy"])
def test_chung_ooi_test2_duration_discrepancy_is_small(material):
    """The known test-2 duration discrepancy stays what it is: about 0.02 %."""
    row = next(r for r in read_rows("chung_ooi_2011/test2") if r["material"] == material)
    published = float(row["contact_duration_s"])
    computed = _closed_form("test2", row)["contact_duration"]
    # measured 1.96e-4 (aluminium), 1.75e-4 (magnesium): above the printed rounding (half a
    # unit of the last digit, 6.8e-5 and 6.5e-5 relative), below 2.5e-4
    rounding = float(half_unit(row["contact_duration_s"])) / published
    assert rounding < (published - computed) / published < 2.5e-4


# --------------------------------------------------------------------------------------
# restitution of the beta dashpot
# --------------------------------------------------------------------------------------
def test_beta_from_restitution():
    assert A.beta_from_restitution(1.0) == 0.0
    assert A.beta_from_restitution(0.0) == -1.0
    e = 0.5
    assert A.beta_from_restitution(e) == pytest.approx(
        math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2))


@pytest.mark.parametrize("e", [0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 1.0])
@pytest.mark.parametrize("v,E,R,m", [(1.0, 1e9, 1e-3, 1e-5),     # defaults
                                     (0.01, 3.8e11, 0.0025, 2.6e-4),
                                     (100.0, 1e7, 0.1, 30.0)])
def test_unclipped_restitution_is_exact_at_any_speed(e, v, E, R, m):
    achieved = A.damped_hertz_restitution(e, limit_force=False, v=v, E_star=E, R_star=R,
                                          m_star=m)
    assert achieved == pytest.approx(e, abs=2e-8)  # measured 1.6e-9 (ODE at rtol 1e-10)


@pytest.mark.parametrize("row", read_rows("analytic/restitution_clipped"),
                         ids=lambda r: r["input_restitution"])
def test_clipped_restitution_matches_published_table(row):
    e = float(row["input_restitution"])
    achieved = A.damped_hertz_restitution(e, limit_force=True)
    assert achieved > e
    pub = row["achieved_restitution"]
    assert abs(Decimal(repr(float(achieved))) - Decimal(pub)) <= half_unit(pub)


@pytest.mark.parametrize("e", [0.1, 0.5, 0.9])
def test_clipped_restitution_independent_of_speed_and_material(e):
    ref = A.damped_hertz_restitution(e, limit_force=True)
    for v, E, R, m in [(0.01, 1e9, 1e-3, 1e-5), (50.0, 1e9, 1e-3, 1e-5),
                       (1.0, 2e11, 1e-3, 1e-5), (1.0, 1e9, 0.2, 1e-5),
                       (1.0, 1e9, 1e-3, 40.0), (3.9, 3.8e11, 0.0025, 2.6e-4)]:
        assert A.damped_hertz_restitution(e, True, v=v, E_star=E, R_star=R,
                                          m_star=m) == pytest.approx(ref, abs=1e-8)


def test_clipped_restitution_increases_with_e():
    es = [0.1, 0.3, 0.5, 0.7, 0.9, 1.0]
    got = [A.damped_hertz_restitution(e, True) for e in es]
    assert all(b > a for a, b in zip(got, got[1:]))
    assert got[-1] == pytest.approx(1.0, abs=1e-9)  # measured 1.0e-10


@pytest.mark.parametrize("e", [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9])
def test_thornton_correction_restores_e_under_clipping(e):
    gamma = A.thornton_damping_ratio(e)
    achieved = A.damped_hertz_restitution_from_ratio(gamma, limit_force=True)
    # Thornton's damping ratio is a fitted correction, not exact: measured 2.5e-4 at worst
    # (e = 0.1 ... 0.9); kept at 3e-4, since 10x the measured would loosen it
    assert achieved == pytest.approx(e, abs=3e-4)


# --------------------------------------------------------------------------------------
# oblique impacts (Chung & Ooi tests 4-6)
# --------------------------------------------------------------------------------------
def kinetic_energy(v_n, v_t, omega, R, m=1.0):
    return 0.5 * m * (v_n**2 + v_t**2) + 0.5 * 0.4 * m * R**2 * omega**2


def test_oblique_50_degree_example_spin():
    r = A.oblique_impact_gross_sliding(0.98, 0.092, 50.0, 3.9, 0.0025)
    assert r["sliding"]
    assert round(r["rebound_angular_velocity"]) == 457          # published: 457 rad/s


def test_oblique_50_degree_example_corrected_values():
    r = A.oblique_impact_gross_sliding(0.98, 0.092, 50.0, 3.9, 0.0025)
    assert round(r["tangential_restitution"], 4) == 0.8471     # published 0.8451
    assert round(r["rebound_angle_deg"], 1) == 29.5             # published 29.3


@pytest.mark.xfail(strict=True, reason="benchmarks.md quotes e_t = 0.8451 and theta_r = "
                   "29.3 deg at 50 deg; the formula it quotes gives 0.8471 and 29.49 deg")
def test_oblique_50_degree_example_as_published():
    r = A.oblique_impact_gross_sliding(0.98, 0.092, 50.0, 3.9, 0.0025)
    assert round(r["tangential_restitution"], 4) == 0.8451
    assert round(r["rebound_angle_deg"], 1) == 29.3


@pytest.mark.parametrize("e,mu", [(0.98, 0.092), (1.0, 0.3), (0.5, 0.4), (0.2, 1.0)])
def test_oblique_gross_sliding_no_energy_gain(e, mu):
    v, R = 3.9, 0.0025
    crit = math.degrees(math.atan(3.5 * mu * (1 + e)))
    for theta in np.linspace(1.0, 89.0, 89):
        r = A.oblique_impact_gross_sliding(e, mu, theta, v, R)
        assert r["sliding"] == (theta >= crit)
        if not r["sliding"]:
            assert math.isnan(r["tangential_restitution"])
            continue
        v_n, v_t = v * math.cos(math.radians(theta)), v * math.sin(math.radians(theta))
        after = kinetic_energy(e * v_n, r["tangential_restitution"] * v_t,
                               r["rebound_angular_velocity"], R)
        assert after <= kinetic_energy(v_n, v_t, 0.0, R) * (1 + 1e-12)
        assert 0.0 <= r["tangential_restitution"] <= 1.0
        assert 0.0 <= r["rebound_angle_deg"] < 90.0
        # the general impulse solution gives the same numbers
        g = A.rigid_sphere_wall_impact(e, mu, v_n, v_t, 0.0, R)
        assert g["v_t"] / v_t == pytest.approx(r["tangential_restitution"], rel=1e-12)
        assert g["omega"] == pytest.approx(r["rebound_angular_velocity"], rel=1e-12)
        assert math.degrees(math.atan(g["slip_after"] / g["v_n"])) == pytest.approx(
            r["rebound_angle_deg"], rel=1e-12, abs=1e-12)


def test_rigid_impact_no_energy_gain_with_spin_and_sticking():
    rng = np.random.default_rng(1)
    R = 0.01
    for _ in range(2000):
        e, mu = rng.uniform(0, 1), rng.uniform(0, 1.5)
        v_n, v_t, w = rng.uniform(0.01, 5), rng.uniform(-5, 5), rng.uniform(-500, 500)
        r = A.rigid_sphere_wall_impact(e, mu, v_n, v_t, w, R)
        assert kinetic_energy(r["v_n"], r["v_t"], r["omega"], R) <= \
            kinetic_energy(v_n, v_t, w, R) * (1 + 1e-12)
        if not r["sliding"]:
            assert abs(r["slip_after"]) <= 1e-12 * (abs(v_t) + abs(R * w) + 1)
        else:   # slip never reverses during gross sliding
            assert r["slip_after"] * r["slip"] >= -1e-15


def test_test4_table_matches_closed_form():
    for row in read_rows("chung_ooi_2011/test4"):
        r = A.oblique_impact_gross_sliding(float(row["restitution"]), float(row["friction"]),
                                           float(row["angle_deg"]), float(row["speed_m_s"]),
                                           float(row["radius_m"]))
        assert row["sliding"] == str(r["sliding"]).lower()
        if r["sliding"]:
            assert float(row["tangential_restitution"]) == pytest.approx(
                r["tangential_restitution"], rel=1e-5)
            assert float(row["rebound_angle_deg"]) == pytest.approx(r["rebound_angle_deg"],
                                                                    rel=1e-5)


def test_test5_table_follows_published_formulas():
    rows = read_rows("chung_ooi_2011/test5")
    assert any(r["sliding"] == "true" for r in rows)
    for row in rows:
        x = math.tan(math.radians(float(row["angle_deg"]))) / float(row["friction"])
        assert float(row["normalised_incident_velocity"]) == pytest.approx(x, rel=1e-5)
        assert (row["sliding"] == "true") == (x >= 7.0)
        if row["sliding"] == "true":
            assert float(row["normalised_recoil_velocity"]) == pytest.approx(x - 7.0, abs=1e-4)
            assert float(row["normalised_rebound_spin"]) == pytest.approx(5.0, rel=1e-12)


def test_test6_table_follows_published_formulas():
    rows = read_rows("chung_ooi_2011/test6")
    assert any(r["sliding"] == "true" for r in rows)
    for row in rows:
        t = math.tan(math.radians(float(row["angle_deg"])))
        assert float(row["tan_incident"]) == pytest.approx(t, rel=1e-5)
        assert (row["sliding"] == "true") == (t >= 2.1)
        if row["sliding"] == "true":
            assert float(row["beta"]) == pytest.approx(-1 + 2.1 / t, rel=1e-5, abs=1e-6)
            assert float(row["tan_recoil"]) == pytest.approx((t - 2.1) / 0.5, rel=1e-5)


# --------------------------------------------------------------------------------------
# rolling resistance and Rayleigh time
# --------------------------------------------------------------------------------------
def test_rolling_with_constant_torque():
    mu_r, v0, g = 0.1, 2.0, 9.81
    r = A.rolling_with_constant_torque(mu_r, v0, g)
    # from Newton's laws, m = R = 1: m a = -F_f, I alpha = F_f R - mu_r m g R, a = R alpha
    I = 0.4
    a = mu_r * g / (1 + I)
    assert r["deceleration"] == pytest.approx(a, rel=1e-14)
    assert r["stop_time"] == pytest.approx(v0 / a, rel=1e-14)
    assert r["stop_distance"] == pytest.approx(0.5 * v0 * r["stop_time"], rel=1e-14)


def test_rayleigh_time():
    R, rho, G, nu = 1e-3, 2500.0, 1e9, 0.25
    assert A.rayleigh_time(R, rho, G, nu) == pytest.approx(
        math.pi * R * math.sqrt(rho / G) / (0.1631 * nu + 0.8766), rel=1e-15)


@pytest.mark.parametrize("nu", [0.0, 0.1, 0.2, 0.3, 0.4, 0.46, 0.5])
def test_rayleigh_fit_against_rayleigh_equation(nu):
    """0.1631 nu + 0.8766 approximates c_R/c_s, the root of Rayleigh's equation."""
    k2 = (1 - 2 * nu) / (2 * (1 - nu))          # (c_s/c_p)^2

    def rayleigh(eta):
        return eta**6 - 8 * eta**4 + (24 - 16 * k2) * eta**2 - 16 * (1 - k2)

    ratio = optimize.brentq(rayleigh, 0.5, 0.999999)
    T_R = A.rayleigh_time(1.0, 1.0, 1.0, nu)
    # a linear fit to the root: measured 3.0e-3 at worst over these nu; kept at 5e-3, since
    # 10x the measured would loosen it
    assert math.pi / ratio == pytest.approx(T_R, rel=5e-3)
