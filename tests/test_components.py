"""Unit checks of the pieces: kernels, walls, neighbour list and history."""
import numpy as np
import pytest

import refdem
from refdem import analytic
from refdem.contact import kernels as K
from refdem.reference.neighbours import NeighbourList


def test_material_moduli_relation():
    m = refdem.Material("m", density=1000.0, shear_modulus=1e6, poisson_ratio=0.46)
    assert m.youngs_modulus == pytest.approx(2.0 * 1e6 * 1.46)


def test_effective_moduli_match_independent_module():
    E1, n1, E2, n2 = 7e10, 0.3, 2.5e9, 0.4
    assert K.effective_modulus(E1, n1, E2, n2) == pytest.approx(analytic.effective_modulus(E1, n1, E2, n2))
    assert K.effective_shear_modulus(E1, n1, E2, n2) == pytest.approx(analytic.effective_shear_modulus(E1, n1, E2, n2))
    # identical materials: G* = G / (2 (2 − ν))
    G = E1 / (2 * 1.3)
    assert K.effective_shear_modulus(E1, n1, E1, n1) == pytest.approx(G / (2 * (2 - n1)))


def test_beta_limits():
    assert K.beta_from_restitution(1.0) == 0.0
    assert -1.0 < K.beta_from_restitution(1e-6) < -0.9
    assert K.beta_from_restitution(0.5) == pytest.approx(analytic.beta_from_restitution(0.5))


def test_hertz_force_is_derivative_of_energy():
    E, R, d = 1e9, 1e-3, np.array([1e-6, 1e-5])
    F, S = K.hertz_normal(E, R, d)
    h = 1e-9
    dE = (K.hertz_normal_energy(E, R, d + h) - K.hertz_normal_energy(E, R, d - h)) / (2 * h)
    # central difference: truncation error h^2 f'''/(6 f') = 0.125 (h/d)^2 = 1.25e-7 relative
    # for the energy (∝ d^2.5) at d = 1e-6, measured 1.3e-7; asserted 1e-6
    np.testing.assert_allclose(F, dE, rtol=1e-6)
    dF = (K.hertz_normal(E, R, d + h)[0] - K.hertz_normal(E, R, d - h)[0]) / (2 * h)
    # the force (∝ d^1.5): 0.042 (h/d)^2 = 4.2e-8, measured 4.2e-8; asserted 5e-7
    np.testing.assert_allclose(S, dF, rtol=5e-7)


def test_coulomb_limit_caps_and_keeps_direction():
    F = np.array([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0]])
    xi = -F / 10.0
    Fc, xin, sliding = K.coulomb_limit(F, xi, np.array([10.0, 10.0]), np.array([0.5, 0.5]), np.array([2.0, 2.0]))
    assert list(sliding) == [True, False]
    np.testing.assert_allclose(np.linalg.norm(Fc[0]), 1.0)
    np.testing.assert_allclose(Fc[0] / np.linalg.norm(Fc[0]), [0.6, 0.8, 0.0])
    np.testing.assert_allclose(-10.0 * xin[0], Fc[0])
    np.testing.assert_allclose(Fc[1], F[1])


@pytest.mark.parametrize("point,expect_delta,expect_n", [
    ((0.0, 0.0, 0.004), 0.001, (0, 0, 1)),          # above the disc's face
    ((0.0, 0.0, -0.004), 0.001, (0, 0, -1)),        # below: the disc is two-sided
    ((0.068, 0.0, 0.0), 0.002, (1, 0, 0)),          # beside the rim, in its plane
    ((0.067, 0.0, 0.002), 0.005 - np.hypot(0.002, 0.002), (1 / np.sqrt(2), 0, 1 / np.sqrt(2))),
])
def test_disc_distance_including_rim(point, expect_delta, expect_n):
    disc = refdem.Disc(refdem.STAINLESS_STEEL, radius=0.065)
    delta, n = disc.contact(np.array([point]), np.array([0.005]))
    assert delta[0] == pytest.approx(expect_delta)
    np.testing.assert_allclose(n[0], expect_n, atol=1e-12)


def test_cone_and_cylinder_distance():
    cone = refdem.Cone(refdem.STAINLESS_STEEL, base=(0, 0, 0.1), radius_bottom=0.025, radius_top=0.125, height=0.1)
    # a point on the axis inside the funnel at mid height: surface radius 0.075 at 45°
    delta, n = cone.contact(np.array([[0.0, 0.0, 0.15]]), np.array([0.01]))
    assert delta[0] == pytest.approx(0.01 - 0.075 / np.sqrt(2))
    cyl = refdem.Cylinder(refdem.STAINLESS_STEEL, radius=0.05, height=0.1)
    delta, n = cyl.contact(np.array([[0.047, 0.0, 0.05], [0.0, 0.053, 0.05]]), np.array([0.004, 0.004]))
    np.testing.assert_allclose(delta, [0.001, 0.001])
    np.testing.assert_allclose(n, [[-1, 0, 0], [0, 1, 0]], atol=1e-12)


def test_history_survives_rebuild_and_removal():
    x = np.array([[0, 0, 0], [0.0099, 0, 0], [0.1, 0, 0]], float)
    r = np.full(3, 0.005)
    ids = np.array([0, 1, 2])
    nl = NeighbourList({"shear": 3}, skin=0.001)
    nl.build(x, r, ids, [])
    assert nl.n_pairs == 1
    nl.history["shear"][0] = [1.0, 2.0, 3.0]
    nl.active[0] = True
    # particle 0 removed: ids 1 and 2 remain; a new neighbour 3 appears next to 1
    x2 = np.array([[0.0099, 0, 0], [0.1, 0, 0], [0.0, 0.0, 0.0]])
    ids2 = np.array([1, 2, 3])
    nl.build(x2, r, ids2, [])
    assert nl.n_pairs == 1
    np.testing.assert_array_equal(nl.history["shear"][0], 0.0)  # pair (1, 3) is new
    # back to the original pair: its history was dropped with the removed particle
    nl.build(x, r, ids, [])
    np.testing.assert_array_equal(nl.history["shear"][0], 0.0)


def test_history_kept_across_rebuilds_gives_same_trajectory():
    """Reference backend: a sliding/sticking oblique contact: rebuilding the Verlet list every step (tiny skin)
    must give the same trajectory as never rebuilding (large skin)."""
    from refdem.experiments import BinaryImpact

    def run(skin):
        imp = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0, angle_deg=20.0,
                           properties=refdem.PairProperties(restitution=0.5, friction=0.3))
        sim = imp.simulation()
        sim.skin = skin
        return refdem.get_backend("numpy").run(sim), sim

    a, sa = run(1e-9)
    b, _ = run(0.01)
    assert a.info["neighbour_builds"] > 100 and b.info["neighbour_builds"] == 1
    np.testing.assert_allclose(a.final["v"], b.final["v"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.final["omega"], b.final["omega"], rtol=1e-12, atol=1e-12)
