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
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from numpy import take

from refdem.backend import BackendBase, Capabilities
from refdem.contact import kernels as K
from refdem.contact.batch import ContactBatch
from refdem.contact.submodels import REGISTRY, SLOTS
from refdem.errors import InvalidParameterError, NonFiniteStateError
from refdem.progress import Progress
from refdem.reference.neighbours import NeighbourList
from refdem.reference.state import ParticleState
from refdem.simulation import OverflowMonitor, Simulation, SimulationResult


_NO_CONTACTS = {"i": np.zeros(0, np.int64), "j": np.zeros(0, np.int64), "delta": np.zeros(0),
                "normal_force": np.zeros(0), "tangential_force": np.zeros((0, 3)),
                "sliding": np.zeros(0, bool)}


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
    typical_speed = 0.46e6  # refdem bench, 10,000 spheres, 1 core (README "Speed")

    @classmethod
    def capabilities(cls) -> Capabilities:
        return Capabilities(
            submodels={s: set(REGISTRY[s]) for s in SLOTS},
            features=frozenset({"wall:Plane", "wall:RevolvedSegment", "insertion:Box",
                                "insertion:CylinderRegion", "removal", "stop:callable", "stop:at_rest",
                                "record:contacts", "record:energy"}),
            notes="vectorised NumPy reference, float64, neighbours from scipy.spatial.cKDTree")

    def _run(self, sim: Simulation, *, seed: int, progress) -> SimulationResult:
        from refdem.reference import _malloc

        _malloc.tune()
        return _Run(sim, seed, progress).execute()


class _Run:
    """State and loop of one run (kept apart from the backend class so a run is re-entrant)."""

    def __init__(self, sim: Simulation, seed: int, progress) -> None:
        self.sim = sim
        self.rng = np.random.default_rng(seed)
        self.model = sim.model
        self.tables = MaterialTables(sim, self.model.coefficients)
        self.walls = list(sim.walls)
        self.wall_mat = np.array([self.tables.index[w.material.name] for w in self.walls], dtype=np.intp)
        self.state = ParticleState()
        p = sim.particles
        if len(p):
            mat = np.array([self.tables.index[m] for m in p.material], dtype=np.intp)
            self.state.add(p.x.copy(), p.v.copy(), p.omega.copy(), p.radius.copy(), mat,
                           self.tables.density[mat])
        self.skin = sim.verlet_skin()
        self.nlist = NeighbourList(self.model.history, self.skin)
        # a law that keeps contacts beyond δ = 0 (JKR neck) needs them in the Verlet list too
        self.nlist.margin = max_reach(sim, self.model, self.tables)
        self.dt = sim.dt
        self.t = 0.0
        self.step = 0
        self.inserted = 0
        self.removed = 0
        self.ins_state = [dict(done=0, next_t=ins.start_time, finished=False, overflow=OverflowMonitor(ins))
                          for ins in sim.insertions]
        self.frames: list = []
        self.energy: dict = {k: [] for k in ("t", "kinetic_translational", "kinetic_rotational", "elastic")}
        self.elastic_energy = 0.0
        self.progress = Progress.make(progress, sim.stop.max_time)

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

        # --- particle–particle contacts among the Verlet candidates
        d = take(s.x, nl.i, axis=0) - take(s.x, nl.j, axis=0)
        d2 = K.dot(d, d)
        rsum = take(s.radius, nl.i) + take(s.radius, nl.j)
        touching = d2 < rsum * rsum
        if self.model.beyond_contact:  # a formed contact lasts while δ > −reach (JKR neck)
            k = np.flatnonzero(~touching & nl.active[:P])
            if k.size:
                R_i, R_j = take(s.radius, take(nl.i, k)), take(s.radius, take(nl.j, k))
                reach = self._reach(take(s.mat, take(nl.i, k)), take(s.mat, take(nl.j, k)),
                                    1.0 / (1.0 / R_i + 1.0 / R_j))
                touching[k] = take(rsum, k) - np.sqrt(take(d2, k)) > -reach
        pc = np.flatnonzero(touching)
        pi, pj = take(nl.i, pc), take(nl.j, pc)
        dist_p = np.sqrt(take(d2, pc))
        n_p = take(d, pc, axis=0) / dist_p[:, None]
        delta_p = take(rsum, pc) - dist_p

        # --- particle–wall contacts among each wall's candidates
        w_rows, w_delta, w_n = [], [], []
        w_active = np.zeros(nl.wall.shape[0], dtype=bool)
        for w_index, rows in enumerate(nl.wall_rows):
            if rows.size == 0:
                continue
            p = take(nl.wall_p, rows)
            delta, n = self.walls[w_index].contact(take(s.x, p, axis=0), take(s.radius, p))
            hit = delta > 0
            if self.model.beyond_contact:  # kept necks (R* = R_i on a wall)
                kept = ~hit & nl.active[P + rows]
                if kept.any():
                    pk = p[kept]
                    hit[kept] = delta[kept] > -self._reach(
                        take(s.mat, pk), np.full(pk.shape[0], self.wall_mat[w_index]), take(s.radius, pk))
            w_active[rows[hit]] = True
            w_rows.append(rows[hit])
            w_delta.append(delta[hit])
            w_n.append(n[hit])
        if w_rows:
            wr = np.concatenate(w_rows)
            wd = np.concatenate(w_delta)
            wn = np.concatenate(w_n).reshape(-1, 3)
        else:
            wr, wd, wn = np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros((0, 3))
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

        # --- one batch for both kinds of contact (a wall: R, m, I = ∞, ω = 0, v = 0)
        ci = np.concatenate([pi, wp])
        n = np.concatenate([n_p, wn])
        delta = np.concatenate([delta_p, wd])
        is_wall = np.zeros(Mp + Mw, bool)
        is_wall[Mp:] = True
        inf_w = np.full(Mw, np.inf)
        zero_w = np.zeros((Mw, 3))
        R_i = take(s.radius, ci)
        R_j = np.concatenate([take(s.radius, pj), inf_w])
        omega_i = take(s.omega, ci, axis=0)
        omega_j = np.concatenate([take(s.omega, pj, axis=0), zero_w])
        arm_i = R_i - 0.5 * delta
        arm_j = np.concatenate([take(s.radius, pj) - 0.5 * delta_p, np.zeros(Mw)])
        # velocity of i's material at the contact point relative to j's:
        # (v_i + ω_i × (−arm_i n)) − (v_j + ω_j × (arm_j n))
        v_rel = take(s.v, ci, axis=0) - np.concatenate([take(s.v, pj, axis=0), zero_w]) \
            - K.cross(arm_i[:, None] * omega_i + arm_j[:, None] * omega_j, n)
        mi = take(s.mat, ci)
        mj = np.concatenate([take(s.mat, pj), take(self.wall_mat, take(nl.wall, wr))])
        pair_mat = mi * self.tables.n + mj  # index into the flattened (n_mat, n_mat) tables
        hist = {k: take(h, rows, axis=0) for k, h in nl.history.items()}
        batch = ContactBatch(
            n=n, delta=delta, dist=np.concatenate([dist_p, R_i[Mp:] - wd]), R_i=R_i, R_j=R_j,
            m_i=take(s.mass, ci), m_j=np.concatenate([take(s.mass, pj), inf_w]),
            I_i=take(s.inertia, ci), I_j=np.concatenate([take(s.inertia, pj), inf_w]), v_rel=v_rel,
            omega_i=omega_i, omega_j=omega_j,
            E_star=take(self.tables.E_star, pair_mat), G_star=take(self.tables.G_star, pair_mat),
            coef={k: take(tab, pair_mat) for k, tab in self.tables.coef.items()},
            history=hist, dt=dt_hist, is_wall=is_wall)
        batch.arm_i, batch.arm_j = arm_i, arm_j  # computed above; the batch would recompute them
        f = self.model.compute(batch)
        for k, h in nl.history.items():
            h[rows] = hist[k]

        F = f.force_on_i(n)
        # torque of the tangential force about each centre: r_c × F_t with r_c = −arm n (i), +arm n (j)
        nxFt = K.cross(n, f.F_t)
        T_i = f.T_i - arm_i[:, None] * nxFt
        T_j = f.T_j[:Mp] - arm_j[:Mp, None] * nxFt[:Mp]
        # scatter: i gets F, T_i; j gets −F, T_j (bincount: the fast, race-free np.add.at)
        idx = np.concatenate([ci, pj])
        for c in range(3):
            force[:, c] += np.bincount(idx, weights=np.concatenate([F[:, c], -F[:Mp, c]]), minlength=N)
            torque[:, c] += np.bincount(idx, weights=np.concatenate([T_i[:, c], T_j[:, c]]), minlength=N)
        s.force, s.torque = force, torque
        if self.sim.record.contacts:
            self.contacts = {"i": take(s.ids, ci), "j": np.concatenate([take(s.ids, pj), -1 - take(nl.wall, wr)]),
                             "delta": delta, "normal_force": f.F_n - f.F_cohesion,
                             "tangential_force": f.F_t, "sliding": f.sliding}
        if self.sim.record.energy_every:
            self.elastic_energy = float(K.hertz_normal_energy(batch.E_star, batch.R_star, delta).sum()) \
                if self.model["normal"].name == "hertz" else 0.0

    def _reach(self, mat_i, mat_j, R_star) -> np.ndarray:
        """The law's break-off separation of contacts between materials mat_i, mat_j."""
        pm = mat_i * self.tables.n + mat_j
        return self.model.reach(R_star, take(self.tables.E_star, pm),
                                {k: take(tab, pm) for k, tab in self.tables.coef.items()})

    def _check_finite(self) -> None:
        s = self.state
        # one sum per array is cheap and turns NaN/inf anywhere into a non-finite total
        if all(math.isfinite(float(a.sum())) for a in (s.force, s.torque, s.x, s.v, s.omega)):
            return
        ok = np.ones(len(s), bool)
        for a in (s.force, s.torque, s.x, s.v, s.omega):
            ok &= np.isfinite(a).all(axis=1)
        bad = np.flatnonzero(~ok)
        k = bad[0]
        raise NonFiniteStateError(
            f"NaN or inf in the state at step {self.step} (t = {self.t:.6g} s) on {bad.size} particle(s), "
            f"first: id {s.ids[k]} at x = {s.x[k]}, v = {s.v[k]}. Usually the time step is too large "
            f"for the stiffest contact (dt = {self.dt:.3g} s) or a particle passed through a wall")

    # ------------------------------------------------------------------ insertion / removal
    def _insert(self) -> bool:
        """Run due insertions; True when particles were added."""
        added = False
        for ins, st in zip(self.sim.insertions, self.ins_state):
            if st["finished"] or self.t + 1e-15 < st["next_t"]:
                continue
            if (self.t >= ins.stop_time or (ins.total is not None and st["done"] >= ins.total)
                    or (ins.stop_after_removed is not None and self.removed >= ins.stop_after_removed)
                    or (ins.stop_on_overflow and self._overflowing(ins, st))):
                st["finished"] = True
                st["finished_at"] = self.t
                continue
            interval = ins.interval_for(self.sim.gravity, self.dt)
            st["next_t"] = self.t + interval
            want = int(math.floor(ins.rate * (self.t - ins.start_time + interval))) - st["done"]
            if ins.total is not None:
                want = min(want, ins.total - st["done"])
            if want <= 0:
                continue
            pos = self._place(ins, want)
            if pos.shape[0] == 0:
                continue
            k = pos.shape[0]
            mat = self.tables.index[ins.material]
            self.state.add(pos, np.tile(ins.velocity, (k, 1)), np.zeros((k, 3)), np.full(k, ins.radius),
                           np.full(k, mat), np.full(k, self.tables.density[mat]))
            st["done"] += k
            self.inserted += k
            added = True
        return added

    def _overflowing(self, ins, st) -> bool:
        """Removed ≥ overflow_fraction × inserted over the last overflow_window seconds
        (:class:`refdem.simulation.OverflowMonitor`, the rule every backend shares)."""
        return st["overflow"].update(self.t, st["done"], self.removed)

    def _place(self, ins, want: int) -> np.ndarray:
        """Random non-overlapping positions in the insertion region (greedy acceptance)."""
        from scipy.spatial import cKDTree

        r = ins.radius
        cand = ins.region.sample(self.rng, want * ins.max_attempts, margin=r)
        s = self.state
        ok = np.ones(cand.shape[0], dtype=bool)
        if len(s):
            tree = cKDTree(s.x)
            reach = r + float(s.radius.max())
            dmin, _ = tree.query(cand, k=1, distance_upper_bound=reach)
            ok &= dmin >= reach
        for wall in self.walls:
            delta, _ = wall.contact(cand, np.full(cand.shape[0], r))
            ok &= delta < 0
        cand = cand[ok]
        if cand.shape[0] == 0:
            return cand
        conflicts = cKDTree(cand).query_pairs(2.0 * r, output_type="ndarray")
        taken = np.ones(cand.shape[0], dtype=bool)
        if conflicts.size:
            partners: dict[int, list[int]] = {}
            for a, b in conflicts:
                partners.setdefault(int(max(a, b)), []).append(int(min(a, b)))
            for b in range(cand.shape[0]):
                if any(taken[a] for a in partners.get(b, ())):
                    taken[b] = False
        return cand[taken][:want]

    def _remove(self) -> bool:
        removed = False
        for rem in self.sim.removals:
            if self.step % rem.every:
                continue
            out = ~rem.keep.contains(self.state.x)
            if out.any():
                self.removed += self.state.remove(out)
                removed = True
        return removed

    def _insertion_finished(self) -> bool:
        return all(st["finished"] or (ins.total is not None and st["done"] >= ins.total)
                   for ins, st in zip(self.sim.insertions, self.ins_state))

    # ------------------------------------------------------------------ recording
    def _record(self) -> None:
        rec = self.sim.record
        if rec.every and self.step % rec.every == 0:
            frame = {"t": self.t, "ids": self.state.ids.copy()}
            for name in rec.fields:
                frame[name] = getattr(self.state, name).copy()
            if rec.contacts:
                frame["contacts"] = self.contacts
            self.frames.append(frame)
        if rec.energy_every and self.step % rec.energy_every == 0:
            kt, kr = self.state.kinetic_energy()
            self.energy["t"].append(self.t)
            self.energy["kinetic_translational"].append(kt)
            self.energy["kinetic_rotational"].append(kr)
            self.energy["elastic"].append(self.elastic_energy)

    # ------------------------------------------------------------------ the loop
    def execute(self) -> SimulationResult:
        sim, s, stop = self.sim, self.state, self.sim.stop
        self._insert()
        self.nlist.build(s.x, s.radius, s.ids, self.walls) if len(s) else None
        self.compute_forces(0.0)
        self._check_finite()
        self._record()
        dt = self.dt
        rest_count = 0
        reason = "max_time"
        max_steps = stop.max_steps if stop.max_steps is not None else math.inf
        n_end = int(math.floor(stop.max_time / dt + 1e-9))
        while self.step < min(n_end, max_steps):
            # kick, drift
            if len(s):
                s.v += (0.5 * dt) * s.force / s.mass[:, None]
                s.omega += (0.5 * dt) * s.torque / s.inertia[:, None]
                s.x += dt * s.v
            self.step += 1
            self.t = self.step * dt
            changed = self._remove() if sim.removals else False
            if sim.insertions:
                changed = self._insert() or changed
            if len(s) and (changed or self.nlist.needs_rebuild(s.x)):
                self.nlist.build(s.x, s.radius, s.ids, self.walls)
            self.compute_forces(dt)
            self._check_finite()
            # kick
            if len(s):
                s.v += (0.5 * dt) * s.force / s.mass[:, None]
                s.omega += (0.5 * dt) * s.torque / s.inertia[:, None]
            rest_count, why = self._end_of_step(rest_count)
            if why:
                reason = why
                break
        else:
            reason = "max_steps" if self.step >= max_steps and max_steps < n_end else "max_time"
        return self._result(reason)

    # ------------------------------------------------------------------ ending (shared with other backends)
    def _end_of_step(self, rest_count: int) -> tuple[int, str | None]:
        """After a completed step: record, report progress, apply the stop rules."""
        self._record()
        if self.progress and self.step % 50 == 0:
            s = self.state
            self.progress.update(self.t, len(s), sum(s.kinetic_energy()))
        return self._stop_check(rest_count)

    def _stop_check(self, rest_count: int) -> tuple[int, str | None]:
        """The stop rules after a step: (updated count of consecutive at-rest checks, the
        reason to stop or None).  ``StopRule`` documents the rules."""
        s, stop = self.state, self.sim.stop
        if stop.when is not None and stop.when(s):
            return rest_count, "when"
        if stop.at_rest and self.step % stop.check_every == 0 and self.t >= stop.min_time \
                and self._insertion_finished() and len(s):
            kt, kr = s.kinetic_energy()
            ke = (kt + kr if stop.include_rotation else kt) / len(s)
            rest_count = rest_count + 1 if ke < stop.kinetic_energy_per_particle else 0
            if rest_count >= stop.rest_checks:
                return rest_count, "at_rest"
        return rest_count, None

    def _result(self, reason: str, backend: str = "numpy") -> SimulationResult:
        s = self.state
        if self.progress:
            self.progress.finish(self.t, len(s), sum(s.kinetic_energy()))
        final = s.snapshot(("ids", "x", "v", "omega", "radius", "mass", "force", "torque"))
        final["material"] = np.array(self.tables.names, dtype=object)[s.mat]
        return SimulationResult(
            backend=backend, final=final, frames=self.frames,
            energy={k: np.asarray(v) for k, v in self.energy.items()},
            time=self.t, steps=self.step, dt=self.dt, inserted=self.inserted, removed=self.removed,
            stop_reason=reason, info={"neighbour_builds": self.nlist.builds, "skin": self.skin,
                                      "insertion_finished_at": [st.get("finished_at") for st in self.ins_state],
                                      "contacts": self._contact_count()})

    def _contact_count(self) -> int:
        return int(self.nlist.active.sum())
