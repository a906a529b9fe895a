"""The reference backend: vectorised NumPy, float64, written to be read.

One time step (velocity Verlet in the half-step "kick–drift–kick" form that LIGGGHTS'
``fix nve/sphere`` uses; Allen & Tildesley 2017, §3.2.1):

    v(t+½Δt) = v(t) + ½Δt F(t)/m              ω(t+½Δt) = ω(t) + ½Δt T(t)/I
    x(t+Δt)  = x(t) + Δt v(t+½Δt)
    F(t+Δt), T(t+Δt) from x(t+Δt) and the half-step velocities (the dashpots need a velocity)
    v(t+Δt)  = v(t+½Δt) + ½Δt F(t+Δt)/m      ω(t+Δt) = ω(t+½Δt) + ½Δt T(t+Δt)/I

Spheres need no orientation, so only ω is integrated.  Forces come from the contact law
(:class:`refdem.contact.ContactModel`) evaluated on every touching pair and wall contact
found through the Verlet list (:mod:`refdem.reference.neighbours`), plus gravity.

Walls may move as prescribed rigid bodies (:mod:`refdem.kinematics`): a wall contact at time
t uses the wall where it is at t, the velocity of the wall's surface at the contact point
(V + Ω â × (p − a)) in place of v_j, and the wall's angular velocity Ω â as ω_j.

Two things make the force pass fast without changing one number (profile and timings:
docs/speed/numpy_reference.md):

* its (M, 3) vector arrays are stored column by column (:mod:`refdem.contact.batch`,
  "Memory layout"), so every component the contact law reads is contiguous;
* what depends only on the two bodies of a candidate — R_i + R_j, R* (Eq. 4), m* (Eq. 8),
  masses, radii, the material pair — is worked out once per neighbour build
  (:class:`CandidateConstants`), and β (Eq. 6) once per material pair
  (:class:`MaterialTables`), with the very expressions the contact law would use per step.
"""
from __future__ import annotations


import numpy as np
from numpy import take

from refdem.backend import BackendBase, Capabilities
from refdem.contact import kernels as K
from refdem.contact.batch import ContactBatch
from refdem.contact.submodels import REGISTRY, SLOTS
from refdem.driver import NO_CONTACTS, Driver, check_finite
from refdem.errors import InvalidParameterError
from refdem.reference.neighbours import NeighbourList
from refdem.reference.state import ParticleState, StateHooks
from refdem.simulation import Simulation, SimulationResult

_NO_CONTACTS = NO_CONTACTS


class MaterialTables:
    """Per material-pair constants as (n_mat, n_mat) tables, indexed by material number."""

    def __init__(self, sim: Simulation, coefficient_names) -> None:
        mats = list(sim.materials)
        self.names = [m.name for m in mats]
        self.index = {n: k for k, n in enumerate(self.names)}
        E = np.array([m.youngs_modulus for m in mats], float)
        nu = np.array([m.poisson_ratio for m in mats], float)
        self.density = np.array([m.density for m in mats], float)
        with np.errstate(divide="ignore"):
            self.E_star = K.effective_modulus(E[:, None], nu[:, None], E[None, :], nu[None, :])
            self.G_star = K.effective_shear_modulus(E[:, None], nu[:, None], E[None, :], nu[None, :])
        n = len(mats)
        self.coef = {}
        for name in coefficient_names:
            tab = np.full((n, n), np.nan)
            for a in range(n):
                for b in range(n):
                    try:
                        props = sim.pairs[(self.names[a], self.names[b])]
                    except InvalidParameterError:
                        continue  # a pair that never meets (e.g. wall–wall); Simulation checks the rest
                    # a field, an ``extra`` coefficient or its declared default (else an error)
                    tab[a, b] = props.coefficient(name, needed_by=f"the contact model {sim.model!r}")
            self.coef[name] = tab.ravel()
        self.n = n
        self.E_star = self.E_star.ravel()
        self.G_star = self.G_star.ravel()
        # β of Eq. (6) depends on the pair's restitution only: once per pair, not per contact
        # (the same kernel ContactBatch.beta would apply per contact, so the same numbers)
        self.beta = None
        if "restitution" in self.coef:
            with np.errstate(invalid="ignore"):  # NaN for pairs that never meet
                self.beta = K.beta_from_restitution(self.coef["restitution"])


class CandidateConstants:
    """Per Verlet-list row (pair candidates, then wall candidates) what depends only on the
    two bodies, worked out once per neighbour build instead of once per step: radii, masses,
    moments of inertia (∞ for a wall), R_i + R_j and its square (the contact test), R* (Eq. 4),
    m* (Eq. 8) and the material-pair index into :class:`MaterialTables`.  Each is computed with
    the expression the per-step code used (:class:`refdem.contact.batch.ContactBatch`), so
    the forces are the same to the bit."""

    def __init__(self, state: ParticleState, nl: NeighbourList, wall_mat: np.ndarray, n_mat: int) -> None:
        s = state
        Q = nl.wall.shape[0]
        inf_w = np.full(Q, np.inf)
        body_i = np.concatenate([nl.i, nl.wall_p])          # i of every row: a particle
        self.R_i = take(s.radius, body_i)
        self.R_j = np.concatenate([take(s.radius, nl.j), inf_w])
        self.m_i = take(s.mass, body_i)
        self.m_j = np.concatenate([take(s.mass, nl.j), inf_w])
        self.I_i = take(s.inertia, body_i)
        self.I_j = np.concatenate([take(s.inertia, nl.j), inf_w])
        P = nl.n_pairs
        self.rsum = self.R_i[:P] + self.R_j[:P]             # pairs only: touching if |d| < R_i + R_j
        self.rsum2 = self.rsum * self.rsum
        self.R_star = 1.0 / (1.0 / self.R_i + 1.0 / self.R_j)   # Eq. (4); a wall's: from R_j = ∞
        self.m_star = 1.0 / (1.0 / self.m_i + 1.0 / self.m_j)   # Eq. (8)
        mat_j = np.concatenate([take(s.mat, nl.j), take(wall_mat, nl.wall)])
        self.pair_mat = take(s.mat, body_i) * n_mat + mat_j    # index into the (n_mat, n_mat) tables
        self.build = nl.builds


def by_columns(a: np.ndarray) -> np.ndarray:
    """The same (N, 3) array stored column by column (refdem.contact.batch, "Memory layout")."""
    return np.asfortranarray(a)


def rows_of(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Rows ``idx`` of an (N, 3) array, column-stored (a gather of each component)."""
    return take(a.T, idx, axis=1).T


def pairs_then_walls(a_p: np.ndarray, a_w: np.ndarray) -> np.ndarray:
    """The pair contacts' rows, then the wall contacts' rows, as one array (vectors
    column-stored): the row order of a batch."""
    if a_p.ndim == 1:
        return np.concatenate([a_p, a_w])
    return np.concatenate([a_p.T, a_w.T], axis=1).T


def put_rows(h: np.ndarray, idx: np.ndarray, values: np.ndarray) -> None:
    """h[idx] = values, one column at a time (faster for column-stored arrays)."""
    for c in range(h.shape[1]):
        h[:, c][idx] = values[:, c]


def max_reach(sim: Simulation, model, tables: MaterialTables) -> float:
    """Largest break-off separation of the law over every material pair, m (0 for a law
    without ``beyond_contact``): the margin the Verlet list adds so that a neck kept past
    δ = 0 stays among the candidates.  Evaluated at R* = the largest radius the run can see
    (a wall contact's R* = R_i), assuming, as for JKR (reach ∝ R*^{1/3}), that the reach
    grows with R*."""
    if not model.beyond_contact:
        return 0.0
    radii = [float(np.max(sim.particles.radius))] if len(sim.particles) else []
    for ins in sim.insertions:
        dist = getattr(ins, "distribution", None)
        radii.append(float(dist.max_radius) if dist is not None else float(ins.radius))
    if not radii:
        return 0.0
    n2 = tables.n * tables.n
    coef = {k: tab for k, tab in tables.coef.items()}
    with np.errstate(invalid="ignore"):
        r = model.reach(np.full(n2, max(radii)), tables.E_star, coef)
    r = np.asarray(r, float)
    return float(np.max(r[np.isfinite(r)], initial=0.0))


class NumpyBackend(BackendBase):
    """The reference solver (``backend="numpy"``)."""

    name = "numpy"
    typical_speed = 0.49e6  # refdem bench, 10,000 spheres, 1 core (docs/speed/numpy_reference.md)

    @classmethod
    def capabilities(cls) -> Capabilities:
        return Capabilities(
            submodels={s: set(REGISTRY[s]) for s in SLOTS},
            features=frozenset({"wall:Plane", "wall:RevolvedSegment", "wall:moving", "insertion:Box",
                                "insertion:CylinderRegion", "insertion:size_distribution", "removal",
                                "stop:callable", "stop:at_rest",
                                "record:contacts", "record:energy"}),
            notes="vectorised NumPy reference, float64, neighbours from scipy.spatial.cKDTree")

    def _run(self, sim: Simulation, *, seed: int, progress) -> SimulationResult:
        from refdem.reference import _malloc

        _malloc.tune()
        return Driver(sim, NumpyEngine(sim), seed, progress, backend=self.name).run()


class NumpyEngine(StateHooks):
    """The reference's physics behind the run driver's hooks (:class:`refdem.driver.StepEngine`):
    particle state, Verlet list with contact history, forces, velocity-Verlet integration.
    The driver does everything else (insertion, removal, phases, stop rules, recording)."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.model = sim.model
        self.tables = MaterialTables(sim, self.model.coefficients)
        self.material_names = self.tables.names
        self.walls = list(sim.walls)
        self.wall_mat = np.array([self.tables.index[w.material.name] for w in self.walls], dtype=np.intp)
        self.state = ParticleState()
        self.skin = sim.verlet_skin()
        self.nlist = NeighbourList(self.model.history, self.skin)
        # a law that keeps contacts beyond δ = 0 (JKR neck) needs them in the Verlet list too
        self.nlist.margin = max_reach(sim, self.model, self.tables)
        self.dt = sim.dt
        self.t = 0.0      # set by the driver: time and step number of the state
        self.step = 0
        self.contacts = _NO_CONTACTS
        self.elastic_energy = 0.0
        self._constants: CandidateConstants | None = None

    # ------------------------------------------------------------------ hooks: particles and walls
    def set_walls(self, walls) -> None:
        self.walls = list(walls)

    # ------------------------------------------------------------------ hooks: the step
    def rebuild(self) -> None:
        s = self.state
        self.nlist.build(s.x, s.radius, s.ids, self.walls, self.t)

    def kick_drift(self, dt: float) -> bool:
        """Opening half-kick and drift of velocity Verlet (module docstring)."""
        s = self.state
        s.v += (0.5 * dt) * s.force / s.mass[:, None]
        s.omega += (0.5 * dt) * s.torque / s.inertia[:, None]
        s.x += dt * s.v
        # walls where they are at the end of this step (the driver sets t = step·Δt after the drift)
        return self.nlist.needs_rebuild(s.x, (self.step + 1) * dt)

    def forces(self, dt_hist: float, kick: bool) -> None:
        """Forces at the new positions, then the closing half-kick."""
        self.compute_forces(dt_hist)
        s = self.state
        check_finite(s, self.step, self.t, self.dt)
        if kick and len(s):
            s.v += (0.5 * self.dt) * s.force / s.mass[:, None]
            s.omega += (0.5 * self.dt) * s.torque / s.inertia[:, None]

    def constants(self) -> CandidateConstants:
        """The candidates' constants of the current neighbour build (made on first use after
        each build: the particles present are those of the build, since the driver rebuilds
        whenever particles come or go)."""
        if self._constants is None or self._constants.build != self.nlist.builds:
            self._constants = CandidateConstants(self.state, self.nlist, self.wall_mat, self.tables.n)
        return self._constants

    def run_info(self) -> dict:
        return {"neighbour_builds": self.nlist.builds, "skin": self.skin,
                "contacts": int(self.nlist.active.sum())}

    # ------------------------------------------------------------------ forces
    def compute_forces(self, dt_hist: float) -> None:
        """F and T on every particle at the current positions and (half-step) velocities.

        ``dt_hist`` is the time over which contact history grows (0 before the first step).
        Gathers use ``np.take`` (several times faster than fancy indexing on (N, 3) arrays).
        """
        s, nl = self.state, self.nlist
        N = len(s)
        force = s.mass[:, None] * self.sim.gravity
        torque = np.zeros((N, 3))
        P = nl.n_pairs
        cc = self.constants()
        # the particles' vectors stored by columns, for the per-contact arithmetic (module docstring)
        x, v, omega = by_columns(s.x), by_columns(s.v), by_columns(s.omega)

        # --- particle–particle contacts among the Verlet candidates
        d = rows_of(x, nl.i) - rows_of(x, nl.j)
        d2 = K.dot(d, d)
        touching = d2 < cc.rsum2  # |x_i − x_j| < R_i + R_j, compared squared
        if self.model.beyond_contact:  # a formed contact lasts while δ > −reach (JKR neck)
            k = np.flatnonzero(~touching & nl.active[:P])
            if k.size:
                reach = self._reach(take(cc.pair_mat, k), take(cc.R_star, k))
                touching[k] = take(cc.rsum, k) - np.sqrt(take(d2, k)) > -reach
        pc = np.flatnonzero(touching)
        pi, pj = take(nl.i, pc), take(nl.j, pc)
        dist_p = np.sqrt(take(d2, pc))
        n_p = rows_of(d, pc) / dist_p[:, None]
        delta_p = take(cc.rsum, pc) - dist_p

        # --- particle–wall contacts among each wall's candidates, each wall where it is at time t
        w_rows, w_delta, w_n, w_vel, w_omega = [], [], [], [], []
        w_active = np.zeros(nl.wall.shape[0], dtype=bool)
        for w_index, rows in enumerate(nl.wall_rows):
            if rows.size == 0:
                continue
            wall = self.walls[w_index]
            p = take(nl.wall_p, rows)
            # row-stored positions here, as always: a tilted Plane's distance is a BLAS
            # matrix–vector product, whose rounding may depend on the layout
            x_p, r_p = take(s.x, p, axis=0), take(s.radius, p)
            delta, n = wall.contact(x_p, r_p, self.t)
            hit = delta > 0
            if self.model.beyond_contact:  # kept necks (R* = R_i on a wall)
                kept = ~hit & nl.active[P + rows]
                if kept.any():
                    hit[kept] = delta[kept] > -self._reach(take(cc.pair_mat, P + rows[kept]), r_p[kept])
            w_active[rows[hit]] = True
            w_rows.append(rows[hit])
            w_delta.append(delta[hit])
            w_n.append(n[hit])
            m = w_n[-1].shape[0]
            if wall.motion is None:          # at rest: v = ω = 0
                w_vel.append(np.zeros((m, 3)))
                w_omega.append(np.zeros((m, 3)))
            else:
                w_vel.append(self._wall_velocity(wall, x_p[hit], r_p[hit] - delta[hit], n[hit]))
                w_omega.append(np.tile(wall.angular_velocity_vector(self.t), (m, 1)))
        if w_rows:
            wr = np.concatenate(w_rows)
            wd = np.concatenate(w_delta)
            wn = np.concatenate(w_n).reshape(-1, 3)
            w_vel = np.concatenate(w_vel).reshape(-1, 3)
            w_omega = np.concatenate(w_omega).reshape(-1, 3)
        else:
            wr, wd, wn = np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros((0, 3))
            w_vel = w_omega = np.zeros((0, 3))
        wp = take(nl.wall_p, wr)
        Mp, Mw = pc.shape[0], wr.shape[0]

        # history rows of every contact; rows that stopped touching lose their history
        rows = np.concatenate([pc, P + wr])
        active_now = np.concatenate([touching, w_active])
        ended = nl.active & ~active_now
        if ended.any():
            for h in nl.history.values():
                h[ended] = 0.0
        nl.active = active_now
        self.elastic_energy = 0.0
        self.contacts = _NO_CONTACTS
        if Mp + Mw == 0:
            s.force, s.torque = force, torque
            return

        # --- one batch for both kinds of contact (a wall: R, m, I = ∞; its v and ω: its motion);
        # rows: the pair contacts, then the wall contacts
        ci = np.concatenate([pi, wp])
        n = pairs_then_walls(n_p, wn)
        delta = np.concatenate([delta_p, wd])
        is_wall = np.zeros(Mp + Mw, bool)
        is_wall[Mp:] = True
        R_i, R_j = take(cc.R_i, rows), take(cc.R_j, rows)
        omega_i = rows_of(omega, ci)
        # a wall's ω is its spin Ω â (the rolling models see ω_i − ω_j); 0 for a wall at rest
        omega_j = pairs_then_walls(rows_of(omega, pj), w_omega)
        arm_i = R_i - 0.5 * delta
        arm_j = np.concatenate([R_j[:Mp] - 0.5 * delta_p, np.zeros(Mw)])
        # velocity of i's material at the contact point relative to j's:
        # (v_i + ω_i × (−arm_i n)) − (v_j + ω_j × (arm_j n)); for a wall v_j is the velocity of
        # its surface at the contact point (arm_j = 0: the spin is already in that velocity)
        v_rel = rows_of(v, ci) - pairs_then_walls(rows_of(v, pj), w_vel) \
            - K.cross(arm_i[:, None] * omega_i + arm_j[:, None] * omega_j, n)
        pair_mat = take(cc.pair_mat, rows)  # index into the flattened (n_mat, n_mat) tables
        hist = {k: rows_of(h, rows) for k, h in nl.history.items()}
        batch = ContactBatch(
            n=n, delta=delta, dist=np.concatenate([dist_p, R_i[Mp:] - wd]), R_i=R_i, R_j=R_j,
            m_i=take(cc.m_i, rows), m_j=take(cc.m_j, rows),
            I_i=take(cc.I_i, rows), I_j=take(cc.I_j, rows), v_rel=v_rel,
            omega_i=omega_i, omega_j=omega_j,
            E_star=take(self.tables.E_star, pair_mat), G_star=take(self.tables.G_star, pair_mat),
            coef={k: take(tab, pair_mat) for k, tab in self.tables.coef.items()},
            history=hist, dt=dt_hist, is_wall=is_wall)
        # known already (the batch would compute them per step with the same expressions)
        batch.arm_i, batch.arm_j = arm_i, arm_j
        batch.R_star, batch.m_star = take(cc.R_star, rows), take(cc.m_star, rows)
        if self.tables.beta is not None:
            batch.beta = take(self.tables.beta, pair_mat)
        f = self.model.compute(batch)
        for k, h in nl.history.items():
            put_rows(h, rows, hist[k])

        F = f.force_on_i(n)
        # torque of the tangential force about each centre: r_c × F_t with r_c = −arm n (i), +arm n (j)
        nxFt = K.cross(n, f.F_t)
        T_i = f.T_i - arm_i[:, None] * nxFt
        T_j = f.T_j[:Mp] - arm_j[:Mp, None] * nxFt[:Mp]
        # scatter: i gets F, T_i; j gets −F, T_j (bincount: the fast, race-free np.add.at).
        # bincount adds in array order, so each particle sums its pair contacts where it is j,
        # then those where it is i, then its wall contacts: the order a loop over the rows
        # (sorted by (i, j), walls last) adding into both particles produces, which is how
        # the compiled backends sum (refdem_numba.loop), to the same bits
        idx = np.concatenate([pj, ci])
        for c in range(3):
            force[:, c] += np.bincount(idx, weights=np.concatenate([-F[:Mp, c], F[:, c]]), minlength=N)
            torque[:, c] += np.bincount(idx, weights=np.concatenate([T_j[:, c], T_i[:, c]]), minlength=N)
        s.force, s.torque = force, torque
        if self.sim.record.contacts:
            self.contacts = {"i": take(s.ids, ci), "j": np.concatenate([take(s.ids, pj), -1 - take(nl.wall, wr)]),
                             "delta": delta, "normal_force": f.F_n - f.F_cohesion,
                             "tangential_force": f.F_t, "sliding": f.sliding}
        if self.sim.record.energy_every:
            self.elastic_energy = float(K.hertz_normal_energy(batch.E_star, batch.R_star, delta).sum()) \
                if self.model["normal"].name == "hertz" else 0.0

    def _reach(self, pm, R_star) -> np.ndarray:
        """The law's break-off separation of contacts of material pairs ``pm`` (indices into
        the flattened tables, :attr:`CandidateConstants.pair_mat`)."""
        return self.model.reach(R_star, take(self.tables.E_star, pm),
                                {k: take(tab, pm) for k, tab in self.tables.coef.items()})

    def _wall_velocity(self, wall, x, dist, n) -> np.ndarray:
        """(M, 3) velocity of a moving wall's surface where it touches spheres at x.

        The touching point of the surface is p = x − dist n (dist = R − δ, the centre's
        distance to the surface), and the wall moves as a rigid body, so its material there
        moves at V + Ω â × (p − a(t)) (:meth:`refdem.walls.Wall.surface_velocity`)."""
        return wall.surface_velocity(x - dist[:, None] * n, self.t)
