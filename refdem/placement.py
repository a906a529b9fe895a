"""Random non-overlapping placement of new spheres in an insertion region.

Random sequential addition (RSA; Widom 1966, J. Chem. Phys. 44, 3888; Feder 1980, J. Theor.
Biol. 87, 237): candidate centres are drawn uniformly in the region and each is kept only if its
sphere overlaps nothing already there.  Here, for each wanted particle in turn (each with its own
radius r), the candidates come from a pool drawn for that radius — uniform over the region shrunk
by r (``region.sample(rng, n, margin=r)``), so the whole sphere lies inside, like LIGGGHTS'
``all_in yes`` — and the first candidate of the pool that

* does not overlap an existing particle j: |x − x_j| ≥ r + r_j,
* does not overlap a wall: the wall's overlap δ(x, r) < 0,
* does not overlap a particle placed earlier in this call, a: |x − x_a| > r + r_a,

is taken.  Particles of equal radius share one pool of ``count × max_attempts`` candidates (so
with one radius this is exactly the placement refdem always did: draw ``want × max_attempts``
candidates, keep the valid ones, accept greedily in draw order).  A particle whose pool runs out
is not placed; the caller decides whether to retry it later.

Deterministic for a given generator state: the pools are drawn in the order in which their radii
first appear in ``radii`` and accepted in a fixed order.
"""
from __future__ import annotations

import numpy as np

from refdem.errors import InvalidParameterError


def place_particles(rng: np.random.Generator, region, radii, x_existing, r_existing, walls,
                    t: float = 0.0, max_attempts: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Place spheres of ``radii`` (m, (n,)) at random in ``region`` without overlaps.

    ``x_existing`` (m, (N, 3)) and ``r_existing`` (m, (N,)) are the particles already present,
    ``walls`` the walls (their geometry at time ``t``, s), ``max_attempts`` the candidate
    positions drawn per wanted particle.  Returns ``(positions (k, 3), radii (k,))`` of the
    particles placed, k ≤ n, in the order of ``radii`` (those that found no room left out).
    """
    from scipy.spatial import cKDTree

    radii = np.asarray(radii, dtype=float).reshape(-1)
    n = radii.shape[0]
    max_attempts = int(max_attempts)
    if max_attempts < 1:
        raise InvalidParameterError(f"max_attempts must be ≥ 1, got {max_attempts}")
    if n == 0:
        return np.zeros((0, 3)), np.zeros(0)
    if not (np.all(np.isfinite(radii)) and np.all(radii > 0)):
        raise InvalidParameterError("radii to place must be positive and finite (m)")
    x_existing = np.asarray(x_existing, dtype=float).reshape(-1, 3)
    r_existing = np.asarray(r_existing, dtype=float).reshape(-1)
    exist_tree = cKDTree(x_existing) if x_existing.shape[0] else None
    r_exist_max = float(r_existing.max()) if r_existing.size else 0.0

    # --- one pool of candidates per distinct radius, in order of first appearance
    sizes, first, owner = np.unique(radii, return_index=True, return_inverse=True)
    order = np.argsort(first)
    counts = np.bincount(owner, minlength=sizes.shape[0])
    cand = np.concatenate([region.sample(rng, int(counts[p]) * max_attempts, margin=float(sizes[p]))
                           for p in order])
    pool_of = np.repeat(order, counts[order] * max_attempts)
    cand_r = sizes[pool_of]

    # --- drop candidates that overlap an existing particle or a wall
    ok = np.ones(cand.shape[0], dtype=bool)
    if exist_tree is not None:
        # overlap with particle j when |x − x_j| < r + r_j; only j within r_max + r_j,max can
        near = cKDTree(cand).sparse_distance_matrix(exist_tree, float(sizes.max()) + r_exist_max,
                                                    output_type="ndarray")
        if near.size:
            bad = near["v"] < cand_r[near["i"]] + r_existing[near["j"]]
            ok[near["i"][bad]] = False
    for wall in walls:
        delta, _ = wall.contact(cand, cand_r, t)   # the wall where it is at time t
        ok &= delta < 0
    cand, cand_r, pool_of = cand[ok], cand_r[ok], pool_of[ok]
    if cand.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0)

    # --- conflicts among candidates, |x_a − x_b| ≤ r_a + r_b (touching counts, as before),
    # as a symmetric adjacency list in CSR form: the partners of c are nbr[start[c]:start[c+1]]
    pairs = cKDTree(cand).query_pairs(2.0 * float(cand_r.max()), output_type="ndarray")
    if pairs.size:
        a, b = pairs[:, 0], pairs[:, 1]
        clash = np.linalg.norm(cand[a] - cand[b], axis=1) <= cand_r[a] + cand_r[b]
        a, b = a[clash], b[clash]
        src, nbr = np.concatenate([a, b]), np.concatenate([b, a])
        by_src = np.argsort(src, kind="stable")
        nbr = nbr[by_src]
        start = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=cand.shape[0]))])
    else:
        nbr, start = np.zeros(0, dtype=np.intp), np.zeros(cand.shape[0] + 1, dtype=np.intp)

    # --- greedy acceptance: each wanted particle takes the next free candidate of its pool
    members = {int(p): np.flatnonzero(pool_of == p) for p in order}
    cursor = {int(p): 0 for p in order}
    taken = np.zeros(cand.shape[0], dtype=bool)
    placed = []
    for k in range(n):
        p = int(owner[k])
        pool = members[p]
        while cursor[p] < pool.shape[0]:
            c = int(pool[cursor[p]])
            cursor[p] += 1
            lo, hi = start[c], start[c + 1]
            if lo == hi or not taken[nbr[lo:hi]].any():
                taken[c] = True
                placed.append(c)
                break
    placed = np.asarray(placed, dtype=np.intp)
    return cand[placed], cand_r[placed]


def unplaced(wanted: np.ndarray, placed: np.ndarray) -> np.ndarray:
    """The radii of ``wanted`` that are not in ``placed`` (a sub-sequence of it, same order)."""
    left, k = [], 0
    for r in wanted:
        if k < placed.shape[0] and placed[k] == r:
            k += 1
        else:
            left.append(r)
    return np.asarray(left, dtype=float)
