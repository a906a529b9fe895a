"""The Numba backend against the reference: the same contact law on random contacts (every
sub-model and option, pairs and walls), the same wall geometry, the same trajectory of a
100-particle system with walls, friction and rolling, the same bookkeeping (insertion,
removal, stop rules, recording), results independent of the thread count, and compile
time reported apart from run time.

Numba is optional: without it these tests skip, except under CI=true where it must be there.
"""
import itertools
import os

import numpy as np
import pytest

import refdem
from refdem.contact import kernels as K
from refdem.contact.batch import ContactBatch
from refdem.contact.model import ContactModel
from refdem.contact.submodels import REGISTRY, SLOTS
from refdem.regions import Box, CylinderRegion
from refdem.simulation import Insertion, Particles, Record, Removal, Simulation, StopRule

try:
    import numba  # noqa: F401

    from refdem_numba import backend as nb
    from refdem_numba import kernels as nk
    from refdem_numba import loop as nl

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the machine
    HAVE_NUMBA = False

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed (pip install numba, "
                                                        "then pip install -e backends/refdem_numba)")


@pytest.mark.skipif(os.environ.get("CI", "").lower() != "true", reason="numba is required in CI only")
def test_ci_has_numba():
    assert HAVE_NUMBA, "numba or refdem_numba is not importable"
    assert "numba" in refdem.list_backends(), nb.NumbaBackend.available()[1]


@needs_numba
def test_missing_numba_names_the_install_command(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "numba" else real(name, *a))
    ok, why = nb.NumbaBackend.available()
    assert not ok and "pip install numba" in why
    assert "numba" not in refdem.list_backends()


# --------------------------------------------------------------------------- every sub-model
def _all_models():
    """Every combination of sub-model and option value the reference has."""
    per_slot = {}
    for slot in SLOTS:
        choices = []
        for name, cls in REGISTRY[slot].items():
            keys = sorted(cls.options)
            for vals in itertools.product(*(cls.options[k] for k in keys)):
                choices.append((name, dict(zip(keys, vals))))
        per_slot[slot] = choices
    for combo in itertools.product(*(per_slot[s] for s in SLOTS)):
        try:
            yield ContactModel(**dict(zip(SLOTS, combo)))
        except refdem.InvalidParameterError:  # e.g. damping without a normal law
            continue


@needs_numba
def test_every_reference_submodel_and_option_is_supported():
    be = refdem.get_backend("numba")
    sim = _bed(n=2, model=ContactModel())
    count = 0
    for model in _all_models():
        sim.model = model
        assert be.supports(sim) == [], model
        count += 1
    assert count > 700  # 3 dampings × 9 tangentials × 13 rollings × 2 cohesions, + normal none


@needs_numba
def test_an_unknown_option_is_named(monkeypatch):
    monkeypatch.setitem(nb.OPTIONS, ("rolling", "cdt"), {"omega": {"relative", "own"},
                                                         "normal_force": {"elastic", "total"}})
    sim = _bed(n=2, model=ContactModel(rolling="cdt"))
    with pytest.raises(refdem.UnsupportedModelError, match="option 'lever'"):
        refdem.get_backend("numba").run(sim)


def _random_batch(rng, M, dt):
    """M random contacts, the last third of them wall contacts, with history that makes some
    stick and some slide (tangential) and some roll fully mobilised (EPSD)."""
    W = M // 3
    is_wall = np.zeros(M, bool)
    is_wall[M - W:] = True
    R_i = rng.uniform(0.5e-3, 5e-3, M)
    R_j = np.where(is_wall, np.inf, rng.uniform(0.5e-3, 5e-3, M))
    rho_i, rho_j = rng.uniform(1000, 8000, M), rng.uniform(1000, 8000, M)
    m_i = 4 / 3 * np.pi * R_i**3 * rho_i
    m_j = np.where(is_wall, np.inf, 4 / 3 * np.pi * np.where(is_wall, 1.0, R_j) ** 3 * rho_j)
    I_i, I_j = 0.4 * m_i * R_i**2, np.where(is_wall, np.inf, 0.4 * m_j * np.where(is_wall, 1.0, R_j) ** 2)
    delta = rng.uniform(1e-4, 3e-2, M) * np.minimum(R_i, np.where(is_wall, R_i, R_j))
    n = rng.normal(size=(M, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    dist = np.where(is_wall, R_i - delta, R_i + np.where(is_wall, 0.0, R_j) - delta)
    v_rel = rng.normal(0, 0.5, (M, 3))
    omega_i = rng.normal(0, 50, (M, 3))
    omega_j = rng.normal(0, 50, (M, 3))   # a wall's row: its spin Ω â (a turning drum)
    omega_j[-W // 2:] = 0.0               # and walls at rest
    omega_i[:5] = 0.0  # a non-rotating contact: the CDT torque's direction is 0
    E_star = rng.uniform(1e6, 1e10, M)
    G_star = E_star * rng.uniform(0.2, 0.5, M)
    coef = {"restitution": rng.uniform(0.06, 1.0, M), "friction": rng.uniform(0.0, 1.2, M),
            "rolling_friction": rng.uniform(0.0, 0.5, M), "rolling_damping": rng.uniform(0.0, 1.0, M),
            "cohesion_energy_density": rng.uniform(0.0, 1e5, M), "work_of_adhesion": rng.uniform(1e-3, 1.0, M)}
    coef["restitution"][:3] = 1.0  # β = 0
    # Mindlin slides once |ξ| > μ E*/(6 G*) δ: these scales give sticking and sliding contacts
    shear = rng.normal(size=(M, 3)) * (rng.choice([1e-3, 1e-1, 10.0], M) * delta)[:, None]
    shear[:4] = 0.0
    rolling = rng.normal(size=(M, 3)) * rng.choice([1e-9, 1e-6, 1e-3], M)[:, None]
    batch = ContactBatch(n=n, delta=delta, dist=dist, R_i=R_i, R_j=R_j, m_i=m_i, m_j=m_j, I_i=I_i, I_j=I_j,
                         v_rel=v_rel, omega_i=omega_i, omega_j=omega_j, E_star=E_star, G_star=G_star,
                         coef=coef, history={"shear": shear, "rolling_torque": rolling}, dt=dt, is_wall=is_wall)
    batch.arm_i = R_i - 0.5 * delta
    batch.arm_j = np.where(is_wall, 0.0, R_j - 0.5 * delta)
    return batch


def _extra(b):
    """The batch's sub-model-owned coefficients as numba's (M, n_extra) table."""
    from refdem_numba.laws import EXTRA_NAMES

    return np.ascontiguousarray(np.stack([b.coef[k] for k in EXTRA_NAMES], axis=1)
                                if EXTRA_NAMES else np.zeros((b.size, 0)))


def _rel_err(got, ref):
    scale = max(float(np.max(np.abs(ref), initial=0.0)), 1e-300)
    return float(np.max(np.abs(np.asarray(got, float) - np.asarray(ref, float)), initial=0.0)) / scale


@needs_numba
@pytest.mark.parametrize("dt", [0.0, 2e-6])
def test_kernels_match_reference(dt, record_property):
    """numba's law = ContactModel.compute (the reference) bit for bit, for every sub-model and
    option combination, on particle pairs and wall contacts: numba composes the reference's
    own functions (refdem.contact.pointwise, refdem.contact.jkr) compiled, so both execute the
    same operations in the same order (measured difference: 0.0)."""
    rng = np.random.default_rng(12)
    worst = 0.0
    n_models = 0
    for model in _all_models():
        b = _random_batch(rng, 90, dt)
        hist_ref = {k: b.history[k].copy() for k in ("shear", "rolling_torque")}
        shear, rolling = hist_ref["shear"].copy(), hist_ref["rolling_torque"].copy()
        b.history = {k: hist_ref[k] for k in model.history}  # the reference keeps only what it needs
        f = model.compute(b)
        beta = K.beta_from_restitution(b.coef["restitution"])
        sc, Ft, Ti, Tj = nk.evaluate_batch(
            nb.encode_model(model), b.n, b.delta, b.dist, b.R_i, b.R_j, b.m_i, b.m_j, b.I_i, b.I_j,
            b.v_rel, b.omega_i, b.omega_j, b.arm_i, b.arm_j, b.is_wall, b.E_star, b.G_star, beta,
            b.coef["friction"], b.coef["rolling_friction"], b.coef["rolling_damping"],
            b.coef["cohesion_energy_density"], _extra(b), float(dt), shear, rolling)
        pairs = [("F_n_elastic", sc[:, 0], f.F_n_elastic), ("S_n", sc[:, 1], f.S_n), ("F_n", sc[:, 2], f.F_n),
                 ("F_cohesion", sc[:, 3], f.F_cohesion), ("F_t", Ft, f.F_t), ("T_i", Ti, f.T_i),
                 ("T_j", Tj, f.T_j)]
        if "shear" in model.history:
            pairs.append(("shear", shear, b.history["shear"]))
        if "rolling_torque" in model.history:
            pairs.append(("rolling_torque", rolling, b.history["rolling_torque"]))
        for name, got, ref in pairs:
            err = _rel_err(got, ref)
            worst = max(worst, err)
            assert err == 0.0, f"{model}: {name} differs by {err:.3g} relative"
        np.testing.assert_array_equal(sc[:, 4] > 0.5, f.sliding, err_msg=str(model))
        if model["tangential"].name == "mindlin":
            assert 0 < f.sliding.sum() < f.sliding.size  # both regimes were exercised
        n_models += 1
    record_property("models", n_models)
    record_property("worst_relative_difference", worst)


@needs_numba
def test_wall_geometry_matches_reference():
    rng = np.random.default_rng(3)
    steel = refdem.STAINLESS_STEEL
    walls = [refdem.Plane(material=steel, point=(0.1, -0.2, 0.3), normal=(0.3, -1.0, 2.0)),
             refdem.Disc(steel, center=(0, 0, 0.01), radius=0.03),
             refdem.Cylinder(steel, base=(0.01, 0, 0), axis=(0.1, 0.2, 1.0), radius=0.02, height=0.05),
             refdem.Cone(steel, base=(0, 0, 0.1), radius_bottom=0.025, radius_top=0.06, height=0.08)]
    kind, par = nb.pack_walls(walls)
    x = rng.uniform(-0.07, 0.2, (3000, 3))
    x[:3] = [[0.0, 0.0, 0.02], [0.0, 0.0, 0.2], [0.03, 0.0, 0.01]]  # on an axis, on a rim
    r = rng.uniform(1e-3, 5e-3, 3000)
    for w, wall in enumerate(walls):
        d_ref, n_ref = wall.contact(x, r)
        d, n = nl.wall_contacts(kind[w], par[w], x, r)
        assert _rel_err(d, d_ref) <= 1e-12, wall
        assert _rel_err(n, n_ref) <= 1e-12, wall


@needs_numba
def test_wall_candidates_are_those_of_the_full_distance_test():
    """build_wall_rows rules spheres far from a revolved wall out by a bounding-box test before
    the full distance (drum shells, end discs, cones); the list must be the one the full test
    on every sphere gives — spheres placed at the bounds' edges, ± a hair, included."""
    from refdem.kinematics import WallMotion

    rng = np.random.default_rng(11)
    steel = refdem.STAINLESS_STEEL
    spin = WallMotion(angular_velocity=3.0, velocity=(0.0, 0.0, 0.2))
    walls = [refdem.Cylinder(steel, base=(0.0, -0.02, 0.0), axis=(0, 1, 0), radius=0.1, height=0.04),
             refdem.Disc(steel, center=(0.0, 0.02, 0.0), normal=(0, 1, 0), radius=0.1),
             refdem.Cone(steel, base=(0, 0, 0.1), radius_bottom=0.025, radius_top=0.06, height=0.08),
             refdem.Cylinder(steel, base=(0.01, 0, 0), axis=(0.1, 0.2, 1.0), radius=0.02, height=0.05,
                             motion=spin),
             refdem.Plane(material=steel, point=(0.1, -0.2, 0.3), normal=(0.3, -1.0, 2.0))]
    kind, par = nb.pack_walls(walls)
    skin, t = 0.0018, 0.37
    r = rng.uniform(1e-3, 5e-3, 6000)
    x = rng.uniform(-0.12, 0.2, (6000, 3))
    # spheres at the edges of the bounding boxes: the drum's shell (ρ = R ± (r + skin)) and
    # its discs (y = ±L/2 ± (r + skin)), each ± 1e-12 m
    k = np.arange(1000)
    phi = rng.uniform(0, 2 * np.pi, 1000)
    edge = (0.1 + np.where(k % 2, 1, -1) * (r[:1000] + skin) + np.where(k % 4 < 2, 1e-12, -1e-12))
    x[:1000] = np.column_stack([edge * np.cos(phi), rng.uniform(-0.02, 0.02, 1000), edge * np.sin(phi)])
    y_edge = 0.02 + np.where(k % 2, 1, -1) * (r[1000:2000] + skin) + np.where(k % 4 < 2, 1e-12, -1e-12)
    x[1000:2000, 1] = y_edge
    x[1000:2000, [0, 2]] = rng.uniform(-0.07, 0.07, (1000, 2))
    reach = np.full(len(r), skin)
    reach[::5] *= 2.0                                    # a wider reach for some spheres
    ww, wp = nl.build_wall_rows(x, r, kind, par, reach, t)
    want_w, want_p = [], []
    for w in range(len(walls)):
        d = np.array([nl.wall_contact(kind[w], par[w], *x[p], r[p], t)[0] for p in range(len(r))])
        hit = np.flatnonzero(d > -reach)
        want_w += [w] * hit.size
        want_p += list(hit)
    assert np.array_equal(ww, want_w) and np.array_equal(wp, want_p)
    full_w, full_p = nl.build_wall_rows(x, r, kind, par, reach, t, False)
    assert np.array_equal(full_w, want_w) and np.array_equal(full_p, want_p)
    assert 0 < ww.size < 0.5 * len(walls) * len(r)       # the test rules most spheres out
    near = set(wp[ww == 0]) & set(range(1000))
    assert 0 < len(near) < 1000                          # the shell's edge spheres fall on both sides


# --------------------------------------------------------------------------- whole runs
def _bed(n=100, model=None, steps=1000, seed=3, tilted=False, record=None):
    """n spheres (R = 3 mm) jittered on a lattice inside a cylinder standing on a disc, cut by
    a vertical plane (``tilted``: a plane tilted 9° instead), with random velocities and
    spins, so that within 1000 steps they collide, stick, slide, roll and touch every wall."""
    soil, steel = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
    r = 0.003
    rng = np.random.default_rng(seed)
    g = np.arange(-0.016, 0.0161, 2.2 * r)
    pts = []
    for z in np.arange(1.6 * r, 1.0, 2.2 * r):
        pts += [(a, b, z) for a in g for b in g if a * a + b * b < (0.02 - 1.2 * r) ** 2]
        if len(pts) >= n:
            break
    x = np.array(pts[:n]) + rng.uniform(-0.05 * r, 0.05 * r, (n, 3))
    # work_of_adhesion: JKR's pull-off 3/2 π w R* ≈ 3.5 mN for two spheres, 1.6 × their weight
    pp = dict(restitution=0.5, friction=0.5, rolling_friction=0.1, rolling_damping=0.3,
              cohesion_energy_density=2e4, extra={"work_of_adhesion": 0.5})
    pw = dict(pp, restitution=0.4, friction=0.3, rolling_friction=0.2)
    ws = [refdem.Disc(steel, center=(0, 0, 0), radius=0.03), refdem.Cylinder(steel, radius=0.02, height=0.1),
          refdem.Plane(material=steel, point=(0.0, 0.0, -0.002), normal=(0.15, 0.05, 1.0)) if tilted else
          refdem.Plane(material=steel, point=(-0.0195, 0.0, 0.0), normal=(1.0, 0.0, 0.0))]
    return Simulation(
        materials=[soil, steel],
        pairs={(soil.name, soil.name): refdem.PairProperties(**pp), (soil.name, steel.name): refdem.PairProperties(**pw)},
        model=model or ContactModel(rolling="cdt"),
        particles=Particles(x=x, radius=r, material=soil.name, v=rng.normal(0, 0.1, (n, 3)),
                            omega=rng.normal(0, 10, (n, 3))),
        walls=ws, stop=StopRule(max_time=1.0, max_steps=steps),
        record=record or Record(every=100, fields=("x", "v", "omega", "force", "torque"),
                                contacts=True, energy_every=50))


TRAJECTORY_MODELS = {
    "cdt": ContactModel(rolling="cdt"),
    "paper cdt, limit_force": ContactModel.paper(limit_force=True),
    "epsd + sjkr, restore_length": ContactModel(rolling="epsd", cohesion="sjkr",
                                                tangential=("mindlin", {"restore_length": True})),
    "liggghts conventions": ContactModel.liggghts(rolling="epsd"),
    "jkr + epsd": ContactModel(rolling="epsd", cohesion="jkr"),
}

# How closely the trajectories agree, and why.  The numba kernels keep the reference's order
# of operations (even numpy.einsum's order inside a dot product), so particle pairs, discs,
# cylinders, cones and axis-aligned planes give the same bits: with those walls the two
# trajectories are identical after 1000 steps (measured: 0.0 in every particle and contact
# field, 2e-16 in the recorded energies; the pour and the funnel pour below: 0.0), so those
# are asked to agree to AXIS_ALIGNED_RTOL = 2e-15, about 10x the energies' round-off.
# The one exception is a Plane with a tilted normal: the reference computes (x − p)·n̂ with a
# BLAS matrix–vector product, whose summation order and use of fused multiply–add depend on
# the number of rows and on the CPU, so the distance to that plane can differ in its last
# bit.  A dense colliding system amplifies such a difference about tenfold every 100 steps
# (chaos; worst in the CDT torque, whose direction ω̂ is discontinuous at ω = 0).  Measured
# on the development machine after 1000 steps (worst frame, relative to each field's max):
# positions ≤ 9e-11, velocities ≤ 2e-9, spins ≤ 2e-8, torques ≤ 9e-8.  So with the tilted
# plane the test asks positions to 1e-9 and every field to 1e-6.
TRAJECTORY_RTOL = 1e-9
TILTED_FIELD_RTOL = 1e-6
AXIS_ALIGNED_RTOL = 2e-15


def _compare(ref, got):
    """Worst relative difference per field over all frames (particles, contacts, energy)."""
    worst = {}
    for fr, fg in zip(ref.frames, got.frames):
        np.testing.assert_array_equal(fg["ids"], fr["ids"])
        for k in ("x", "v", "omega", "force", "torque"):
            worst[k] = max(worst.get(k, 0.0), _rel_err(fg[k], fr[k]))
        cr, cg = fr["contacts"], fg["contacts"]
        np.testing.assert_array_equal(cg["i"], cr["i"])
        np.testing.assert_array_equal(cg["j"], cr["j"])
        np.testing.assert_array_equal(cg["sliding"], cr["sliding"])
        for k in ("delta", "normal_force", "tangential_force"):
            worst[k] = max(worst.get(k, 0.0), _rel_err(cg[k], cr[k]))
    for k in ("kinetic_translational", "kinetic_rotational", "elastic"):
        worst[k] = _rel_err(got.energy[k], ref.energy[k])
    return worst


@needs_numba
@pytest.mark.parametrize("tilted", [False, True], ids=["axis-aligned walls", "tilted plane"])
@pytest.mark.parametrize("label", list(TRAJECTORY_MODELS))
def test_trajectory_follows_the_reference(label, tilted, record_property):
    sim = _bed(model=TRAJECTORY_MODELS[label], tilted=tilted)
    ref = refdem.get_backend("numpy").run(sim)
    got = refdem.get_backend("numba").run(sim)
    assert got.steps == ref.steps == 1000
    assert len(got.frames) == len(ref.frames) == 11
    touched = set(np.concatenate([f["contacts"]["j"] for f in ref.frames]).tolist())
    assert {-1, -2, -3} <= touched  # the disc, the cylinder and the plane were all hit
    if sim.model.beyond_contact:  # necks (δ < 0) were kept, and numba kept the same ones
        assert min(float(f["contacts"]["delta"].min(initial=0.0)) for f in ref.frames) < 0
    assert got.info["contacts"] == ref.info["contacts"]
    worst = _compare(ref, got)
    for k, v in worst.items():
        record_property(f"worst_{k}", v)
    if not tilted:
        assert max(worst.values()) <= AXIS_ALIGNED_RTOL, worst
    else:
        assert worst["x"] <= TRAJECTORY_RTOL, worst
        assert max(worst.values()) <= TILTED_FIELD_RTOL, worst


@needs_numba
def test_pour_with_insertion_removal_and_rest_matches_reference():
    """History keyed by permanent ids survives insertion and removal; the same particles are
    inserted and removed at the same steps, and the at-rest rule stops both at the same step."""
    soil, steel = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
    r = 0.002
    pp = refdem.PairProperties(restitution=0.3, friction=0.6, rolling_friction=0.2)
    sim = Simulation(
        materials=[soil, steel], pairs={(soil.name, soil.name): pp, (soil.name, steel.name): pp},
        model=ContactModel(rolling="epsd"),
        walls=[refdem.Disc(steel, center=(0, 0, 0), radius=0.012),
               refdem.Plane(material=steel, point=(0, 0, -0.02), normal=(0, 0, 1))],
        insertions=[Insertion(region=CylinderRegion(center=(0, 0), radius=0.008, z_lo=0.01, z_hi=0.02),
                              radius=r, material=soil.name, rate=4000.0, velocity=(0, 0, -0.5), total=60),
                    Insertion(region=Box(lo=(0.004, -0.004, 0.022), hi=(0.012, 0.004, 0.03)), radius=r,
                              material=soil.name, rate=2000.0, total=15)],
        removals=[Removal(keep=Box(lo=(-1, -1, -0.01), hi=(1, 1, 1)), every=20)],
        stop=StopRule(max_time=0.6, at_rest=True, kinetic_energy_per_particle=1e-8, check_every=200,
                      min_time=0.05))
    ref = refdem.get_backend("numpy").run(sim, seed=5)
    got = refdem.get_backend("numba").run(sim, seed=5)
    assert (got.inserted, got.removed, got.steps, got.stop_reason) == \
        (ref.inserted, ref.removed, ref.steps, ref.stop_reason)
    assert ref.removed > 0 and ref.inserted == 75
    np.testing.assert_array_equal(got.final["ids"], ref.final["ids"])
    for k in ("x", "v", "omega"):
        assert _rel_err(got.final[k], ref.final[k]) <= AXIS_ALIGNED_RTOL, k  # measured 0.0


@needs_numba
def test_stop_callable_sees_the_state():
    sim = _bed(n=30, steps=400, record=Record())
    sim.stop.when = lambda s: bool(s.x[:, 2].min() < 0.0035)
    ref = refdem.get_backend("numpy").run(sim)
    got = refdem.get_backend("numba").run(sim)
    assert got.stop_reason == ref.stop_reason == "when"
    assert got.steps == ref.steps < 400


@needs_numba
@pytest.mark.skipif(HAVE_NUMBA and numba.config.NUMBA_NUM_THREADS < 2, reason="needs ≥ 2 Numba threads")
@pytest.mark.parametrize("form", ["generic", "in passes", "in passes, reordered", "mixed"])
def test_results_do_not_depend_on_the_thread_count(form, monkeypatch):
    """Each particle sums its contacts in a fixed order: one and two threads give the same
    bits, and those of the serial twins.  (serial_below=0: the parallel kernels even for 100
    particles, which would otherwise run on the serial ones.)

    "generic": per-row output, then the per-particle gather.  "in passes": the force pass
    compiled for the model with its law in passes (loop.contact_forces_in_passes) — on one
    thread its chunks of rows in order, on threads the blocked scatter (loop.build_blocks: the
    crossing rows into a buffer, then each block into its own particles), with one block per
    thread and with 7 blocks on the two threads — on the bench's FCC bed of 3,000 spheres
    (≈ 15,000 rows, nearly all touching, about a fifth of them crossing between blocks in
    index order; full blocks of the passes).  "reordered": the particles sorted along a Morton
    curve at every build, so that a pair's smaller index is often its j (its near particle in
    the block order).  "mixed": the loose bed, where few rows touch, compiled for the model:
    its first step (no count of touching rows yet) in passes as the blocked scatter, the rest
    row by row in the two-pass form, whose arrays are built on first need."""
    calls = []
    reorder = 0 if form.endswith("reordered") else None
    if form.startswith("in passes"):
        from refdem.app.bench import bed_simulation

        monkeypatch.setattr(nb, "SPECIALISE_ABOVE", 0)
        monkeypatch.setattr(nb, "PASSES_FROM_TOUCHING", 1e-9)   # passes once any row touches
        monkeypatch.setattr(nb, "BLOCKED_MAX_CROSSING", 1.0)    # the blocks however many rows cross
        sim = bed_simulation(3000, steps=60, model=TRAJECTORY_MODELS["epsd + sjkr, restore_length"])
        key = tuple(int(v) for v in nb.encode_model(sim.model))
        passes = nb.specialised(key, True)[0]

        def spy(*args):
            pstart, cross = args[28][0], args[28][2]
            calls.append((args[27], pstart.shape[0] - 1, cross.shape[0]))   # (phase, blocks, crossing rows)
            return passes(*args)

        monkeypatch.setitem(nb._special, (key, True), spy)
    elif form == "mixed":
        monkeypatch.setattr(nb, "SPECIALISE_ABOVE", 0)
        monkeypatch.setattr(nb, "BLOCKED_MAX_CROSSING", 1.0)
        sim = _bed(model=TRAJECTORY_MODELS["epsd + sjkr, restore_length"], steps=300)
        key = tuple(int(v) for v in nb.encode_model(sim.model))
        for in_passes in (True, False):
            f = nb.specialised(key, in_passes)[0]

            def spy(*args, f=f, in_passes=in_passes):
                calls.append((in_passes, args[27] if in_passes else 0))
                return f(*args)

            monkeypatch.setitem(nb._special, (key, in_passes), spy)
    else:
        sim = _bed(model=ContactModel(rolling="epsd", cohesion="sjkr"), steps=300, record=Record())
    out = {}
    for threads, blocks in ((1, None), (2, None), (2, 7)):
        if blocks is not None and not form.startswith("in passes"):
            continue
        if blocks is not None:
            monkeypatch.setattr(nb.NumbaEngine, "_blocks", lambda self: blocks)
        be = nb.NumbaBackend(serial_below=0, reorder_above=reorder)
        be.set_workers(threads)
        res = be.run(sim)
        assert res.info["threads"] == threads
        out[threads, blocks] = res.final
    if form.startswith("in passes"):   # the blocked scatter ran, at 2 and at 7 blocks, with crossing rows
        for nblk in (2, 7):
            assert any(ph == 1 and n == nblk and c > 0 for ph, n, c in calls), (nblk, calls[:5])
            assert any(ph == 2 and n == nblk for ph, n, c in calls), (nblk, calls[:5])
    if form == "mixed":   # two threads: the blocked scatter first, then the two-pass rows
        assert (True, 2) in calls and (False, 0) in calls, set(calls)
    if form == "in passes":
        # in index order a fifth of the rows cross: above the backend's bound, two threads
        # run the two-pass form instead (per-row output and the gather) — the same bits
        monkeypatch.undo()
        monkeypatch.setattr(nb, "SPECIALISE_ABOVE", 0)
        monkeypatch.setattr(nb, "PASSES_FROM_TOUCHING", 1e-9)
        monkeypatch.setitem(nb._special, (key, True), spy)
        del calls[:]
        be = nb.NumbaBackend(serial_below=0)
        be.set_workers(2)
        out["two-pass"] = be.run(sim).final
        assert calls and all(ph == 0 and n == 1 for ph, n, c in calls), calls[:5]
    out["serial"] = nb.NumbaBackend(serial_below=10**9, reorder_above=reorder).run(sim).final  # never specialised
    for k in ("x", "v", "omega", "force", "torque"):
        for run in out:
            np.testing.assert_array_equal(out[1, None][k], out[run][k], err_msg=f"{k} {run}")


@needs_numba
def test_history_is_carried_to_the_rows_with_the_same_key():
    """refdem_numba.loop.carry_history against a dictionary: every new row whose key (pair
    id_i·2³² + id_j, or wall −(w+1)·2³² − id − 1) was a touching old row gets that row's
    history and is marked touching; every other new row is left at zero."""
    from refdem_numba import loop as L

    rng = np.random.default_rng(11)
    ids = rng.permutation(3000)[:400]
    a, b = rng.choice(ids, 900), rng.choice(ids, 900)
    pairs = {(min(p, q), max(p, q)) for p, q in zip(a, b) if p != q}
    old_keys = np.array([p * 2**32 + q for p, q in pairs]
                        + [-(w + 1) * 2**32 - p - 1 for w in range(3) for p in ids[:50]], np.int64)
    rng.shuffle(old_keys)
    old_touch = (rng.random(old_keys.size) < 0.7).astype(np.uint8)
    old_hist = rng.normal(size=(old_keys.size, 6))
    new_keys = np.concatenate([rng.choice(old_keys, old_keys.size // 2, replace=False),
                               np.array([7 * 2**32 + 9, -(5 * 2**32) - 8], np.int64)])   # two new contacts
    rng.shuffle(new_keys)
    new_hist, new_touch = np.zeros((new_keys.size, 6)), np.zeros(new_keys.size, np.uint8)
    found = L.PARALLEL.carry_history(old_keys, old_touch, old_hist, new_keys, new_hist, new_touch)
    was = {k: h for k, t, h in zip(old_keys, old_touch, old_hist) if t}
    expect = np.array([was.get(k, np.zeros(6)) for k in new_keys])
    np.testing.assert_array_equal(new_hist, expect)
    np.testing.assert_array_equal(new_touch, [k in was for k in new_keys])
    assert found == sum(k in was for k in new_keys) > 100


@needs_numba
def test_compile_time_reported_apart_from_run_time():
    be = refdem.get_backend("numba")
    first = be.run(_bed(n=20, steps=10, record=Record()))
    second = be.run(_bed(n=20, steps=10, record=Record()))
    for res in (first, second):
        assert res.info["run_s"] > 0
        assert res.info["compile_s"] >= 0
        assert res.info["run_s"] <= res.wall_time
    # kernels are compiled (or loaded from Numba's cache) once per process
    assert second.info["compile_s"] == 0.0
    assert second.info["first_compile_s"] > 0


@needs_numba
def test_bad_worker_count_is_explained():
    with pytest.raises(ValueError, match="NUMBA_NUM_THREADS"):
        nb.NumbaBackend().set_workers(10_000)


@needs_numba
def test_the_first_seconds_of_a_funnel_pour_match_the_reference():
    """The funnel test (cone, disc, insertion, removal) on both: the same particles at the
    same places after 3 s of pouring, so the funnel angles agree by construction wherever the
    trajectories do (the 10 mm and 6 mm comparisons of issue 6)."""
    from refdem.experiments import FunnelRepose

    ex = FunnelRepose(0.010, max_time=3.0)
    ref, got = ex.run(backend="numpy", seed=2), ex.run(backend="numba", seed=2)
    assert got.info["backend"] == "numba"
    assert (got["inserted"], got["removed"], got["steps"]) == (ref["inserted"], ref["removed"], ref["steps"])
    assert ref["inserted"] > 50
    np.testing.assert_array_equal(got.result.final["ids"], ref.result.final["ids"])
    for k in ("x", "v"):  # measured 0.0 (a disc and a cone: the same bits)
        assert _rel_err(got.result.final[k], ref.result.final[k]) <= AXIS_ALIGNED_RTOL, k


# Spatial reordering (NumbaEngine.reorder): the particles permuted along a Morton curve at
# every neighbour build (reorder_above=0, reorder_every=1: the most reorders possible).  The
# physics is the same, but each particle sums its contacts in another order, so the run
# leaves the reference's bits: measured on this bed with EPSD + SJKR + restore_length (the
# numba skin, 10 builds in 300 steps), worst field relative to its max 2e-16 after 100 steps,
# 8.9e-14 after 300 (torque; positions 2e-16) and 1.2e-9 after 1000 (chaos, as with the
# tilted plane).  So 300 steps, every field to 1e-12 (about 10x the measured worst).
REORDERED_RTOL = 1e-12


@needs_numba
def test_reordered_run_follows_the_reference_to_round_off():
    sim = _bed(model=TRAJECTORY_MODELS["epsd + sjkr, restore_length"], steps=300)
    ref = refdem.get_backend("numpy").run(sim)
    got = nb.NumbaBackend(reorder_above=0, reorder_every=1).run(sim)
    assert got.info["reorders"] == got.info["neighbour_builds"] >= 5
    ids = got.final["ids"]
    assert np.all(ids[1:] > ids[:-1])              # results come back in id order
    worst = _compare(ref, got)                     # the same contacts, in the reference's order
    assert max(worst.values()) <= REORDERED_RTOL, worst
    assert max(worst.values()) > 0.0               # it did reorder: the sums changed order


@needs_numba
@pytest.mark.skipif(HAVE_NUMBA and numba.config.NUMBA_NUM_THREADS < 2, reason="needs ≥ 2 Numba threads")
def test_reordered_results_do_not_depend_on_the_thread_count():
    sim = _bed(model=ContactModel(rolling="epsd", cohesion="sjkr"), steps=300, record=Record())
    out = {}
    for threads in (1, 2):
        be = nb.NumbaBackend(serial_below=0, reorder_above=0, reorder_every=1)
        be.set_workers(threads)
        out[threads] = be.run(sim).final
    for k in ("x", "v", "omega", "force", "torque"):
        np.testing.assert_array_equal(out[1][k], out[2][k], err_msg=k)


@needs_numba
def test_bad_reorder_settings_are_explained():
    with pytest.raises(ValueError, match="reorder_every"):
        nb.NumbaBackend(reorder_every=0)
    with pytest.raises(ValueError, match="reorder_above"):
        nb.NumbaBackend(reorder_above=-1)


@needs_numba
def test_force_pass_compiled_for_the_model_gives_the_same_bits(monkeypatch):
    """refdem_numba.loop.specialised_contact_forces (the model's codes a constant of the
    compiled code; used from SPECIALISE_ABOVE particles) against the reference, here from 0
    particles: the same trajectory to the bit, like the generic loop — row by row at the first
    step (no row touched before it), in passes from the second (PASSES_FROM_TOUCHING lowered
    to let them; this loose bed never reaches the default share)."""
    monkeypatch.setattr(nb, "SPECIALISE_ABOVE", 0)
    monkeypatch.setattr(nb, "PASSES_FROM_TOUCHING", 1e-9)   # passes once any row touches
    sim = _bed(model=TRAJECTORY_MODELS["epsd + sjkr, restore_length"], steps=300)
    ref = refdem.get_backend("numpy").run(sim)
    be = nb.NumbaBackend(serial_below=0)
    be.set_workers(1)
    got = be.run(sim)
    codes = tuple(int(v) for v in nb.encode_model(sim.model))
    assert (codes, True) in nb._special and (codes, False) in nb._special   # both forms were used
    assert got.info["compile_s"] >= got.info["specialise_s"] >= 0.0
    assert max(_compare(ref, got).values()) <= AXIS_ALIGNED_RTOL


@needs_numba
@pytest.mark.parametrize("label", ["cdt", "liggghts conventions", "jkr + epsd"])
def test_force_pass_in_passes_gives_the_bits_of_the_rows_form(label, monkeypatch):
    """refdem_numba.loop.contact_forces_in_passes (the specialised pass: the law evaluated in
    vectorisable passes over blocks of rows) against the row-by-row contact_forces, called on
    the same states of a run — CDT, EPSD with LIGGGHTS's options, a scalar-kernel cohesion
    law (JKR; SJKR is in the test above, against the reference; each model costs ≈ 25 s to
    compile on a cold cache, hence three of TRAJECTORY_MODELS), the bed's disc, plane
    and a cylinder that turns and slides (a moving wall's surface velocity and spin), both the
    one-thread scatter and the per-row output of the threaded step, with contact records and
    energies: every output identical to the bit."""
    import dataclasses

    from refdem.kinematics import WallMotion

    sim = _bed(model=TRAJECTORY_MODELS[label], steps=240)
    moving = WallMotion(angular_velocity=40.0, velocity=(0.0, 0.0, 0.01))
    walls = [dataclasses.replace(w, motion=moving) if w.name == "cylinder" else w for w in sim.walls]
    sim = dataclasses.replace(sim, walls=walls)
    key = tuple(int(v) for v in nb.encode_model(sim.model))
    passes = nl.specialised_contact_forces(key, True)
    rows = nl.PARALLEL.contact_forces
    checked = []

    def spy(*args):
        args = args[:27]                  # the row form's arguments (the passes' phase 0 needs no blocks)
        n_rows = args[6].shape[0] + args[8].shape[0]
        if len(checked) < 6 and n_rows and spy.calls % 40 == 20:
            for scatter in (True, False):
                got = []
                for f in (rows, lambda *a: passes(*a, 0, nl.no_blocks())):
                    a = [v.copy() if isinstance(v, np.ndarray) else v for v in args]
                    a[20] = np.full((n_rows, nl.OUT_W), np.nan)       # out
                    a[21] = np.full((n_rows, nl.REC_W), np.nan)       # rec
                    a[22], a[23], a[24] = True, True, scatter        # want_rec, want_energy, scatter
                    got.append((f(*a), a))
                (n_a, a), (n_b, b) = got
                assert n_a == n_b > 0
                for k, (u, w) in enumerate(zip(a, b)):
                    if isinstance(u, np.ndarray):
                        assert np.array_equal(u, w, equal_nan=True), (label, scatter, k)
            checked.append(spy.calls)
        spy.calls += 1
        return passes(*args, 0, nl.no_blocks())

    spy.calls = 0
    monkeypatch.setattr(nb, "SPECIALISE_ABOVE", 0)
    monkeypatch.setitem(nb._special, (key, True), spy)
    monkeypatch.setitem(nb._special, (key, False), spy)
    be = nb.NumbaBackend(serial_below=0)
    be.set_workers(1)
    res = be.run(sim)
    assert len(checked) == 6, checked
    assert res.info["contacts"] > 0


@needs_numba
@pytest.mark.parametrize("shuffled", [False, True], ids=["index order", "random order"])
def test_pair_build_gives_the_reference_list(shuffled):
    """refdem_numba.loop.build_pairs (cell list, pairs found in cell order, then grouped and
    sorted) returns exactly the reference's cKDTree list, in the same (i, j) order, for
    polydisperse spheres with a sparse stream above a dense bed, in index order and in a
    random memory order, from both compilations, in both forms (the one-thread form scans
    once into a list that starts at 8 pairs per sphere and grows; the clump of 300 spheres
    overlapping in a 1 cm box, 19 pairs per sphere, makes it grow)."""
    from refdem.reference.neighbours import NeighbourList

    rng = np.random.default_rng(1)
    for n, box, stream in ((2, 0.05, True), (60, 0.05, True), (2500, 0.05, True), (300, 0.01, False)):
        x = rng.uniform(0.0, box, (n, 3))
        if stream:
            x[: n // 10, 2] += rng.uniform(0.0, 0.5, n // 10)     # the stream: a tall, sparse box
        if not shuffled:
            x = x[np.lexsort((x[:, 1], x[:, 0], x[:, 2]))]
        r = rng.uniform(0.001, 0.002, n)
        ref = NeighbourList({}, 0.0005)
        ref.build(x, r, np.arange(n), [], 0.0)
        assert ref.n_pairs > 0 or n == 2
        even = np.full(n, 0.00025)                                 # every share skin/2
        # uneven shares: the stream's spheres (and every seventh) wider, up to 3× (a fast
        # sphere scans more layers of cells; slow–fast pairs are the fast one's)
        uneven = even.copy()
        uneven[: n // 10] *= rng.uniform(1.0, 3.0, n // 10)
        uneven[::7] *= 2.5
        d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)) if n <= 2500 else None
        for k in (nl.PARALLEL, nl.SERIAL):
            for one_pass in (False, True):   # count then write, or one scan into a growing list
                pi, pj = k.build_pairs(x, r, even, one_pass)
                np.testing.assert_array_equal(pi, ref.i)
                np.testing.assert_array_equal(pj, ref.j)
                pi, pj = k.build_pairs(x, r, uneven, one_pass)
                reach = r[:, None] + r[None, :] + (uneven[:, None] + uneven[None, :])
                want_i, want_j = np.nonzero(np.triu(d < reach, 1))  # row-major: sorted by (i, j)
                np.testing.assert_array_equal(pi, want_i)
                np.testing.assert_array_equal(pj, want_j)


@needs_numba
@pytest.mark.skipif(HAVE_NUMBA and numba.config.NUMBA_NUM_THREADS < 2, reason="needs ≥ 2 Numba threads")
def test_default_threads_leave_busy_cores_alone(monkeypatch):
    """workers=None: a run takes the cores no other program uses (two threads with a core
    busy elsewhere ran at 0.61x one thread); an explicit count is obeyed whatever the load."""
    total = numba.config.NUMBA_NUM_THREADS
    sim = _bed(n=20, steps=5, record=Record())
    monkeypatch.setattr(nb, "_runnable_tasks", lambda: 1 + (total - 1))   # all other cores busy
    assert nb.NumbaBackend().run(sim).info["threads"] == 1
    monkeypatch.setattr(nb, "_runnable_tasks", lambda: 1)                 # only this process
    assert nb.NumbaBackend().run(sim).info["threads"] == total
    monkeypatch.setattr(nb, "_runnable_tasks", lambda: None)              # the machine does not say
    assert nb.free_cores(total) == total
    monkeypatch.setattr(nb, "_runnable_tasks", lambda: 50)
    be = nb.NumbaBackend(workers=2)
    assert be.run(sim).info["threads"] == 2
