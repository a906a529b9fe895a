"""The one run driver: everything about a run that is not contact physics, written once.

A backend brings the physics — forces, integration, neighbour lists — through a small set
of hooks (an *engine*).  The driver owns the schedule, the same for every backend:

* **insertion** — when each :class:`~refdem.simulation.Insertion` is due, how many particles
  it owes, where they go (:mod:`refdem.placement`), when it stops (total, time, removed count,
  overflow: :class:`~refdem.simulation.OverflowMonitor`);
* **removal** — particles whose centres leave a :class:`~refdem.simulation.Removal` region;
* **phases** — a run is phase 0 (``Simulation.stop``) followed by each
  :class:`~refdem.simulation.Phase`; a phase may switch wall motions on or off at its start
  ("lift the cylinder once the fill is at rest");
* **stop rules** — ``max_time``, ``max_steps``, ``at_rest``, ``when``
  (:class:`~refdem.simulation.StopRule`), per phase;
* **recording**, **progress**, **step counting** and the :class:`SimulationResult`.

Two kinds of engine, because two kinds of solver exist:

* a :class:`StepEngine` (the NumPy reference, Numba) exposes one velocity-Verlet step in
  pieces, and the driver runs the loop (the form LIGGGHTS' ``fix nve/sphere`` uses;
  Allen & Tildesley 2017, §3.2.1)::

      kick_drift      v += ½Δt F/m, ω += ½Δt T/I, x += Δt v     (→ "moved more than skin/2?")
      t += Δt;  removal, insertion (the driver; through add/remove_particles)
      rebuild         when particles or walls moved too far, or particles came or went
      forces          F(t+Δt), T(t+Δt) and the closing kick v += ½Δt F/m, ω += ½Δt T/I
      record, progress, stop rules (the driver)

* a :class:`PieceEngine` (LIGGGHTS, a separate program) runs n steps at a time and inserts
  and removes by itself; the driver plans pieces so that each ends where a rule must be
  applied (a stop check, the end of a phase) and applies the same
  rules between pieces, so a stop can come up to one piece later than on a step engine.

**Where the time goes** (``SimulationResult.info["time_split_s"]``, seconds of wall time): on
a step engine the driver adds up, with :func:`time.perf_counter` around each piece of the loop
(at most 8 calls and 7 additions a step: 0.65 µs measured, against 0.1 ms or more per step
of any real run; docs/speed/end_to_end.md),

* ``kick_drift``, ``rebuild``, ``forces`` — the engine's hooks: together *the force loop*
  (:data:`FORCE_LOOP`); ``rebuild`` includes the rebuilds at the start and at a phase change;
* ``insert`` — due insertions: drawing radii, placement (:mod:`refdem.placement`), adding
  (and the initial particles);
* ``remove`` — the removal regions' tests and the removals;
* ``record`` — frames and energies (:class:`~refdem.simulation.Record`);
* ``stop_checks`` — the ``when`` and ``at_rest`` rules (the kinetic energy and mass sums);
* ``other`` — the rest of :meth:`Driver.run`: progress, the loop's own Python, the phases'
  bookkeeping, the final snapshot (the driver's total less the parts above).  The few
  statements between two hooks count in the part that follows them.

``info["particle_steps"]``: the particles present summed over the steps (on a piece engine
the trapezoid of each piece's two ends), for a speed per particle of runs whose count changes.

A piece engine's split is its backend's (LIGGGHTS: the program's own timing breakdown and
refdem's time around it); the driver measures there only ``engine`` (time inside the engine's
hooks, i.e. waiting for the program) and ``driver`` (the rest).

Units: SI; ``t`` in s; steps count from 0 at the start of the run.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from typing import Protocol

import numpy as np

from refdem.errors import NonFiniteStateError
from refdem.progress import Progress
from refdem.simulation import OverflowMonitor, Phase, Simulation, SimulationResult, StopRule

#: contact record of a force pass with no contacts (Record.contacts)
NO_CONTACTS = {"i": np.zeros(0, np.int64), "j": np.zeros(0, np.int64), "delta": np.zeros(0),
               "normal_force": np.zeros(0), "tangential_force": np.zeros((0, 3)),
               "sliding": np.zeros(0, bool)}

#: steps between progress reports of a step engine
PROGRESS_EVERY = 50

#: the parts of a step engine's run in ``SimulationResult.info["time_split_s"]`` (seconds)
TIME_SPLIT_KEYS = ("kick_drift", "rebuild", "forces", "insert", "remove", "record", "stop_checks", "other")
#: the parts that make the force loop (the rest is what the driver does around it)
FORCE_LOOP = ("kick_drift", "rebuild", "forces")


# --------------------------------------------------------------------------- the hooks
class StepEngine(Protocol):
    """What a stepping backend provides to the driver (the reference and numba do).

    Attributes the driver reads: ``state`` (a :class:`refdem.reference.state.ParticleState`
    or anything with its fields and methods), ``contacts`` (the contact record of the last
    force pass, :data:`NO_CONTACTS` when not recorded) and ``elastic_energy`` (J, when
    ``Record.energy_every``).  Attributes the driver sets before each hook call: ``t`` (s)
    and ``step``, the time and step number of the state.
    """

    def add_particles(self, x, v, omega, radius, material) -> None:
        """Append particles (arrays (k, 3), (k,); ``material`` a name or k names)."""

    def remove_particles(self, mask) -> int:
        """Remove the particles where ``mask`` is True (index order kept); return how many."""

    def set_walls(self, walls) -> None:
        """Replace the walls (same count and order; a phase changed motions)."""

    def rebuild(self) -> None:
        """Rebuild neighbour and wall candidate lists, carrying contact history over."""

    def kick_drift(self, dt: float) -> bool:
        """Opening half-kick and drift; True when the lists must be rebuilt (a particle or a
        wall moved more than half the skin since the last build)."""

    def forces(self, dt_hist: float, kick: bool) -> None:
        """Forces and torques at the current positions (contact history grown over
        ``dt_hist``), then with ``kick`` the closing half-kick.  Raises
        :class:`NonFiniteStateError` (see :func:`check_finite`) when the state is not finite."""

    def run_info(self) -> dict:
        """Backend facts for ``SimulationResult.info`` (neighbour builds, contacts, ...)."""


class PieceEngine(Protocol):
    """What a program that runs pieces of many steps provides (LIGGGHTS does).

    Insertion and removal happen inside the program; the driver asks for counts and energies
    and tells it when to stop an insertion, apply the removals, or change wall motions.
    """

    def start(self) -> int:
        """Set the simulation up; return the number of particles present at step 0."""

    def advance(self, n_steps: int, insertions: list[int]) -> dict:
        """Run ``n_steps``; return ``step``, ``atoms``, ``ke`` and ``erot`` (J), ``mass`` (kg,
        the particles' total; for ``StopRule.rms_speed``) and
        ``inserted`` (a list: the count generated so far by each insertion in ``insertions``)."""

    def apply_removals(self) -> dict:
        """Delete particles outside the removal regions; return ``atoms``, ``ke``, ``erot``, ``mass``."""

    def stop_insertion(self, index: int) -> None:
        """Stop insertion ``index`` (its count stays as it is)."""

    def set_walls(self, walls, t: float) -> None:
        """Walls (same order) whose motions may have changed at time ``t`` (s); the engine
        starts or stops its own motion commands to match."""

    def finish(self) -> dict:
        """Write the final state; return ``step`` and ``atoms``."""


def check_finite(state, step: int, t: float, dt: float) -> None:
    """Raise :class:`NonFiniteStateError` naming the first particle whose force, torque,
    position or velocity is NaN or infinite (one sum per array is cheap and turns any NaN or
    inf into a non-finite total, so the search runs only when something is wrong)."""
    arrays = (state.force, state.torque, state.x, state.v, state.omega)
    if all(math.isfinite(float(a.sum())) for a in arrays):
        return
    ok = np.ones(len(state), bool)
    for a in arrays:
        ok &= np.isfinite(a).all(axis=1)
    bad = np.flatnonzero(~ok)
    k = bad[0]
    raise NonFiniteStateError(
        f"NaN or inf in the state at step {step} (t = {t:.6g} s) on {bad.size} particle(s), "
        f"first: id {state.ids[k]} at x = {state.x[k]}, v = {state.v[k]}. Usually the time step is "
        f"too large for the stiffest contact (dt = {dt:.3g} s) or a particle passed through a wall")


# --------------------------------------------------------------------------- insertion bookkeeping
class InsertionClock:
    """One :class:`~refdem.simulation.Insertion`'s bookkeeping: how many it has generated,
    when it is next due, and whether (and when) it has finished."""

    def __init__(self, insertion, gravity, dt: float) -> None:
        self.ins = insertion
        self.done = 0
        self.next_t = insertion.start_time
        self.finished = False
        self.finished_at: float | None = None
        self.interval = insertion.interval_for(gravity, dt)
        self.overflow = OverflowMonitor(insertion)
        self.pending = np.zeros(0)  # radii drawn earlier that found no room: tried first next time

    def ends(self, t: float, removed: int) -> bool:
        """Whether one of the insertion's stop conditions holds at time ``t``: its stop time,
        its total, the removed count, or the overflow test (checked when asked, i.e. at the
        insertion's own times on a step engine and at piece ends on a piece engine)."""
        ins = self.ins
        return (t >= ins.stop_time or (ins.total is not None and self.done >= ins.total)
                or (ins.stop_after_removed is not None and removed >= ins.stop_after_removed)
                or (ins.stop_on_overflow and self.overflow.update(t, self.done, removed)))

    def finish(self, t: float) -> None:
        self.finished = True
        self.finished_at = t

    def complete(self) -> bool:
        ins = self.ins
        return self.finished or (ins.total is not None and self.done >= ins.total)

    def owed(self, t: float) -> int:
        """Particles owed at ``t``: the rate times the time to the end of this interval, less
        those already generated (so a deficit from a crowded region carries over)."""
        ins = self.ins
        want = int(math.floor(ins.rate * (t - ins.start_time + self.interval))) - self.done
        if ins.total is not None:
            want = min(want, ins.total - self.done)
        return want


# --------------------------------------------------------------------------- the driver
@dataclass
class PhaseRecord:
    """How one phase of a run ended (``SimulationResult.info["phases"]``)."""

    name: str
    reason: str
    start_time: float
    end_time: float
    steps: int


class Driver:
    """Runs one :class:`Simulation` on one engine.  ``Driver(sim, engine, seed, progress).run()``.

    The random generator (insertion placement) belongs to the driver, so the same seed gives
    the same particles on every step engine.
    """

    def __init__(self, sim: Simulation, engine, seed: int = 0, progress=None, backend: str = "") -> None:
        self.sim = sim
        self.engine = engine
        self.backend = backend
        self.rng = np.random.default_rng(seed)
        self.dt = sim.dt
        self.t = 0.0
        self.step = 0
        self.inserted = 0
        self.removed = 0
        self.walls = list(sim.walls)
        self.clocks = [InsertionClock(ins, sim.gravity, sim.dt) for ins in sim.insertions]
        self.phases: list[Phase] = [Phase(stop=sim.stop, name="main")] + list(sim.phases)
        self.phase_log: list[PhaseRecord] = []
        self.frames: list = []
        self.energy: dict = {k: [] for k in ("t", "kinetic_translational", "kinetic_rotational", "elastic")}
        total = sum(p.stop.max_time for p in self.phases)
        self.progress = Progress.make(progress, total)
        self.split = dict.fromkeys(TIME_SPLIT_KEYS, 0.0)  # s; see the module docstring
        self.particle_steps = 0  # Σ over the steps of the particles present (speed per particle)
        self._started = time.perf_counter()

    # ------------------------------------------------------------------ shared pieces
    def _stepping(self) -> bool:
        return hasattr(self.engine, "kick_drift")

    def _insertion_finished(self) -> bool:
        return all(c.complete() for c in self.clocks)

    def _begin_phase(self, phase: Phase) -> None:
        """Switch the phase's wall motions on: each named wall keeps where it is now (its
        displacement so far is baked into its geometry) and gets the new motion, whose times
        are relative to the phase start."""
        if not phase.motions:
            return
        names = [w.name for w in self.walls]
        for name, motion in phase.motions.items():
            k = names.index(name)  # Simulation checked that the name exists
            shifted = replace(motion, start=self.t + motion.start, stop=self.t + motion.stop)
            self.walls[k] = self.walls[k].at_time(self.t).with_motion(shifted)
        if self._stepping():
            self.engine.set_walls(list(self.walls))
            if len(self.engine.state):
                self.engine.rebuild()   # the lists remember the walls they were built with
        else:
            self.engine.set_walls(list(self.walls), self.t)

    def _at_rest_check(self, stop: StopRule, phase_step: int, phase_t: float, n: int, ke_t: float,
                       ke_r: float, count: int, mass: float = math.nan) -> int:
        """The at-rest rule after a check: the updated count of consecutive quiet checks
        (:meth:`StopRule.quiet`; ``mass`` (kg), the particles' total, for ``rms_speed``)."""
        if not (stop.at_rest and phase_step % stop.check_every == 0 and phase_t >= stop.min_time
                and self._insertion_finished() and n):
            return count
        return count + 1 if stop.quiet(n, ke_t, ke_r, mass) else 0

    # ------------------------------------------------------------------ entry point
    def run(self) -> SimulationResult | dict:
        """Run every phase.  A step engine gives a :class:`SimulationResult`; a piece engine
        a dict of counts for its backend to complete (its final state lives in its files)."""
        self._started = time.perf_counter()
        return self._run_steps() if self._stepping() else self._run_pieces()

    # ================================================================== step engines
    def _run_steps(self) -> SimulationResult:
        e, sim = self.engine, self.sim
        pc, split = time.perf_counter, self.split
        p = sim.particles
        t0 = pc()
        if len(p):
            e.add_particles(p.x.copy(), p.v.copy(), p.omega.copy(), p.radius.copy(), p.material)
        e.t, e.step = self.t, self.step
        self._insert()
        t1 = pc()
        split["insert"] += t1 - t0
        if len(e.state):
            e.rebuild()
        t2 = pc()
        split["rebuild"] += t2 - t1
        e.forces(0.0, False)
        t3 = pc()
        split["forces"] += t3 - t2
        self._record()
        split["record"] += pc() - t3
        reason = "max_time"
        for phase in self.phases:
            t0 = pc()
            self._begin_phase(phase)    # at most a rebuild for the new wall motions
            split["rebuild"] += pc() - t0
            start_t, start_step = self.t, self.step
            reason = self._run_phase_steps(phase.stop)
            self.phase_log.append(PhaseRecord(phase.name, reason, start_t, self.t, self.step - start_step))
        return self._result(reason)

    def _run_phase_steps(self, stop: StopRule) -> str:
        e, sim, dt = self.engine, self.sim, self.dt
        pc, split = time.perf_counter, self.split   # the time split (module docstring)
        s0 = self.step
        t0 = s0 * dt
        n_end = s0 + int(math.floor(stop.max_time / dt + 1e-9))
        max_steps = s0 + stop.max_steps if stop.max_steps is not None else math.inf
        rest = 0
        ended = None
        while self.step < min(n_end, max_steps):
            ta = pc()
            moved = e.kick_drift(dt) if len(e.state) else False
            tb = pc()
            split["kick_drift"] += tb - ta
            self.step += 1
            self.t = self.step * dt
            e.t, e.step = self.t, self.step
            changed = False
            if sim.removals:
                changed = self._remove()
                ta, tb = tb, pc()
                split["remove"] += tb - ta
            if sim.insertions:
                changed = self._insert() or changed
                ta, tb = tb, pc()
                split["insert"] += tb - ta
            if len(e.state) and (changed or moved):
                e.rebuild()
                ta, tb = tb, pc()
                split["rebuild"] += tb - ta
            e.forces(dt, True)
            ta = pc()
            split["forces"] += ta - tb
            self._record()
            tb = pc()
            split["record"] += tb - ta
            s = e.state
            self.particle_steps += len(s)
            if self.progress and self.step % PROGRESS_EVERY == 0:
                self.progress.update(self.t, len(s), sum(s.kinetic_energy()))
                tb = pc()   # progress counts as "other"
            if stop.when is not None and stop.when(s):
                ended = "when"
            elif stop.at_rest:
                check = (self.step - s0) % stop.check_every == 0
                kt, kr = s.kinetic_energy() if check else (0.0, 0.0)
                mass = float(np.sum(s.mass)) if check else math.nan
                rest = self._at_rest_check(stop, self.step - s0, self.t - t0, len(s), kt, kr, rest, mass)
                if rest >= stop.rest_checks:
                    ended = "at_rest"
            if stop.when is not None or stop.at_rest:
                split["stop_checks"] += pc() - tb
            if ended:
                return ended
        if self.step >= max_steps and max_steps < n_end:
            return "max_steps"
        return "max_time"

    # ------------------------------------------------------------------ insertion / removal
    def _insert(self) -> bool:
        """Run due insertions; True when particles were added."""
        from refdem.placement import place_particles, unplaced

        e, added = self.engine, False
        for c in self.clocks:
            if c.finished or self.t + 1e-15 < c.next_t:
                continue
            if c.ends(self.t, self.removed):
                c.finish(self.t)
                continue
            c.next_t = self.t + c.interval
            want = c.owed(self.t)
            if want <= 0:
                continue
            s = e.state
            # radii that found no room before go first, so a crowded region delays large
            # particles rather than leaving them out (which would bias the sizes towards small
            # ones); one radius draws no random numbers, so a monodisperse insertion places as
            # it always did
            later, pending = c.pending[want:], c.pending[:want]
            radii = np.concatenate([pending, c.ins.distribution.sample(self.rng, want - pending.shape[0])])
            pos, placed = place_particles(self.rng, c.ins.region, radii, s.x, s.radius, self.walls, self.t,
                                          c.ins.max_attempts)
            c.pending = np.concatenate([unplaced(radii, placed), later])
            radii = placed
            k = pos.shape[0]
            if k == 0:
                continue
            e.add_particles(pos, np.tile(c.ins.velocity, (k, 1)), np.zeros((k, 3)), radii, c.ins.material)
            c.done += k
            self.inserted += k
            added = True
        return added

    def _remove(self) -> bool:
        removed = False
        for rem in self.sim.removals:
            if self.step % rem.every:
                continue
            out = ~rem.keep.contains(self.engine.state.x)
            if out.any():
                self.removed += self.engine.remove_particles(out)
                removed = True
        return removed

    # ------------------------------------------------------------------ recording / result
    def time_split(self) -> dict:
        """Where the wall time of the run so far went (s; :data:`TIME_SPLIT_KEYS`), "other"
        being the driver's total since :meth:`run` began less the named parts."""
        split = dict(self.split)
        named = sum(v for k, v in split.items() if k != "other")
        split["other"] = max(0.0, time.perf_counter() - self._started - named)
        return split

    def _record(self) -> None:
        rec, e = self.sim.record, self.engine
        if rec.every and self.step % rec.every == 0:
            frame = {"t": self.t}
            frame.update(e.state.snapshot(("ids",) + tuple(n for n in rec.fields if n != "ids")))
            if rec.contacts:
                frame["contacts"] = e.contacts
            self.frames.append(frame)
        if rec.energy_every and self.step % rec.energy_every == 0:
            kt, kr = e.state.kinetic_energy()
            self.energy["t"].append(self.t)
            self.energy["kinetic_translational"].append(kt)
            self.energy["kinetic_rotational"].append(kr)
            self.energy["elastic"].append(e.elastic_energy)

    def _result(self, reason: str) -> SimulationResult:
        e = self.engine
        s = e.state
        if self.progress:
            self.progress.finish(self.t, len(s), sum(s.kinetic_energy()))
        final = s.snapshot(("ids", "x", "v", "omega", "radius", "mass", "force", "torque", "mat"))
        final["material"] = np.array(e.material_names, dtype=object)[final.pop("mat")]
        info = {"insertion_finished_at": [c.finished_at for c in self.clocks],
                "phases": [asdict(p) for p in self.phase_log]}
        info.update(e.run_info())
        info["time_split_s"] = self.time_split()
        info["particle_steps"] = self.particle_steps
        return SimulationResult(
            backend=self.backend, final=final, frames=self.frames,
            energy={k: np.asarray(v) for k, v in self.energy.items()},
            time=self.t, steps=self.step, dt=self.dt, inserted=self.inserted, removed=self.removed,
            stop_reason=reason, info=info)

    # ================================================================== piece engines
    #: piece length when no rule asks for a shorter one
    PIECE_STEPS = 200

    def _run_pieces(self) -> dict:
        """Run a piece engine: pieces of ``StopRule.check_every`` (at rest) or
        :attr:`PIECE_STEPS` steps, cut at the end of each phase (a wall motion's own time window
        is the engine's to follow within a piece);
        after each piece the removals, the insertions' stop conditions and the at-rest rule
        are applied, exactly the rules of the step loop."""
        e, sim = self.engine, self.sim
        pc = time.perf_counter
        self.engine_s = 0.0  # s inside the engine's hooks (the program working, and its answers)
        t0 = pc()
        initial = e.start()
        self.engine_s += pc() - t0
        atoms = initial
        self.pieces = 0
        active = list(range(len(self.clocks)))
        reason = "max_time"
        for phase in self.phases:
            t0 = pc()
            self._begin_phase(phase)   # the engine's set_walls
            self.engine_s += pc() - t0
            start_t, start_step = self.t, self.step
            reason, atoms = self._run_phase_pieces(phase.stop, active, initial, atoms)
            self.phase_log.append(PhaseRecord(phase.name, reason, start_t, self.t, self.step - start_step))
        t0 = pc()
        done = e.finish()
        self.engine_s += pc() - t0
        self.step, atoms = int(done["step"]), int(done["atoms"])
        self.t = self.step * self.dt
        if self.progress:
            self.progress.finish(self.t, atoms, 0.0)
        return {"step": self.step, "reason": reason, "inserted": sum(c.done for c in self.clocks),
                "removed": initial + sum(c.done for c in self.clocks) - atoms, "pieces": self.pieces,
                "insertion_finished_at": [c.finished_at for c in self.clocks],
                "phases": [asdict(p) for p in self.phase_log],
                "particle_steps": self.particle_steps,
                "time_split_s": {"engine": self.engine_s,
                                 "driver": max(0.0, pc() - self._started - self.engine_s)}}

    def _run_phase_pieces(self, stop: StopRule, active: list[int], initial: int, atoms: int):
        e, sim, dt = self.engine, self.sim, self.dt
        s0 = self.step
        t0 = s0 * dt
        n_end = s0 + int(math.floor(stop.max_time / dt + 1e-9))
        if stop.max_steps is not None:
            n_end = min(n_end, s0 + stop.max_steps)
        rules = bool(sim.insertions or sim.removals or stop.at_rest)
        piece = stop.check_every if stop.at_rest else self.PIECE_STEPS
        rest = 0
        pc = time.perf_counter
        while self.step < n_end:
            k = n_end - self.step if not rules else min(piece, n_end - self.step)
            ta = pc()
            got = e.advance(k, list(active))
            self.engine_s += pc() - ta
            self.pieces += 1
            # the particle count inside a piece is not known: the trapezoid of its two ends
            self.particle_steps += (int(got["step"]) - self.step) * (atoms + int(got["atoms"])) // 2
            self.step = int(got["step"])
            self.t = self.step * dt
            atoms, ke, erot, mass = int(got["atoms"]), got["ke"], got["erot"], got.get("mass", math.nan)
            for i, count in zip(active, got["inserted"]):
                self.clocks[i].done = int(count)
            if sim.removals:
                ta = pc()
                after = e.apply_removals()
                self.engine_s += pc() - ta
                atoms, ke, erot = int(after["atoms"]), after["ke"], after["erot"]
                mass = after.get("mass", math.nan)
            self.removed = initial + sum(c.done for c in self.clocks) - atoms
            for i in list(active):
                c = self.clocks[i]
                if c.ends(self.t, self.removed):
                    ta = pc()
                    e.stop_insertion(i)
                    self.engine_s += pc() - ta
                    active.remove(i)
                    c.finish(self.t)
            if self.progress:
                self.progress.update(self.t, atoms, ke + erot)
            rest = self._at_rest_check(stop, self.step - s0, self.t - t0, atoms, ke, erot, rest, mass)
            if stop.at_rest and rest >= stop.rest_checks:
                return "at_rest", atoms
        if stop.max_steps is not None and self.step - s0 >= stop.max_steps \
                and stop.max_steps < int(math.floor(stop.max_time / dt + 1e-9)):
            return "max_steps", atoms
        return "max_time", atoms
