"""The hot path, compiled: wall geometry, the cell-list Verlet build, contact history carried
over rebuilds, the parallel force loop and the velocity-Verlet integration.

Race-free parallel accumulation (the reason for the two-pass layout):
a contact adds a force to two particles, so a loop over contacts that adds into the
particles' force arrays would have threads writing the same particle at once.  Instead

1. :func:`contact_forces` — ``prange`` over the Verlet list's rows: each row writes only its
   own slots (force on i, torque on i, torque on j, new history);
2. :func:`gather_and_kick` — ``prange`` over particles: each particle reads the rows it
   belongs to through a CSR index (``offsets``, ``entries``) and writes only its own force.

From :data:`refdem_numba.backend.SPECIALISE_ABOVE` particles the force pass is the one compiled
for the run's contact model, in passes (:func:`contact_forces_in_passes`): the rows in blocks,
the law evaluated pass by pass over each block so that LLVM vectorises it — the same rows,
the same outputs, the same bits.  On threads it runs, where few rows cross between them, as
the *blocked scatter* instead of the two passes above: the particles cut into one block of
consecutive indices per thread (:func:`build_blocks`), the crossing rows evaluated first into
a small buffer, then each block adding its own rows straight into its own particles, the
buffered shares at their place — no per-row output and no gather pass.

No two threads write the same memory, and every particle sums its contacts in a fixed order
(the order the reference's ``np.bincount`` uses: the pairs where it is j, then the pairs
where it is i, then its wall contacts), so the result does not depend on the thread count.

Rows 0..P−1 are particle pairs (i < j, sorted by (i, j)); rows P..P+Q−1 are wall candidates
(sorted by wall, then particle), as in :class:`refdem.reference.neighbours.NeighbourList`.
"""
from __future__ import annotations

import hashlib
import inspect
import math
import types
from types import SimpleNamespace

import numpy as np
from numba import njit, prange

from refdem_numba import kernels as _kernels
from refdem_numba.kernels import (N_TAB, OPT, ROLL_EPSD, contact_law, dot, hertz_energy, law_passes,
                                  pair_constants, total_passes)
# the rows of the force pass's block buffers (refdem_numba.kernels: BI_* inputs, BO_* results)
from refdem_numba.kernels import (BI_ARMI, BI_ARMJ, BI_BETA, BI_D2, BI_DELTA, BI_DIST, BI_E, BI_ETA, BI_G,
                                  BI_IR, BI_KC, BI_M, BI_MSTAR, BI_MU, BI_MUR, BI_N, BI_RI, BI_RJ, BI_RSTAR,
                                  BI_RSUM, BI_V, BI_WALL, BI_WI, BI_WJ, BI_XI, BO_F, BO_FCOH, BO_FN, BO_FT,
                                  BO_M, BO_SLIDE, BO_TQI, BO_TQJ, BO_XI, N_BI, N_BO)

_OPT_BEYOND, _OPT_COHESION = OPT["beyond_contact"], OPT["cohesion"]  # global ints (Numba constants)
from refdem_numba.laws import LAW_HASH, reach_scalar

# wall kinds and the layout of a wall's parameter row (see backend.pack_walls): geometry in
# 0:13 (point/origin, normal/axis, basis, ρ0 z0 ρ1 z1), the motion (refdem.kinematics.WallMotion)
# in 13:20: translation velocity V, spin Ω, start, stop, and a flag (1: the wall moves)
PLANE, REVOLVED = 0, 1
W_VEL, W_SPIN, W_START, W_STOP, W_MOVING = 13, 16, 17, 18, 19
WPAR = 20
_SHIFT = np.int64(1) << np.int64(32)

#: columns of the per-row output: force on i (0:3), torque on i (3:6), torque on j (6:9)
OUT_W = 9
#: columns of the per-row record: δ, F_n − F_c, F_t (3), sliding, elastic energy
REC_W = 7
#: history columns: tangential displacement ξ (0:3), EPSD spring torque (3:6, EPSD only)
HIST_W = 6


# --------------------------------------------------------------------------- walls
@njit(cache=True, error_model="numpy")
def wall_point(p, t):
    """The wall's point/origin at time t: at rest p[0:3]; moving p[0:3] + V·clip(t − start, 0,
    stop − start) (WallMotion.displacement, the same operations in the same order)."""
    if p[W_MOVING] == 0.0:
        return (p[0], p[1], p[2])
    s = min(max(t - p[W_START], 0.0), p[W_STOP] - p[W_START])
    return (p[0] + p[W_VEL] * s, p[1] + p[W_VEL + 1] * s, p[2] + p[W_VEL + 2] * s)


@njit(cache=True, error_model="numpy")
def wall_contact(kind, p, x0, x1, x2, r, t):
    """(δ, n) of a sphere (centre x, radius r) and one wall at time t; mirrors refdem.walls.

    Plane: δ = r − (x − point)·n̂ (Plane.contact).
    RevolvedSegment: δ = r − distance from the centre's meridian point (ρ, z) to the
    segment (ρ0, z0)–(ρ1, z1), n from the closest point towards the centre
    (RevolvedSegment.contact).  A moving wall's point/origin is where it is at t (wall_point).
    """
    o = wall_point(p, t)
    if kind == PLANE:
        d = (x0 - o[0], x1 - o[1], x2 - o[2])
        nrm = (p[3], p[4], p[5])
        return r - dot(d, nrm), nrm
    rel = (x0 - o[0], x1 - o[1], x2 - o[2])
    axis = (p[3], p[4], p[5])
    z = dot(rel, axis)
    radial = (rel[0] - z * axis[0], rel[1] - z * axis[1], rel[2] - z * axis[2])
    rho = math.sqrt(dot(radial, radial))
    if rho < 1e-300:                     # centre on the axis: any radial direction will do
        e_rho = (p[6], p[7], p[8])
    else:
        e_rho = (radial[0] / rho, radial[1] / rho, radial[2] / rho)
    rho0, z0, rho1, z1 = p[9], p[10], p[11], p[12]
    dr = rho1 - rho0
    dz = z1 - z0
    u = ((rho - rho0) * dr + (z - z0) * dz) / (dr * dr + dz * dz)   # along the segment
    u = min(max(u, 0.0), 1.0)            # clip to the segment: rims come out right
    p_rho = rho - (rho0 + u * dr)
    p_z = z - (z0 + u * dz)
    dist = math.hypot(p_rho, p_z)
    safe = dist if dist > 0.0 else 1.0
    a = p_rho / safe
    b = p_z / safe
    n = (a * e_rho[0] + b * axis[0], a * e_rho[1] + b * axis[1], a * e_rho[2] + b * axis[2])
    return r - dist, n


@njit(cache=True, error_model="numpy")
def wall_motion_at(kind, p, q0, q1, q2, t):
    """(velocity of the wall's surface at the point q, the wall's angular velocity) at time t
    of a moving wall (Wall.surface_velocity, Wall.angular_velocity_vector): the rigid-body
    field V + Ω â × (q − a(t)) inside the motion's window, 0 outside."""
    active = p[W_START] <= t < p[W_STOP]
    if active:
        v = (p[W_VEL], p[W_VEL + 1], p[W_VEL + 2])
    else:
        v = (0.0, 0.0, 0.0)
    if kind == PLANE:
        return v, (0.0, 0.0, 0.0)
    spin = p[W_SPIN] if active else 0.0
    w = (spin * p[3], spin * p[4], spin * p[5])
    if spin != 0.0:
        o = wall_point(p, t)
        rel = (q0 - o[0], q1 - o[1], q2 - o[2])
        v = (v[0] + (w[1] * rel[2] - w[2] * rel[1]), v[1] + (w[2] * rel[0] - w[0] * rel[2]),
             v[2] + (w[0] * rel[1] - w[1] * rel[0]))
    return v, w


# --------------------------------------------------------------------------- neighbour build
@njit(cache=True, parallel=True, error_model="numpy")
def build_pairs(x, radius, half_reach, one_pass=False):
    """Verlet pairs (i < j with |x_i − x_j| < R_i + R_j + h_i + h_j) from a cell list,
    ``half_reach`` h (N,) each sphere's share of the skin (h = skin/2 for all: the usual list).

    Per-sphere shares let a fast sphere (a pour's falling stream) carry a wider skin than the
    still bulk, so that it does not force a rebuild every few steps (NumbaEngine.skin_shares);
    the spheres at the smallest share are *slow*, the others *fast*.  Cells are sized for two
    slow spheres, so a slow sphere finds its slow partners in the 27 cells around it; a fast
    sphere scans as many layers of cells as its own reach needs and takes every slow partner
    and the fast partners after it, so each pair is found once (:func:`_scan`).

    Cells have edge ≥ 2 R_max + 2 h_slow, so every slow candidate of a slow particle lies in its
    own cell or one of the 26 around it (Allen & Tildesley 2017, §5.3.2).  In a sparse system (a tall pour)
    the edge grows until there are at most max(4 N, 2¹⁷) cells, which keeps memory bounded
    and is still correct.  Two passes over the particles in cell order (count, then fill)
    give each particle its own slice of the output, so the build is parallel and
    deterministic; the pairs are then grouped by their smaller index and sorted, giving the
    (i, j) order the reference's list has.  Each
    particle's cell coordinates are computed once, into arrays (no allocation per particle:
    an earlier version allocated a 3-vector per lookup, which made the build 3–4x slower).

    ``one_pass`` (only for a build on one thread): the particles are scanned once, each
    particle's partners appended to a growing list, instead of counted in one pass and
    written in a second — the same list, half the distance tests.  Measured at one thread
    (scripts/numba_rebuild_parts.py, phases capped at 1.5 s / 1 s): the 6 mm funnel's pour
    0.46 → 0.31 ms a build, the 6 mm drum at 20 rpm 1.00 → 0.64 ms.
    """
    N = x.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = x[:, k].min()
        hi[k] = x[:, k].max()
    slow = half_reach.min()
    widest = half_reach.max()
    fast = np.empty(N, np.uint8)
    for p in range(N):
        fast[p] = half_reach[p] > slow
    rmax = radius.max()
    cutoff = 2.0 * rmax + (slow + slow)
    cell = cutoff
    nc = np.empty(3, np.int64)
    # at most max(4 N, 2¹⁷) cells (8 bytes each in ``start``): a sparse system (a pour's
    # falling stream above its heap) would otherwise grow the cells, and every particle of
    # the dense heap would scan 27 cells each several times too large (measured on the 6 mm
    # funnel: 1.6x the cell edge at 4 N, 4x the candidates); 2¹⁷ cells cost ~0.1 ms a build
    limit = max(4 * N, 1 << 17)
    while True:
        total = 1
        for k in range(3):
            nc[k] = int((hi[k] - lo[k]) / cell) + 1
            total *= nc[k]
        if total <= limit:
            break
        cell *= 1.26
    inv_cell = 1.0 / cell
    nx, ny, nz = nc[0], nc[1], nc[2]
    # each particle's cell (clipped to the grid), then a counting sort of particles by cell
    cc = np.empty((N, 3), np.int64)
    cid = np.empty(N, np.int64)
    for p in range(N):
        for k in range(3):
            q = int((x[p, k] - lo[k]) * inv_cell)
            cc[p, k] = min(max(q, 0), nc[k] - 1)
        cid[p] = (cc[p, 2] * ny + cc[p, 1]) * nx + cc[p, 0]
    start = np.zeros(total + 1, np.int64)
    fullest = 0                       # the most particles in one cell
    for p in range(N):
        start[cid[p] + 1] += 1
        fullest = max(fullest, start[cid[p] + 1])
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(N, np.int64)
    for p in range(N):
        members[fill[cid[p]]] = p
        fill[cid[p]] += 1

    # 1. pairs found in cell order: the particle at position q of ``members`` pairs with the
    #    members after it (positions k > q) in the 27 cells around it.  Each pair is found
    #    once, and whole cells lie before or after q, so the test k > q is predictable
    #    whatever order the particles have in memory (in index order it was a coin flip
    #    for particles inserted in random places: a pour, a drum)
    counts = np.zeros(N + 1, np.int64)
    if one_pass:
        # a particle's candidates lie in (2L + 1)³ cells (27 for a slow one): the fullest
        # cell bounds the scratch row
        side = 2 * _layers(2.0 * rmax + (widest + widest), cell) + 1
        buf = np.empty(side * side * side * fullest + 1, np.int64)
        found = np.empty(max(8 * N, 64), np.int64)
        P = 0
        for q in range(N):
            n = _scan(x, radius, half_reach, fast, rmax, widest, cell, cc, nx, ny, nz, start, members,
                      q, buf, True)
            if P + n > found.shape[0]:          # grow (doubling: amortised O(1) per pair)
                more = np.empty(max(2 * found.shape[0], P + n), np.int64)
                for k in range(P):            # (a loop: Numba's parfor mis-sizes the slice copy)
                    more[k] = found[k]
                found = more
            for k in range(n):
                found[P + k] = buf[k]
            P += n
            counts[q + 1] = P
    else:
        nothing = np.empty(0, np.int64)
        for q in prange(N):
            counts[q + 1] = _scan(x, radius, half_reach, fast, rmax, widest, cell, cc, nx, ny, nz, start,
                                  members, q, nothing, False)
        most = 0
        for q in range(N):
            most = max(most, counts[q + 1])
            counts[q + 1] += counts[q]
        P = counts[N]
        found = np.empty(P, np.int64)
        chunks = (N + _CHUNK - 1) // _CHUNK
        for ch in prange(chunks):
            buf = np.empty(most + 1, np.int64)   # one scratch row per chunk (see _scan)
            for q in range(ch * _CHUNK, min(N, (ch + 1) * _CHUNK)):
                n = _scan(x, radius, half_reach, fast, rmax, widest, cell, cc, nx, ny, nz, start,
                          members, q, buf, True)
                for k in range(n):
                    found[counts[q] + k] = buf[k]
    # 2. the pairs as (i, j) with i < j in index order, grouped by i (a counting sort) and
    #    each group sorted by j: exactly the list, in exactly the order, of the reference
    per_i = np.zeros(N + 1, np.int64)
    for q in range(N):
        p = members[q]
        for r in range(counts[q], counts[q + 1]):
            per_i[min(p, found[r]) + 1] += 1
    for i in range(N):
        per_i[i + 1] += per_i[i]
    pi = np.empty(P, np.int64)
    pj = np.empty(P, np.int64)
    fill = per_i[:-1].copy()
    for q in range(N):
        p = members[q]
        for r in range(counts[q], counts[q + 1]):
            j = found[r]
            i = min(p, j)
            pj[fill[i]] = max(p, j)
            fill[i] += 1
    for i in prange(N):
        a, b = per_i[i], per_i[i + 1]
        for k in range(a, b):          # insertion sort of i's slice by j (a dozen entries)
            pi[k] = i
            v = pj[k]
            m = k - 1
            while m >= a and pj[m] > v:
                pj[m + 1] = pj[m]
                m -= 1
            pj[m + 1] = v
    return pi, pj


#: particles per task of the pair build's fill pass (each task allocates one scratch row)
_CHUNK = 256


@njit(cache=True, error_model="numpy", inline="always")
def _layers(reach, cell):
    """Layers of cells around a sphere's own that hold every centre within ``reach``."""
    return max(1, int(math.ceil(reach / cell)))


@njit(cache=True, error_model="numpy")
def _scan(x, radius, half_reach, fast, rmax, widest, cell, cc, nx, ny, nz, start, members, q,
          out, write):
    """Partners of the particle i = members[q] with |x_i − x_j| < R_i + R_j + h_i + h_j;
    count them, and with ``write`` store their indices in ``out[0:]`` (one slot more than
    their count).

    A slow i (the smallest share h) takes the slow members at positions k > q of the 27 cells
    around its cell; a fast i scans the layers of cells its widest pair's reach needs
    (R_i + R_max + h_i + h_max) and takes the slow members and the fast ones after it
    (k > q).  So a pair of two slow spheres is found by the first in cell order, a pair with
    a fast one by the fast one (the first of two fast ones): once each.  With every share
    equal all are slow and this is the plain 27-cell half scan.

    The distance test has no branch: every candidate is stored at out[n] and n advanced by
    the test's outcome, which no branch predictor could learn (about a quarter pass)."""
    i = members[q]
    n = 0
    xi0, xi1, xi2, ri, hi = x[i, 0], x[i, 1], x[i, 2], radius[i], half_reach[i]
    fi = fast[i]
    L = _layers(ri + rmax + (hi + widest), cell) if fi else 1
    for dz in range(-L, L + 1):
        cz = cc[i, 2] + dz
        if cz < 0 or cz >= nz:
            continue
        for dy in range(-L, L + 1):
            cy = cc[i, 1] + dy
            if cy < 0 or cy >= ny:
                continue
            for dx in range(-L, L + 1):
                cx = cc[i, 0] + dx
                if cx < 0 or cx >= nx:
                    continue
                cell_id = (cz * ny + cy) * nx + cx
                first = start[cell_id] if fi else max(start[cell_id], q + 1)
                for k in range(first, start[cell_id + 1]):
                    j = members[k]
                    d0 = xi0 - x[j, 0]
                    d1 = xi1 - x[j, 1]
                    d2 = xi2 - x[j, 2]
                    reach = ri + radius[j] + (hi + half_reach[j])
                    # slow i: slow partners only; fast i: slow partners, and fast ones after it
                    mine = fast[j] == 0 or (fi != 0 and k > q)
                    if write:
                        out[n] = j
                    n += np.int64(((d0 * d0 + d2 * d2) + d1 * d1 < reach * reach) & mine)
    return n


@njit(cache=True, error_model="numpy", inline="always")
def _beyond_segment(p, o, x0, x1, x2, reach):
    """True when a sphere centre (x0, x1, x2) lies certainly farther than ``reach`` from a
    revolved wall (origin ``o`` at the time of the build): the meridian distance to the
    segment (ρ0, z0)–(ρ1, z1) is at least the distance to the segment's bounding box, so
    z beyond [z_lo − reach, z_hi + reach] or ρ beyond [ρ_lo − reach, ρ_hi + reach] rules the
    wall out without the square root, the clip and the divisions of :func:`wall_contact`.
    The bounds are widened by 1e-6 of the wall's size, far above any rounding of these few
    operations, so a sphere ruled out here is one :func:`wall_contact` would also find beyond
    reach: the list of candidates is the one the full test gives."""
    rho_lo, rho_hi = min(p[9], p[11]), max(p[9], p[11])
    z_lo, z_hi = min(p[10], p[12]), max(p[10], p[12])
    reach = reach + 1e-6 * (rho_hi + abs(z_lo) + abs(z_hi) + reach)
    rel = (x0 - o[0], x1 - o[1], x2 - o[2])
    z = rel[0] * p[3] + rel[1] * p[4] + rel[2] * p[5]
    if z < z_lo - reach or z > z_hi + reach:
        return True
    rho2 = dot(rel, rel) - z * z
    if rho2 > (rho_hi + reach) ** 2:
        return True
    inner = rho_lo - reach
    return inner > 0.0 and rho2 < inner * inner


@njit(cache=True, error_model="numpy")
def build_wall_rows(x, radius, wkind, wpar, reach, t, prefilter=True):
    """Wall candidates (wall w, particle p) with δ > −reach_p at time t (``reach`` (N,): each
    sphere's share of the skin plus the wall's), sorted by wall then particle.

    A revolved wall (a drum's shell and end discs, a funnel's cone) first rules out the
    spheres far from it by a bounding-box test (:func:`_beyond_segment`): most of a drum's
    spheres are nowhere near its shell or its discs, and the full distance is only computed
    for the rest.  The candidates are the same as with the full test on every sphere
    (``prefilter=False``: the full test alone, for tests and scripts/bench_wall_rows.py)."""
    N = x.shape[0]
    W = wkind.shape[0]
    flag = np.zeros((W, N), np.bool_)
    Q = 0
    for w in range(W):
        par = wpar[w]
        revolved = prefilter and wkind[w] != PLANE
        o = wall_point(par, t)
        for p in range(N):
            if revolved and _beyond_segment(par, o, x[p, 0], x[p, 1], x[p, 2], radius[p] + reach[p]):
                continue
            d, _ = wall_contact(wkind[w], par, x[p, 0], x[p, 1], x[p, 2], radius[p], t)
            if d > -reach[p]:
                flag[w, p] = True
                Q += 1
    ww = np.empty(Q, np.int64)
    wp = np.empty(Q, np.int64)
    q = 0
    for w in range(W):
        for p in range(N):
            if flag[w, p]:
                ww[q] = w
                wp[q] = p
                q += 1
    return ww, wp


@njit(cache=True, error_model="numpy")
def row_keys(ids, pi, pj, ww, wp):
    """Permanent keys of the rows (refdem.reference.neighbours.pair_keys / wall_keys):
    id_i·2³² + id_j for pairs, −(w+1)·2³² − id_p − 1 for wall contacts."""
    P = pi.shape[0]
    Q = ww.shape[0]
    keys = np.empty(P + Q, np.int64)
    for r in range(P):
        keys[r] = ids[pi[r]] * _SHIFT + ids[pj[r]]
    for q in range(Q):
        keys[P + q] = -(ww[q] + 1) * _SHIFT - ids[wp[q]] - 1
    return keys


@njit(cache=True, error_model="numpy", inline="always")
def _anchor(key):
    """The permanent id a row key is filed under in :func:`carry_history`: id_i of a pair
    (key id_i·2³² + id_j), id_p of a wall contact (key −(w+1)·2³² − id_p − 1)."""
    if key >= 0:
        return key >> 32
    return (-key - 1) & (_SHIFT - 1)


@njit(cache=True, parallel=True, error_model="numpy")
def carry_history(old_keys, old_touch, old_hist, new_keys, new_hist, new_touch):
    """Copy the history of every contact that was touching at the last force evaluation to
    its row in the new list, matched by permanent key (so it survives rebuilds, insertions
    and removals, as in NeighbourList.build), and mark it as touching (a neck kept beyond
    δ = 0 must stay formed across a rebuild).  Returns how many were carried.

    The old touching rows are filed by the permanent id of their particle i (a counting
    sort: a particle has a dozen rows at most), and each new row, in parallel, looks among
    the old rows of its own i for its key.  (A sort of all old keys and a binary search per
    new row did the same in 50 ms of one thread at 50,000 spheres — more than the pair
    build; this takes a few.)"""
    n_old = old_keys.shape[0]
    top = 0
    for r in range(n_old):
        if old_touch[r]:
            top = max(top, _anchor(old_keys[r]))
    for r in range(new_keys.shape[0]):
        top = max(top, _anchor(new_keys[r]))
    start = np.zeros(top + 2, np.int64)
    for r in range(n_old):
        if old_touch[r]:
            start[_anchor(old_keys[r]) + 1] += 1
    for a in range(top + 1):
        start[a + 1] += start[a]
    filed = np.empty(start[top + 1], np.int64)
    fill = start[:-1].copy()
    for r in range(n_old):
        if old_touch[r]:
            a = _anchor(old_keys[r])
            filed[fill[a]] = r
            fill[a] += 1
    found = 0
    for r in prange(new_keys.shape[0]):
        key = new_keys[r]
        a = _anchor(key)
        for m in range(start[a], start[a + 1]):
            src = filed[m]
            if old_keys[src] == key:
                for c in range(new_hist.shape[1]):
                    new_hist[r, c] = old_hist[src, c]
                new_touch[r] = 1
                found += 1
                break
    return found


@njit(cache=True, parallel=True, error_model="numpy")
def row_constants(radius, mass, inertia, pi, pj, wp):
    """R*, m*, I_r of every row (kernels.pair_constants), once per neighbour build."""
    P = pi.shape[0]
    R = P + wp.shape[0]
    rc = np.empty((R, 3))
    inf = np.inf
    for r in prange(R):
        if r < P:
            i = pi[r]
            j = pj[r]
            a, b, c = pair_constants(radius[i], radius[j], mass[i], mass[j], inertia[i], inertia[j])
        else:
            i = wp[r - P]
            a, b, c = pair_constants(radius[i], inf, mass[i], inf, inertia[i], inf)
        rc[r, 0] = a
        rc[r, 1] = b
        rc[r, 2] = c
    return rc


@njit(cache=True, error_model="numpy")
def orient_by_id(pi, pj, ids):
    """Make every pair row's i the particle with the smaller permanent id (in place).  Index
    order is id order unless the particles were reordered in space (:func:`morton_order`),
    and then this keeps each contact's key (refdem.reference.neighbours.pair_keys) and the
    sense of its history (ξ of i relative to j) the same across reorders."""
    for r in range(pi.shape[0]):
        if ids[pi[r]] > ids[pj[r]]:
            a = pi[r]
            pi[r] = pj[r]
            pj[r] = a


@njit(cache=True, error_model="numpy")
def morton_order(x, cell):
    """The permutation that sorts the particles along a Morton (Z-order) curve of cells of
    edge ``cell``: the bits of the three integer cell coordinates interleaved (21 bits each),
    so that particles close in space are close in memory (Morton 1966; the ordering that
    particle codes apply to keep neighbours in cache, e.g. HOOMD-blue and LAMMPS's
    ``atom_modify sort``).  A stable sort: ties keep their order, so the result is
    deterministic."""
    N = x.shape[0]
    lo = np.empty(3)
    for k in range(3):
        lo[k] = x[:, k].min()
    code = np.empty(N, np.int64)
    for p in range(N):
        c = np.int64(0)
        q0 = min(int((x[p, 0] - lo[0]) / cell), 2097151)
        q1 = min(int((x[p, 1] - lo[1]) / cell), 2097151)
        q2 = min(int((x[p, 2] - lo[2]) / cell), 2097151)
        for b in range(21):
            c |= ((np.int64(q0) >> b) & 1) << (3 * b)
            c |= ((np.int64(q1) >> b) & 1) << (3 * b + 1)
            c |= ((np.int64(q2) >> b) & 1) << (3 * b + 2)
        code[p] = c
    return np.argsort(code, kind="mergesort")


@njit(cache=True, error_model="numpy")
def build_csr(N, pi, pj, wp):
    """Particle → rows index.  Entry −(r+1): pair row r where the particle is j; entry ≥ 0:
    a row where it is i (pairs, then its wall contacts).  Per particle its pair rows come in
    row order, then its walls: the order a serial loop over the rows adding into both
    particles produces (the one-thread scatter of :func:`contact_forces`), so the threaded
    and the one-thread step give the same bits.  Without reordering, rows sorted by (i, j)
    put the pairs where the particle is j first, then those where it is i: the order in
    which the reference's ``np.bincount`` adds them, so the sums equal the reference's too."""
    P = pi.shape[0]
    Q = wp.shape[0]
    off = np.zeros(N + 1, np.int64)
    for r in range(P):
        off[pi[r] + 1] += 1
        off[pj[r] + 1] += 1
    for q in range(Q):
        off[wp[q] + 1] += 1
    for p in range(N):
        off[p + 1] += off[p]
    fill = off[:-1].copy()
    ent = np.empty(off[N], np.int64)
    for r in range(P):
        ent[fill[pi[r]]] = r
        fill[pi[r]] += 1
        ent[fill[pj[r]]] = -(r + 1)
        fill[pj[r]] += 1
    for q in range(Q):
        ent[fill[wp[q]]] = P + q
        fill[wp[q]] += 1
    return off, ent


# --------------------------------------------------------------------------- blocks of the threaded pass
@njit(cache=True, error_model="numpy")
def _cuts(work, nblk):
    """Block boundaries over consecutive particles: cut k at the first particle whose
    preceding work (rows) reaches k/nblk of the total."""
    N = work.shape[0]
    total = 0
    for p in range(N):
        total += work[p]
    pstart = np.empty(nblk + 1, np.int64)
    pstart[0] = 0
    k = 1
    acc = 0
    for p in range(N):
        while k < nblk and acc * nblk >= k * total:
            pstart[k] = p
            k += 1
        acc += work[p]
    while k < nblk:
        pstart[k] = N
        k += 1
    pstart[nblk] = N
    return pstart


@njit(cache=True, error_model="numpy")
def build_blocks(N, pi, pj, wp, nblk):
    """The particles cut into ``nblk`` blocks of consecutive indices, each owned by one task of
    the threaded force pass in passes (:func:`contact_forces_in_passes`, phases 1 and 2), so
    that every task adds forces only into
    particles of its own block: no two threads write the same memory, and no per-row output
    and gather pass is needed for the rows inside a block.

    A pair row belongs to the block of its smaller particle index (its *near* particle).
    Rows are sorted by (smaller index, larger index) (:func:`build_pairs`), so each block
    owns a contiguous range of pair rows; the cuts are placed where the rows (pairs by their
    near particle, wall candidates by their particle) split evenly.  A pair row whose larger
    index lies in a later block *crosses*: it is evaluated first, in a pass of its own, into
    a small buffer, and each side then adds its share at its place in the order.

    The order is what keeps the bits: a particle sums its pair rows in row order, then its
    walls (the order of one serial loop over the rows adding into both particles, and of the
    reference's ``np.bincount`` without reordering).  For a particle of block k the rows where
    it is the far particle of a crossing row have their near particle in an earlier block,
    so they come before all its other rows: its block adds them first, in row order, then
    runs its own rows in order.  So every thread count — and every block count — gives the
    same sums.  (On a Morton-ordered system a block is a compact region of space, and the
    crossing rows are those across its surface; see docs/speed/README.md.)

    Returns (pstart, rstart, cross, cross_off, inc, inc_off, wrow, wrow_off):
    block k holds particles pstart[k]:pstart[k+1] and pair rows rstart[k]:rstart[k+1]; its
    crossing rows (ascending) are cross[cross_off[k]:cross_off[k+1]]; ``inc[inc_off[k]:
    inc_off[k+1]]`` are the positions in ``cross`` (ascending) of the crossing rows whose far
    particle is in block k; ``wrow[wrow_off[k]:wrow_off[k+1]]`` its wall rows (absolute row
    numbers P + q, ascending)."""
    P = pi.shape[0]
    Q = wp.shape[0]
    nblk = max(1, nblk)
    work = np.zeros(N, np.int64)
    last = -1
    for r in range(P):
        a = min(pi[r], pj[r])
        if a < last:
            raise ValueError("build_blocks: pair rows are not sorted by their smaller index")
        last = a
        work[a] += 1
    for q in range(Q):
        work[wp[q]] += 1
    pstart = _cuts(work, nblk)
    blk = np.empty(N, np.int64)
    # the crossing rows are shared out evenly (phase 1), so what must balance is each block's
    # own rows less its crossing ones: cut again by that work, twice (the crossing set moves
    # with the cuts; measured on the 10,000-sphere bench bed in index order, 20 % of the rows
    # crossing at two blocks, the cut by all rows left one block 1.6x the other's phase 2)
    for it in range(3):
        for b in range(nblk):
            for p in range(pstart[b], pstart[b + 1]):
                blk[p] = b
        if it == 2 or nblk == 1:
            break
        own = work.copy()
        for r in range(P):
            a = min(pi[r], pj[r])
            if blk[max(pi[r], pj[r])] != blk[a]:
                own[a] -= 1
        pstart = _cuts(own, nblk)
    # pair-row ranges, and the crossing rows (grouped by near block because rows are sorted)
    rstart = np.empty(nblk + 1, np.int64)
    rstart[0] = 0
    cross_off = np.zeros(nblk + 1, np.int64)
    inc_off = np.zeros(nblk + 1, np.int64)
    k = 1
    n_cross = 0
    for r in range(P):
        a = min(pi[r], pj[r])
        while k < nblk and a >= pstart[k]:
            rstart[k] = r
            k += 1
        if blk[max(pi[r], pj[r])] != blk[a]:
            n_cross += 1
            cross_off[blk[a] + 1] += 1
            inc_off[blk[max(pi[r], pj[r])] + 1] += 1
    while k <= nblk:
        rstart[k] = P
        k += 1
    for b in range(nblk):
        cross_off[b + 1] += cross_off[b]
        inc_off[b + 1] += inc_off[b]
    cross = np.empty(n_cross, np.int64)
    inc = np.empty(n_cross, np.int64)
    fill = inc_off[:-1].copy()
    c = 0
    for r in range(P):
        a = min(pi[r], pj[r])
        fb = blk[max(pi[r], pj[r])]
        if fb != blk[a]:
            cross[c] = r
            inc[fill[fb]] = c
            fill[fb] += 1
            c += 1
    # wall rows by the block of their particle, each block's in row order
    wrow_off = np.zeros(nblk + 1, np.int64)
    for q in range(Q):
        wrow_off[blk[wp[q]] + 1] += 1
    for b in range(nblk):
        wrow_off[b + 1] += wrow_off[b]
    wrow = np.empty(Q, np.int64)
    fill = wrow_off[:-1].copy()
    for q in range(Q):
        b = blk[wp[q]]
        wrow[fill[b]] = P + q
        fill[b] += 1
    return pstart, rstart, cross, cross_off, inc, inc_off, wrow, wrow_off


def no_blocks():
    """The ``blocks`` argument where there are none (:func:`build_blocks`'s form: one empty
    block): phase 0 of :func:`contact_forces_in_passes` ignores it."""
    z = np.zeros(0, np.int64)
    two = np.zeros(2, np.int64)
    return (two, two, z, two, z, two, z, two)


@njit(cache=True, error_model="numpy")
def _add_buffered(c, r, p0, p1, pi, pj, touch, buf, force, torque):
    """Add the share of crossing row r (buffered at ``buf[c]`` by phase 1 of
    :func:`contact_forces_in_passes`) to whichever of its particles lies in the block p0:p1: i
    receives F and its torque, j receives −F and its own torque."""
    if touch[r]:
        i = pi[r]
        j = pj[r]
        if p0 <= i < p1:
            for a in range(3):
                force[i, a] += buf[c, a]
                torque[i, a] += buf[c, 3 + a]
        if p0 <= j < p1:
            for a in range(3):
                force[j, a] -= buf[c, a]
                torque[j, a] += buf[c, 6 + a]


# --------------------------------------------------------------------------- forces
@njit(cache=True, parallel=True, error_model="numpy")
def contact_forces(x, v, omega, radius, mat, rowc, pi, pj, ww, wp, wkind, wpar, wall_mat, t,
                   n_mat, pairtab, opts, dt_hist, hist, touch, out, rec, want_rec, want_energy,
                   scatter, force, torque):
    """The force pass over every Verlet row, in one of two forms:

    * threads (``scatter`` False): pass 1 of the two-pass step, the rows in parallel, each
      writing only its own slots, its force and torques into ``out`` (row r);
      :func:`gather_and_kick` then sums them per particle;
    * one thread (``scatter`` True; ONLY when the loop runs on one thread: the serial twin,
      or the parallel compilation with one Numba thread, whose single chunk runs the rows in
      order): the rows in order, each adding its force and torques straight into both particles' sums
      ``force`` and ``torque`` (zeroed here; :func:`finish_and_kick` adds gravity).  No
      per-row output and no gather pass: 9 stores and 9 loads per row saved.  The rows are
      sorted by (i, j), walls last, so each particle receives its pairs where it is j, then
      where it is i, then its walls — the order of :func:`build_csr` and of the reference's
      ``np.bincount``, so both forms give the same bits.  (The parallel compilation runs
      the scatter form at one thread because Numba's parfor code is measured faster than
      the serial twin's: 2.7 against 3.4 ms per pass at 10,000 particles.)

    Geometry as in the reference's compute_forces: a pair touches when |d|² < (R_i + R_j)²,
    n = d/|d|, δ = R_i + R_j − |d|; lever arms R − δ/2 (ContactBatch.arm_i); the contact
    point's relative velocity v_i − v_j − (arm_i ω_i + arm_j ω_j) × n; a wall is where it is at
    time t, its v_j the velocity of its surface at p = x_i − (R_i − δ) n and ω_j its spin
    (wall_motion_at).  A row that does not touch loses its history (the contact ended).  With a
    beyond-contact law (opts "beyond_contact") a row that touched at the last evaluation still
    touches while δ > −reach (the reference's compute_forces).  Returns the number of touching rows.
    """
    P = pi.shape[0]
    R = P + ww.shape[0]
    inf = np.inf
    hw = hist.shape[1]
    n_touch = 0
    beyond = opts[_OPT_BEYOND] == 1
    coh = opts[_OPT_COHESION]
    if scatter:
        force[:] = 0.0
        torque[:] = 0.0
    for r in prange(R):
        # defaults, overwritten below (every variable needs a value on every path)
        dist = 0.0
        delta = 0.0
        n = (0.0, 0.0, 1.0)
        R_j = inf
        v_j = (0.0, 0.0, 0.0)
        w_j = (0.0, 0.0, 0.0)
        arm_j = 0.0
        mj = 0
        is_wall = True
        if r < P:
            i = pi[r]
            j = pj[r]
            d = (x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2])
            d2 = dot(d, d)
            rsum = radius[i] + radius[j]
            ok = d2 < rsum * rsum
            if not ok and beyond and touch[r] == 1:   # a kept neck: δ > −reach
                pk = mat[i] * n_mat + mat[j]
                ok = rsum - math.sqrt(d2) > -reach_scalar(coh, opts, rowc[r, 0], pairtab[0, pk],
                                                          pairtab[N_TAB:, pk])
            if ok:
                dist = math.sqrt(d2)
                n = (d[0] / dist, d[1] / dist, d[2] / dist)
                delta = rsum - dist
                R_j = radius[j]
                v_j = (v[j, 0], v[j, 1], v[j, 2])
                w_j = (omega[j, 0], omega[j, 1], omega[j, 2])
                arm_j = R_j - 0.5 * delta
                mj = mat[j]
                is_wall = False
        else:
            q = r - P
            i = wp[q]
            wq = ww[q]
            delta, n = wall_contact(wkind[wq], wpar[wq], x[i, 0], x[i, 1], x[i, 2], radius[i], t)
            ok = delta > 0.0
            dist = radius[i] - delta      # ContactBatch.dist of a wall contact: R_i − δ
            mj = wall_mat[wq]             # R_j = ∞, arm_j = 0; v_j = ω_j = 0 unless the wall moves
            if not ok and beyond and touch[r] == 1:   # a kept neck (R* = R_i, as the reference)
                pk = mat[i] * n_mat + mj
                ok = delta > -reach_scalar(coh, opts, radius[i], pairtab[0, pk], pairtab[N_TAB:, pk])
            if ok and wpar[wq, W_MOVING] != 0.0:
                v_j, w_j = wall_motion_at(wkind[wq], wpar[wq], x[i, 0] - dist * n[0], x[i, 1] - dist * n[1],
                                          x[i, 2] - dist * n[2], t)
        if not ok:
            touch[r] = 0
            for c in range(hw):
                hist[r, c] = 0.0
            continue
        touch[r] = 1
        n_touch += 1
        R_i = radius[i]
        arm_i = R_i - 0.5 * delta
        w_i = (omega[i, 0], omega[i, 1], omega[i, 2])
        lever = (arm_i * w_i[0] + arm_j * w_j[0], arm_i * w_i[1] + arm_j * w_j[1],
                 arm_i * w_i[2] + arm_j * w_j[2])
        # cross(lever, n), written out (kernels.cross)
        cx = (lever[1] * n[2] - lever[2] * n[1], lever[2] * n[0] - lever[0] * n[2],
              lever[0] * n[1] - lever[1] * n[0])
        v_rel = ((v[i, 0] - v_j[0]) - cx[0], (v[i, 1] - v_j[1]) - cx[1], (v[i, 2] - v_j[2]) - cx[2])
        pm = mat[i] * n_mat + mj
        M_old = (hist[r, 3], hist[r, 4], hist[r, 5]) if hw == 6 else (0.0, 0.0, 0.0)
        res = contact_law(opts, n, delta, dist, R_i, R_j, rowc[r, 0], rowc[r, 1], rowc[r, 2], v_rel, w_i, w_j,
                          arm_i, arm_j, is_wall, pairtab[0, pm], pairtab[1, pm], pairtab[2, pm],
                          pairtab[3, pm], pairtab[4, pm], pairtab[5, pm], pairtab[6, pm], pairtab[N_TAB:, pm],
                          dt_hist,
                          (hist[r, 0], hist[r, 1], hist[r, 2]), M_old)
        F_el, S_n, F_n, F_coh, F_t, T_i, T_j, sliding, xi, M = res
        # total force on i: (F_n − F_c) n + F_t (ContactForces.force_on_i)
        fnet = F_n - F_coh
        F = (fnet * n[0] + F_t[0], fnet * n[1] + F_t[1], fnet * n[2] + F_t[2])
        # torque of F_t about each centre: r_c × F_t, r_c = −arm_i n (i), +arm_j n (j):
        # T_i − arm_i (n × F_t), T_j − arm_j (n × F_t) (reference compute_forces)
        nxF = (n[1] * F_t[2] - n[2] * F_t[1], n[2] * F_t[0] - n[0] * F_t[2], n[0] * F_t[1] - n[1] * F_t[0])
        if scatter:
            for c in range(3):
                force[i, c] += F[c]
                torque[i, c] += (0.0 + T_i[c]) - arm_i * nxF[c]
            if not is_wall:                   # j receives −F and its own torque
                for c in range(3):
                    force[j, c] -= F[c]
                    torque[j, c] += (0.0 + T_j[c]) - arm_j * nxF[c]
        else:
            for c in range(3):
                out[r, c] = F[c]
                out[r, 3 + c] = (0.0 + T_i[c]) - arm_i * nxF[c]
                out[r, 6 + c] = (0.0 + T_j[c]) - arm_j * nxF[c]
        for c in range(3):
            hist[r, c] = xi[c]
            if hw == 6:
                hist[r, 3 + c] = M[c]
        if want_rec:
            rec[r, 0] = delta
            rec[r, 1] = fnet
            rec[r, 2] = F_t[0]
            rec[r, 3] = F_t[1]
            rec[r, 4] = F_t[2]
            rec[r, 5] = 1.0 if sliding else 0.0
        if want_energy:
            rec[r, 6] = hertz_energy(pairtab[0, pm], R_i, R_j, delta)
    return n_touch


@njit(cache=True, error_model="numpy", inline="always")
def pair_geometry_passes(cnt, bi):
    """The rest of each contact's geometry, over a block (:func:`contact_forces_in_passes`),
    as contact_forces computes it row by row: for a pair |d| = √(d·d), n = d/|d|,
    δ = R_i + R_j − |d| (a wall's n, δ and |d| = R_i − δ came from its own geometry); the lever
    arms R − δ/2 (a wall's 0); the contact point's relative velocity
    v_i − v_j − (arm_i ω_i + arm_j ω_j) × n.  Loops over the block with few results each, so
    that LLVM vectorises them (selects, not branches, between a pair and a wall)."""
    wall, d2, rsum = bi[BI_WALL], bi[BI_D2], bi[BI_RSUM]
    dist, delta, R_i, R_j = bi[BI_DIST], bi[BI_DELTA], bi[BI_RI], bi[BI_RJ]
    arm_i, arm_j = bi[BI_ARMI], bi[BI_ARMJ]
    for c in range(cnt):
        w = wall[c] != 0.0
        dp = math.sqrt(d2[c])
        dl = rsum[c] - dp
        dist[c] = dist[c] if w else dp
        dl = delta[c] if w else dl
        delta[c] = dl
        arm_i[c] = R_i[c] - 0.5 * dl
        arm_j[c] = 0.0 if w else R_j[c] - 0.5 * dl
    n0, n1, n2 = bi[BI_N], bi[BI_N + 1], bi[BI_N + 2]
    for c in range(cnt):
        w = wall[c] != 0.0
        dd = dist[c]
        a0 = n0[c] / dd
        a1 = n1[c] / dd
        a2 = n2[c] / dd
        n0[c] = n0[c] if w else a0
        n1[c] = n1[c] if w else a1
        n2[c] = n2[c] if w else a2
    a0_, a1_, a2_ = bi[BI_WI], bi[BI_WI + 1], bi[BI_WI + 2]
    b0, b1, b2 = bi[BI_WJ], bi[BI_WJ + 1], bi[BI_WJ + 2]
    v0, v1, v2 = bi[BI_V], bi[BI_V + 1], bi[BI_V + 2]
    for c in range(cnt):
        ai = arm_i[c]
        aj = arm_j[c]
        l0 = ai * a0_[c] + aj * b0[c]
        l1 = ai * a1_[c] + aj * b1[c]
        l2 = ai * a2_[c] + aj * b2[c]
        v0[c] = v0[c] - (l1 * n2[c] - l2 * n1[c])
        v1[c] = v1[c] - (l2 * n0[c] - l0 * n2[c])
        v2[c] = v2[c] - (l0 * n1[c] - l1 * n0[c])


#: rows per block of the force pass in passes (:func:`contact_forces_in_passes`): its two
#: buffers, (37 + 32) × 72 doubles = 40 kB, stay in the core's L1/L2 cache (measured on the
#: bench bed at 10,000 spheres, one thread: 35–38 ns a row at 16–64 rows a block, 39 at 128,
#: 42 at 256; the rows' form 43)
BLOCK = 64
#: blocks per chunk of work (and per allocation of the buffers): 2,048 rows
CHUNK_BLOCKS = 32


# a plain function: it only runs pasted into the pass compiled for one model
# (specialised_contact_forces, through _contact_forces_in_passes_body), whose constant codes
# are what let LLVM vectorise its loops
def contact_forces_in_passes(x, v, omega, radius, mat, rowc, pi, pj, ww, wp, wkind, wpar, wall_mat, t,
                             n_mat, pairtab, opts, dt_hist, hist, touch, out, rec, want_rec, want_energy,
                             scatter, force, torque, phase, blocks):
    """:func:`contact_forces` with the contact law evaluated in passes over blocks of
    :data:`BLOCK` rows (refdem_numba.kernels.law_passes): per block, the geometry of every
    row as in contact_forces, the touching rows' inputs filed in order into a buffer by
    fields; then the law, pass by pass, over the buffer (loops LLVM vectorises once the
    model's codes are constants: only :func:`specialised_contact_forces` calls it); then each
    touching row's force, torques, history and record, in row order.  The same operations on
    the same numbers in the same order as contact_forces, so the same bits (tested).

    ``phase`` 0: every row, the blocks of rows in parallel like contact_forces' rows (each
    row's force and torques into ``out[r]``), or in order on one thread (``scatter``).
    With threads, the blocked scatter instead (``blocks``, :func:`build_blocks`: the particles
    cut into one block of consecutive indices per thread), which needs no per-row output and
    no gather:

    * ``phase`` 1: the rows that cross from one block into another, shared out evenly, each
      into its own slot of the small buffer ``out`` (its position in ``cross``);
    * ``phase`` 2: each block in parallel zeroes its particles' sums, adds the crossing rows
      whose far particle it holds (from ``out``, in row order), then runs its own rows in
      order — a pair row inside the block adds straight into both particles, a crossing row
      adds its buffered share to its near particle at its place — and last its wall rows;
      :func:`finish_and_kick` then adds gravity and kicks.

    Every particle so sums its pair rows in row order, then its walls, whatever the number of
    blocks or threads (build_blocks says why): the same bits as the one-thread scatter."""
    P = pi.shape[0]
    R = P + ww.shape[0]
    inf = np.inf
    hw = hist.shape[1]
    beyond = opts[_OPT_BEYOND] == 1
    coh = opts[_OPT_COHESION]
    if scatter and phase == 0:
        force[:] = 0.0
        torque[:] = 0.0
    ex_all = pairtab[N_TAB:]
    pstart, rstart, cross, cross_off, inc, inc_off, wrow, wrow_off = blocks
    # the tasks: phase 0, chunks of CHUNK_BLOCKS blocks of rows, each with its own buffers
    # (allocated once per chunk, not per block), shared out over the threads — on one thread
    # they run in order, and so do the rows (not one chunk per thread: asking Numba for the
    # thread count makes the function uncachable); phase 1, chunks of the crossing rows;
    # phase 2, the particles' blocks
    chunk = CHUNK_BLOCKS * BLOCK
    if phase == 0:
        n_tasks = max(1, (R + chunk - 1) // chunk)
    elif phase == 1:
        n_tasks = max(1, (cross.shape[0] + chunk - 1) // chunk)
    else:
        n_tasks = pstart.shape[0] - 1
    counts = np.zeros(n_tasks, np.int64)   # touching rows per task (no parfor reduction over cnt)
    for task in prange(n_tasks):
        bi = np.empty((N_BI, BLOCK + 8))   # rows one cache line longer than the block: a power-of-two
        # row length would put every field of a contact in the same L1 cache set (measured: 63 against
        # 38 ns a row at 128 rows a block)
        bo = np.empty((N_BO, BLOCK + 8))
        if phase == 2:
            # a crossing row's slot is evaluated with whatever the slot held before and the
            # result discarded: zeros (or an earlier contact's numbers) keep that harmless
            bi[:, :] = 0.0
            bo[:, :] = 0.0
        rows = np.empty(BLOCK, np.int64)
        ii = np.empty(BLOCK, np.int64)
        jj = np.empty(BLOCK, np.int64)
        pms = np.empty(BLOCK, np.int64)
        slot = np.empty(BLOCK, np.int64)   # where a row's output goes: out[slot] (phases 0 and 1)
        pre = np.empty(BLOCK, np.int64)    # phase 2: its buffer slot for a crossing row, else −1
        p0 = 0
        p1 = 0
        r1 = 0
        cc = 0
        cc_end = 0
        if phase == 0:
            lo = task * chunk
            hi = min(R, lo + chunk)
        elif phase == 1:
            lo = task * chunk
            hi = min(cross.shape[0], lo + chunk)
        else:
            p0 = pstart[task]
            p1 = pstart[task + 1]
            for p in range(p0, p1):
                for c in range(3):
                    force[p, c] = 0.0
                    torque[p, c] = 0.0
            for m in range(inc_off[task], inc_off[task + 1]):   # crossing rows where we are far
                _add_buffered(inc[m], cross[inc[m]], p0, p1, pi, pj, touch, out, force, torque)
            lo = rstart[task]
            r1 = rstart[task + 1]
            hi = r1 + wrow_off[task + 1] - wrow_off[task]
            cc = cross_off[task]          # the next crossing row of this block
            cc_end = cross_off[task + 1]
        for b0 in range(lo, hi, BLOCK):
            cnt = 0
            n_pre = 0
            for m in range(b0, min(hi, b0 + BLOCK)):
                if phase == 1:
                    r = cross[m]
                elif phase == 2 and m >= r1:
                    r = wrow[wrow_off[task] + m - r1]
                else:
                    r = m
                if phase == 2 and cc < cc_end and cross[cc] == r:
                    # evaluated in phase 1: its share is added at its place, in row order
                    rows[cnt] = r
                    pre[cnt] = cc
                    pms[cnt] = 0
                    cc += 1
                    cnt += 1
                    n_pre += 1
                    continue
                pre[cnt] = -1
                slot[cnt] = m if phase == 1 else r
                # ---- geometry: contact_forces' first half, the square root and the divisions of a
                #      pair left to the geometry pass (pair_geometry_passes).  Written out again
                #      rather than shared: a helper inlined into a parallel loop trips Numba's parfor
                #      array analysis on its tuples ("Dimension mismatch"), and one called instead
                #      returned its tuples through memory (measured 2.5 → 16 ms a pass, the table above)
                R_j = inf
                v_j = (0.0, 0.0, 0.0)
                w_j = (0.0, 0.0, 0.0)
                mj = 0
                j = -1
                if r < P:
                    i = pi[r]
                    j = pj[r]
                    d = (x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2])
                    d2 = dot(d, d)
                    rsum = radius[i] + radius[j]
                    ok = d2 < rsum * rsum
                    if not ok and beyond and touch[r] == 1:   # a kept neck: δ > −reach
                        pk = mat[i] * n_mat + mat[j]
                        ok = rsum - math.sqrt(d2) > -reach_scalar(coh, opts, rowc[r, 0], pairtab[0, pk],
                                                                  pairtab[N_TAB:, pk])
                    if ok:
                        R_j = radius[j]
                        v_j = (v[j, 0], v[j, 1], v[j, 2])
                        w_j = (omega[j, 0], omega[j, 1], omega[j, 2])
                        mj = mat[j]
                        for k in range(3):
                            bi[BI_N + k, cnt] = d[k]      # n = d/|d| in the geometry pass
                        bi[BI_D2, cnt] = d2
                        bi[BI_RSUM, cnt] = rsum
                        bi[BI_WALL, cnt] = 0.0
                else:
                    q = r - P
                    i = wp[q]
                    wq = ww[q]
                    delta, n = wall_contact(wkind[wq], wpar[wq], x[i, 0], x[i, 1], x[i, 2], radius[i], t)
                    ok = delta > 0.0
                    dist = radius[i] - delta      # ContactBatch.dist of a wall contact: R_i − δ
                    mj = wall_mat[wq]             # R_j = ∞, arm_j = 0; v_j = ω_j = 0 unless the wall moves
                    if not ok and beyond and touch[r] == 1:
                        pk = mat[i] * n_mat + mj
                        ok = delta > -reach_scalar(coh, opts, radius[i], pairtab[0, pk], pairtab[N_TAB:, pk])
                    if ok:
                        if wpar[wq, W_MOVING] != 0.0:
                            v_j, w_j = wall_motion_at(wkind[wq], wpar[wq], x[i, 0] - dist * n[0],
                                                      x[i, 1] - dist * n[1], x[i, 2] - dist * n[2], t)
                        for k in range(3):
                            bi[BI_N + k, cnt] = n[k]
                        bi[BI_DELTA, cnt] = delta
                        bi[BI_DIST, cnt] = dist
                        bi[BI_D2, cnt] = 1.0          # harmless numbers for the pair formulas the pass
                        bi[BI_RSUM, cnt] = 0.0        # evaluates and then discards for a wall
                        bi[BI_WALL, cnt] = 1.0
                if not ok:
                    touch[r] = 0
                    for c in range(hw):
                        hist[r, c] = 0.0
                    continue
                touch[r] = 1
                pm = mat[i] * n_mat + mj
                # ---- the rest of the law's inputs, filed by fields (only those the model reads:
                #      the codes are constants of the specialised loop, so the tests fold away)
                for k in range(3):
                    bi[BI_V + k, cnt] = v[i, k] - v_j[k]     # v_rel = this − (lever × n) in the pass
                    bi[BI_WI + k, cnt] = omega[i, k]
                    bi[BI_WJ + k, cnt] = w_j[k]
                bi[BI_RI, cnt] = radius[i]
                bi[BI_RJ, cnt] = R_j
                bi[BI_RSTAR, cnt] = rowc[r, 0]
                bi[BI_MSTAR, cnt] = rowc[r, 1]
                bi[BI_E, cnt] = pairtab[0, pm]
                bi[BI_BETA, cnt] = pairtab[2, pm]
                if coh != 0:
                    bi[BI_KC, cnt] = pairtab[6, pm]
                if opts[3] == 1:
                    bi[BI_G, cnt] = pairtab[1, pm]
                    bi[BI_MU, cnt] = pairtab[3, pm]
                    for k in range(3):
                        bi[BI_XI + k, cnt] = hist[r, k]
                if opts[7] != 0:
                    bi[BI_MUR, cnt] = pairtab[4, pm]
                if opts[7] == ROLL_EPSD:
                    bi[BI_IR, cnt] = rowc[r, 2]
                    bi[BI_ETA, cnt] = pairtab[5, pm]
                    for k in range(3):
                        bi[BI_M + k, cnt] = hist[r, 3 + k] if hw == 6 else 0.0
                rows[cnt] = r
                ii[cnt] = i
                jj[cnt] = j
                pms[cnt] = pm
                cnt += 1
            pair_geometry_passes(cnt, bi)
            law_passes(opts, cnt, bi, bo, ex_all, pms, dt_hist)
            counts[task] += cnt - n_pre
            total_passes(cnt, bi, bo)
            for c in range(cnt):
                # ---- contact_forces' second half: the totals added into both particles (or
                #      written per row), the new history, the record
                r = rows[c]
                if pre[c] >= 0:                   # phase 2: a crossing row's share, at its place
                    _add_buffered(pre[c], r, p0, p1, pi, pj, touch, out, force, torque)
                    continue
                i = ii[c]
                if (scatter and phase == 0) or phase == 2:
                    for k in range(3):
                        force[i, k] += bo[BO_F + k, c]
                        torque[i, k] += bo[BO_TQI + k, c]
                    j = jj[c]
                    if j >= 0:                    # not a wall: j receives −F and its own torque
                        for k in range(3):
                            force[j, k] -= bo[BO_F + k, c]
                            torque[j, k] += bo[BO_TQJ + k, c]
                else:                             # per row (phase 0) or per crossing row (1)
                    o = slot[c]
                    for k in range(3):
                        out[o, k] = bo[BO_F + k, c]
                        out[o, 3 + k] = bo[BO_TQI + k, c]
                        out[o, 6 + k] = bo[BO_TQJ + k, c]
                for k in range(3):
                    hist[r, k] = bo[BO_XI + k, c]
                    if hw == 6:
                        hist[r, 3 + k] = bo[BO_M + k, c]
                if want_rec:
                    rec[r, 0] = bi[BI_DELTA, c]
                    rec[r, 1] = bo[BO_FN, c] - bo[BO_FCOH, c]
                    rec[r, 2] = bo[BO_FT, c]
                    rec[r, 3] = bo[BO_FT + 1, c]
                    rec[r, 4] = bo[BO_FT + 2, c]
                    rec[r, 5] = bo[BO_SLIDE, c]
                if want_energy:
                    rec[r, 6] = hertz_energy(pairtab[0, pms[c]], bi[BI_RI, c], bi[BI_RJ, c], bi[BI_DELTA, c])
    return counts.sum()


@njit(cache=True, error_model="numpy", inline="always")
def _check_and_kick(p, m, inertia, force, torque, x, v, omega, half_dt, kick):
    """Particle p after its force sum: 1 if any of x, v, ω, F, T is not finite (then no
    kick), else 0 after (``kick``) the closing half-kick v += ½Δt F/m, ω += ½Δt T/I
    (reference engine, Allen & Tildesley §3.2.1)."""
    fin = True
    for c in range(3):
        fin = fin and math.isfinite(force[p, c]) and math.isfinite(torque[p, c]) \
            and math.isfinite(x[p, c]) and math.isfinite(v[p, c]) and math.isfinite(omega[p, c])
    if not fin:
        return 1
    if kick:
        for c in range(3):
            v[p, c] = v[p, c] + half_dt * force[p, c] / m
            omega[p, c] = omega[p, c] + half_dt * torque[p, c] / inertia[p]
    return 0


@njit(cache=True, parallel=True, error_model="numpy")
def gather_and_kick(off, ent, touch, out, mass, inertia, gravity, force, torque, x, v, omega, half_dt, kick):
    """Pass 2: every particle, in parallel, sums its rows (CSR) into F = m g + Σ and T = Σ,
    then (``kick``) the closing half-kick of velocity Verlet:
    v += ½Δt F/m, ω += ½Δt T/I (reference engine, Allen & Tildesley §3.2.1).
    Returns the number of particles with a non-finite x, v, ω, F or T."""
    N = mass.shape[0]
    bad = 0
    for p in prange(N):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for k in range(off[p], off[p + 1]):
            e = ent[k]
            if e >= 0:
                if touch[e]:
                    s0 += out[e, 0]
                    s1 += out[e, 1]
                    s2 += out[e, 2]
                    t0 += out[e, 3]
                    t1 += out[e, 4]
                    t2 += out[e, 5]
            else:
                r = -e - 1
                if touch[r]:             # j receives −F and its own torque
                    s0 -= out[r, 0]
                    s1 -= out[r, 1]
                    s2 -= out[r, 2]
                    t0 += out[r, 6]
                    t1 += out[r, 7]
                    t2 += out[r, 8]
        m = mass[p]
        force[p, 0] = m * gravity[0] + s0
        force[p, 1] = m * gravity[1] + s1
        force[p, 2] = m * gravity[2] + s2
        torque[p, 0] = t0
        torque[p, 1] = t1
        torque[p, 2] = t2
        bad += _check_and_kick(p, m, inertia, force, torque, x, v, omega, half_dt, kick)
    return bad


@njit(cache=True, parallel=True, error_model="numpy")
def finish_and_kick(mass, inertia, gravity, force, torque, x, v, omega, half_dt, kick):
    """After the one-thread (scatter) force pass: F = m g + Σ (the reference's order, gravity
    plus the contact sum), then (``kick``) the closing half-kick v += ½Δt F/m,
    ω += ½Δt T/I, as :func:`gather_and_kick`.  Returns the number of particles with a
    non-finite x, v, ω, F or T."""
    N = mass.shape[0]
    bad = 0
    for p in prange(N):
        m = mass[p]
        for c in range(3):
            force[p, c] = m * gravity[c] + force[p, c]
        bad += _check_and_kick(p, m, inertia, force, torque, x, v, omega, half_dt, kick)
    return bad


@njit(cache=True, parallel=True, error_model="numpy")
def kick_drift(x, v, omega, force, torque, mass, inertia, dt, x_ref, lim2):
    """Opening half-kick and drift of velocity Verlet: v += ½Δt F/m, ω += ½Δt T/I,
    x += Δt v.  Returns how many particles moved more than their share of the skin,
    √lim2[p], since the last neighbour build (NeighbourList.needs_rebuild)."""
    N = mass.shape[0]
    h = 0.5 * dt
    moved = 0
    for p in prange(N):
        m = mass[p]
        I = inertia[p]
        for c in range(3):
            v[p, c] = v[p, c] + h * force[p, c] / m
            omega[p, c] = omega[p, c] + h * torque[p, c] / I
            x[p, c] = x[p, c] + dt * v[p, c]
        d = (x[p, 0] - x_ref[p, 0], x[p, 1] - x_ref[p, 1], x[p, 2] - x_ref[p, 2])
        if dot(d, d) > lim2[p]:
            moved += 1
    return moved


@njit(cache=True, error_model="numpy")
def wall_contacts(kind, par, x, r, t=0.0):
    """:func:`wall_contact` for many spheres at time t (for tests): (δ (N,), n (N, 3))."""
    N = x.shape[0]
    delta = np.empty(N)
    n = np.empty((N, 3))
    for p in range(N):
        d, nn = wall_contact(kind, par, x[p, 0], x[p, 1], x[p, 2], r[p], t)
        delta[p] = d
        n[p, 0] = nn[0]
        n[p, 1] = nn[1]
        n[p, 2] = nn[2]
    return delta, n


# --------------------------------------------------------------------------- serial twins
def _twin(dispatcher, parallel: bool):
    """The same function compiled (with or without ``parallel``; without, ``prange`` runs as
    ``range``) under a name that carries :data:`LAW_HASH` and the hash of
    :mod:`refdem_numba.kernels`' source, so that Numba's on-disk cache (which only watches
    this file) is never served a loop compiled with another version of the contact law.

    Serial twins: starting a parallel region costs 5–100 µs (thread wake-up; most with TBB
    on a virtual machine), which dominates below about a thousand particles, so small
    systems use them.  The arithmetic is identical, so the results are the same bits.

    Starting a parallel region costs 5–100 µs (thread wake-up; most with TBB on a virtual
    machine), which dominates below about a thousand particles, so small systems use these.
    The arithmetic is identical, so the results are the same bits either way.  A renamed copy
    of the Python function keeps Numba's on-disk cache entries of the two versions apart."""
    f = dispatcher.py_func
    suffix = ("_par_" if parallel else "_serial_") + _SOURCE_HASH
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__ + suffix, f.__defaults__, f.__closure__)
    g.__qualname__ = f.__qualname__ + suffix
    g.__doc__ = f.__doc__
    return njit(cache=True, parallel=parallel, error_model="numpy")(g)


_SOURCE_HASH = hashlib.sha256((LAW_HASH + inspect.getsource(_kernels)).encode()).hexdigest()[:12]


PARALLEL_KERNELS = ("build_pairs", "carry_history", "row_constants", "contact_forces", "gather_and_kick",
                    "finish_and_kick",
                    "kick_drift")
SERIAL = SimpleNamespace(**{name: _twin(globals()[name], False) for name in PARALLEL_KERNELS})
PARALLEL = SimpleNamespace(**{name: _twin(globals()[name], True) for name in PARALLEL_KERNELS})

# the force pass as a body to paste into a specialised caller (njit inline="always" works on
# Numba's untyped IR, so the caller's constant opts reach every branch of the law)
_contact_forces_body = njit(error_model="numpy", inline="always")(contact_forces.py_func)
_contact_forces_in_passes_body = njit(error_model="numpy", inline="always")(contact_forces_in_passes)


def specialised_contact_forces(opts, parallel: bool, in_passes: bool = True):
    """The force pass compiled for one contact model: the model's integer codes ``opts``
    (refdem_numba.backend.encode_model) are a constant of the compiled code instead of an
    argument, so LLVM removes every branch of the law the model does not take.  With
    ``in_passes`` (the default) it is :func:`contact_forces_in_passes`, whose law LLVM can then
    vectorise; without, :func:`contact_forces` row by row.  The same operations in the same
    order, so the same bits as the generic loop either way (tested); the ``opts`` argument is
    ignored.  Measured on the bench bed (10,000 spheres, Hertz–Mindlin + CDT, one thread,
    AMD EPYC with AVX-512, best of 30 calls on the same state, ``scripts/force_pass_forms.py
    bed 10000``): 3.57 ms per pass generic, 2.24 specialised row by row, 1.88 in passes (69,
    43 and 36 ns a row).  Compiling costs
    ≈ 25 s per model and kind (parallel or serial; ≈ 6 s row by row), once per machine: Numba
    caches it on disk, keyed by the codes (a closure's variables are part of its cache key)
    and, through the function's name, by the hash of the law's source (as :func:`_twin`)."""
    OPTS = tuple(int(v) for v in opts)

    def contact_forces_special(x, v, omega, radius, mat, rowc, pi, pj, ww, wp, wkind, wpar, wall_mat, t,
                               n_mat, pairtab, opts, dt_hist, hist, touch, out, rec, want_rec, want_energy,
                               scatter, force, torque):
        return _contact_forces_body(x, v, omega, radius, mat, rowc, pi, pj, ww, wp, wkind, wpar, wall_mat, t,
                                    n_mat, pairtab, OPTS, dt_hist, hist, touch, out, rec, want_rec,
                                    want_energy, scatter, force, torque)

    def contact_forces_special_in_passes(x, v, omega, radius, mat, rowc, pi, pj, ww, wp, wkind, wpar, wall_mat,
                                         t, n_mat, pairtab, opts, dt_hist, hist, touch, out, rec, want_rec,
                                         want_energy, scatter, force, torque, phase, blocks):
        return _contact_forces_in_passes_body(x, v, omega, radius, mat, rowc, pi, pj, ww, wp, wkind, wpar,
                                              wall_mat, t, n_mat, pairtab, OPTS, dt_hist, hist, touch, out, rec,
                                              want_rec, want_energy, scatter, force, torque, phase, blocks)

    f = contact_forces_special_in_passes if in_passes else contact_forces_special
    return _twin(types.SimpleNamespace(py_func=f), parallel)
