"""Verlet neighbour list from ``scipy.spatial.cKDTree``, with contact history that survives rebuilds.

A Verlet list holds every pair closer than R_i + R_j + skin, and every particle closer than
its radius + skin to each wall.  It stays valid until some particle has moved more than
skin/2 since the build (then no pair outside the list can have come into contact;
Allen & Tildesley, *Computer Simulation of Liquids*, 2nd ed., §5.3).  A moving wall is treated
as a particle is: the list is rebuilt once a wall has been displaced more than skin/2 since the
build, so a sphere and a wall close their gap by at most skin/2 + skin/2 = skin before the
next build (spinning a surface of revolution about its axis does not move its surface).
Wall candidates are found with each wall where it is at the time of the build.

Contact history (the tangential displacement, the rolling spring, …) is stored in rows
aligned with the list.  A rebuild computes a key for each entry from the particles'
permanent ids (and the wall index) and copies each surviving contact's history to its new
row, so history is kept across rebuilds, insertions and removals.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

_SHIFT = np.int64(1) << np.int64(32)


def pair_keys(ids: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Permanent key of particle pairs: id_i · 2³² + id_j (ids < 2³¹, id_i < id_j)."""
    return ids[i].astype(np.int64) * _SHIFT + ids[j].astype(np.int64)


def wall_keys(ids: np.ndarray, w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Permanent key of wall contacts, negative so they never meet a pair key."""
    return -(w.astype(np.int64) + 1) * _SHIFT - ids[p].astype(np.int64) - 1


def _history(rows: int, width: int) -> np.ndarray:
    """Zeroed (rows, width) history, stored column by column like the force pass's vectors
    (refdem.contact.batch, "Memory layout"), so its gathered rows need no reordering."""
    return np.zeros((width, rows)).T


class NeighbourList:
    """Candidate pairs (i < j) and wall candidates (wall w, particle p) with history rows.

    Rows 0..P−1 of every history array belong to pairs, rows P..P+Q−1 to wall candidates.
    """

    def __init__(self, history_widths: dict[str, int], skin: float) -> None:
        self.widths = dict(history_widths)
        self.skin = float(skin)
        # extra reach of the candidates beyond the skin, m: the break-off separation of a law
        # that keeps contacts past δ = 0 (JKR); the rebuild rule still uses skin/2
        self.margin = 0.0
        self.i = np.zeros(0, dtype=np.intp)
        self.j = np.zeros(0, dtype=np.intp)
        self.wall = np.zeros(0, dtype=np.intp)
        self.wall_p = np.zeros(0, dtype=np.intp)
        self.wall_rows: list[np.ndarray] = []
        self.keys = np.zeros(0, dtype=np.int64)
        self.history = {k: _history(0, w) for k, w in self.widths.items()}
        self.active = np.zeros(0, dtype=bool)   # rows in contact at the last force evaluation
        self.x_ref = np.zeros((0, 3))
        self.moving_walls: list = []             # (wall, its displacement at the last build)
        self.builds = 0

    @property
    def n_pairs(self) -> int:
        return self.i.shape[0]

    def needs_rebuild(self, x: np.ndarray, t: float = 0.0) -> bool:
        """True once a particle, or a wall, has moved more than skin/2 since the last build
        (t: the current time, s, where the walls are)."""
        if x.shape != self.x_ref.shape:
            return True
        if self.walls_moved(t):
            return True
        d = x - self.x_ref
        return bool(np.max(np.einsum("ij,ij->i", d, d), initial=0.0) > (0.5 * self.skin) ** 2)

    def walls_moved(self, t: float) -> bool:
        """True once a moving wall has been displaced more than skin/2 since the last build."""
        lim2 = (0.5 * self.skin) ** 2
        for wall, ref in self.moving_walls:
            d = wall.displacement(t) - ref
            if float(d @ d) > lim2:
                return True
        return False

    def remember_walls(self, walls: list, t: float) -> None:
        """Note where the moving walls are at the build (time t, s)."""
        self.moving_walls = [(w, w.displacement(t)) for w in walls if w.motion is not None]

    def build(self, x: np.ndarray, radius: np.ndarray, ids: np.ndarray, walls: list,
              t: float = 0.0) -> None:
        """Find candidates anew (walls where they are at time t, s) and carry the history of
        surviving contacts over."""
        N = x.shape[0]
        skin = self.skin + self.margin  # = self.skin for contact laws that end at δ = 0
        if N > 1:
            tree = cKDTree(x)
            cutoff = 2.0 * float(radius.max()) + skin
            pairs = tree.query_pairs(cutoff, output_type="ndarray")
            i, j = pairs[:, 0].astype(np.intp), pairs[:, 1].astype(np.intp)
            swap = i > j
            i[swap], j[swap] = j[swap], i[swap].copy()
            # polydisperse systems: keep only pairs within their own reach
            d = x[i] - x[j]
            keep = np.einsum("ij,ij->i", d, d) < (radius[i] + radius[j] + skin) ** 2
            i, j = i[keep], j[keep]
            order = np.lexsort((j, i))
            i, j = i[order], j[order]
        else:
            i = j = np.zeros(0, dtype=np.intp)
        ws, ps = [], []
        for w_index, wall in enumerate(walls):
            delta, _ = wall.contact(x, radius, t)
            p = np.flatnonzero(delta > -skin)
            ws.append(np.full(p.shape[0], w_index, dtype=np.intp))
            ps.append(p)
        wall = np.concatenate(ws) if ws else np.zeros(0, dtype=np.intp)
        wall_p = np.concatenate(ps) if ps else np.zeros(0, dtype=np.intp)

        new_keys = np.concatenate([pair_keys(ids, i, j), wall_keys(ids, wall, wall_p)])
        new_hist = {k: _history(new_keys.shape[0], w) for k, w in self.widths.items()}
        new_active = np.zeros(new_keys.shape[0], dtype=bool)
        if self.keys.shape[0] and self.active.any() and new_keys.shape[0]:
            old_rows = np.flatnonzero(self.active)      # only contacts have history to keep
            old_keys = self.keys[old_rows]
            order = np.argsort(old_keys)
            sorted_keys = old_keys[order]
            pos = np.searchsorted(sorted_keys, new_keys)
            pos_c = np.minimum(pos, sorted_keys.shape[0] - 1)
            found = sorted_keys[pos_c] == new_keys
            src = old_rows[order[pos_c[found]]]
            for k in self.widths:
                new_hist[k][found] = self.history[k][src]
            new_active[found] = True
        self.i, self.j, self.wall, self.wall_p = i, j, wall, wall_p
        self.wall_rows = [np.flatnonzero(wall == w) for w in range(len(walls))]
        self.keys, self.history, self.active = new_keys, new_hist, new_active
        self.x_ref = x.copy()
        self.remember_walls(walls, t)
        self.builds += 1
