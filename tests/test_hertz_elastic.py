"""Elastic Hertz impacts (e = 1) against the closed form (Johnson 1985 §11.4) and the
published Chung & Ooi (2011) values (to their printed rounding)."""
import pytest

import refdem
from benchcases import material_from_row, rows
from refdem import analytic
from refdem.experiments import BinaryImpact

ELASTIC = refdem.PairProperties(restitution=1.0, friction=0.0)
KEYS = ("contact_duration", "max_overlap", "max_normal_force")
# Against the closed form: the time-integration error of the run (dt = dt_fraction × the
# Rayleigh time). Measured 5.1e-7 relative (numpy, numba, liggghts; every case but one) and
# 4.2e-5 (liggghts, sphere onto a wall: Chung & Ooi test 2); asserted ~10× that.
TOL_CLOSED = 5e-6
TOL_CLOSED_LIGGGHTS_WALL = 5e-4
# Against the published numbers: they are printed to 3–4 significant digits, so half a unit
# of the last digit is up to 9.2e-4 relative (limestone, 5.42e-05 s); measured 2.9e-4
# (glass, max force 1.070e+04 N) on every backend. The bound is the printed rounding.
TOL_PUBLISHED = 1e-3


def _check(obs, expected, tol=TOL_CLOSED):
    for k in KEYS:
        assert obs[k] == pytest.approx(expected[k], rel=tol), k


def _published(row):
    return {"contact_duration": row["contact_duration_s"], "max_overlap": row["max_overlap_m"],
            "max_normal_force": row["max_normal_force_N"]}


def test_paper_black_soil_pair(backend, model_for):
    """The paper's black soil (Table 1), R = 5 mm, 1 m/s relative speed, sphere on sphere."""
    imp = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0, properties=ELASTIC,
                       model=model_for())
    obs = imp.run(backend=backend)
    _check(obs, imp.closed_form())
    assert obs["restitution"] == pytest.approx(1.0, abs=2e-7)  # measured 2.2e-8 (all three)


@pytest.mark.parametrize("row", rows("chung_ooi_2011/test1"), ids=lambda r: r["material"])
def test_chung_ooi_test1_pair(backend, model_for, row):
    """Test 1: identical spheres head-on at ±10 m/s (glass, limestone)."""
    mat = material_from_row(row)
    imp = BinaryImpact(radius=row["radius_m"], material=mat, speed=row["relative_speed_m_s"],
                       properties=ELASTIC, model=model_for())
    obs = imp.run(backend=backend)
    _check(obs, imp.closed_form())
    _check(obs, _published(row), TOL_PUBLISHED)


@pytest.mark.parametrize("row", rows("chung_ooi_2011/test2"), ids=lambda r: r["material"])
def test_chung_ooi_test2_wall(backend, model_for, row):
    """Test 2: R = 0.1 m sphere onto a rigid wall at 0.2 m/s (Al and Mg alloys)."""
    mat = material_from_row(row)
    imp = BinaryImpact(radius=row["radius_m"], material=mat, speed=row["speed_m_s"], target="wall",
                       properties=ELASTIC, model=model_for())
    obs = imp.run(backend=backend)
    _check(obs, imp.closed_form(), TOL_CLOSED_LIGGGHTS_WALL if backend == "liggghts" else TOL_CLOSED)
    _check(obs, _published(row), TOL_PUBLISHED)


def test_unequal_spheres_and_materials(backend, model_for):
    """Different radii and materials: E*, R*, m* all enter (Eqs. 3, 4, 8)."""
    glass = refdem.Material("glass", density=2800.0, youngs_modulus=4.8e10, poisson_ratio=0.20)
    steel = refdem.Material("steel", density=7850.0, youngs_modulus=2.08e11, poisson_ratio=0.30)
    imp = BinaryImpact(radius=0.004, material=glass, radius2=0.012, material2=steel, speed=2.0,
                       properties=ELASTIC, model=model_for())
    obs = imp.run(backend=backend)
    m1 = 4 / 3 * 3.141592653589793 * 0.004**3 * 2800
    m2 = 4 / 3 * 3.141592653589793 * 0.012**3 * 7850
    expected = analytic.hertz_impact(analytic.effective_modulus(4.8e10, 0.2, 2.08e11, 0.3),
                                     analytic.effective_radius(0.004, 0.012),
                                     analytic.effective_mass(m1, m2), 2.0)
    _check(obs, expected)
