"""The contact law for ONE contact, composed from the reference's compiled physics.

No physics is retyped here: every sub-model's arithmetic is the reference's own
(:mod:`refdem.contact.pointwise` for Hertz, the restitution dashpot, Mindlin + Coulomb, CDT,
EPSD and SJKR; a law's own module such as :mod:`refdem.contact.jkr` for the scalar-kernel
laws), compiled by :mod:`refdem_numba.laws`.  :func:`contact_law` only composes them for one
contact in the reference's evaluation order (refdem.contact.submodels.EVALUATION_ORDER), with
the sub-model choices as integer codes, so a compiled loop can evaluate every contact
without temporary arrays.  Both backends execute the same lines in the same order of
operations, so they agree to the last bit;
``tests/test_numba_backend.py::test_kernels_match_reference`` checks it for every sub-model
and option, for particle pairs and wall contacts.

Vectors are 3-tuples of floats (they live in registers; no allocation).  A wall is a body
with R_j = m_j = I_j = ∞, ω_j = 0 and arm_j = 0 (DESIGN.md), exactly as in the reference's
batch, so one code path serves both kinds of contact.

The sub-model choices arrive as integer codes in ``opts`` (see :data:`OPT`), encoded by
:func:`refdem_numba.backend.encode_model`; the scalar-kernel cohesion laws are called
through the dispatch :mod:`refdem_numba.laws` generates from the registry (cohesion codes
≥ 2), their coefficients in ``ex``, the contact's column of the extra rows of the pair
table (:data:`refdem_numba.laws.EXTRA_NAMES`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from refdem_numba.laws import EXTRA_NAMES, N_SCALAR_OPTS, OPT_SCALAR, POINTWISE, cohesion_scalar

# the reference's own physics (refdem.contact.pointwise), compiled by refdem_numba.laws
hertz = POINTWISE["hertz"]
restitution_damping = POINTWISE["restitution_damping"]
mindlin_stiffness = POINTWISE["mindlin_stiffness"]
mindlin = POINTWISE["mindlin"]
cdt = POINTWISE["cdt"]
epsd = POINTWISE["epsd"]
sjkr = POINTWISE["sjkr"]
v_dot = POINTWISE["v_dot"]


#: positions in the ``opts`` integer array
OPT = dict(normal=0, damping=1, limit_force=2, tangential=3, coulomb_total=4, damping_when_sliding=5,
           restore_length=6, rolling=7, cdt_omega_own=8, cdt_normal_total=9, cdt_lever_particle=10,
           epsd_secant=11, epsd_cap_total=12, cohesion=13, beyond_contact=14, cdt_wall_particle=15,
           cdt_torsion_torque=16)
N_OPTS = OPT_SCALAR + N_SCALAR_OPTS   # then the scalar cohesion law's option codes
COH_NONE, COH_SJKR = 0, 1             # codes ≥ 2: refdem_numba.laws.SCALAR_COHESION
ROLL_NONE, ROLL_CDT, ROLL_EPSD = 0, 1, 2

#: rows of the per-material-pair constant table (``pairtab[k, pair]``)
TAB = dict(E_star=0, G_star=1, beta=2, friction=3, rolling_friction=4, rolling_damping=5,
           cohesion_energy_density=6)
N_TAB = 7
#: row of each sub-model-owned coefficient (refdem_numba.laws.EXTRA_NAMES) in the pair table
TAB_EXTRA = {name: N_TAB + k for k, name in enumerate(EXTRA_NAMES)}
N_TAB_ALL = N_TAB + len(EXTRA_NAMES)

#: what :func:`contact_law` returns, in order (for the batch evaluator and the tests)
OUT_SCALARS = ("F_n_elastic", "S_n", "F_n", "F_cohesion", "sliding")


# --------------------------------------------------------------------------- vector helpers
@njit(cache=True, error_model="numpy")
def dot(a, b):
    """a·b summed as (a0 b0 + a2 b2) + a1 b1: the order numpy.einsum("ij,ij->i") uses
    (refdem.contact.kernels.dot), so a dot product here equals the reference's bit for bit."""
    return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]


@njit(cache=True, error_model="numpy")
def cross(a, b):
    """a × b (refdem.contact.kernels.cross)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, error_model="numpy")
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, error_model="numpy")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, error_model="numpy")
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, error_model="numpy")
def neg(a):
    return (-a[0], -a[1], -a[2])


@njit(cache=True, error_model="numpy")
def tangential_part(a, n):
    """a − (a·n) n: a with its component along the unit normal removed."""
    return sub(a, scale(dot(a, n), n))


ZERO3 = (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- the whole law
@njit(cache=True, error_model="numpy")
def pair_constants(R_i, R_j, m_i, m_j, I_i, I_j):
    """Constants of a pair that do not change while it is in the Verlet list:
    R* from Eq. (4) 1/R* = 1/R_i + 1/R_j, m* from Eq. (8) 1/m* = 1/m_i + 1/m_j
    (ContactBatch.R_star, .m_star), and EPSD's rolling inertia
    I_r = [1/(I_i + m_i R_i²) + 1/(I_j + m_j R_j²)]⁻¹ (Ai et al. 2011; EPSDRolling).
    For a wall R_j = m_j = I_j = ∞ and 1/∞ = 0 leaves R* = R_i, m* = m_i, I_r = 1.4 m R².
    The loop computes them once per neighbour build instead of every step (six divisions
    per contact saved; the same expressions, so the same numbers)."""
    R_star = 1.0 / (1.0 / R_i + 1.0 / R_j)
    m_star = 1.0 / (1.0 / m_i + 1.0 / m_j)
    I_ri = I_i + m_i * (R_i * R_i)
    I_rj = I_j + m_j * (R_j * R_j)
    I_r = 1.0 / (1.0 / I_ri + 1.0 / I_rj)
    return R_star, m_star, I_r


# inline="always": Numba pastes the law into the contact loop, so the ten-odd results stay
# in registers instead of travelling through a returned struct (≈ 15 % of the loop's time)
@njit(cache=True, error_model="numpy", inline="always")
def contact_law(opts, n, delta, dist, R_i, R_j, R_star, m_star, I_r, v_rel, w_i, w_j, arm_i, arm_j,
                is_wall, E_star, G_star, beta, mu, mu_r, eta_r, k_c, ex, dt, xi_old, M_old):
    """Forces of one contact, sub-models in the order normal → damping → cohesion →
    tangential → rolling (refdem.contact.submodels.EVALUATION_ORDER).

    ``n`` unit normal from j to i; ``v_rel`` velocity of i's contact point relative to j's;
    ``xi_old``, ``M_old`` the stored tangential displacement and EPSD spring torque;
    ``R_star``, ``m_star``, ``I_r`` from :func:`pair_constants`; ``ex`` the sub-model-owned
    coefficients of the pair (:data:`TAB_EXTRA` order).  δ ≤ 0 only occurs in a neck kept by
    a beyond-contact law: there the Hertz and Mindlin terms are those of δ = 0.
    Returns (F_n_elastic, S_n, F_n, F_cohesion, F_t, T_i, T_j, sliding, xi_new, M_new):
    the ContactForces fields of the reference and the new history.
    """

    # ---- normal: Hertz, paper Eqs. (2), (7) (pointwise.hertz; 0 outside contact)
    F_el = 0.0
    S_n = 0.0
    F_n = 0.0
    if opts[0] == 1:
        F_el, S_n = hertz(E_star, R_star, delta)
        F_n = F_el

    # ---- damping: paper Eqs. (5)–(8) (pointwise.restitution_damping); β = ln e/√(ln²e + π²)
    #      (Eq. 6) arrives precomputed per material pair
    v_n = v_dot(v_rel, n)  # < 0 while approaching
    if opts[1] == 1:
        F_n = restitution_damping(F_n, beta, S_n, m_star, v_n, opts[2] == 1)

    # ---- cohesion, before tangential: a law like JKR shifts the critical normal force
    #      F_ncrit of the Coulomb limits (ContactForces.critical_force) and sets the contact
    #      radius of the Mindlin spring
    F_coh = 0.0
    has_shift = False
    shift = 0.0
    a_law = 0.0
    if opts[13] == COH_SJKR:   # pointwise.sjkr
        F_coh = sjkr(delta, dist, R_i, R_j, is_wall, k_c)
    elif opts[13] > COH_SJKR:  # a reference scalar law, compiled (refdem_numba.laws)
        F_coh, shift, a_law = cohesion_scalar(opts[13], opts, delta, dist, R_i, R_j, R_star, E_star,
                                              is_wall, F_el, ex)
        has_shift = True

    # ---- tangential: Mindlin no-slip with Coulomb's limit, paper Eqs. (9)–(11) (pointwise.mindlin)
    F_t = ZERO3
    sliding = False
    xi = ZERO3
    if opts[3] == 1:
        if has_shift:   # an adhesion law's contact radius: 8 G* a (kernels.mindlin_stiffness_from_radius)
            S_t = 8.0 * G_star * a_law
        else:           # Eq. (10)
            S_t = mindlin_stiffness(G_star, R_star, delta)
        F_lim = F_n if opts[4] == 1 else F_el              # coulomb_force total | elastic
        if has_shift:
            F_lim = F_lim + shift
        F_t, xi, sliding = mindlin(v_rel, n, v_n, xi_old, dt, S_t, beta, m_star, mu, F_lim,
                                   opts[5] == 1, opts[6] == 1)

    # ---- rolling resistance (pointwise.cdt, pointwise.epsd)
    T_i = ZERO3
    T_j = ZERO3
    M_new = ZERO3
    if opts[7] == ROLL_CDT:
        F_roll = F_el + shift if has_shift else F_el       # normal_force elastic (LIGGGHTS k_n δ)
        if opts[9] == 1:                                    # total, clipped at 0
            F_roll = np.maximum(F_n + shift if has_shift else F_n, 0.0)
        T_i, T_j = cdt(w_i, w_j, n, F_roll, mu_r, R_star, arm_i, arm_j, is_wall, opts[8] == 0, opts[10] == 0,
                       opts[15] == 1, opts[16] == 1)
    elif opts[7] == ROLL_EPSD:
        F_cap_r = F_el if opts[12] == 0 else F_n
        if has_shift:
            F_cap_r = F_cap_r + shift
        T, M_new = epsd(w_i, w_j, n, M_old, S_n, mu_r, R_star, I_r, eta_r, F_cap_r, dt, opts[11] == 1)
        T_i = T
        T_j = neg(T)
    return F_el, S_n, F_n, F_coh, F_t, T_i, T_j, sliding, xi, M_new


@njit(cache=True, error_model="numpy")
def hertz_energy(E_star, R_i, R_j, delta):
    """Elastic energy 8/15 E* √R* δ^{5/2} of a Hertz contact (kernels.hertz_normal_energy)."""
    R_star = 1.0 / (1.0 / R_i + 1.0 / R_j)
    d_pos = delta if delta > 0.0 else 0.0  # a kept neck stores no Hertz energy
    return (8.0 / 15.0) * E_star * math.sqrt(R_star) * d_pos ** 2.5


# --------------------------------------------------------------------------- a batch, for tests
def evaluate_batch(opts, n, delta, dist, R_i, R_j, m_i, m_j, I_i, I_j, v_rel, omega_i, omega_j,
                   arm_i, arm_j, is_wall, E_star, G_star, beta, mu, mu_r, eta_r, k_c, ex, dt, shear, rolling):
    """:func:`contact_law` on M contacts given as arrays (the reference's ContactBatch
    fields); ``ex`` (M, len(EXTRA_NAMES)) the sub-model-owned coefficients; ``shear`` and
    ``rolling`` (M, 3) histories are updated in place.  Returns
    (scalars (M, 5) in the order of :data:`OUT_SCALARS`, F_t, T_i, T_j)."""
    M = delta.shape[0]
    sc = np.empty((M, 5))
    Ft = np.empty((M, 3))
    Ti = np.empty((M, 3))
    Tj = np.empty((M, 3))
    for k in range(M):
        nk = (n[k, 0], n[k, 1], n[k, 2])
        R_star, m_star, I_r = pair_constants(R_i[k], R_j[k], m_i[k], m_j[k], I_i[k], I_j[k])
        r = contact_law(opts, nk, delta[k], dist[k], R_i[k], R_j[k], R_star, m_star, I_r,
                        (v_rel[k, 0], v_rel[k, 1], v_rel[k, 2]),
                        (omega_i[k, 0], omega_i[k, 1], omega_i[k, 2]),
                        (omega_j[k, 0], omega_j[k, 1], omega_j[k, 2]),
                        arm_i[k], arm_j[k], is_wall[k], E_star[k], G_star[k], beta[k], mu[k], mu_r[k],
                        eta_r[k], k_c[k], ex[k], dt,
                        (shear[k, 0], shear[k, 1], shear[k, 2]),
                        (rolling[k, 0], rolling[k, 1], rolling[k, 2]))
        sc[k, 0] = r[0]
        sc[k, 1] = r[1]
        sc[k, 2] = r[2]
        sc[k, 3] = r[3]
        sc[k, 4] = 1.0 if r[7] else 0.0
        for c in range(3):
            Ft[k, c] = r[4][c]
            Ti[k, c] = r[5][c]
            Tj[k, c] = r[6][c]
            shear[k, c] = r[8][c]
            rolling[k, c] = r[9][c]
    return sc, Ft, Ti, Tj


def _hashed(f):
    """evaluate_batch compiled under a name carrying the hash of this file and of the
    compiled reference laws (see refdem_numba.loop._twin: Numba's cache watches one file)."""
    import hashlib
    import inspect
    import sys
    import types

    from refdem_numba.laws import LAW_HASH

    h = hashlib.sha256((LAW_HASH + inspect.getsource(sys.modules[__name__])).encode()).hexdigest()[:12]
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__ + "_" + h, f.__defaults__, f.__closure__)
    g.__qualname__ = f.__qualname__ + "_" + h
    g.__doc__ = f.__doc__
    return njit(cache=True, error_model="numpy")(g)


evaluate_batch = _hashed(evaluate_batch)


# --------------------------------------------------------------------------- the law in passes
# The same law as :func:`contact_law`, over a block of contacts stored by fields (one row of
# ``bi`` per input, one row of ``bo`` per result), cut into passes of a few results each.
# Why: LLVM vectorises a loop over contacts (8 square roots or divisions per instruction with
# AVX-512, 4 with AVX2; exact IEEE operations, so the bits do not change) only when the loop
# stores few arrays — the whole law in one loop, with its ten-odd results, stays scalar
# (docs/speed/README.md, "A vectorised law").  Each pass is a loop over the block calling the
# reference's own kernels (refdem.contact.pointwise, compiled) exactly as contact_law calls
# them; Mindlin's spring is evaluated twice, once for the force and once for the new history,
# which costs less than the scalar loop it replaces.  Only the loop compiled for one model
# (refdem_numba.loop.specialised_contact_forces) uses it: there the option codes are
# constants, so every branch below folds away before LLVM sees the loops.

#: rows of the block's input buffer ``bi``
BI_N, BI_DELTA, BI_DIST, BI_RI, BI_RJ, BI_RSTAR, BI_MSTAR, BI_IR = 0, 3, 4, 5, 6, 7, 8, 9
BI_V, BI_WI, BI_WJ, BI_ARMI, BI_ARMJ, BI_WALL = 10, 13, 16, 19, 20, 21
BI_E, BI_G, BI_BETA, BI_MU, BI_MUR, BI_ETA, BI_KC, BI_XI, BI_M = 22, 23, 24, 25, 26, 27, 28, 29, 32
BI_D2, BI_RSUM = 35, 36   # a pair's |d|² and R_i + R_j, for the geometry pass (refdem_numba.loop)
N_BI = 37
#: rows of the block's output buffer ``bo``
BO_FEL, BO_SN, BO_FN, BO_VN, BO_FCOH, BO_SHIFT, BO_ALAW, BO_FT, BO_SLIDE = 0, 1, 2, 3, 4, 5, 6, 7, 10
BO_XI, BO_TI, BO_TJ, BO_M = 11, 14, 17, 20
BO_F, BO_TQI, BO_TQJ = 23, 26, 29    # the contact's totals: force on i, torque on i, torque on j
N_BO = 32


@njit(cache=True, error_model="numpy", inline="always")
def law_passes(opts, cnt, bi, bo, ex_all, pms, dt):
    """:func:`contact_law` on the first ``cnt`` contacts of a block (inputs ``bi``, results
    ``bo``, rows as :data:`BI_N` …, :data:`BO_FEL` …; ``ex_all[:, pm]`` the pair's extra
    coefficients, ``pms`` each contact's material pair).  The same calls in the same order
    on the same numbers as contact_law, so the same bits (tested)."""
    n0, n1, n2 = bi[BI_N], bi[BI_N + 1], bi[BI_N + 2]
    v0, v1, v2 = bi[BI_V], bi[BI_V + 1], bi[BI_V + 2]
    delta, R_star, m_star, beta = bi[BI_DELTA], bi[BI_RSTAR], bi[BI_MSTAR], bi[BI_BETA]
    F_el_o, S_n_o, F_n_o, v_n_o = bo[BO_FEL], bo[BO_SN], bo[BO_FN], bo[BO_VN]
    E_star = bi[BI_E]
    # ---- normal and damping (contact_law's first two blocks)
    for c in range(cnt):
        F_el = 0.0
        S_n = 0.0
        F_n = 0.0
        if opts[0] == 1:
            F_el, S_n = hertz(E_star[c], R_star[c], delta[c])
            F_n = F_el
        v_n = v_dot((v0[c], v1[c], v2[c]), (n0[c], n1[c], n2[c]))
        if opts[1] == 1:
            F_n = restitution_damping(F_n, beta[c], S_n, m_star[c], v_n, opts[2] == 1)
        F_el_o[c] = F_el
        S_n_o[c] = S_n
        F_n_o[c] = F_n
        v_n_o[c] = v_n
    # ---- cohesion
    F_coh_o, shift_o, a_o = bo[BO_FCOH], bo[BO_SHIFT], bo[BO_ALAW]
    has_shift = opts[13] > COH_SJKR
    if opts[13] == COH_SJKR:
        dist, R_i, R_j, wall, k_c = bi[BI_DIST], bi[BI_RI], bi[BI_RJ], bi[BI_WALL], bi[BI_KC]
        for c in range(cnt):
            F_coh_o[c] = sjkr(delta[c], dist[c], R_i[c], R_j[c], wall[c] != 0.0, k_c[c])
        bo[BO_SHIFT:BO_ALAW + 1, :cnt] = 0.0
    elif has_shift:
        dist, R_i, R_j, wall = bi[BI_DIST], bi[BI_RI], bi[BI_RJ], bi[BI_WALL]
        for c in range(cnt):
            F_coh, shift, a_law = cohesion_scalar(opts[13], opts, delta[c], dist[c], R_i[c], R_j[c],
                                                  R_star[c], E_star[c], wall[c] != 0.0, F_el_o[c],
                                                  ex_all[:, pms[c]])
            F_coh_o[c] = F_coh
            shift_o[c] = shift
            a_o[c] = a_law
    else:
        bo[BO_FCOH:BO_ALAW + 1, :cnt] = 0.0
    # ---- tangential: the force and the sliding flag in one pass, the new history in another
    if opts[3] == 1:
        f0, f1, f2, slide = bo[BO_FT], bo[BO_FT + 1], bo[BO_FT + 2], bo[BO_SLIDE]
        h0, h1, h2 = bo[BO_XI], bo[BO_XI + 1], bo[BO_XI + 2]
        G_star, mu = bi[BI_G], bi[BI_MU]
        x0, x1, x2 = bi[BI_XI], bi[BI_XI + 1], bi[BI_XI + 2]
        for c in range(cnt):
            S_t, F_lim = _mindlin_inputs(opts, has_shift, G_star[c], R_star[c], delta[c], a_o[c],
                                         F_n_o[c], F_el_o[c], shift_o[c])
            F_t, xi, sliding = mindlin((v0[c], v1[c], v2[c]), (n0[c], n1[c], n2[c]), v_n_o[c],
                                       (x0[c], x1[c], x2[c]), dt, S_t, beta[c], m_star[c], mu[c], F_lim,
                                       opts[5] == 1, opts[6] == 1)
            f0[c] = F_t[0]
            f1[c] = F_t[1]
            f2[c] = F_t[2]
            slide[c] = 1.0 if sliding else 0.0
        for c in range(cnt):
            S_t, F_lim = _mindlin_inputs(opts, has_shift, G_star[c], R_star[c], delta[c], a_o[c],
                                         F_n_o[c], F_el_o[c], shift_o[c])
            F_t, xi, sliding = mindlin((v0[c], v1[c], v2[c]), (n0[c], n1[c], n2[c]), v_n_o[c],
                                       (x0[c], x1[c], x2[c]), dt, S_t, beta[c], m_star[c], mu[c], F_lim,
                                       opts[5] == 1, opts[6] == 1)
            h0[c] = xi[0]
            h1[c] = xi[1]
            h2[c] = xi[2]
    else:
        bo[BO_FT:BO_SLIDE + 1, :cnt] = 0.0        # F_t and the sliding flag
        bo[BO_XI:BO_XI + 3, :cnt] = 0.0
    # ---- rolling resistance
    ti0, ti1, ti2 = bo[BO_TI], bo[BO_TI + 1], bo[BO_TI + 2]
    tj0, tj1, tj2 = bo[BO_TJ], bo[BO_TJ + 1], bo[BO_TJ + 2]
    if opts[7] == ROLL_CDT:
        a0, a1, a2 = bi[BI_WI], bi[BI_WI + 1], bi[BI_WI + 2]
        b0, b1, b2 = bi[BI_WJ], bi[BI_WJ + 1], bi[BI_WJ + 2]
        mu_r, arm_i, arm_j, wall = bi[BI_MUR], bi[BI_ARMI], bi[BI_ARMJ], bi[BI_WALL]
        for c in range(cnt):
            F_roll = F_el_o[c] + shift_o[c] if has_shift else F_el_o[c]
            if opts[9] == 1:
                F_roll = np.maximum(F_n_o[c] + shift_o[c] if has_shift else F_n_o[c], 0.0)
            T_i, T_j = cdt((a0[c], a1[c], a2[c]), (b0[c], b1[c], b2[c]), (n0[c], n1[c], n2[c]), F_roll,
                           mu_r[c], R_star[c], arm_i[c], arm_j[c], wall[c] != 0.0, opts[8] == 0,
                           opts[10] == 0, opts[15] == 1, opts[16] == 1)
            ti0[c] = T_i[0]
            ti1[c] = T_i[1]
            ti2[c] = T_i[2]
            tj0[c] = T_j[0]
            tj1[c] = T_j[1]
            tj2[c] = T_j[2]
        bo[BO_M:BO_M + 3, :cnt] = 0.0
    elif opts[7] == ROLL_EPSD:
        a0, a1, a2 = bi[BI_WI], bi[BI_WI + 1], bi[BI_WI + 2]
        b0, b1, b2 = bi[BI_WJ], bi[BI_WJ + 1], bi[BI_WJ + 2]
        q0, q1, q2 = bi[BI_M], bi[BI_M + 1], bi[BI_M + 2]
        mu_r, I_r, eta_r = bi[BI_MUR], bi[BI_IR], bi[BI_ETA]
        m0, m1, m2 = bo[BO_M], bo[BO_M + 1], bo[BO_M + 2]
        for c in range(cnt):
            F_cap_r = F_el_o[c] if opts[12] == 0 else F_n_o[c]
            if has_shift:
                F_cap_r = F_cap_r + shift_o[c]
            T, M_new = epsd((a0[c], a1[c], a2[c]), (b0[c], b1[c], b2[c]), (n0[c], n1[c], n2[c]),
                            (q0[c], q1[c], q2[c]), S_n_o[c], mu_r[c], R_star[c], I_r[c], eta_r[c], F_cap_r,
                            dt, opts[11] == 1)
            ti0[c] = T[0]
            ti1[c] = T[1]
            ti2[c] = T[2]
            tj0[c] = -T[0]
            tj1[c] = -T[1]
            tj2[c] = -T[2]
            m0[c] = M_new[0]
            m1[c] = M_new[1]
            m2[c] = M_new[2]
    else:
        bo[BO_TI:BO_M + 3, :cnt] = 0.0            # T_i, T_j and the EPSD torque


@njit(cache=True, error_model="numpy", inline="always")
def _mindlin_inputs(opts, has_shift, G_star, R_star, delta, a_law, F_n, F_el, shift):
    """(S_t, F_lim) of :func:`contact_law`'s tangential block."""
    if has_shift:
        S_t = 8.0 * G_star * a_law
    else:
        S_t = mindlin_stiffness(G_star, R_star, delta)
    F_lim = F_n if opts[4] == 1 else F_el
    if has_shift:
        F_lim = F_lim + shift
    return S_t, F_lim


@njit(cache=True, error_model="numpy", inline="always")
def total_passes(cnt, bi, bo):
    """Each contact's totals from :func:`law_passes`' results, as contact_forces forms them:
    the force on i, (F_n − F_c) n + F_t (ContactForces.force_on_i), and the torques about
    each centre, T_i − arm_i (n × F_t) and T_j − arm_j (n × F_t) — in three passes of three
    results, for the vectoriser."""
    n0, n1, n2 = bi[BI_N], bi[BI_N + 1], bi[BI_N + 2]
    f0, f1, f2 = bo[BO_FT], bo[BO_FT + 1], bo[BO_FT + 2]
    F_n, F_c = bo[BO_FN], bo[BO_FCOH]
    o0, o1, o2 = bo[BO_F], bo[BO_F + 1], bo[BO_F + 2]
    for c in range(cnt):
        fnet = F_n[c] - F_c[c]
        o0[c] = fnet * n0[c] + f0[c]
        o1[c] = fnet * n1[c] + f1[c]
        o2[c] = fnet * n2[c] + f2[c]
    for side in range(2):
        arm = bi[BI_ARMI] if side == 0 else bi[BI_ARMJ]
        T = BO_TI if side == 0 else BO_TJ
        Q = BO_TQI if side == 0 else BO_TQJ
        t0, t1, t2 = bo[T], bo[T + 1], bo[T + 2]
        q0, q1, q2 = bo[Q], bo[Q + 1], bo[Q + 2]
        for c in range(cnt):
            nx0 = n1[c] * f2[c] - n2[c] * f1[c]
            nx1 = n2[c] * f0[c] - n0[c] * f2[c]
            nx2 = n0[c] * f1[c] - n1[c] * f0[c]
            q0[c] = (0.0 + t0[c]) - arm[c] * nx0
            q1[c] = (0.0 + t1[c]) - arm[c] * nx1
            q2[c] = (0.0 + t2[c]) - arm[c] * nx2
