"""The funnel test and the rotating drum with a size distribution in place of one diameter
(issue 14 item 3), as the lifted cylinder already takes one.

What must hold: the distribution (or its dict form) is accepted and survives to_dict/from_dict
and the content key; every quantity derived from the size uses the diameter the experiments'
docstrings name (mean-volume for counts and speed scales, largest for what must fit, smallest
for the time step and the skin); numba follows the reference bit for bit through a
polydisperse run; LIGGGHTS runs it (size classes for the funnel's insertion, given radii for
the drum's fill); bad input is refused by name.  One size given as a distribution is that
diameter, with the same key as the float.
"""
import json
import math

import numpy as np
import pytest

import refdem
from refdem.distributions import DiscreteSizes, Monodisperse, UniformRadius
from refdem.errors import InvalidParameterError
from refdem.experiments import FunnelRepose, RotatingDrum, from_dict
from refdem.timestep import rayleigh_time

DIST = UniformRadius(0.0032, 0.0048)          # 8 mm ± 20 % in radius
SOIL = refdem.BLACK_SOIL


def _numba():
    if "numba" not in refdem.list_backends():
        pytest.skip("numba backend not installed")


def _liggghts():
    if "liggghts" not in refdem.list_backends():
        pytest.skip("LIGGGHTS backend not installed")


# --------------------------------------------------------------------------- as data
@pytest.mark.parametrize("cls", [FunnelRepose, RotatingDrum])
def test_a_distribution_or_its_dict_round_trips_with_its_key(cls):
    ex = cls(DIST)
    assert ex.particle_diameter == DIST and ex.distribution == DIST
    assert cls(DIST.to_dict()) == ex                                  # the dict form
    back = from_dict(json.loads(json.dumps(ex.to_dict())))
    assert back == ex and back.key("numpy", 3) == ex.key("numpy", 3) != ex.key("numpy", 4)
    assert ex.key("numpy", 3) != cls(0.008).key("numpy", 3)
    assert ex.key("numpy", 3) != cls(UniformRadius(0.0032, 0.0049)).key("numpy", 3)


@pytest.mark.parametrize("cls", [FunnelRepose, RotatingDrum])
def test_one_size_as_a_distribution_is_that_diameter(cls):
    for one in (Monodisperse(0.004), DiscreteSizes(radii=(0.004, 0.005), fractions=(1.0, 0.0))):
        ex = cls(one)
        assert ex.particle_diameter == 0.008 and isinstance(ex.particle_diameter, float)
        assert ex.key("numpy", 1) == cls(0.008).key("numpy", 1)


def test_funnel_sizes_follow_the_documented_diameters():
    ex = FunnelRepose(DIST)
    v_mean = DIST.mean_volume()
    d_mv = (6 * v_mean / math.pi) ** (1 / 3)
    assert ex.d == pytest.approx(d_mv, rel=1e-14) and ex.d_max == 0.0096 and ex.d_min == 0.0064
    # counts and speed scales: the mean particle (mass ρ V̄, mean-volume d)
    assert ex.particle_mass == pytest.approx(SOIL.density * v_mean, rel=1e-14)
    assert ex.rest_energy() == pytest.approx(0.5 * SOIL.density * v_mean * (0.01 * math.sqrt(9.81 * d_mv)) ** 2,
                                             rel=1e-14)
    # the rate: the paper's 8 mm rate (d is within 10 % of 8 mm) at equal mass flow, then the
    # Beverloo cap (which binds at 8 mm): half of 0.58 ρ_b √g (D − 1.5 d)^{5/2} / m̄
    beverloo = 0.58 * 0.6 * SOIL.density * math.sqrt(9.81) * (0.05 - 1.5 * d_mv) ** 2.5 / (SOIL.density * v_mean)
    paper_8mm = 1000.0 * (math.pi / 6 * 0.008**3) / v_mean
    assert ex.paper_rate() == pytest.approx(paper_8mm, rel=1e-12)
    assert ex.rate == pytest.approx(min(paper_8mm, 0.5 * beverloo), rel=1e-12)
    # far from every paper size: the 10 mm rule's mass flow
    far = FunnelRepose(UniformRadius(0.0055, 0.0070))           # d ≈ 12.6 mm
    assert far.paper_rate() == pytest.approx(40.0 * (math.pi / 6 * 0.010**3) / far.distribution.mean_volume())
    sim = ex.simulation()
    ins = sim.insertions[0]
    assert ins.distribution == DIST and "insertion:size_distribution" in sim.features()
    # what must fit: the largest particle (region inside the rim, 3 d_max tall; removal depth)
    assert ins.region.radius == pytest.approx(0.075 - 1.5 * 0.0096)
    assert ins.region.z_hi - ins.region.z_lo == pytest.approx(3 * 0.0096)
    assert sim.removals[0].keep.z_lo == -0.0096
    # the smallest: time step and skin
    assert sim.dt == pytest.approx(ex.dt_fraction * rayleigh_time(0.0032, SOIL), rel=1e-12)
    assert sim.verlet_skin() == pytest.approx(0.3 * 0.0032)
    # the overflow rule's minimum count is in mean particles: one layer + a 40° cone
    Rd = 0.065
    cone = math.pi * Rd**3 * math.tan(math.radians(40)) / 3 * 0.6 / v_mean
    assert ex.min_particles() == int(0.9 * (Rd / (0.5 * d_mv)) ** 2 + cone)


def test_funnel_pile_is_binned_by_the_mean_volume_diameter():
    """The measurement's bins are d wide: a pile whose on-disc particles are mostly the small
    ones is still binned by the experiment's d, not by their median."""
    from refdem.experiments.pile_measure import measure_pile

    ex = FunnelRepose(DIST)
    rng = np.random.default_rng(0)
    n = 400
    r = np.where(rng.random(n) < 0.8, 0.0032, 0.0048)
    rho = rng.uniform(0, 0.06, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    z = r + (0.06 - rho) * math.tan(math.radians(30.0))
    x = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])

    class R:
        final = {"x": x, "radius": r}

    m = ex.measure(R)
    direct = measure_pile(x, r, 0.065, z_max=ex.drop_height, d=ex.d)
    median = measure_pile(x, r, 0.065, z_max=ex.drop_height)
    assert m.fit_points == direct.fit_points != median.fit_points
    assert m.angle_fit_deg == direct.angle_fit_deg
    for bad in (0.0, -0.008, math.nan):
        with pytest.raises(ValueError, match="d must be"):
            measure_pile(x, r, 0.065, d=bad)


def test_drum_sizes_follow_the_documented_diameters():
    ex = RotatingDrum(DIST, rpm=30)
    v_mean = DIST.mean_volume()
    assert ex.fill_count() == round(0.3 * 0.6 * (math.pi / 4 * 0.2**2 * 0.04) / v_mean)
    assert ex.d == pytest.approx((6 * v_mean / math.pi) ** (1 / 3), rel=1e-14)
    sim = ex.simulation(seed=1)
    dt, per = ex.time_step()
    assert sim.dt == dt and dt <= ex.dt_fraction * rayleigh_time(0.0032, SOIL) and per * dt == pytest.approx(0.05)
    # the skin is the backend's (Simulation.verlet_skin: 0.3 × the smallest radius present,
    # here the fill's smallest draw, just above the distribution's 3.2 mm)
    assert sim.verlet_skin() == pytest.approx(0.3 * sim.particles.radius.min()) and sim.verlet_skin() >= 0.3 * 0.0032
    r = sim.particles.radius
    assert r.min() >= 0.0032 and r.max() <= 0.0048 and np.ptp(r) > 0.001


@pytest.mark.parametrize("cls, kwargs, match", [
    (FunnelRepose, dict(particle_diameter=UniformRadius(0.01, 0.026)), "outlet"),
    (FunnelRepose, dict(particle_diameter={"distribution": "Gaussian", "mean": 0.004}), "unknown size distribution"),
    (FunnelRepose, dict(particle_diameter={"distribution": "UniformRadius", "r_min": 0.004}), "UniformRadius takes"),
    (FunnelRepose, dict(particle_diameter="8 mm"), "particle_diameter"),
    (FunnelRepose, dict(particle_diameter=True), "particle_diameter"),
    (FunnelRepose, dict(particle_diameter=math.nan), "particle_diameter"),
    (RotatingDrum, dict(particle_diameter={"distribution": "UniformRadius", "r_min": 0.005, "r_max": 0.004}),
     "particle_diameter"),
    (RotatingDrum, dict(particle_diameter=UniformRadius(0.005, 0.0101)), "0.02 m across"),
])
def test_bad_sizes_are_refused_by_name(cls, kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        cls(**kwargs)


# --------------------------------------------------------------------------- runs
#: a short polydisperse funnel pour: 180 particles of 8–10 mm, 0.6 s (numba 1.8 s, numpy 2.3 s
#: on a loaded 2-core machine); contacts between unequal spheres, with the cone and the disc
SHORT_FUNNEL = dict(particle_diameter=UniformRadius(0.004, 0.005), rate=300.0, max_time=0.6)
#: a short polydisperse drum: 14–17 mm, 120 rpm (0.5 s turns: 1.5 s simulated)
SHORT_DRUM = dict(particle_diameter=UniformRadius(0.007, 0.0085), rpm=120.0)


def test_funnel_numba_equals_the_reference_with_a_distribution():
    _numba()
    ex = FunnelRepose(**SHORT_FUNNEL)
    ref, got = ex.run(backend="numpy", seed=3), ex.run(backend="numba", seed=3)
    assert ref["inserted"] == got["inserted"] > 150 and ref.result.info["contacts"] > 20
    assert ref["removed"] == got["removed"] and ref["steps"] == got["steps"]
    r = ref.result.final["radius"]
    assert r.min() >= 0.004 and r.max() <= 0.005 and np.ptp(r) > 0.0008
    # measured: 0 difference in every array (the same bits); the same insertion draws
    for k in ("ids", "radius", "x", "v", "omega"):
        np.testing.assert_array_equal(got.result.final[k], ref.result.final[k], err_msg=k)


def test_drum_numba_equals_the_reference_with_a_distribution():
    _numba()
    ex = RotatingDrum(**SHORT_DRUM)
    ref, got = ex.run(backend="numpy", seed=2), ex.run(backend="numba", seed=2)
    assert ref["n_samples"] == got["n_samples"] == 10 and ref["lost"] == 0
    for fr, fg in zip(ref.result.frames, got.result.frames):   # measured: 0 (the same bits)
        np.testing.assert_array_equal(fg["x"], fr["x"])
    for k in ("dynamic_angle_deg", "dynamic_angle_std_deg", "mean_slope"):
        assert got[k] == ref[k], k


def test_funnel_on_liggghts_with_a_distribution():
    """LIGGGHTS inserts the distribution from 20 equal-number size classes
    (particledistribution/discrete/numberbased): the radii come from those classes, inside
    the distribution's range, and more than one class appears."""
    _liggghts()
    ex = FunnelRepose(**SHORT_FUNNEL, model="native")
    assert ex.problems("liggghts") == []
    obs = ex.run(backend="liggghts", seed=3)
    r = obs.result.final["radius"]
    assert obs["inserted"] > 150 and r.size == obs["inserted"] - obs["removed"]
    assert r.min() >= 0.004 * (1 - 1e-9) and r.max() <= 0.005 * (1 + 1e-9)
    assert np.unique(np.round(r, 9)).size >= 5


def test_drum_on_liggghts_with_a_distribution():
    """The drum's polydisperse fill reaches LIGGGHTS as given particles (read_data): the same
    radii as the reference's fill of that seed."""
    _liggghts()
    ex = RotatingDrum(**SHORT_DRUM, model="native")
    obs = ex.run(backend="liggghts", seed=2)
    fill = ex.fill(seed=2).radius
    assert obs["n_samples"] == 10 and obs["lost"] == 0 and obs["particles"] == fill.size
    np.testing.assert_allclose(np.sort(obs.result.final["radius"]), np.sort(fill), rtol=1e-6)
