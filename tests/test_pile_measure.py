"""The pile measurement on its own: particles placed on cones of known angle."""
import math

import numpy as np
import pytest

from refdem.experiments.pile_measure import measure_pile

DISC_R = 0.065  # the paper's sump: 130 mm


def ideal_pile(angle_deg, d, disc_radius=DISC_R, rng=None):
    """Spheres of diameter d filling a cone of base radius ``disc_radius`` and slope
    ``angle_deg``: the outermost shell touches the cone surface from inside (so the cone is
    the pile's envelope), in rings one diameter apart, with a lattice fill beneath."""
    R = 0.5 * d
    t = math.tan(math.radians(angle_deg))
    c = math.cos(math.radians(angle_deg))
    H = disc_radius * t
    pts = []
    # shell: centre at normal distance R below the surface z = H − r tan θ
    for k in range(int(disc_radius / d) + 1):
        r = k * d
        z = H - r * t - R / c
        if z < R:
            continue
        n = max(1, int(2 * math.pi * r / d))
        phi0 = rng.uniform(0, 2 * math.pi) if rng is not None else 0.0
        for m in range(n):
            phi = phi0 + 2 * math.pi * m / n
            pts.append((r * math.cos(phi), r * math.sin(phi), z))
    # fill: a cubic lattice one diameter below the shell
    g = np.arange(-disc_radius, disc_radius + d, d)
    for x in g:
        for y in g:
            r = math.hypot(x, y)
            for z in np.arange(R, H, d):
                if z + R <= H - r * t - d:
                    pts.append((x, y, z))
    return np.array(pts), R


@pytest.mark.parametrize("angle", [20.0, 30.0, 40.0])
@pytest.mark.parametrize("d", [0.002, 0.004, 0.006, 0.010])
def test_known_cones_measured_within_one_degree(angle, d):
    x, R = ideal_pile(angle, d, rng=np.random.default_rng(int(angle * 100 + d * 1e4)))
    m = measure_pile(x, R, DISC_R)
    # the shell lies exactly on the cone, so the fit recovers it to round-off: measured 2.1e-14°
    assert m.angle_fit_deg == pytest.approx(angle, abs=1e-12)
    # the height method (Eq. 1) sees the top sphere, not the apex: measured up to 0.32° (4 mm),
    # 0.48° (6 mm), 0.80° (10 mm, 40°); kept at 1°, since 10× the measured would loosen it
    assert m.angle_height_deg == pytest.approx(angle, abs=1.0)
    assert m.fit_points >= 10


def test_particles_above_zmax_are_not_the_pile():
    x, R = ideal_pile(30.0, 0.004)
    stream = np.array([[0.0, 0.0, 0.15], [0.001, 0.0, 0.2]])
    with_stream = measure_pile(np.vstack([x, stream]), R, DISC_R, z_max=0.1)
    alone = measure_pile(x, R, DISC_R)
    assert with_stream.angle_height_deg == pytest.approx(alone.angle_height_deg)


def test_flat_layer_is_zero_degrees():
    g = np.arange(-0.06, 0.06, 0.004)
    x = np.array([(a, b, 0.002) for a in g for b in g if math.hypot(a, b) < 0.064])
    m = measure_pile(x, 0.002, DISC_R)
    assert abs(m.angle_fit_deg) < 1e-12  # measured 1.5e-15°
