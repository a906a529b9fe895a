"""A backend-neutral description of a DEM simulation, and what a run gives back.

A :class:`Simulation` says *what* to simulate — particles, walls, materials, contact law,
insertion, removal, gravity, time step, when to stop and what to record — and nothing
about *how*.  Every backend runs the same description (``backend.run(sim, seed=...)``) and
returns a :class:`SimulationResult`.

Units: SI throughout (m, s, kg, N, rad/s).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from refdem.contact.model import ContactModel
from refdem.distributions import SizeDistribution, as_distribution
from refdem.errors import InvalidParameterError, TimeStepTooLargeError
from refdem.materials import Material, PairProperties, PairTable
from refdem.walls import Wall


# --------------------------------------------------------------------------- particles
@dataclass
class Particles:
    """Initial particles (structure of arrays).  ``material`` is one name or one per particle."""

    x: np.ndarray                      # positions, m, (N, 3)
    radius: np.ndarray | float         # m, (N,) or scalar
    material: str | list | np.ndarray  # material name(s)
    v: np.ndarray | None = None        # m/s, (N, 3)
    omega: np.ndarray | None = None    # rad/s, (N, 3)

    def __post_init__(self):
        self.x = np.atleast_2d(np.asarray(self.x, dtype=float)).reshape(-1, 3)
        N = self.x.shape[0]
        self.radius = np.broadcast_to(np.asarray(self.radius, dtype=float), (N,)).copy()
        self.v = np.zeros((N, 3)) if self.v is None else np.asarray(self.v, float).reshape(N, 3).copy()
        self.omega = np.zeros((N, 3)) if self.omega is None else np.asarray(self.omega, float).reshape(N, 3).copy()
        if isinstance(self.material, str):
            self.material = np.array([self.material] * N, dtype=object)
        else:
            self.material = np.asarray(self.material, dtype=object).reshape(N)
        if N and (not np.all(np.isfinite(self.radius)) or np.any(self.radius <= 0)):
            raise InvalidParameterError("particle radii must be positive and finite (m)")
        for name in ("x", "v", "omega"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise InvalidParameterError(f"particle {name} contains NaN or inf")

    def __len__(self) -> int:
        return self.x.shape[0]

    @classmethod
    def empty(cls) -> "Particles":
        return cls(x=np.zeros((0, 3)), radius=np.zeros(0), material=np.zeros(0, dtype=object))


# --------------------------------------------------------------------------- insertion / removal
@dataclass
class Insertion:
    """Generate non-overlapping particles inside ``region`` at ``rate`` particles per second.

    Every ``interval`` seconds of simulated time the backend adds as many particles as the
    rate asks for since the last time, placed at random (non-overlapping with each other and
    with particles already there; :mod:`refdem.placement`), with velocity ``velocity``.
    Placement that finds no room after ``max_attempts`` tries per particle carries the deficit
    (with a size distribution: those particles' radii) to the next interval.
    Generation stops after ``total`` particles, at ``stop_time``, once ``stop_after_removed``
    particles have been removed, or — with ``stop_on_overflow`` — once the heap it feeds
    overflows: once it has inserted at least ``overflow_min_inserted`` particles, over the last
    ``overflow_window`` seconds (default: the time to insert 25 particles) at least
    ``overflow_fraction`` as many particles were removed as inserted.
    Whichever comes first.

    ``radius`` is one radius in m or a :class:`refdem.distributions.SizeDistribution`
    (:class:`~refdem.distributions.UniformRadius`, :class:`~refdem.distributions.DiscreteSizes`,
    :class:`~refdem.distributions.SieveCurve`, ...); each inserted particle draws its own radius
    from it (number-weighted).  ``rate`` and ``total`` count particles, whatever their size.
    :attr:`distribution` is always a SizeDistribution (a float becomes ``Monodisperse``);
    a distribution of one size (``Monodisperse``, or discrete classes with one non-zero
    fraction) is stored in ``radius`` as that float.
    """

    region: object                      # a refdem.regions region
    radius: float | SizeDistribution    # m, or a size distribution
    material: str
    rate: float                         # particles / s
    velocity: tuple = (0.0, 0.0, 0.0)   # m/s
    total: int | None = None
    start_time: float = 0.0
    stop_time: float = math.inf
    stop_after_removed: int | None = None
    stop_on_overflow: bool = False
    overflow_window: float | None = None  # s
    overflow_fraction: float = 0.5
    overflow_min_inserted: int = 0
    interval: float | None = None       # s; default: the time to fall one diameter at |v|
    max_attempts: int = 50

    def __post_init__(self):
        try:
            dist = as_distribution(self.radius)  # validates; a dict is to_dict() output
        except InvalidParameterError as e:
            raise InvalidParameterError(f"Insertion radius: {e}") from None
        # one size is kept as a plain float, so code reading ``radius`` as a number still works
        self.radius = float(dist.min_radius) if dist.is_monodisperse else dist
        if not (self.rate > 0 and math.isfinite(self.rate)):
            raise InvalidParameterError(f"Insertion rate must be > 0 particles/s, got {self.rate}")
        self.velocity = np.asarray(self.velocity, float).reshape(3)
        if self.overflow_window is None:
            self.overflow_window = 25.0 / self.rate
        if not (0.0 < self.overflow_fraction <= 1.0):
            raise InvalidParameterError("Insertion.overflow_fraction must lie in (0, 1]")

    @property
    def distribution(self) -> SizeDistribution:
        """The radii this insertion draws from (``Monodisperse`` when ``radius`` is a float)."""
        return as_distribution(self.radius)

    def interval_for(self, gravity, dt: float) -> float:
        """Seconds between insertions: ``interval``, or by default the time the largest new
        particle needs to clear its own diameter (at the insertion speed, or falling from rest
        under gravity: ½ g t² = 2R_max), so a batch never lands on the previous one.  At least ``dt``."""
        interval = self.interval
        if interval is None:
            r = self.distribution.max_radius
            speed = float(np.linalg.norm(self.velocity))
            g = float(np.linalg.norm(gravity))
            fall = math.sqrt(4.0 * r / g) if g > 0 else math.inf
            interval = min(2.0 * r / speed if speed > 0 else math.inf, fall)
            if not math.isfinite(interval):
                interval = 100 * dt
        return max(interval, dt)


class OverflowMonitor:
    """The ``stop_on_overflow`` test of one :class:`Insertion`, shared by every backend.

    Call :meth:`update` with the time and the running totals of particles inserted by this
    insertion and removed from the system; it answers True once, over the last
    ``overflow_window`` seconds, at least ``overflow_fraction`` as many particles were removed
    as inserted (a sliding window, evaluated at the times the caller samples), and at least
    ``overflow_min_inserted`` have been inserted.
    """

    def __init__(self, insertion: Insertion) -> None:
        self.ins = insertion
        self.log: list[tuple[float, int, int]] = []

    def update(self, t: float, inserted: int, removed: int) -> bool:
        ins, log = self.ins, self.log
        log.append((t, inserted, removed))
        t0 = t - ins.overflow_window
        if log[0][0] > t0:
            return False  # not a full window yet
        while len(log) > 1 and log[1][0] <= t0:
            log.pop(0)
        _, inserted0, removed0 = log[0]
        if inserted < ins.overflow_min_inserted:
            return False
        new = inserted - inserted0
        return new > 0 and (removed - removed0) >= ins.overflow_fraction * new


@dataclass
class Removal:
    """Remove particles whose centres leave ``keep`` (a region), checked every ``every`` steps."""

    keep: object
    every: int = 50


# --------------------------------------------------------------------------- stop / record
@dataclass
class StopRule:
    """When a run ends.

    * ``max_time`` (s) — always; the run ends there at the latest.
    * ``max_steps``.
    * ``at_rest`` — end once insertion has finished, at least ``min_time`` has passed, and the
      mean translational kinetic energy per particle (J; with ``include_rotation`` also the
      rotational) stays below ``kinetic_energy_per_particle`` for ``rest_checks`` consecutive
      checks made every ``check_every`` steps.  Rotation is left out by default: Hertz–Mindlin
      has no torsional friction, so a sphere touching only the floor may spin about the
      normal for ever (and CDT rolling makes spins jitter) while the pile does not move.
    * ``rms_speed`` (m/s) — with ``at_rest``, the quiet test is instead that the rms
      translational speed of all particles, √(2 E_kin,t / M) with M their total mass (the
      mass-weighted rms, the speed a laboratory's "at rest" is judged by), is below this value;
      ``kinetic_energy_per_particle`` and ``include_rotation`` are then not used.
    * ``when`` — a callable ``f(state) -> bool`` (reference backend only; not backend-neutral).
    """

    max_time: float = 1.0
    max_steps: int | None = None
    at_rest: bool = False
    kinetic_energy_per_particle: float = 1e-9
    min_time: float = 0.0
    check_every: int = 100
    rest_checks: int = 3
    include_rotation: bool = False
    rms_speed: float | None = None      # m/s
    when: Callable | None = None

    def __post_init__(self):
        if not (self.max_time > 0):
            raise InvalidParameterError("StopRule.max_time must be > 0 s")
        if self.rms_speed is not None and not (self.rms_speed > 0 and math.isfinite(self.rms_speed)):
            raise InvalidParameterError(f"StopRule.rms_speed must be a speed > 0 m/s or None, got {self.rms_speed}")

    def quiet(self, n: int, ke_t: float, ke_r: float, mass: float) -> bool:
        """The at-rest test of one check, on ``n`` particles of total ``mass`` (kg) with
        translational and rotational kinetic energies ``ke_t``, ``ke_r`` (J)."""
        if self.rms_speed is not None:
            return mass > 0 and math.sqrt(2.0 * ke_t / mass) < self.rms_speed
        ke = ke_t + ke_r if self.include_rotation else ke_t
        return ke / n < self.kinetic_energy_per_particle


@dataclass
class Phase:
    """A stage of a run after the first: its own stop rule, and wall motions switched at its start.

    A run is phase 0 — :attr:`Simulation.stop`, with the walls' own motions — followed by each
    ``Phase`` of :attr:`Simulation.phases` in order.  Each phase ends by its ``stop`` rule (its
    ``max_time``, ``max_steps`` and ``min_time`` count from the phase's start), and the next
    begins.  ``motions`` maps wall names to :class:`refdem.kinematics.WallMotion` objects that
    replace those walls' motions at the phase start, their ``start``/``stop`` times relative to
    it; a wall keeps where it has moved to.  Example, "lift the cylinder once the fill rests"::

        Simulation(..., stop=StopRule(max_time=3, at_rest=True),
                   phases=[Phase(StopRule(max_time=1.0), {"cylinder": WallMotion((0, 0, 0.05), stop=0.5)},
                                 name="lift")])
    """

    stop: StopRule
    motions: dict = field(default_factory=dict)
    name: str = ""

    def __post_init__(self):
        if not isinstance(self.stop, StopRule):
            raise InvalidParameterError("Phase.stop must be a refdem.StopRule")
        self.motions = dict(self.motions)


@dataclass
class Record:
    """What to keep during a run.

    ``every`` — store a frame of the particle ``fields`` every that many steps (0 = never;
    the final state is always returned).  ``fields`` from x, v, omega, force, torque, radius.
    ``energy_every`` — store kinetic and elastic energy every that many steps (0 = never).
    ``contacts`` — with each frame, also store the contacts: a dict with ``i`` and ``j``
    (particle ids; a wall is ``-1 - wall index``), ``delta`` (m), ``normal_force`` (N, along
    n, elastic + damping − cohesion), ``tangential_force`` (N, (M, 3), on i) and ``sliding``
    (bool, Coulomb limit reached).
    """

    every: int = 0
    fields: tuple = ("x", "v", "omega")
    energy_every: int = 0
    contacts: bool = False

    VALID = ("x", "v", "omega", "force", "torque", "radius")

    def __post_init__(self):
        bad = [f for f in self.fields if f not in self.VALID]
        if bad:
            raise InvalidParameterError(f"Record fields {bad} unknown; valid: {list(self.VALID)}")


# --------------------------------------------------------------------------- the description
@dataclass
class Simulation:
    """Everything a backend needs to run one simulation.

    ``dt`` in s; ``None`` picks ``dt_fraction`` × the Rayleigh time of the smallest particle
    (:func:`refdem.timestep.rayleigh_time`; the paper uses 22 %).  A ``dt`` above the
    Rayleigh time raises :class:`TimeStepTooLargeError`; above ``WARN_FRACTION`` of it warns.
    ``skin`` (m) is the Verlet skin; None = 0.3 × the smallest radius.
    ``allow_initial_overlap`` (m): largest overlap tolerated between given initial bodies
    (default: 1 % of the smaller radius).
    """

    materials: list[Material]
    pairs: PairTable
    model: ContactModel = field(default_factory=ContactModel)
    particles: Particles = field(default_factory=Particles.empty)
    walls: list[Wall] = field(default_factory=list)
    insertions: list[Insertion] = field(default_factory=list)
    removals: list[Removal] = field(default_factory=list)
    gravity: tuple = (0.0, 0.0, -9.81)
    dt: float | None = None
    dt_fraction: float = 0.2
    stop: StopRule = field(default_factory=StopRule)
    phases: list[Phase] = field(default_factory=list)
    record: Record = field(default_factory=Record)
    skin: float | None = None
    allow_initial_overlap: float | None = None
    check_timestep: bool = True
    description: str = ""

    WARN_FRACTION = 0.35

    def __post_init__(self):
        self.pairs = PairTable.coerce(self.pairs)
        names = [m.name for m in self.materials]
        if len(set(names)) != len(names):
            raise InvalidParameterError(f"duplicate material names in {names}")
        self.gravity = np.asarray(self.gravity, float).reshape(3)
        if not isinstance(self.model, ContactModel):
            raise InvalidParameterError("model must be a refdem.ContactModel")
        used = set(self.particles.material) | {ins.material for ins in self.insertions}
        for m in used:
            if m not in names:
                raise InvalidParameterError(f"particle material {m!r} is not in materials {names}")
        for m in used:
            for other in used | {w.material.name for w in self.walls}:
                self.pairs[(m, other)]  # raises with the missing pair named
        for w in self.walls:
            if w.material.name not in names:
                raise InvalidParameterError(
                    f"wall {w.name!r} material {w.material.name!r} is not in materials {names}")
        self.phases = list(self.phases)
        wall_names = [w.name for w in self.walls]
        for k, ph in enumerate(self.phases):
            if not isinstance(ph, Phase):
                raise InvalidParameterError(f"Simulation.phases[{k}] must be a refdem.Phase, got {ph!r}")
            for name in ph.motions:
                if wall_names.count(name) != 1:
                    raise InvalidParameterError(
                        f"phase {ph.name or k!r} moves wall {name!r}, but the walls are named {wall_names} "
                        f"(a moved wall's name must be unique)")
        if self.dt is None:
            self.dt = self.dt_fraction * self.rayleigh_time()
        self.dt = float(self.dt)
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise InvalidParameterError(f"dt must be a positive time step in s, got {self.dt}")
        if self.check_timestep:
            self.check_time_step()

    # -- helpers
    def material(self, name: str) -> Material:
        for m in self.materials:
            if m.name == name:
                return m
        raise InvalidParameterError(f"no material {name!r}")

    def particle_kinds(self) -> list[tuple[float, str]]:
        """(radius, material) of every kind of particle that can appear.  An insertion with a
        size distribution contributes its smallest and its largest radius: the extremes are what
        the time step (smallest Rayleigh time), the skin (smallest radius) and the neighbour
        reach (largest radius) depend on."""
        kinds = {(float(r), str(m)) for r, m in zip(self.particles.radius, self.particles.material)}
        for i in self.insertions:
            d = i.distribution
            kinds |= {(float(d.min_radius), i.material), (float(d.max_radius), i.material)}
        return sorted(kinds)

    def verlet_skin(self) -> float:
        """The Verlet skin, m: ``skin``, or by default 0.3 × the smallest particle radius
        (given particles and the smallest radius any insertion can draw)."""
        if self.skin is not None:
            return float(self.skin)
        return 0.3 * min(r for r, _ in self.particle_kinds())

    def rayleigh_time(self) -> float:
        """Smallest Rayleigh time over every particle kind, s (see refdem.timestep)."""
        from refdem.timestep import rayleigh_time

        kinds = self.particle_kinds()
        if not kinds:
            raise InvalidParameterError("the simulation has no particles and no insertion")
        return min(rayleigh_time(r, self.material(m)) for r, m in kinds)

    def check_time_step(self) -> None:
        T_R = self.rayleigh_time()
        frac = self.dt / T_R
        if frac > 1.0:
            raise TimeStepTooLargeError(
                f"dt = {self.dt:.3g} s is {frac:.0%} of the Rayleigh time {T_R:.3g} s of the smallest "
                f"particle; explicit contact integration is unstable there. Use dt ≤ "
                f"{self.WARN_FRACTION * T_R:.3g} s (e.g. dt=None, dt_fraction=0.2)")
        if frac > self.WARN_FRACTION:
            from refdem.timestep import TimeStepWarning

            warnings.warn(
                f"dt = {self.dt:.3g} s is {frac:.0%} of the Rayleigh time {T_R:.3g} s "
                f"(above {self.WARN_FRACTION:.0%}); results may be inaccurate", TimeStepWarning,
                stacklevel=3)

    def check_initial_state(self) -> None:
        """Raise if given particles overlap each other or a wall beyond the tolerance
        (``allow_initial_overlap``, default 1 % of the smaller radius).  Every backend runs
        this before it starts (:meth:`refdem.backend.BackendBase.run`)."""
        from scipy.spatial import cKDTree

        from refdem.errors import OverlapError, WallPenetrationError

        p = self.particles
        x, r = p.x, p.radius
        tol_default = self.allow_initial_overlap
        if len(p) > 1:
            pairs = cKDTree(x).query_pairs(2.0 * r.max(), output_type="ndarray")
            if pairs.size:
                i, j = pairs[:, 0], pairs[:, 1]
                overlap = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
                tol = 0.01 * np.minimum(r[i], r[j]) if tol_default is None else np.full(i.shape, tol_default)
                bad = np.flatnonzero(overlap > tol)
                if bad.size:
                    k = bad[np.argmax(overlap[bad])]
                    raise OverlapError(
                        f"{bad.size} particle pair(s) overlap at start; worst: particles {i[k]} and "
                        f"{j[k]} by {overlap[k]:.3g} m (radii {r[i[k]]:.3g}, {r[j[k]]:.3g} m). "
                        f"Move them apart or raise allow_initial_overlap")
        for wall in self.walls if len(p) else ():
            delta, _ = wall.contact(x, r)
            tol = 0.01 * r if tol_default is None else tol_default
            bad = np.flatnonzero(delta > tol)
            if bad.size:
                k = bad[np.argmax(delta[bad])]
                raise WallPenetrationError(
                    f"{bad.size} particle(s) start inside wall {wall.name or type(wall).__name__!r}; "
                    f"worst: particle {k} at {x[k]} overlaps it by {delta[k]:.3g} m "
                    f"(radius {r[k]:.3g} m). Place particles at least one radius from walls")

    def features(self) -> set[str]:
        """Names of the capabilities this description needs from a backend."""
        feats = {f"wall:{type(w).__name__}" for w in self.walls}
        # a prescribed wall motion, set on the wall itself or by a later run phase
        if any(w.motion is not None for w in self.walls) \
                or any(getattr(ph, "motions", None) for ph in getattr(self, "phases", ())):
            feats.add("wall:moving")
        if self.insertions:
            feats |= {f"insertion:{type(i.region).__name__}" for i in self.insertions}
            if any(not i.distribution.is_monodisperse for i in self.insertions):
                feats.add("insertion:size_distribution")  # more than one radius (refdem.distributions)
        if self.removals:
            feats.add("removal")
        stops = [self.stop] + [ph.stop for ph in self.phases]
        if any(st.when is not None for st in stops):
            feats.add("stop:callable")
        if any(st.at_rest for st in stops):
            feats.add("stop:at_rest")
        if any(ph.motions for ph in self.phases):
            feats.add("wall:moving")
        if self.record.contacts:
            feats.add("record:contacts")
        if self.record.energy_every:
            feats.add("record:energy")
        return feats


# --------------------------------------------------------------------------- the result
@dataclass
class SimulationResult:
    """What a backend returns.

    ``final`` maps field name to the final arrays (``ids``, ``x``, ``v``, ``omega``,
    ``radius``, ``mass``, ``material``, ``force``, ``torque``).  ``frames`` is a list of dicts
    (``t`` plus the recorded fields and ``ids``), ``energy`` a dict of arrays (``t``,
    ``kinetic_translational``, ``kinetic_rotational``, ``elastic``), all SI.
    """

    backend: str
    final: dict
    frames: list = field(default_factory=list)
    energy: dict = field(default_factory=dict)
    time: float = 0.0
    steps: int = 0
    dt: float = 0.0
    wall_time: float = 0.0
    inserted: int = 0
    removed: int = 0
    stop_reason: str = ""
    info: dict = field(default_factory=dict)

    def stacked(self, name: str) -> np.ndarray:
        """Frames of a fixed-size system stacked into one array, (n_frames, N, ...)."""
        return np.stack([f[name] for f in self.frames])

    @property
    def times(self) -> np.ndarray:
        return np.array([f["t"] for f in self.frames])
