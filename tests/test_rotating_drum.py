"""The rotating drum (refdem.experiments.RotatingDrum, issue 14 item 2): the measurement on
synthetic beds of known slope, the fill, the drum's wall motions, a short run on every
backend, numba against the reference, and bad input."""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

import refdem
from refdem.distributions import UniformRadius
from refdem.errors import InvalidParameterError
from refdem.experiments import RotatingDrum, from_dict
from refdem.experiments.rotating_drum import measure_bed

D = 0.006


# --------------------------------------------------------------------------- the measurement
def _tilted_bed(slope, d=D, n_surface=4000, seed=0, x_range=(-0.08, 0.08)):
    """A bed whose free surface is the plane z = a + slope·x exactly: surface particles
    (radius d/2, random x and |y| < 0.02 − d) touch it from below (z + r = a + slope·x), and
    buried particles lie well under it."""
    rng = np.random.default_rng(seed)
    r = 0.5 * d
    a = -0.01
    xs = rng.uniform(*x_range, n_surface)
    ys = rng.uniform(-(0.02 - d) * 0.999, (0.02 - d) * 0.999, n_surface)
    surface = np.stack([xs, ys, a + slope * xs - r], axis=1)
    xb = rng.uniform(*x_range, 2000)
    buried = np.stack([xb, rng.uniform(-0.02 + r, 0.02 - r, 2000), a + slope * xb - r - rng.uniform(2 * d, 0.05, 2000)],
                      axis=1)
    return np.concatenate([surface, buried]), r, a


def _slope_bound(sample, slope, d):
    """The largest slope error the binning allows: the highest top in a bin lies somewhere in
    the bin, so its height differs from the plane's at the bin centre by e ≤ |slope|·d/2; a
    least-squares slope moves by at most e·Σ|x_i − x̄| / Σ(x_i − x̄)² for such errors."""
    c = sample.bin_x - sample.bin_x.mean()
    return 0.5 * abs(slope) * d * np.abs(c).sum() / (c**2).sum()


@pytest.mark.parametrize("angle_deg", [5.0, 25.0, 40.0])
@pytest.mark.parametrize("sign", [-1, 1])
def test_measure_bed_on_a_tilted_plane_recovers_its_angle(angle_deg, sign):
    slope = sign * math.tan(math.radians(angle_deg))
    x, r, _ = _tilted_bed(slope)
    s = measure_bed(x, r, D)
    bound = _slope_bound(s, slope, D)
    assert abs(s.slope - slope) <= bound * 1.0001, (s.slope, slope, bound)
    # dense surface particles: the top in each bin is near its uphill end at every bin, so the
    # real error is far below the worst case (measured 0.0014–0.0038 of it, ≤ 0.011°); the
    # angle's bound follows from the slope's (|d atan| ≤ |d slope|)
    assert abs(s.angle_deg - angle_deg) <= math.degrees(bound) + 1e-9
    assert np.sign(s.slope) == sign


def test_measure_bed_bins_the_central_60_percent_in_bins_of_d():
    slope = -0.5
    x, r, _ = _tilted_bed(slope)
    s = measure_bed(x, r, D)
    sel = np.abs(x[:, 1]) < 0.02 - D
    lo, hi = x[sel, 0].min(), x[sel, 0].max()
    assert s.x_lo == pytest.approx(lo + 0.2 * (hi - lo), abs=1e-15)
    assert s.x_hi == pytest.approx(hi - 0.2 * (hi - lo), abs=1e-15)
    assert np.allclose(np.diff(s.bin_x), D)  # dense surface: every bin filled, width d
    assert s.bin_x.size == int(0.6 * (hi - lo) / D)
    assert s.bin_x.min() > s.x_lo and s.bin_x.max() < s.x_hi


def test_measure_bed_ignores_the_end_walls_and_the_outer_40_percent():
    """Particles piled up against the end walls (|y| ≥ 0.02 − d) and a lip climbing the drum
    wall at the bed's ends (outside the central 60 %) must not change the fit."""
    slope = -0.6
    x, r, a = _tilted_bed(slope, x_range=(-0.06, 0.06))
    clean = measure_bed(x, r, D)
    rng = np.random.default_rng(5)
    n = 300
    xe = rng.uniform(-0.06, 0.06, n)
    at_ends = np.stack([xe, rng.choice([-1, 1], n) * rng.uniform(0.02 - D, 0.02 - r, n),
                        a + slope * xe + 0.03], axis=1)                       # far above the plane
    lip_x = np.concatenate([rng.uniform(-0.08, -0.06 - 1e-4, 40), rng.uniform(0.06 + 1e-4, 0.08, 40)])
    lip = np.stack([lip_x, rng.uniform(-0.01, 0.01, 80), np.full(80, 0.05)], axis=1)  # high lips
    # the lips widen the extent to [-0.08, 0.08]: keep it known, and the central 60 % is then
    # [-0.048, 0.048], inside the plane's part [-0.06, 0.06]
    lip[0, 0], lip[-1, 0] = -0.08, 0.08
    dirty = measure_bed(np.concatenate([x, at_ends, lip]), r, D)
    assert dirty.x_lo == pytest.approx(-0.048) and dirty.x_hi == pytest.approx(0.048)
    assert abs(dirty.slope - slope) <= _slope_bound(dirty, slope, D) * 1.0001
    # without the selection the high particles would dominate: the end-wall pile is 30 mm up
    assert np.all(dirty.bin_top <= a + slope * dirty.bin_x + 0.5 * abs(slope) * D + 1e-12)
    assert math.isfinite(clean.slope)


def test_measure_bed_with_too_few_bins_gives_nan():
    x = np.array([[0.0, 0.0, -0.09], [0.004, 0.0, -0.09]])
    s = measure_bed(x, D / 2, D)
    assert math.isnan(s.slope) and math.isnan(s.angle_deg)


# --------------------------------------------------------------------------- fill and walls
@pytest.mark.parametrize("d", [0.006, 0.010, 0.016])
def test_fill_count_and_positions(d):
    ex = RotatingDrum(d)
    v_drum = math.pi / 4 * 0.20**2 * 0.04
    assert ex.fill_count() == round(0.3 * 0.6 * v_drum / (math.pi / 6 * d**3))
    p = ex.fill(seed=3)
    assert len(p) == ex.fill_count()
    assert np.all(p.v == 0) and np.all(p.omega == 0)
    # inside the drum, clear of its walls
    assert np.all(np.hypot(p.x[:, 0], p.x[:, 2]) + p.radius <= 0.1)
    assert np.all(np.abs(p.x[:, 1]) + p.radius <= 0.02)
    # non-overlapping
    from scipy.spatial import cKDTree

    assert not cKDTree(p.x).query_pairs(d * (1 - 1e-9))
    # in the lower half; a coarse fill (few lattice layers fit between the end walls) takes
    # the lowest layers that hold N, at most one layer (1.05 d) above the axis here
    if d <= 0.006:
        assert np.all(p.x[:, 2] < 0)
    assert p.x[:, 2].max() < 1.1 * d
    # reproducible from the seed, different for another seed
    assert np.array_equal(ex.fill(seed=3).x, p.x)
    assert not np.array_equal(ex.fill(seed=4).x, p.x)


def test_fill_count_with_a_size_distribution_uses_the_mean_volume():
    dist = UniformRadius(0.004, 0.006)
    ex = RotatingDrum(dist)
    v_drum = math.pi / 4 * 0.20**2 * 0.04
    assert ex.fill_count() == round(0.3 * 0.6 * v_drum / dist.mean_volume())
    assert ex.d == pytest.approx((6 * dist.mean_volume() / math.pi) ** (1 / 3))
    p = ex.fill(seed=1)
    assert p.radius.min() >= 0.004 and p.radius.max() <= 0.006 and np.ptp(p.radius) > 0.001
    assert from_dict(ex.to_dict()) == ex


@pytest.mark.parametrize("d", [0.006, 0.008])
def test_a_wide_size_spread_fills_on_the_close_packed_lattice(d):
    """Radius spread 0.4 (the polydispersity effect's step): the largest grain sets the cubic
    lattice's spacing and the whole drum has too few sites (measured: 1,444 for 1,724 grains
    at d = 6 mm, 588 for 727 at 8 mm); the close-packed fallback holds them, no two overlapping,
    all inside the drum."""
    from scipy.spatial import cKDTree

    r = d / 2
    ex = RotatingDrum(UniformRadius(0.6 * r, 1.4 * r), rpm=30.0)
    p = ex.fill(seed=3)
    assert len(p) == ex.fill_count()
    assert np.all(np.hypot(p.x[:, 0], p.x[:, 2]) + p.radius <= 0.1)
    assert np.all(np.abs(p.x[:, 1]) + p.radius <= 0.02)
    i, j = np.array(sorted(cKDTree(p.x).query_pairs(2.5 * p.radius.max()))).T
    assert np.all(np.linalg.norm(p.x[i] - p.x[j], axis=1) >= p.radius[i] + p.radius[j])
    # the bed starts higher than the monodisperse one (the settling phase brings it down)
    assert p.x[:, 2].max() > 0


def test_a_spread_too_wide_for_any_lattice_says_so():
    with pytest.raises(InvalidParameterError, match="close-packed fill lattice"):
        RotatingDrum(UniformRadius(0.004 * 0.5, 0.004 * 1.5), rpm=30.0).fill(seed=1)


def test_the_end_discs_turn_with_the_drum():
    ex = RotatingDrum(0.012, rpm=30)
    sim = ex.simulation()
    assert [w.name for w in sim.walls] == ["drum", "end_back", "end_front"]
    assert all(w.motion is None for w in sim.walls)           # still while the fill settles
    warm, measure = sim.phases
    assert set(warm.motions) == {"drum", "end_back", "end_front"} and not measure.motions
    omega = 2 * math.pi * 30 / 60
    rng = np.random.default_rng(0)
    for w in sim.walls:
        moving = w.with_motion(warm.motions[w.name])
        np.testing.assert_array_equal(moving.angular_velocity_vector(1.0), [0.0, omega, 0.0])
        # every point of every wall moves as one rigid body turning about the y axis
        p = rng.uniform(-0.1, 0.1, (20, 3))
        np.testing.assert_allclose(moving.surface_velocity(p, 1.0), np.cross([0.0, omega, 0.0], p),
                                   rtol=0, atol=1e-15)
    assert sim.stop.max_time == 0.5 and warm.stop.max_time == measure.stop.max_time == 2.0
    # samples every 0.05 s exactly: a whole number of steps
    assert sim.record.every * sim.dt == pytest.approx(0.05, rel=1e-12)


def test_end_discs_at_rest_or_of_their_own_material():
    """Beside issue 14's drum: end discs that stay still while the shell turns, and end discs
    whose pair with the soil is their own (a glass window, or frictionless discs)."""
    still = RotatingDrum(0.012, rpm=30, end_walls="still").simulation()
    warm, _ = still.phases
    assert set(warm.motions) == {"drum"}
    assert [w.material.name for w in still.walls] == ["stainless_steel"] * 3
    smooth_pair = refdem.PairProperties(restitution=0.38, friction=0.0, rolling_friction=0.0)
    ex = RotatingDrum(0.012, rpm=30, soil_end_wall=smooth_pair)
    sim = ex.simulation()
    names = [w.material.name for w in sim.walls]
    assert names == ["stainless_steel", "stainless_steel_end", "stainless_steel_end"]
    assert sim.pairs[("black_soil", "stainless_steel_end")] == smooth_pair
    assert sim.pairs[("black_soil", "stainless_steel")] == ex.soil_wall   # the shell keeps its own
    end = sim.walls[1].material
    assert end.youngs_modulus == refdem.STAINLESS_STEEL.youngs_modulus and end.density == refdem.STAINLESS_STEEL.density
    assert set(sim.phases[0].motions) == {"drum", "end_back", "end_front"}
    # issue 14's drum at its defaults keeps the key its runs were stored under (the options
    # are left out of it there) and a changed end disc gets a key of its own
    base = RotatingDrum(0.012, rpm=30)
    assert base.key("numpy", 1) == RotatingDrum(0.012, rpm=30, end_walls="turning").key("numpy", 1)
    assert len({base.key("numpy", 1), ex.key("numpy", 1),
                RotatingDrum(0.012, rpm=30, end_walls="still").key("numpy", 1)}) == 3
    assert from_dict(ex.to_dict()) == ex


@pytest.mark.parametrize("kwargs, match", [
    (dict(end_walls="fixed"), r"end_walls must be one of \['turning', 'still'\]"),
    (dict(soil_end_wall=0.3), "soil_end_wall must be PairProperties"),
    (dict(end_wall_material=refdem.BLACK_SOIL), "end_wall_material needs soil_end_wall"),
    (dict(soil_end_wall=refdem.PairProperties(), end_wall_material=refdem.BLACK_SOIL), "a name of its own"),
])
def test_bad_end_disc_options_are_refused(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        RotatingDrum(0.012, rpm=30, **kwargs)


def test_frictionless_end_discs_exert_no_tangential_force():
    """With μ_s = μ_r = 0 against the end discs their contacts carry only a normal force (the
    contact log's F_t is zero there), while the shell's carry friction; short run, 16 mm."""
    backend = "numba" if "numba" in refdem.list_backends() else "numpy"
    pair = refdem.PairProperties(restitution=0.38, friction=0.0, rolling_friction=0.0)
    ex = RotatingDrum(FAST["particle_diameter"], rpm=FAST["rpm"], soil_end_wall=pair)
    sim = ex.simulation_for(backend, seed=2)
    sim.stop.max_time = 0.1
    sim.phases = [dataclasses.replace(sim.phases[0], stop=refdem.StopRule(max_time=0.2))]
    sim.record = refdem.Record(every=sim.record.every, fields=("x", "v", "radius"), contacts=True)
    res = refdem.get_backend(backend).run(sim, seed=2)
    ends = [-1 - k for k, w in enumerate(sim.walls) if w.name.startswith("end_")]
    shell = -1 - [w.name for w in sim.walls].index("drum")
    ft_ends, ft_shell = [], []
    for frame in res.frames[1:]:
        c = frame["contacts"]
        ft = np.linalg.norm(c["tangential_force"], axis=1)
        ft_ends.append(ft[np.isin(c["j"], ends)])
        ft_shell.append(ft[c["j"] == shell])
    ft_ends, ft_shell = np.concatenate(ft_ends), np.concatenate(ft_shell)
    assert ft_ends.size > 50 and ft_shell.size > 50            # both kinds of contact occur
    assert np.all(ft_ends == 0.0)                              # Coulomb's limit μ F_n = 0: exactly none
    assert np.median(ft_shell) > 0.0                           # the steel shell grips


@pytest.mark.parametrize("kwargs, match", [
    (dict(particle_diameter=0.0), "particle_diameter"),
    (dict(particle_diameter=-0.01), "particle_diameter"),
    (dict(particle_diameter=0.02), "particle_diameter"),
    (dict(particle_diameter="6mm"), "particle_diameter"),
    (dict(particle_diameter=0.006, rpm=0), "rpm"),
    (dict(particle_diameter=0.006, rpm=math.inf), "rpm"),
    (dict(particle_diameter=0.006, dt_fraction=1.5), "dt_fraction"),
    (dict(particle_diameter=UniformRadius(0.005, 0.011)), "0.02 m across"),
    (dict(particle_diameter=0.006, model="liggghts"), "model"),
])
def test_bad_input_is_refused_with_a_message(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        RotatingDrum(**kwargs)


# --------------------------------------------------------------------------- runs
#: the short run: 16 mm (105 particles), 60 rpm (a 1 s revolution): 2.5 s of simulated time
FAST = dict(particle_diameter=0.016, rpm=60.0)


@functools.lru_cache(maxsize=None)
def _fast_run(backend: str, rpm: float = 60.0):
    model = None if backend != "liggghts" else "native"
    ex = RotatingDrum(FAST["particle_diameter"], rpm=rpm, model=model)
    sim = ex.simulation_for(backend)
    missing = refdem.get_backend(backend).supports(sim)
    if missing:
        pytest.skip(f"backend {backend!r} lacks " + "; ".join(missing))
    return ex, ex.run(backend=backend, seed=2)


def test_short_run_samples_and_leans_the_right_way(backend):
    # measured on a quiet 2-core machine: numpy 6.9 s, numba 1.3 s, LIGGGHTS 15 s (79 s under load)
    ex, obs = _fast_run(backend)
    # one sample per 0.05 s over the measured 1 s revolution, each with a fit
    assert obs["n_samples"] == 20
    assert obs["lost"] == 0 and obs["particles"] == ex.fill_count()
    # rpm > 0: the drum turns about +y, its −x side rises, the surface falls towards +x
    assert obs["mean_slope"] < 0
    assert 5.0 < obs["dynamic_angle_deg"] < 70.0
    phases = [p["name"] for p in obs.info["phases"]]
    assert phases == ["main", "warm-up", "measure"]
    assert obs["physical_time"] == pytest.approx(2.5, abs=2 * obs.info["dt"])


def test_reversed_drum_leans_the_other_way():
    # on numba when installed (the same trajectories as the reference, 8x faster here)
    _, obs = _fast_run("numba" if "numba" in refdem.list_backends() else "numpy", -60.0)
    assert obs["n_samples"] == 20 and obs["mean_slope"] > 0


def test_numba_equals_the_reference():
    if "numba" not in refdem.list_backends():
        pytest.skip("numba backend not installed")
    _, ref = _fast_run("numpy")
    _, got = _fast_run("numba")
    # numba keeps the reference's order of operations: measured 0.0 m difference in every
    # position of every frame of this 9,650-step run (bit for bit); 1e-12 m leaves room for
    # round-off only (a trajectory that differs anywhere grows apart by far more over a run)
    assert len(got.result.frames) == len(ref.result.frames) == 51
    for fr, fg in zip(ref.result.frames, got.result.frames):
        np.testing.assert_allclose(fg["x"], fr["x"], rtol=0, atol=1e-12)
    for k in ("dynamic_angle_deg", "dynamic_angle_std_deg", "mean_slope"):
        assert got[k] == pytest.approx(ref[k], rel=1e-12), k


def test_pictures_and_vtk(tmp_path):
    from refdem.experiments.plots import plot_drum_angle, plot_drum_side, write_vtk

    ex, obs = _fast_run("numpy")
    assert plot_drum_side(ex, obs, tmp_path / "side.png").stat().st_size > 10_000
    assert plot_drum_angle(ex, obs, tmp_path / "angle.png").stat().st_size > 10_000
    paths = write_vtk(obs, tmp_path / "vtk")
    assert len(paths) == 1 + len(obs.result.frames)


def test_cli_writes_pictures_observables_and_a_summary(tmp_path):
    import json

    from refdem.app.cli import main

    backend = "numba" if "numba" in refdem.list_backends() else "numpy"
    assert main(["drum", "--diameter-mm", "16", "--rpm", "60", "--seeds", "3", "--backend", backend,
                 "--no-vtk", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    obs = json.loads((tmp_path / "seed3" / "observables.json").read_text())
    assert summary["seeds"] == [3] and summary["dynamic_angle_deg"] == [obs["values"]["dynamic_angle_deg"]]
    assert obs["values"]["n_samples"] == 20
    assert (tmp_path / "seed3" / "side.png").exists() and (tmp_path / "seed3" / "angle.png").exists()


def test_cli_end_disc_options_reach_the_experiment(tmp_path):
    """``refdem drum --end-walls still --end-wall-friction 0.3``: the experiment run (recorded
    in summary.json) has still end discs whose pair with the soil has μ_s = 0.3 and keeps the
    soil–steel pair's other properties; without the options it is issue 14's drum."""
    import argparse
    import json

    from refdem import paper
    from refdem.app.cli import main
    from refdem.app.drum import end_wall_options

    plain = argparse.Namespace(end_walls="turning", end_wall_friction=None, end_wall_rolling_friction=None)
    assert end_wall_options(plain) == {}
    backend = "numba" if "numba" in refdem.list_backends() else "numpy"
    assert main(["drum", "--diameter-mm", "16", "--rpm", "60", "--seeds", "3", "--backend", backend,
                 "--end-walls", "still", "--end-wall-friction", "0.3", "--no-vtk", "--out", str(tmp_path)]) == 0
    ex = from_dict(json.loads((tmp_path / "summary.json").read_text())["experiment"])
    steel = paper.soil_steel_properties()
    assert ex.end_walls == "still"
    assert ex.soil_end_wall == dataclasses.replace(steel, friction=0.3)
    assert ex.soil_wall == steel


@pytest.mark.slow
def test_numba_and_liggghts_agree_within_replicate_spread():
    """12 mm, 30 rpm, seeds 1–12, LIGGGHTS's contact conventions on both (so only the solvers
    differ, and the fill is the same): the mean dynamic angles differ by no more than the larger
    seed-to-seed standard deviation (docs/rotating_drum/README.md has the table).

    Measured: before the engine followed LIGGGHTS's two CDT conventions (docs/funnel_compare/
    gap.md) numba gave 49.42 ± 1.79° against LIGGGHTS 52.20 ± 0.76° (seeds 1–6) and this
    failed; with them numba gave 50.91 ± 1.57°, within the spread.  Six seeds proved too few:
    after the engine's summation order changed (docs/speed/README.md; every trajectory moved
    within its spread) numba's seeds 1–6 give 50.37 ± 1.08° against LIGGGHTS's 52.20 ± 0.76°
    (1.83° apart: this test then failed), while LIGGGHTS's own seeds 7–12 give 50.39° — its
    seeds 1–6 run high, and a six-seed mean moves by ≈ 1° when only LIGGGHTS's mesh of the end
    discs changes (docs/rotating_drum/end_walls.md).  Over seeds 1–12 (code of 23 Dec 2026):
    numba 50.59 ± 1.28°, LIGGGHTS 51.29 ± 1.56°.  About 12 min here (3–6 s per numba run,
    40–70 s per LIGGGHTS run)."""
    if not {"numba", "liggghts"} <= set(refdem.list_backends()):
        pytest.skip("needs the numba and liggghts backends")
    from refdem.app.drum import compare_drum

    res = compare_drum(backends=("numba", "liggghts"), d_mm=12.0, rpm=30.0, seeds=tuple(range(1, 13)))
    assert all(r["n_samples"] == 40 and r["lost"] == 0 for r in res["runs"])
    assert res["agree"], (res["summary"], res["difference_deg"], res["spread_deg"])


@pytest.mark.slow
def test_with_frictionless_end_discs_numba_and_liggghts_agree_within_three_standard_errors():
    """The drum's residual against LIGGGHTS lives at its end discs (docs/rotating_drum/
    end_walls.md): with frictionless discs (μ_s = μ_r = 0 against the soil; the shell, the
    grains and every convention unchanged) the two codes must agree closely — within three
    standard errors of the difference of the means, not only the replicate spread.  Measured,
    seeds 1–6: numba 48.09 ± 1.16°, LIGGGHTS 47.82 ± 0.82°, difference +0.27 ± 0.58°
    (16 numba and 12 LIGGGHTS seeds: +0.21 ± 0.38°).  About 5 min (4 s per numba run,
    45 s per LIGGGHTS run)."""
    if not {"numba", "liggghts"} <= set(refdem.list_backends()):
        pytest.skip("needs the numba and liggghts backends")
    from refdem import paper
    from refdem.app.drum import compare_drum

    pair = refdem.PairProperties(restitution=paper.SOIL_STEEL_RESTITUTION, friction=0.0, rolling_friction=0.0)
    res = compare_drum(backends=("numba", "liggghts"), d_mm=12.0, rpm=30.0, seeds=(1, 2, 3, 4, 5, 6),
                       soil_end_wall=pair)
    assert all(r["n_samples"] == 40 and r["lost"] == 0 for r in res["runs"])
    s = res["summary"]
    se = math.hypot(s["numba"]["std_deg"] / math.sqrt(s["numba"]["n"]),
                    s["liggghts"]["std_deg"] / math.sqrt(s["liggghts"]["n"]))
    assert res["agree"], (s, res["difference_deg"], res["spread_deg"])
    assert res["difference_deg"] < 3.0 * se, (s, res["difference_deg"], se)


def test_a_size_distribution_runs_and_keeps_its_radii():
    backend = "numba" if "numba" in refdem.list_backends() else "numpy"
    dist = UniformRadius(0.007, 0.0085)
    ex = RotatingDrum(dist, rpm=60)
    obs = ex.run(backend=backend, seed=1)
    r = obs.result.final["radius"]
    assert obs["particles"] == ex.fill_count() and obs["n_samples"] == 20 and obs["mean_slope"] < 0
    assert r.min() >= 0.007 and r.max() <= 0.0085 and np.ptp(r) > 0.001
