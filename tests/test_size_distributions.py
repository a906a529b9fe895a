"""Size distributions (refdem.distributions) and polydisperse insertion on every backend.

What must hold: samples follow each distribution (Kolmogorov–Smirnov against closed-form CDFs,
chi-square for discrete classes); mass fractions given by mass (DiscreteSizes basis="mass", a
sieve curve) come back within the sampling error computed here by the delta method; a pour
inserts sizes that follow the distribution; the time step follows the smallest particle, the
skin the smallest radius, the insertion interval the largest; bad input is refused by name.

Statistical checks run at fixed seeds, so they are deterministic; each threshold (p > 0.01,
|error| < 4 standard errors) would fail for a wrong distribution — the "power" tests show the
same samples rejecting a wrong one.
"""
import math

import numpy as np
import pytest
from scipy import stats

import refdem
from conftest import require
from refdem.distributions import (DiscreteSizes, Monodisperse, SieveCurve, SizeDistribution,
                                  UniformRadius, as_distribution)
from refdem.errors import InvalidParameterError
from refdem.placement import place_particles
from refdem.regions import Box
from refdem.simulation import Insertion

SOIL, STEEL = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
PROPS = refdem.PairProperties(restitution=0.3, friction=0.6, rolling_friction=0.2)
N_SAMPLE = 20_000
P_MIN = 0.01  # smallest p-value accepted at a fixed seed (direct sampling)
P_POUR = 1e-3  # the same for the pours (see test_a_pour_inserts_the_distribution)

# a sieve analysis in m (diameters) with one empty interval, cumulative mass passing
SIEVE = SieveCurve(sizes=(1.0e-3, 1.6e-3, 2.0e-3, 2.5e-3, 4.0e-3), passing=(0.0, 0.15, 0.15, 0.55, 1.0))
DISCRETE_MASS = DiscreteSizes(radii=(1.5e-3, 0.6e-3, 1.0e-3), fractions=(0.5, 0.2, 0.3), basis="mass")


# --------------------------------------------------------------------------- sampling
def test_uniform_radius_follows_its_closed_form():
    d = UniformRadius(0.5e-3, 1.5e-3)
    r = d.sample(np.random.default_rng(1), N_SAMPLE)
    assert r.min() >= 0.5e-3 and r.max() <= 1.5e-3
    assert stats.kstest(r, stats.uniform(loc=0.5e-3, scale=1.0e-3).cdf).pvalue > P_MIN
    # power: the same sample rejects a 10 % narrower range
    assert stats.kstest(r, stats.uniform(loc=0.55e-3, scale=0.9e-3).cdf).pvalue < 1e-6
    # E[r³] = (b⁴ − a⁴) / (4 (b − a))
    a, b = 0.5e-3, 1.5e-3
    assert d.mean_volume() == pytest.approx(4 / 3 * math.pi * (b**4 - a**4) / (4 * (b - a)), rel=1e-12)


def _mass_fraction_se(n, r_classes, n_fractions, k):
    """Standard error of the sample mass fraction of class k (delta method for a ratio of
    means): w = Σ a_i / Σ b_i with a = r³ 1[class k], b = r³ gives
    Var(ŵ) ≈ E[(a − w b)²] / (n E[b]²)."""
    r3 = np.asarray(r_classes) ** 3
    nf = np.asarray(n_fractions)
    w = nf[k] * r3[k] / np.dot(nf, r3)
    ind = np.zeros(len(nf))
    ind[k] = 1.0
    return math.sqrt(np.dot(nf, r3**2 * (ind - w) ** 2) / n) / np.dot(nf, r3)


def test_discrete_mass_basis_recovers_its_mass_fractions():
    d = DISCRETE_MASS
    # n_k ∝ w_k / r_k³, by hand
    raw = np.array([0.5 / 1.5**3, 0.2 / 0.6**3, 0.3 / 1.0**3])
    np.testing.assert_allclose(d.number_fractions, raw / raw.sum(), rtol=1e-12)
    r = d.sample(np.random.default_rng(2), N_SAMPLE)
    assert set(np.unique(r)) == {1.5e-3, 0.6e-3, 1.0e-3}
    for k, rk in enumerate(d.radii):
        got = np.sum(r[r == rk] ** 3) / np.sum(r**3)
        se = _mass_fraction_se(N_SAMPLE, d.radii, d.number_fractions, k)  # 0.003–0.006 here
        assert abs(got - d.fractions[k]) < 4 * se, (rk, got, d.fractions[k], se)  # |z| ≤ 1.8 measured
    # counts follow the number fractions (chi-square); power: not the mass fractions
    counts = np.array([np.sum(r == rk) for rk in d.radii])
    assert stats.chisquare(counts, N_SAMPLE * d.number_fractions).pvalue > P_MIN
    assert stats.chisquare(counts, N_SAMPLE * np.asarray(d.fractions)).pvalue < 1e-6


def test_discrete_number_basis_and_classes_are_exact():
    d = DiscreteSizes(radii=(2e-3, 1e-3), fractions=(0.25, 0.75))
    r, f = d.classes()
    np.testing.assert_array_equal(r, [1e-3, 2e-3])
    np.testing.assert_allclose(f, [0.75, 0.25], rtol=1e-15)
    counts = np.bincount((d.sample(np.random.default_rng(3), N_SAMPLE) > 1.5e-3).astype(int))
    assert stats.chisquare(counts, [0.75 * N_SAMPLE, 0.25 * N_SAMPLE]).pvalue > P_MIN
    assert d.mean_volume() == pytest.approx(4 / 3 * math.pi * (0.75 * 1e-9 + 0.25 * 8e-9), rel=1e-12)


def _sieve_s6(curve: SieveCurve):
    """Per interval, ∫ r⁶ dF and N_k (unnormalised), derived here from the definition:
    number density (m_k/Δd) d⁻³ in interval k, so N_k = m_k/Δd (lo⁻² − hi⁻²)/2 and
    ∫ (d/2)⁶ (m_k/Δd) d⁻³ dd = m_k/Δd (hi⁴ − lo⁴)/(4·64)."""
    d = np.asarray(curve.sizes)
    m = np.diff(curve.passing)
    lo, hi = d[:-1], d[1:]
    N = m / (hi - lo) * (lo**-2 - hi**-2) / 2
    S6 = m / (hi - lo) * (hi**4 - lo**4) / (4 * 64)
    return N, S6


def test_sieve_curve_recovers_the_mass_passing_each_sieve():
    curve = SIEVE
    r = curve.sample(np.random.default_rng(4), N_SAMPLE)
    assert r.min() >= 0.5e-3 and r.max() <= 2.0e-3
    assert not np.any((r > 0.8e-3) & (r < 1.0e-3))  # the empty 1.6–2.0 mm interval
    N, S6 = _sieve_s6(curve)
    Er3 = 1.0 / (8 * N.sum())  # Σ m_k = 1 over Σ N_k, per d³ → r³
    assert curve.mean_volume() == pytest.approx(4 / 3 * math.pi * Er3, rel=1e-12)
    E6 = S6 / N.sum()  # ∫ r⁶ dF per interval
    for k in range(1, len(curve.sizes) - 1):
        P = curve.passing[k]
        got = np.sum(r[2 * r <= curve.sizes[k]] ** 3) / np.sum(r**3)
        below = np.arange(len(E6)) < k
        se = math.sqrt((np.sum(E6[below]) * (1 - P) ** 2 + np.sum(E6[~below]) * P**2) / N_SAMPLE) / Er3
        assert abs(got - P) < 4 * se, (curve.sizes[k], got, P, se)  # se 0.002–0.006, |z| ≤ 0.09 measured


def test_sieve_cdf_is_the_number_distribution_of_the_curve():
    """Integrating r³ dF over the number CDF gives back the linear sieve curve (mass uniform
    in diameter within each interval); and the samples follow that CDF (KS)."""
    curve = SIEVE
    grid = np.linspace(curve.min_radius, curve.max_radius, 200_001)
    dF = np.diff(curve.cdf(grid))
    mid = 0.5 * (grid[1:] + grid[:-1])
    M = np.concatenate([[0.0], np.cumsum(mid**3 * dF)])
    M /= M[-1]
    # midpoint-rule error measured 1.9e-11; the bar is ~10× that
    np.testing.assert_allclose(M, np.interp(2 * grid, curve.sizes, curve.passing), atol=2e-10)
    r = curve.sample(np.random.default_rng(5), N_SAMPLE)
    assert stats.kstest(r, curve.cdf).pvalue > P_MIN
    # power: a curve spread uniformly in *number* over the same range is rejected
    wrong = UniformRadius(curve.min_radius, curve.max_radius)
    assert stats.kstest(r, wrong.cdf).pvalue < 1e-6


@pytest.mark.parametrize("dist", [UniformRadius(0.5e-3, 1.5e-3), SIEVE])
def test_classes_keep_number_and_mass(dist):
    r, f = dist.classes(max_classes=6)
    assert len(r) <= 6 and np.all(np.diff(r) > 0)
    assert f.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.dot(f, 4 / 3 * math.pi * r**3) == pytest.approx(dist.mean_volume(), rel=1e-12)
    assert dist.min_radius <= r[0] and r[-1] <= dist.max_radius


@pytest.mark.parametrize("dist", [Monodisperse(1e-3), UniformRadius(0.5e-3, 1e-3), DISCRETE_MASS, SIEVE])
def test_to_dict_round_trips(dist):
    d = dist.to_dict()
    assert d["distribution"] == type(dist).__name__
    import json

    assert SizeDistribution.from_dict(json.loads(json.dumps(d))) == dist


def test_sampling_is_reproducible_for_a_seed():
    a = SIEVE.sample(np.random.default_rng(9), 100)
    b = SIEVE.sample(np.random.default_rng(9), 100)
    np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("make, words", [
    (lambda: Monodisperse(0.0), "positive"),
    (lambda: Monodisperse(float("nan")), "positive"),
    (lambda: UniformRadius(2e-3, 1e-3), "r_min < r_max"),
    (lambda: UniformRadius(-1e-3, 1e-3), "positive"),
    (lambda: DiscreteSizes((1e-3, 2e-3), (0.5, 0.4)), "sum to 1"),
    (lambda: DiscreteSizes((1e-3, 2e-3), (30, 70)), "sum to 1"),
    (lambda: DiscreteSizes((1e-3, -2e-3), (0.5, 0.5)), "positive"),
    (lambda: DiscreteSizes((1e-3, 1e-3), (0.5, 0.5)), "distinct"),
    (lambda: DiscreteSizes((1e-3, 2e-3), (1.2, -0.2)), "≥ 0"),
    (lambda: DiscreteSizes((1e-3,), (0.5, 0.5)), "one fraction per radius"),
    (lambda: DiscreteSizes((1e-3, 2e-3), (0.5, 0.5), basis="volume"), "basis"),
    (lambda: SieveCurve((2e-3, 1e-3), (0.0, 1.0)), "ascending"),
    (lambda: SieveCurve((1e-3, 2e-3), (0.0, 0.9)), "end at 1"),
    (lambda: SieveCurve((1e-3, 2e-3), (0.2, 1.0)), "start at 0"),
    (lambda: SieveCurve((1e-3, 2e-3, 3e-3), (0.0, 0.7, 0.5)), "non-decreasing"),
    (lambda: SieveCurve((1e-3,), (1.0,)), "at least two"),
    (lambda: SieveCurve((0.0, 1e-3), (0.0, 1.0)), "positive"),
    (lambda: SizeDistribution.from_dict({"distribution": "LogNormal"}), "unknown size distribution"),
    (lambda: SizeDistribution.from_dict({"distribution": "UniformRadius", "r_min": 1e-3}), "takes"),
    (lambda: as_distribution("1mm"), "SizeDistribution"),
    (lambda: Insertion(region=Box((0, 0, 0), (1, 1, 1)), radius=-1e-3, material="x", rate=1.0), "positive"),
    (lambda: UniformRadius(1e-3, 2e-3).classes(0), "max_classes"),
])
def test_bad_input_is_refused_by_name(make, words):
    with pytest.raises(InvalidParameterError, match=words):
        make()


# --------------------------------------------------------------------------- the simulation
def _sim(dist, total=400, **kw):
    half = 0.02
    walls = [w for w in refdem.box_walls(STEEL, (-half, -half, 0.0), (half, half, 0.2)) if w.name != "box_hi2"]
    ins = Insertion(region=Box((-half, -half, 0.01), (half, half, 0.03)), radius=dist, material=SOIL.name,
                    rate=1e5, total=total, interval=1e-3, velocity=(0.0, 0.0, -1.0))
    return refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, SOIL.name): PROPS, (SOIL.name, STEEL.name): PROPS},
        walls=walls, insertions=[ins], **kw)


def _rayleigh(R, mat):
    # Rayleigh time π R sqrt(ρ/G) / (0.1631 ν + 0.8766) (Li, Xu & Thornton 2005)
    return math.pi * R * math.sqrt(mat.density / mat.shear_modulus) / (0.1631 * mat.poisson_ratio + 0.8766)


def test_time_step_skin_and_interval_follow_the_extreme_sizes():
    dist = UniformRadius(0.4e-3, 1.6e-3)
    sim = _sim(dist, stop=refdem.StopRule(max_time=1e-3))
    assert sim.dt == pytest.approx(sim.dt_fraction * _rayleigh(0.4e-3, SOIL), rel=1e-12)
    assert sim.verlet_skin() == pytest.approx(0.3 * 0.4e-3, rel=1e-12)
    ins = Insertion(region=Box((0, 0, 0), (1, 1, 1)), radius=dist, material=SOIL.name, rate=1.0)
    # clears the largest diameter falling from rest: ½ g t² = 2 R_max
    assert ins.interval_for((0, 0, -9.81), 1e-9) == pytest.approx(math.sqrt(4 * 1.6e-3 / 9.81), rel=1e-12)
    one = Insertion(region=ins.region, radius=1e-3, material="x", rate=1.0)
    assert one.distribution == Monodisperse(1e-3) and one.radius == 1e-3
    # one size given as a distribution is kept as that float (readers of ``radius`` need a number)
    for d in (Monodisperse(2e-3), DiscreteSizes((1e-3, 2e-3), (0.0, 1.0)), Monodisperse(2e-3).to_dict()):
        assert Insertion(region=ins.region, radius=d, material="x", rate=1.0).radius == 2e-3
    assert Insertion(region=ins.region, radius=SIEVE.to_dict(), material="x", rate=1.0).distribution == SIEVE


@pytest.mark.parametrize("dist", [UniformRadius(0.6e-3, 1.2e-3), SIEVE, DISCRETE_MASS],
                         ids=["uniform", "sieve", "discrete-mass"])
def test_a_pour_inserts_the_distribution(backend, model_for, dist):
    sim = _sim(dist, stop=refdem.StopRule(max_time=5.5e-3), model=model_for())
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=11)
    r = res.final["radius"]
    assert res.inserted == 400 and r.shape[0] == 400
    # the skin follows the smallest radius (numba takes a multiple of the default: its own
    # rebuild/row trade-off, refdem_numba.backend.SKIN_FACTOR)
    factor = 1.0
    if backend == "numba":
        from refdem_numba.backend import SKIN_FACTOR as factor
    assert res.info["skin"] == pytest.approx(factor * 0.3 * dist.min_radius, rel=1e-12)
    assert res.dt == pytest.approx(sim.dt_fraction * _rayleigh(dist.min_radius, SOIL), rel=1e-12)
    assert r.min() >= dist.min_radius and r.max() <= dist.max_radius
    # 400 draws: p-values at seed 11 are 0.011 (uniform), 0.024 (sieve), 0.035 (discrete), the
    # same on both backends; over seeds 0–29 the uniform and sieve p-values are themselves
    # uniform (KS p = 0.88, 0.49), so no bias; the bar is 1e-3 so that a change in the random
    # stream (not in the physics) fails this only 1 time in 1000
    if isinstance(dist, DiscreteSizes):
        counts = np.array([np.sum(r == rk) for rk in dist.radii])
        assert counts.sum() == 400
        assert stats.chisquare(counts, 400 * dist.number_fractions).pvalue > P_POUR
    else:
        assert stats.kstest(r, dist.cdf).pvalue > P_POUR
    # no placement overlap (one would start at up to a full radius): the worst pair overlap
    # after the short fall is 2.2e-4 of the smaller radius (sieve; 0 for the others)
    x = res.final["x"]
    from scipy.spatial import cKDTree

    pairs = cKDTree(x).query_pairs(2 * r.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = (r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)) / np.minimum(r[i], r[j])
    assert overlap.max(initial=0.0) < 3e-3


def test_a_crowded_insertion_keeps_the_distribution(backend):
    """A region too small for what the rate asks (about 30 of the ~100 wanted fit per batch):
    large radii fail more often, so dropping the unplaced ones would bias the inserted sizes
    small (measured: KS p = 2e-12, mean radius 0.87 mm instead of 1.0 mm); carrying them to
    the next batch keeps the distribution (p = 0.50 at this seed)."""
    dist = UniformRadius(0.5e-3, 1.5e-3)
    ins = Insertion(region=Box((-0.006, -0.006, 0.01), (0.006, 0.006, 0.016)), radius=dist,
                    material=SOIL.name, rate=4e4, total=300, interval=1e-3, velocity=(0.0, 0.0, -3.0),
                    max_attempts=20)
    sim = refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, SOIL.name): PROPS, (SOIL.name, STEEL.name): PROPS},
        insertions=[ins], stop=refdem.StopRule(max_time=0.014))
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=3)
    assert res.inserted == 300
    assert stats.kstest(res.final["radius"], dist.cdf).pvalue > P_POUR


def test_numba_follows_the_reference_through_a_polydisperse_pour():
    """The numba backend inherits the reference's insertion: the same radii at the same places,
    then the same trajectories (mixed radii in every pair and wall contact) as the reference."""
    if "numba" not in refdem.list_backends():
        pytest.skip("numba backend not installed")
    half = 0.006
    walls = [w for w in refdem.box_walls(STEEL, (-half, -half, 0.0), (half, half, 0.2)) if w.name != "box_hi2"]
    ins = Insertion(region=Box((-half, -half, 0.004), (half, half, 0.012)), radius=SIEVE, material=SOIL.name,
                    rate=2e4, total=120, interval=1e-3, velocity=(0.0, 0.0, -0.5))
    sim = refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, SOIL.name): PROPS, (SOIL.name, STEEL.name): PROPS},
        model=refdem.ContactModel(rolling="cdt"), walls=walls, insertions=[ins],
        stop=refdem.StopRule(max_time=0.03))
    ref = refdem.get_backend("numpy").run(sim, seed=4)
    got = refdem.get_backend("numba").run(sim, seed=4)
    assert ref.inserted == got.inserted and ref.inserted > 100 and ref.info["contacts"] > 50
    np.testing.assert_array_equal(got.final["radius"], ref.final["radius"])
    for k in ("x", "v", "omega"):
        scale = np.abs(ref.final[k]).max()
        # measured: 0 (bit for bit); the bound is the trajectory tests' TRAJECTORY_RTOL
        assert np.abs(got.final[k] - ref.final[k]).max() <= 1e-9 * scale, k


def test_a_size_distribution_is_a_feature_a_backend_declares():
    sim = _sim(UniformRadius(0.6e-3, 1.2e-3), stop=refdem.StopRule(max_time=1e-3))
    assert "insertion:size_distribution" in sim.features()
    assert "insertion:size_distribution" not in _sim(1e-3, stop=refdem.StopRule(max_time=1e-3)).features()


# --------------------------------------------------------------------------- placement
def test_placement_never_overlaps_and_respects_each_radius():
    rng = np.random.default_rng(6)
    region = Box((0, 0, 0), (0.01, 0.01, 0.01))
    x0 = np.array([[0.005, 0.005, 0.005]])
    r0 = np.array([2e-3])
    radii = UniformRadius(0.3e-3, 1.5e-3).sample(rng, 100)
    floor = refdem.Plane(material=STEEL, point=(0, 0, 0.002), normal=(0, 0, 1))
    x, r = place_particles(rng, region, radii, x0, r0, [floor], t=0.0, max_attempts=20)
    assert 0 < x.shape[0] <= 100 and r.shape == (x.shape[0],)
    assert np.all(np.isin(r, radii))
    assert np.all(x - r[:, None] >= 0) and np.all(x + r[:, None] <= 0.01)  # wholly inside
    assert np.all(x[:, 2] - r > 0.002)  # clear of the floor
    assert np.all(np.linalg.norm(x - x0, axis=1) >= r + r0[0])
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(d, np.inf)
    assert np.all(d > r[:, None] + r[None, :])
    # deterministic for a seed: the same generator state gives the same placement
    rng2 = np.random.default_rng(6)
    UniformRadius(0.3e-3, 1.5e-3).sample(rng2, 100)
    x2, r2 = place_particles(rng2, region, radii, x0, r0, [floor], t=0.0, max_attempts=20)
    np.testing.assert_array_equal(x, x2)
    np.testing.assert_array_equal(r, r2)
