"""Moving walls and size distributions on the LIGGGHTS backend (``fix move/mesh``,
``particledistribution/discrete/numberbased``).

The physics checks are closed forms in LIGGGHTS's own conventions
(``ContactModel.liggghts()``), and, where the reference runs moving walls, the reference's
trajectory in the same conventions.  Each tolerance is about 10× the error measured here
(the measured value is in the comment beside it; reproduce with
``pytest -q -s tests/test_liggghts_motion.py``, which prints them).

* A sphere set down on a plate that starts translating at V (friction μ, no rolling
  friction) slides, then rolls at 2V/7 (rigid body with Coulomb friction:
  Δv = μ g t, Δω = 5 μ g t / (2R), rolling when v = V − ωR, so v = 2V/7 at t = 2V/(7 μ g)).
* On a disc spinning at Ω about +z a sphere at radius r0 is dragged along Ω ẑ × r0 x̂ = +Ω r0 ŷ
  (right-hand rule), at first to 2/7 of that surface speed.
* In a drum turning slowly about its horizontal axis a sphere rolls without slipping: its
  contact point moves with the shell.
* A plate lifted at V during [t0, t1] ends V (t1 − t0) higher: the sphere resting on it too.
"""
import math

import numpy as np
import pytest

import refdem
from refdem.kinematics import WallMotion

liggghts = pytest.importorskip("refdem_liggghts")
from refdem_liggghts import backend as lb  # noqa: E402
from refdem_liggghts import deck  # noqa: E402

needs_binary = pytest.mark.skipif(lb.find_binary() is None, reason="LIGGGHTS not installed here")

SOIL, STEEL = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
R = 0.005      # m, sphere radius
G = 9.81       # m/s²


def _sim(walls, x0, *, mu=0.4, mu_r=0.0, rolling="none", t_end=0.02, every=5):
    props = refdem.PairProperties(restitution=0.5, friction=mu, rolling_friction=mu_r)
    sim = refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, STEEL.name): props, (SOIL.name, SOIL.name): props},
        model=refdem.ContactModel.liggghts(rolling=rolling),
        particles=refdem.Particles(x=[x0], radius=R, material=SOIL.name), walls=walls,
        stop=refdem.StopRule(max_time=t_end), record=refdem.Record(every=every))
    sim.record.contacts = False
    return sim


def _resting_height():
    """Centre height (m) of the sphere resting on a plate at z = 0 under gravity: the Hertz
    overlap δ with m g = 4/3 E* √R δ^{3/2} (Johnson, Contact Mechanics, eq. 4.22), so that
    it starts at rest instead of bouncing."""
    e_star = 1.0 / ((1 - SOIL.poisson_ratio ** 2) / SOIL.youngs_modulus
                    + (1 - STEEL.poisson_ratio ** 2) / STEEL.youngs_modulus)
    mg = SOIL.density * 4.0 / 3.0 * math.pi * R ** 3 * G
    return R - (mg / (4.0 / 3.0 * e_star * math.sqrt(R))) ** (2.0 / 3.0)


def _reference_or_skip(sim):
    """The reference's result for ``sim``, or a skip while it cannot run moving walls."""
    missing = refdem.get_backend("numpy").supports(sim)
    if missing:
        pytest.skip("the reference lacks " + "; ".join(missing))
    return refdem.get_backend("numpy").run(sim)


# ------------------------------------------------------------------ the deck (no binary)
def test_motion_commands_follow_the_right_hand_rule_and_the_window():
    disc = refdem.Disc(STEEL, center=(0, 0, 0.01), normal=(0, 0, 1), radius=0.05)
    spin = WallMotion(velocity=(0.1, 0, 0), angular_velocity=-2.0, start=0.01, stop=0.03)
    start = deck.motion_start_commands(3, disc, spin, dt=1e-3)
    # translation first (the spin axis then travels with the wall), then the spin about +axis
    moves = [c for c in start if c.startswith("fix ")]
    assert moves[0] == "fix move3 all move/mesh mesh mesh3 linear/variable v_mv3x v_mv3y v_mv3z"
    assert moves[1] == ("fix spin3 all move/mesh mesh mesh3 rotate/variable origin 0.0 0.0 0.01 "
                        "axis 0.0 0.0 1.0 omega v_om3")
    assert "variable om3 equal -2.0*" in start[-2]
    assert deck.motion_stop_commands(3, spin) == ["unfix spin3", "unfix move3"]  # reverse order
    plane = refdem.Plane(STEEL, point=(0, 0, 0), normal=(0, 0, 1))
    with pytest.raises(refdem.UnsupportedModelError, match="cannot spin"):
        deck.motion_start_commands(0, plane, WallMotion(angular_velocity=1.0), dt=1e-3)


@pytest.mark.parametrize("start, stop", [(0.01, 0.03), (0.01037, 0.02961), (0.0, math.inf), (0.0102, 0.0107)])
def test_the_window_fraction_gives_the_references_displacement(start, stop):
    """Σ_k V dt f_k over the steps = V clip(t − start, 0, stop − start) at every step: the
    formula LIGGGHTS evaluates, evaluated here with Python's arithmetic (``step`` an integer)."""
    dt = 1e-3
    m = WallMotion(velocity=(1.0, 0, 0), start=start, stop=stop)
    formula = deck.window_fraction(m, dt)
    f = [eval(formula, {"step": k}) for k in range(1, 60)]
    moved = np.cumsum(f) * dt
    expected = [m.displacement(k * dt)[0] for k in range(1, 60)]
    np.testing.assert_allclose(moved, expected, rtol=0, atol=1e-15)


def test_a_sliding_plane_rectangle_covers_the_box_and_stays_inside():
    plane = refdem.Plane(STEEL, point=(0, 0, 0), normal=(0, 0, 1), motion=WallMotion(velocity=(0.5, -0.2, 0)))
    lo, hi = np.array([-1.0, -1.0, -0.1]), np.array([1.0, 1.0, 0.5])
    tris = deck.plane_rectangle(plane, lo, hi, t_end=1.0)
    d = plane.displacement(1.0)
    for shift in (np.zeros(3), d):  # at the start and at the end of the slide
        pts = tris.reshape(-1, 3) + shift
        assert np.all(pts >= lo) and np.all(pts <= hi)
    # the box minus the slide on either side is covered all the time
    pts = tris.reshape(-1, 3)
    assert pts[:, 0].min() <= lo[0] + 1e-5 and pts[:, 0].max() >= hi[0] - 0.5 - 1e-5
    assert np.all(pts[:, 2] == 0.0)


# ------------------------------------------------------------------ moving walls, run
T_SLIDE = 0.002  # s, the plate starts moving here (the sphere has settled on it)


def _plate_run(kind, V=0.1, mu=0.4):
    ts = 2 * V / (7 * mu * G)
    motion = WallMotion(velocity=(V, 0, 0), start=T_SLIDE)
    if kind == "disc":
        wall = refdem.Disc(STEEL, center=(0, 0, 0), radius=0.05, motion=motion)
    else:
        wall = refdem.Plane(STEEL, point=(0, 0, 0), normal=(0, 0, 1), motion=motion)
    sim = _sim([wall], (0, 0, _resting_height()), mu=mu, t_end=T_SLIDE + 3 * ts, every=1)
    return sim, ts


@needs_binary
def test_a_translating_disc_drags_the_sphere_to_2V_over_7():
    V = 0.1
    sim, ts = _plate_run("disc", V)
    res = refdem.get_backend("liggghts").run(sim)
    t, vx = res.times, res.stacked("v")[:, 0, 0]
    assert np.all(np.abs(vx[t < T_SLIDE - sim.dt]) < 1e-6)  # at rest before the window opens
    # sliding phase: v = μ g (t − t0) (closed form)
    t0 = T_SLIDE
    slide = (t > t0 + 0.2 * ts) & (t < t0 + 0.8 * ts)
    lag = (t[slide] - t0) - vx[slide] / (0.4 * G)  # s, how late the sphere is on the closed form
    slope = np.polyfit(t[slide], vx[slide], 1)[0] / (0.4 * G) - 1
    print(f"\ntranslating disc: sliding acceleration error {slope:.2e}, lag {np.mean(lag) / sim.dt:.3f} steps")
    assert abs(slope) < MEASURED["slide_slope"] * 10
    # the start falls inside a step (t0 = 13.55 dt): resolved to within a step; measured −0.047 dt
    assert abs(np.mean(lag) / sim.dt) < 0.5
    # rolling phase: the elastic tangential spring rings about 2V/7; its mean is 2V/7
    roll = t > T_SLIDE + 1.5 * ts
    err_roll = abs(np.mean(vx[roll]) / (2 * V / 7) - 1)
    print(f"translating disc: rolling mean error {err_roll:.2e} of 2V/7")
    assert err_roll < MEASURED["roll"] * 10
    ref = _reference_or_skip(sim)
    d = res.stacked("v")[:, 0] - ref.stacked("v")[:, 0]
    # sliding: how many steps LIGGGHTS is behind the reference (v differs by μ g dt a step)
    offset = np.mean(d[slide, 0]) / (0.4 * G * sim.dt)
    late = np.max(np.abs(d[t > t0 + 2 * ts])) / V
    print(f"translating disc vs reference: sliding {offset:.3f} steps behind, rolling {late:.2e} of V")
    assert abs(offset) < 1e-9  # measured 1.7e-15: the same start to round-off
    assert late < MEASURED["disc_vs_reference"] * 10


@needs_binary
def test_pieces_of_a_run_with_a_moving_wall_continue_as_one_run():
    """Runs cut into pieces (here by at-rest checks every 10 steps) continue without LIGGGHTS's
    set-up (``run N pre no``), whose forces would miss the mesh velocity for a step per piece
    (measured without it: 5.7 % of V after 18 pieces)."""
    one = refdem.get_backend("liggghts").run(_plate_run("disc")[0])
    sim, _ = _plate_run("disc")
    sim.stop = refdem.StopRule(max_time=sim.stop.max_time, at_rest=True, kinetic_energy_per_particle=1e-30,
                               check_every=10)
    cut = refdem.get_backend("liggghts").run(sim)
    assert cut.info["pieces"] > 10
    np.testing.assert_array_equal(cut.stacked("v"), one.stacked("v"))  # measured: identical


@needs_binary
def test_a_translating_plane_is_the_translating_disc():
    """A moving Plane becomes a rectangle mesh: same contact as the meshed disc."""
    a = refdem.get_backend("liggghts").run(_plate_run("disc")[0])
    b = refdem.get_backend("liggghts").run(_plate_run("plane")[0])
    diff = np.max(np.abs(a.stacked("v") - b.stacked("v")))
    print(f"\nplane vs disc: {diff:.2e} m/s")
    assert diff < 1e-12  # measured 0 (both are flat meshes under the sphere)


@needs_binary
@pytest.mark.parametrize("omega", [1.0, -1.0])
def test_a_spinning_disc_drags_by_the_right_hand_rule(omega):
    r0 = 0.02
    disc = refdem.Disc(STEEL, center=(0, 0, 0), radius=0.05, motion=WallMotion(angular_velocity=omega))
    sim = _sim([disc], (r0, 0, _resting_height()), t_end=0.015, every=10)
    res = refdem.get_backend("liggghts").run(sim)
    v = res.final["v"][0]
    expected = 2.0 / 7.0 * omega * r0  # along +y for Ω > 0 (Ω ẑ × r0 x̂)
    err = abs(v[1] / expected - 1)
    print(f"\nspinning disc Ω={omega}: v_y/(2/7 Ω r0) − 1 = {err:.2e}")
    assert np.sign(v[1]) == np.sign(omega)
    assert err < MEASURED["spin_disc"] * 10


@needs_binary
def test_a_translating_spinning_disc_carries_its_axis_along():
    """Translation and spin superposed: the spin's axis travels with the disc (the translation's
    ``fix move/mesh`` comes first).  After 50 ms the disc has moved 10 mm; an axis left behind
    would change the surface speed under the sphere by Ω × 10 mm = 0.05 m/s = 25 % of V."""
    V, W, r0 = 0.2, 5.0, 0.01
    disc = refdem.Disc(STEEL, center=(0, 0, 0), radius=0.06,
                       motion=WallMotion(velocity=(V, 0, 0), angular_velocity=W))
    sim = _sim([disc], (r0, 0, _resting_height()), t_end=0.05, every=20)
    res = refdem.get_backend("liggghts").run(sim)
    ref = _reference_or_skip(sim)
    diff = np.max(np.abs(res.final["v"][0] - ref.final["v"][0])) / V
    print(f"\ntranslating + spinning disc vs reference: final v differs by {diff:.2e} of V")
    assert diff < MEASURED["combined_vs_reference"] * 10


@needs_binary
def test_a_drum_turns_the_sphere_without_slipping():
    """Drum about +y at Ω: the shell's bottom moves along Ω ŷ × (−ρ ẑ) = −Ω ρ x̂, so the sphere
    is carried towards −x (φ > 0 below) and rolls: its contact point keeps the shell's speed
    along the shell (the sphere swings about its resting angle like a pendulum, so the
    elastic tangential spring stretches and relaxes: the slip is measured on average)."""
    Rd, L, W = 0.05, 0.03, 0.5
    drum = refdem.Cylinder(STEEL, base=(0, -L / 2, 0), axis=(0, 1, 0), radius=Rd, height=L,
                           motion=WallMotion(angular_velocity=W))
    sim = _sim([drum], (0, 0, -(Rd - R) * 0.99999), mu=0.5, mu_r=0.1, rolling="cdt", t_end=0.6, every=5)
    res = refdem.get_backend("liggghts").run(sim)
    late = res.times > 0.1
    x, v, w = (res.stacked(k)[late, 0] for k in ("x", "v", "omega"))
    phi = np.arctan2(-x[:, 0], -x[:, 2])  # from the bottom, about +y
    n = x / np.linalg.norm(x, axis=1)[:, None]  # outward, towards the contact
    along = np.cross([0.0, 1.0, 0.0], n)  # the shell's direction of motion at the contact
    contact = v + np.cross(w, R * n)
    shell = W * Rd * along
    slip = np.einsum("ij,ij->i", contact - shell, along) / (W * Rd)
    print(f"\ndrum: mean φ {np.degrees(phi.mean()):.2f}°, slip along the shell: mean {slip.mean():.2e}, "
          f"mean |slip| {np.abs(slip).mean():.2e} of the shell speed")
    assert phi.mean() > 0
    assert abs(slip.mean()) < MEASURED["drum_slip"] * 10
    assert np.abs(slip).mean() < MEASURED["drum_abs_slip"] * 10
    ref = _reference_or_skip(sim)
    xr = ref.stacked("x")[ref.times > 0.1, 0]
    phi_ref = np.arctan2(-xr[:, 0], -xr[:, 2])
    diff = abs(phi.mean() / phi_ref.mean() - 1)
    print(f"drum vs reference: mean φ {np.degrees(phi.mean()):.3f}° vs {np.degrees(phi_ref.mean()):.3f}° "
          f"({diff:.2e}; LIGGGHTS's drum is a 720-sided polygon)")
    assert diff < MEASURED["drum_vs_reference"] * 10


@needs_binary
def test_the_motion_window_stops_the_wall_where_it_is():
    """A plate lifted at V during [t0, t1] carries the sphere resting on it V (t1 − t0) up,
    and neither moves once the window has closed."""
    V, t0, t1 = 0.02, 0.005, 0.015
    disc = refdem.Disc(STEEL, center=(0, 0, 0), radius=0.05,
                       motion=WallMotion(velocity=(0, 0, V), start=t0, stop=t1))
    sim = _sim([disc], (0, 0, _resting_height()), t_end=0.08, every=10)
    res = refdem.get_backend("liggghts").run(sim)
    z, t = res.stacked("x")[:, 0, 2], res.times
    before = z[np.argmin(np.abs(t - t0))]
    lift = V * (t1 - t0)
    err = abs((z[-1] - before) / lift - 1)
    print(f"\nwindow: rise / lift − 1 = {err:.2e}; pieces {res.info['pieces']}")
    assert res.info["pieces"] == 1  # the window runs inside LIGGGHTS
    assert err < MEASURED["window"] * 10
    ref = _reference_or_skip(sim)
    diff = abs(z[-1] - ref.final["x"][0, 2]) / (V * (t1 - t0))
    print(f"window vs reference: {diff:.2e} of the lift")
    assert diff < MEASURED["window_vs_reference"] * 10


@needs_binary
def test_a_motion_switched_between_pieces_moves_the_wall_from_where_it_is(tmp_path):
    """What a run phase does (the shared driver sends these commands between pieces): the
    lift started at t0 is stopped at t_p with :func:`deck.motion_stop_commands`, and a
    second lift, its window [t_p + 5 ms, t_p + 15 ms) in absolute time, is started with
    :func:`deck.motion_start_commands` from the disc's place at t_p.  The sphere resting on
    the disc ends V1 (t_p − t0) + V2 × 10 ms higher."""
    from refdem_liggghts.session import LiggghtsSession

    V1, V2, t0, tp = 0.02, 0.01, 0.004, 0.012
    lift = WallMotion(velocity=(0, 0, V1), start=t0)
    disc = refdem.Disc(STEEL, center=(0, 0, 0), radius=0.05, motion=lift)
    sim = _sim([disc], (0, 0, _resting_height()), t_end=0.08, every=0)
    second = WallMotion(velocity=(0, 0, V2), start=tp + 0.005, stop=tp + 0.015)
    n_p, n_end = round(tp / sim.dt), round(0.08 / sim.dt)
    ses = LiggghtsSession(lb.find_binary(), tmp_path, timeout=120)
    try:
        ses.query(deck.setup_commands(sim, tmp_path, 0, 0), deck.QUERY_STEP)
        ses.query([f"run {n_p}"], deck.QUERY_STEP)
        t = n_p * sim.dt
        ses.send(deck.motion_stop_commands(0, lift))
        ses.send(deck.motion_start_commands(0, disc.at_time(t), second, sim.dt))
        ses.query([f"run {n_end - n_p}"], deck.QUERY_STEP)
        ses.query(deck.final_commands(0), deck.QUERY_STEP)
        ses.close()
    except BaseException:
        ses.kill()
        raise
    z = lb.parse_dump(tmp_path / "dump.final")[-1]["x"][0, 2]
    expected = V1 * (t - t0) + V2 * 0.010
    err = abs((z - _resting_height()) / expected - 1)
    print(f"\nswitched motion: rise / expected − 1 = {err:.2e}")
    assert err < MEASURED["switch"] * 10


# ------------------------------------------------------------------ size distributions
def _inserted_radii(dist, seed=3, total=300):
    from refdem.regions import Box

    props = refdem.PairProperties(restitution=0.5, friction=0.4)
    ins = refdem.Insertion(region=Box((-0.04, -0.04, 0.02), (0.04, 0.04, 0.06)), radius=dist,
                           material=SOIL.name, rate=2000, total=total)
    sim = refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, STEEL.name): props, (SOIL.name, SOIL.name): props},
        model=refdem.ContactModel.liggghts(), insertions=[ins],
        walls=refdem.box_walls(STEEL, (-0.05, -0.05, 0), (0.05, 0.05, 0.1)), stop=refdem.StopRule(max_time=0.2))
    sim.record.contacts = False
    res = refdem.get_backend("liggghts").run(sim, seed=seed)
    return sim, np.sort(res.final["radius"])


def test_the_deck_has_one_template_per_class_and_follows_the_size_extremes(tmp_path):
    """No binary needed: the deck for a mass-based discrete distribution has one
    ``particletemplate/sphere`` per class, number fractions in a ``numberbased``
    distribution, the skin 0.3 × the smallest radius, and the domain margin from the largest."""
    from refdem.distributions import DiscreteSizes
    from refdem.regions import Box

    dist = DiscreteSizes([0.002, 0.003, 0.004], [0.2, 0.3, 0.5], basis="mass")
    props = refdem.PairProperties(restitution=0.5, friction=0.4)
    ins = refdem.Insertion(region=Box((-0.04, -0.04, 0.02), (0.04, 0.04, 0.06)), radius=dist,
                           material=SOIL.name, rate=2000, total=30)
    sim = refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, STEEL.name): props, (SOIL.name, SOIL.name): props},
        model=refdem.ContactModel.liggghts(), insertions=[ins],
        walls=refdem.box_walls(STEEL, (-0.05, -0.05, 0), (0.05, 0.05, 0.1)), stop=refdem.StopRule(max_time=0.1))
    deck_lines = deck.setup_commands(sim, tmp_path, 0, 0)
    templates = [c for c in deck_lines if "particletemplate/sphere" in c]
    assert [float(c.split()[-1]) for c in templates] == [0.002, 0.003, 0.004]
    assert len({c.split()[4] for c in templates}) == 3  # a seed of its own each
    (dist_line,) = [c for c in deck_lines if "particledistribution" in c]
    words = dist_line.split()
    assert words[3] == "particledistribution/discrete/numberbased" and words[5] == "3"
    weights = np.array([float(w) for w in words[7::2]])
    n = np.array([0.2, 0.3, 0.5]) / np.array([0.002, 0.003, 0.004]) ** 3  # mass → number: w / r³
    np.testing.assert_allclose(weights, n / n.sum(), rtol=1e-12)
    assert f"neighbor {0.3 * 0.002!r} bin" in deck_lines
    assert deck.radius_range(sim) == (0.002, 0.004)
    lo, hi = deck.domain_box(sim)
    assert hi[2] == pytest.approx(0.06 + 4 * 0.004 + 0.3 * 0.002 + 1e-6)  # region top + 4 R_max + skin


def _ks(radii, cdf):
    """Kolmogorov–Smirnov distance between the sample and ``cdf``, both sides of each step
    (exact for a discrete ``cdf`` too)."""
    n = len(radii)
    f = cdf(radii)
    hi = np.arange(1, n + 1) / n
    lo = np.arange(n) / n
    # at ties, only the last of a run of equal values counts for F_n(r), the first for F_n(r−)
    last = np.r_[radii[1:] != radii[:-1], True]
    first = np.r_[True, radii[1:] != radii[:-1]]
    return max(np.max(np.abs(hi[last] - f[last])), np.max(np.abs(lo[first] - (f[first] - _jump(radii[first], cdf)))))


def _jump(r, cdf):
    return cdf(r) - cdf(r * (1 - 1e-9))


@needs_binary
def test_inserted_sizes_follow_a_mass_based_discrete_distribution():
    from refdem.distributions import DiscreteSizes

    dist = DiscreteSizes([0.002, 0.003, 0.004], [0.2, 0.3, 0.5], basis="mass")
    sim, r = _inserted_radii(dist)
    assert len(r) == 300
    assert set(np.round(r, 12)) <= {0.002, 0.003, 0.004}
    d = _ks(r, dist.cdf)
    crit = 1.63 / math.sqrt(len(r))  # KS critical value at α = 1 %
    print(f"\ndiscrete (mass basis): KS D = {d:.3f} (1 % critical {crit:.3f})")
    assert d < crit  # measured 0.002
    # the time step and the skin follow the smallest particle
    assert sim.verlet_skin() == pytest.approx(0.3 * 0.002)
    assert sim.dt == pytest.approx(sim.dt_fraction * refdem.rayleigh_time(0.002, SOIL))


def _continuous(name):
    from refdem.distributions import SieveCurve, UniformRadius

    if name == "uniform":
        return UniformRadius(0.002, 0.004)
    # sieve apertures are diameters (m), cumulative mass fractions passing
    return SieveCurve((0.004, 0.005, 0.006, 0.008), (0.0, 0.3, 0.3, 1.0))


@needs_binary
@pytest.mark.parametrize("name", ["uniform", "sieve"])
def test_inserted_sizes_follow_a_continuous_distribution(name):
    dist = _continuous(name)
    _, r = _inserted_radii(dist)
    d = _ks(r, dist.cdf)
    # LIGGGHTS inserts 20 classes of equal number (deck.size_classes): their staircase is up to
    # 1/40 from the continuous CDF, on top of the sampling's critical value
    crit = 1.63 / math.sqrt(len(r)) + 0.5 / deck.N_CLASSES
    print(f"\n{name}: KS D = {d:.3f} (allowed {crit:.3f})")
    assert d < crit  # measured 0.038 for both (20 equal-number classes, one seed: the same class draws)


# the errors measured on LIGGGHTS-PUBLIC 3.8.0 (tolerances are 10× these)
MEASURED = {
    "slide_slope": 1e-13,        # 2e-16 to 9e-16, round-off: allowed 1e-12
    "roll": 1.6e-3,              # mean of the rolling phase vs 2V/7
    "spin_disc": 1.4e-3,         # v_y vs 2/7 Ω r0 after 15 ms
    "drum_slip": 9e-4,           # mean slip along the shell / shell speed
    "drum_abs_slip": 3.9e-3,     # mean |slip| (the tangential spring's breathing)
    "window": 4.6e-9,            # rise vs V (t1 − t0)
    "switch": 1.6e-8,            # rise vs V1 (t_p − t0) + V2 × 10 ms
    # against the reference (ContactModel.liggghts() on both; skipped where it lacks moving walls)
    "disc_vs_reference": 1e-13,   # rolling phase, / V: measured 4.5e-16, round-off: allowed 1e-12
    "drum_vs_reference": 1.1e-2,  # mean φ, relative (LIGGGHTS faceting: 1.5e-2 with 472 sides)
    "window_vs_reference": 1.6e-9,
    # final v / V; moving from t = 0, LIGGGHTS's set-up forces see the mesh at rest for a step
    "combined_vs_reference": 6.1e-4,
}
