"""The funnel angle-of-repose test (paper §2.1(3), §2.4) and its comparison with Table 5.

The reduced steepest-climb study (10 mm, one seed, the five levels) asserts only what the
physics must give whatever the solver details: the angle rises monotonically over the
levels, and its rise from level 1 to 5 lies between half and one and a half times the
published rise.  The absolute offset from the paper is printed and recorded, not asserted.
The full study (10 and 8 mm, three seeds) is `refdem funnel-study` or `pytest -m slow`.

The reduced study runs on the numba backend when it is installed: at these sizes (a few hundred
spheres, below its spatial reordering) numba computes the reference's numbers to the bit
(tests/test_numba_backend.py), and measured on this study it did — the five levels' angles,
heights and particle counts equal to the last digit, 39 s against 328 s on the NumPy reference
(24 Dec 2026, 2-core VM).
"""
import math

import numpy as np
import pytest

import refdem
from refdem.experiments import FunnelRepose
from refdem.backend import list_backends
from refdem.app.studies import rise_check, steepest_climb, summarise, write_comparison


def test_geometry_defaults_follow_the_paper():
    ex = FunnelRepose(0.010)
    sim = ex.simulation()
    disc, funnel = sim.walls
    assert disc.rho1 == pytest.approx(0.065)                      # 130 mm sump
    assert funnel.rho0 == pytest.approx(0.025)                    # 50 mm outlet
    assert funnel.origin[2] == pytest.approx(0.100)               # 100 mm above the sump
    assert ex.rate == 40.0                                        # paper §2.4, 10 mm
    assert math.degrees(math.atan2(funnel.rho1 - funnel.rho0, funnel.z1 - funnel.z0)) == pytest.approx(30.0)


def test_bad_funnel_input():
    with pytest.raises(refdem.InvalidParameterError, match="outlet"):
        FunnelRepose(0.06)


@pytest.fixture(scope="module")
def reduced_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("funnel_study")
    backend = "numba" if "numba" in list_backends() else "numpy"
    runs = steepest_climb(sizes_mm=(10.0,), seeds=(1,), backend=backend, out_dir=out)
    return runs, out


def test_reduced_study_rises_like_the_paper(reduced_study, record_property):
    runs, out = reduced_study
    summary = summarise(runs)
    rc = rise_check(summary, 10.0)
    record_property("rise_check_10mm", rc)
    print(f"\n10 mm, Eq. 1 angle: {[round(s['height_mean_deg'], 2) for s in summary]} vs published "
          f"{[s['published_deg'] for s in summary]}; rise ratio {rc['rise_ratio']:.2f}, "
          f"mean offset {rc['mean_offset']:+.2f}°")
    assert rc["monotonic"], [s["height_mean_deg"] for s in summary]
    assert 0.5 <= rc["rise_ratio"] <= 1.5
    assert (out / "steepest_climb_comparison.csv").stat().st_size > 0
    assert (out / "steepest_climb_comparison.png").stat().st_size > 0


def test_each_run_ends_with_a_measured_pile_and_its_files(reduced_study):
    runs, out = reduced_study
    for r in runs:
        # at level 1 (μ_s 0.2, μ_r 0.01) 10 mm spheres mostly roll off: a few stay, still measured
        assert r["particles_on_disc"] >= 1
        assert np.isfinite(r["angle_height_deg"])
        assert (out / f"d10mm_level{r['level']}_seed1" / "profile.png").exists()
        assert (out / f"d10mm_level{r['level']}_seed1" / "final.vtk").exists()


@pytest.mark.slow
def test_full_study_10_and_8_mm(tmp_path):
    runs = steepest_climb(sizes_mm=(10.0, 8.0), seeds=(1, 2, 3), out_dir=tmp_path)
    summary = summarise(runs)
    for size in (10.0, 8.0):
        rc = rise_check(summary, size)
        assert rc["monotonic"] and 0.5 <= rc["rise_ratio"] <= 1.5, (size, rc)
