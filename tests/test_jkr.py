"""JKR adhesion (``cohesion="jkr"``) against its closed forms, and its pull-off hysteresis in
whole runs on the reference and on numba.

Closed forms (Johnson, Kendall & Roberts 1971; Johnson, *Contact Mechanics*, 1985, §5.5;
Marshall 2009), w the work of adhesion, R* and E* the effective radius and modulus:
δ(a) = a²/R* − √(2π w a/E*), F(a) = 4E*a³/(3R*) − √(8π w E* a³), a0³ = 9π w R*²/(2E*),
pull-off force F_po = 3/2 π w R* (the largest pull, at a0/4^{1/3}), the neck breaks at
a_f = a0/6^{2/3}, δ_c = −a0²/(2·6^{1/3} R*), pulling there F(a_f) = −5/6 π w R*; at first
touch (δ = 0) F = −4/3 π w R*.  The tests parametrise by the contact radius a (which needs
no solver) and check the sub-model, which solves for a(δ).
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq, minimize_scalar

import refdem
from refdem.contact import jkr
from refdem.contact.batch import ContactBatch
from refdem.contact.model import ContactModel
from refdem.simulation import Particles, Record, Simulation, StopRule

R_STAR, E_STAR, W = 0.5e-3, 5.5e6, 0.05   # m, Pa, J/m²


def delta_of(a, R=R_STAR, E=E_STAR, w=W):
    return a * a / R - math.sqrt(2 * math.pi * w * a / E)


def force_of(a, R=R_STAR, E=E_STAR, w=W):
    return 4 * E * a**3 / (3 * R) - math.sqrt(8 * math.pi * w * E * a**3)


A0 = (9 * math.pi * W * R_STAR**2 / (2 * E_STAR)) ** (1 / 3)
A_F = A0 / 6 ** (2 / 3)
DELTA_C = -A0**2 / (2 * 6 ** (1 / 3) * R_STAR)
F_PO = 1.5 * math.pi * W * R_STAR


def _batch(delta, R_star=R_STAR, E_star=E_STAR, w=W, friction=0.0, shear=None):
    """Sphere–wall contacts (R* = R_i) at overlaps ``delta``, at rest, e = 1."""
    delta = np.atleast_1d(np.asarray(delta, float))
    M = delta.shape[0]
    R = np.full(M, R_star)
    m = np.full(M, 1e-6)
    inf = np.full(M, np.inf)
    z = np.zeros((M, 3))
    n = np.tile([0.0, 0.0, 1.0], (M, 1))
    return ContactBatch(
        n=n, delta=delta, dist=R - delta, R_i=R, R_j=inf, m_i=m, m_j=inf, I_i=0.4 * m * R * R, I_j=inf,
        v_rel=z, omega_i=z, omega_j=z, E_star=np.full(M, E_star), G_star=np.full(M, E_star / 3),
        coef={"restitution": np.ones(M), "friction": np.full(M, friction), "work_of_adhesion": np.full(M, w)},
        history={"shear": np.zeros((M, 3)) if shear is None else shear}, dt=0.0,
        is_wall=np.ones(M, bool))


def _normal_force(delta, **kw):
    f = ContactModel(cohesion="jkr").compute(_batch(delta, **kw))
    return f.F_n - f.F_cohesion


def test_contact_radius_solves_the_jkr_relation():
    """a(δ) from the closed-form quartic root equals the root of δ(a) = δ on the stable
    branch (a > a_f) found by bisection, from the break-off point to deep overlap.
    Measured: 4e-13 relative within 1e-7 δ_c of the double root at δ_c, 1.3e-14 elsewhere."""
    deltas = np.concatenate([DELTA_C * np.array([0.9999999, 0.999, 0.9, 0.5, 0.1]),
                             [0.0], np.geomspace(1e-4, 1e3, 30) * abs(DELTA_C)])
    a = jkr.contact_radius(deltas, R_STAR, E_STAR, W)
    for d, got in zip(deltas, a):
        want = brentq(lambda x: delta_of(x) - d, A_F, 1e3 * A0, xtol=1e-22, rtol=4 * np.finfo(float).eps)
        assert got == pytest.approx(want, rel=5e-12), d


def test_zero_load_radius_and_force():
    """At the overlap of a0 the JKR force vanishes (Johnson 1985 §5.5): a0³ = 9π w R*²/(2E*).
    Measured |F|/F_po = 2.8e-15, a0 to 7e-16."""
    assert jkr.zero_load_radius(R_STAR, E_STAR, W) == pytest.approx(A0, rel=1e-14)
    F = _normal_force(delta_of(A0))[0]
    assert abs(F) / F_PO < 3e-14


def test_pulloff_force_is_three_halves_pi_w_R():
    """The most tensile force along the curve is −3/2 π w R* (JKR 1971), reached at
    a_c = a0/4^{1/3}; found by minimising the sub-model's force over δ ∈ [δ_c, 0].
    Measured: the force to the last bit (0 difference); the radius of the minimum to 7e-9
    (the optimiser's tolerance on a flat minimum)."""
    res = minimize_scalar(lambda d: _normal_force(d)[0], bounds=(DELTA_C, 0.0), method="bounded",
                          options={"xatol": 1e-16 * abs(DELTA_C)})
    assert -res.fun == pytest.approx(F_PO, rel=1e-14)
    assert jkr.contact_radius(res.x, R_STAR, E_STAR, W) == pytest.approx(A0 / 4 ** (1 / 3), rel=1e-7)
    assert jkr.pulloff_force(R_STAR, W) == pytest.approx(F_PO, rel=1e-15)


def test_touch_and_break_forces_and_the_reach():
    """First touch (δ = 0): F = −4/3 π w R*; at break-off (δ_c): F = −5/6 π w R*; the
    reach is −δ_c (option breakage="displacement"), or −δ(a0/4^{1/3}) ("force", LAMMPS).
    Measured: forces 4.4e-16 relative, reaches ≤ 3.6e-15."""
    F0, Fc = _normal_force([0.0, DELTA_C])
    assert F0 == pytest.approx(-4 / 3 * math.pi * W * R_STAR, rel=5e-15)
    assert Fc == pytest.approx(-5 / 6 * math.pi * W * R_STAR, rel=5e-15)
    disp = ContactModel(cohesion="jkr")["cohesion"]
    force = ContactModel(cohesion=("jkr", {"breakage": "force"}))["cohesion"]
    coef = {"work_of_adhesion": np.array([W])}
    assert disp.reach(np.array([R_STAR]), np.array([E_STAR]), coef)[0] == pytest.approx(-DELTA_C, rel=5e-14)
    assert force.reach(np.array([R_STAR]), np.array([E_STAR]), coef)[0] == \
        pytest.approx(-delta_of(A0 / 4 ** (1 / 3)), rel=5e-14)


def test_coulomb_limit_uses_the_critical_force():
    """A sliding JKR contact's friction is μ F_ncrit with F_ncrit = |F_ne + 2 F_po| (LAMMPS
    GranSubModNormalJKR::set_fncrit), F_ne the elastic JKR force: at zero load F_ne = 0 and
    the contact still holds μ · 2 F_po; in the neck (where the Mindlin spring is 8 G* a with
    the JKR radius) too.  Measured: 7e-16 relative."""
    deltas = np.array([delta_of(A0), 0.5 * DELTA_C, 3 * abs(DELTA_C)])
    shear = np.tile([1.0, 0.0, 0.0], (3, 1))  # far beyond the cap: every contact slides
    mu = 0.4
    f = ContactModel(cohesion="jkr").compute(_batch(deltas, friction=mu, shear=shear))
    assert f.sliding.all()
    a = [brentq(lambda x, d=d: delta_of(x) - d, A_F, 1e3 * A0, xtol=1e-22) for d in deltas]
    want = mu * np.abs(np.array([force_of(x) for x in a]) + 2 * F_PO)
    np.testing.assert_allclose(np.linalg.norm(f.F_t, axis=1), want, rtol=1e-14)


# --------------------------------------------------------------------------- whole runs
SOFT = refdem.Material("soft", density=1000.0, youngs_modulus=1e7, poisson_ratio=0.3)
R = 1e-3
PAIR_R_STAR = R / 2
PAIR_E_STAR = 1 / (2 * (1 - 0.3**2) / 1e7)
PAIR_A0 = (9 * math.pi * W * PAIR_R_STAR**2 / (2 * PAIR_E_STAR)) ** (1 / 3)
PAIR_DELTA_C = -PAIR_A0**2 / (2 * 6 ** (1 / 3) * PAIR_R_STAR)
# 1/20 of the Rayleigh step the run would choose (1.1e-5 s): the neck, 0.6 µm deep, is crossed
# in ≈ 50 steps at 20 mm/s, so the energy it takes is integrated to ≈ 1e-3
DT = 5e-7


def _pair(speed, steps, model=None):
    """Two spheres (R = 1 mm, no gravity, e = 1, no friction) 2 µm apart, approaching at
    ``speed`` (relative); every step recorded with its contacts."""
    props = refdem.PairProperties(restitution=1.0, friction=0.0, extra={"work_of_adhesion": W})
    x = np.array([[0.0, 0.0, 0.0], [2 * R + 2e-6, 0.0, 0.0]])
    v = np.array([[0.5 * speed, 0.0, 0.0], [-0.5 * speed, 0.0, 0.0]])
    return Simulation(
        materials=[SOFT], pairs={("soft", "soft"): props}, model=model or ContactModel(cohesion="jkr"),
        particles=Particles(x=x, radius=R, material="soft", v=v), gravity=(0.0, 0.0, 0.0),
        dt=DT, stop=StopRule(max_time=1.0, max_steps=steps),
        record=Record(every=1, fields=("x", "v"), contacts=True))


def _history(res):
    """Per frame: gap overlap δ from the positions, whether a contact was listed, v_rel."""
    x = np.array([f["x"][1, 0] - f["x"][0, 0] for f in res.frames])
    v = np.array([f["v"][1, 0] - f["v"][0, 0] for f in res.frames])
    touching = np.array([f["contacts"]["delta"].shape[0] == 1 for f in res.frames])
    return 2 * R - x, touching, v


def _hysteresis_loss():
    """Energy lost in one JKR contact cycle (J): the contact forms at δ = 0 (no force before)
    and breaks at δ_c, so the work of the neck's pull, −∫_{δ_c}^{0} F dδ, is not returned;
    along the curve F(a), δ(a) parametrised by a from a_f to a(δ = 0) = (2π w R*²/E*)^{1/3}."""
    a_touch = (2 * math.pi * W * PAIR_R_STAR**2 / PAIR_E_STAR) ** (1 / 3)
    a_f = PAIR_A0 / 6 ** (2 / 3)
    args = (PAIR_R_STAR, PAIR_E_STAR, W)

    def integrand(a):
        d_delta = 2 * a / PAIR_R_STAR - 0.5 * math.sqrt(2 * math.pi * W / (PAIR_E_STAR * a))
        return force_of(a, *args) * d_delta

    return -quad(integrand, a_f, a_touch, epsabs=0, epsrel=1e-12)[0]


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_pull_off_hysteresis_in_a_collision(backend):
    """A collision at 20 mm/s: the contact forms at δ = 0 (nothing listed before), the spheres
    rebound and the neck holds them past δ = 0 down to δ_c, where it breaks (within the
    step's travel); they leave slower by exactly the hysteresis loss −∫F dδ over the neck.
    Measured (Δt = 5e-7 s): exit speed 5e-4 relative to the energy balance (first touch and
    break-off fall between steps: an O(F_c v Δt) energy error, 4e-4 at Δt/2); asked to 5e-3."""
    if backend == "numba":
        pytest.importorskip("refdem_numba")
    speed = 0.02
    res = refdem.get_backend(backend).run(_pair(speed, 1500))
    delta, touching, v = _history(res)
    first = np.argmax(touching)
    assert not touching[:first].any() and delta[first] > 0 >= delta[first - 1]  # forms at δ = 0
    last = len(touching) - 1 - np.argmax(touching[::-1])
    assert not touching[last + 1:].any() and last < len(touching) - 100          # it broke
    neck = touching & (delta < 0)
    assert neck[first:last + 1].sum() > 20                                         # a neck was kept (58 steps)
    assert delta[touching].min() >= PAIR_DELTA_C
    step = abs(v[last]) * res.dt
    assert delta[last] - PAIR_DELTA_C < step and PAIR_DELTA_C - delta[last + 1] < step
    m_star = 0.5 * SOFT.density * 4 / 3 * math.pi * R**3
    v_out = math.sqrt(speed**2 - 2 * _hysteresis_loss() / m_star)
    assert v[-1] == pytest.approx(v_out, rel=5e-3)
    assert v[-1] < 0.99 * speed  # the loss is visible (8 % of the speed here)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_slow_collision_sticks(backend):
    """Below the speed √(2 ΔE/m*) the rebound cannot pay the hysteresis loss: the spheres
    stay stuck (a contact at every step after the first touch)."""
    if backend == "numba":
        pytest.importorskip("refdem_numba")
    m_star = 0.5 * SOFT.density * 4 / 3 * math.pi * R**3
    v_stick = math.sqrt(2 * _hysteresis_loss() / m_star)
    res = refdem.get_backend(backend).run(_pair(0.5 * v_stick, 3000))
    delta, touching, _ = _history(res)
    first = np.argmax(touching)
    assert touching[first:].all() and (delta[first:] < 0).any()


def test_numba_runs_jkr_as_the_reference_bit_for_bit():
    """The compiled JKR (the reference's own scalar kernels, refdem_numba.laws) gives the
    same trajectory to the bit, through contact, neck and break-off; with the LAMMPS
    break-off too."""
    pytest.importorskip("refdem_numba")
    for model in (ContactModel(cohesion="jkr"), ContactModel(cohesion=("jkr", {"breakage": "force"}))):
        sim = _pair(0.02, 1500, model=model)
        ref = refdem.get_backend("numpy").run(sim)
        got = refdem.get_backend("numba").run(sim)
        for fr, fg in zip(ref.frames, got.frames):
            np.testing.assert_array_equal(fg["x"], fr["x"])
            np.testing.assert_array_equal(fg["v"], fr["v"])
            np.testing.assert_array_equal(fg["contacts"]["normal_force"], fr["contacts"]["normal_force"])
