"""Random non-overlapping placement of new particles in an insertion region."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def place_particles(rng, region, radii, x_existing, r_existing, walls, t, max_attempts):
    """Positions for particles of ``radii`` (m) inside ``region``, overlapping neither the
    particles already there (centres ``x_existing``, radii ``r_existing``), nor each other,
    nor the walls at time ``t`` (s).  Greedy acceptance of random candidates, ``max_attempts``
    per wanted particle; fewer than wanted come back when the region is crowded (the caller
    carries the deficit over).  Returns (positions (k, 3), radii (k,))."""
    radii = np.asarray(radii, float)
    want = radii.shape[0]
    r = float(radii.max()) if want else 0.0
    cand = region.sample(rng, want * max_attempts, margin=r)
    ok = np.ones(cand.shape[0], dtype=bool)
    if len(x_existing):
        reach = r + float(np.max(r_existing))
        dmin, _ = cKDTree(x_existing).query(cand, k=1, distance_upper_bound=reach)
        ok &= dmin >= reach
    for wall in walls:
        delta, _ = wall.contact(cand, np.full(cand.shape[0], r), t)
        ok &= delta < 0
    cand = cand[ok]
    if cand.shape[0] == 0:
        return cand, radii[:0]
    conflicts = cKDTree(cand).query_pairs(2.0 * r, output_type="ndarray")
    taken = np.ones(cand.shape[0], dtype=bool)
    if conflicts.size:
        partners: dict[int, list[int]] = {}
        for a, b in conflicts:
            partners.setdefault(int(max(a, b)), []).append(int(min(a, b)))
        for b in range(cand.shape[0]):
            if any(taken[a] for a in partners.get(b, ())):
                taken[b] = False
    pos = cand[taken][:want]
    return pos, radii[:pos.shape[0]]
