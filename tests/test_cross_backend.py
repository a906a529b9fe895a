"""Cross-validation: every other backend against the reference, in that backend's own
conventions (the reference can take any of them), within ~10× the measured agreement."""
import math

import numpy as np
import pytest

import refdem
from refdem import paper
from benchcases import material_from_row, rows
from refdem.experiments import BinaryImpact, RollingSphere

OTHERS = [b for b in refdem.list_backends() if b != "numpy"]
# numba keeps the reference's order of operations: measured 0 difference (bit for bit) in every
# test here; 1e-12 relative leaves room for round-off only.
# LIGGGHTS integrates the same law in its own code (and meshes revolved walls); the measured
# worst relative differences are in the comments at each tolerance.
NUMBA_TOL = 1e-12
KEYS = ("contact_duration", "max_overlap", "max_normal_force", "restitution",
        "tangential_restitution", "rebound_angular_velocity")


def _cases():
    al = material_from_row(rows("chung_ooi_2011/test6")[0])
    soil = refdem.BLACK_SOIL
    props = refdem.PairProperties(restitution=0.5, friction=0.4)
    return {
        "soil pair oblique": dict(radius=0.005, material=soil, speed=1.0, angle_deg=30.0, properties=props),
        "unequal pair": dict(radius=0.004, material=soil, radius2=0.007, speed=0.7, angle_deg=55.0,
                             properties=refdem.PairProperties(restitution=0.3, friction=0.2)),
        "test 6 spin, 80°": dict(radius=0.1, material=al, normal_speed=0.2, tangential_speed=0.0,
                                target="wall", spin=(0.0, 0.2 * math.tan(math.radians(80)) / 0.1, 0.0),
                                properties=props),
        "test 4 grazing 85°": dict(radius=0.0025, material=material_from_row(rows("chung_ooi_2011/test4")[0]),
                                   speed=3.9, angle_deg=85.0, target="wall",
                                   properties=refdem.PairProperties(restitution=0.98, friction=0.092)),
    }


@pytest.mark.parametrize("other", OTHERS)
@pytest.mark.parametrize("case", list(_cases()))
@pytest.mark.parametrize("limit_force", [False, True])
def test_binary_impact_matches_reference(other, case, limit_force):
    model = type(refdem.get_backend(other)).native_model(limit_force=limit_force)
    imp = BinaryImpact(model=model, **_cases()[case])
    ref = imp.run(backend="numpy")
    got = imp.run(backend=other)
    for k in KEYS:
        if math.isnan(ref[k]):
            assert math.isnan(got[k]), k
            continue
        # liggghts: measured 4.1e-5 (contact duration, overlap, force), 1.5e-5 (e_t), 1.6e-7 (ω)
        assert got[k] == pytest.approx(ref[k], rel=NUMBA_TOL if other == "numba" else 5e-4), k


@pytest.mark.parametrize("other", OTHERS)
@pytest.mark.parametrize("rolling", ["cdt", "epsd"])
def test_rolling_matches_reference(other, rolling):
    model = type(refdem.get_backend(other)).native_model(rolling=rolling)
    ex = RollingSphere(0.005, refdem.BLACK_SOIL, refdem.STAINLESS_STEEL,
                       refdem.PairProperties(restitution=0.5, friction=0.8, rolling_friction=0.1),
                       speed=0.2, model=model)
    ref, got = ex.run(backend="numpy"), ex.run(backend=other)
    # liggghts: measured 6.3e-16 (cdt; round-off), 1.2e-4 (epsd, stop distance)
    tol = NUMBA_TOL if other == "numba" or rolling == "cdt" else 1e-3
    for k in ("deceleration", "stop_time", "stop_distance"):
        assert got[k] == pytest.approx(ref[k], rel=tol), k


def _wall_impact(wall, x0, v0, model, radius=0.005):
    """One soil sphere thrown at ``wall`` without gravity; runs until well after the bounce."""
    soil, steel = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
    props = refdem.PairProperties(restitution=0.5, friction=0.4, rolling_friction=0.1)
    sim = refdem.Simulation(
        materials=[soil, steel], pairs={(soil.name, steel.name): props, (soil.name, soil.name): props},
        model=model, particles=refdem.Particles(x=[x0], radius=radius, material=soil.name, v=[v0]),
        walls=[wall], gravity=(0.0, 0.0, 0.0), dt_fraction=0.05, stop=refdem.StopRule(max_time=4e-3))
    return sim


def _revolved_cases():
    """An oblique throw at the sump disc, and one at the funnel's cone along its reference
    direction (+y for a vertical axis), where a meshed cone has a facet's middle."""
    steel = refdem.STAINLESS_STEEL
    R, gap = 0.005, 5e-4
    s30, c30 = math.sin(math.radians(30)), math.cos(math.radians(30))
    disc = refdem.Disc(steel, center=(0, 0, 0), radius=0.065)
    cone = refdem.Cone(steel, base=(0, 0, 0.1), radius_bottom=0.025, radius_top=0.075, height=0.0866)
    # a point of the cone 40 mm above its outlet; inner normal (towards the axis, upwards)
    z_c = 0.04
    rho_c = 0.025 + z_c * (0.05 / 0.0866)
    half = math.atan(0.05 / 0.0866)
    n_in = (0.0, -math.cos(half), math.sin(half))
    surf = (0.0, rho_c, 0.1 + z_c)
    along = (0.0, math.sin(half), math.cos(half))  # up the cone's wall
    x_cone = tuple(s + (R + gap) * n for s, n in zip(surf, n_in))
    v_cone = tuple(-1.0 * n + 0.4 * a for n, a in zip(n_in, along))
    return {
        "disc oblique 30°": (disc, (0.02, 0.01, R + gap), (s30, 0.0, -c30)),
        "cone wall, inside": (cone, x_cone, v_cone),
    }


@pytest.mark.parametrize("other", OTHERS)
@pytest.mark.parametrize("case", list(_revolved_cases()))
def test_revolved_wall_bounce_matches_reference(other, case):
    """A disc and a cone (analytic surfaces on the reference; STL meshes on LIGGGHTS): the
    velocity and spin after the bounce agree within 3e-4 of the impact speed (liggghts; the
    cone's facets: measured 2.7e-5 of the speed for v, 2.5e-5 of speed/R for ω; the disc 2e-16)
    and to round-off on numba (measured 0)."""
    wall, x0, v0 = _revolved_cases()[case]
    model = type(refdem.get_backend(other)).native_model(rolling="cdt")
    ref = refdem.get_backend("numpy").run(_wall_impact(wall, x0, v0, model))
    got = refdem.get_backend(other).run(_wall_impact(wall, x0, v0, model))
    speed = float(np.linalg.norm(v0))
    v_ref = ref.final["v"][0]
    assert np.dot(v_ref, v0) < 0  # it did bounce
    tol = NUMBA_TOL if other == "numba" else 3e-4
    np.testing.assert_allclose(got.final["v"][0], v_ref, rtol=0, atol=tol * speed)
    w_scale = speed / 0.005
    np.testing.assert_allclose(got.final["omega"][0], ref.final["omega"][0], rtol=0, atol=tol * w_scale)


@pytest.mark.slow
@pytest.mark.parametrize("other", OTHERS)
@pytest.mark.parametrize("level", [None, 5])
def test_funnel_10mm_agrees_within_replicate_spread(other, level):
    """The 10 mm funnel test (paper optimum, and Table 5 level 5) on the reference and on
    ``other`` with the same contact conventions and seeds: mean angles differ by no more than
    the larger replicate standard deviation.  ``refdem funnel-compare`` runs the same study."""
    from refdem.app.studies import compare_funnel

    res = compare_funnel(backends=("numpy", other), d_mm=10.0, seeds=(1, 2, 3), level=level,
                         conventions=other)
    print(res["summary"], res["difference_deg"], res["spread_deg"])
    assert res["agree"], res["summary"]


#: issue 14 item 7 at 6 mm: the residual after the CDT conventions were matched (gap.md)
FUNNEL_6MM_RESIDUAL = (
    "measured with LIGGGHTS's CDT conventions on both, seeds 11-15: numba 17.64 ± 0.15° against "
    "LIGGGHTS (default mesh, 720 cone sectors) 18.10 ± 0.21°: numba 0.46° LOWER (after being 1.7° "
    "higher; the CDT torsion convention's share was -2.2°), more than the larger spread. LIGGGHTS "
    "with other cone meshes gives 17.60 (180 sectors), 18.28 (360) and 17.79° (1440) over the same "
    "seeds: the residual is of the size of the variation between LIGGGHTS's own meshes, so no "
    "engine difference is shown at this precision, and the test's rule (the larger five-seed spread) "
    "is tighter than that variation; docs/funnel_compare/gap.md")


@pytest.mark.slow
@pytest.mark.parametrize("d_mm", [8.0, pytest.param(6.0, marks=pytest.mark.xfail(strict=True,
                                                                                 reason=FUNNEL_6MM_RESIDUAL))])
def test_funnel_6_and_8_mm_numba_agrees_with_liggghts(d_mm):
    """Issue 14 item 7: the funnel test at 6 and 8 mm (soil–soil μ_s 0.6, μ_r 0.2; soil–steel
    μ_r 0.1; the paper's other values), LIGGGHTS's contact conventions on both, seeds 11–15:
    the mean Eq. 1 angles differ by no more than the larger replicate standard deviation.

    Before LIGGGHTS's two CDT conventions were followed (docs/funnel_compare/gap.md) numba was
    2.6° (8 mm) and 1.7° (6 mm) higher, five standard errors and more.  Measured after, numba
    with ``ContactModel.liggghts(rolling="cdt")``, seeds 11–15: 8 mm numba 19.54 ± 1.37°,
    LIGGGHTS 19.36 ± 1.39° (difference 0.18°); at 6 mm a residual of −0.46° remains over seeds
    11–15 (strict xfail, :data:`FUNNEL_6MM_RESIDUAL`).  Cost: about 2 min CPU per
    run at 8 mm on numba, 4 min at 6 mm, LIGGGHTS 2–3× that (run alone:
    ``pytest -m slow -k funnel_6_and_8 tests/test_cross_backend.py``)."""
    from refdem.app.studies import compare_funnel

    if not {"numba", "liggghts"} <= set(refdem.list_backends()):
        pytest.skip("needs the numba and liggghts backends")
    res = compare_funnel(backends=("numba", "liggghts"), d_mm=d_mm, seeds=(11, 12, 13, 14, 15),
                         conventions="liggghts",
                         soil_soil=paper.soil_soil_properties(friction=0.6, rolling_friction=0.2),
                         soil_wall=paper.soil_steel_properties(rolling_friction=0.1))
    print(res["summary"], res["difference_deg"], res["spread_deg"])
    assert res["agree"], (res["summary"], res["difference_deg"], res["spread_deg"])
