"""The Numba backend (``backend="numba"``): the reference's physics, compiled and parallel.

Design
------
* **The rare events are the run driver's** (:mod:`refdem.driver`, shared by every backend):
  insertion (placement, rates, overflow), removal, phases, recording, progress and the stop
  rules, so this backend and the reference agree on *when* things happen by construction.
  :class:`NumbaEngine` provides only the driver's hooks.  Particle arrays live in the
  reference's :class:`~refdem.reference.state.ParticleState` (id order, float64, contiguous).
* **The hot path is compiled** (:mod:`refdem_numba.loop`): the opening kick + drift + the
  "moved more than its share of the skin?" test in one parallel kernel (each sphere's share
  grows with its speed at the build: :meth:`NumbaEngine.skin_shares`), the Verlet rebuild (cell list), the
  contact loop and the gather + closing kick.  One time step is three compiled calls and a
  few Python comparisons (≈ 20 µs), small beside the ≈ 2 ms a step takes at 10,000 particles.
* **One contact law**: :func:`refdem_numba.kernels.contact_law` composes the reference's
  own sub-model functions (:mod:`refdem.contact.pointwise`, and the scalar-kernel laws such
  as :mod:`refdem.contact.jkr`), compiled by :mod:`refdem_numba.laws`; nothing is retyped.
  ``tests/test_numba_backend.py`` proves it equal to ``ContactModel.compute``, bit for bit,
  for every sub-model and option.
* **Deterministic parallelism**: per-row then per-particle passes (see :mod:`refdem_numba.loop`),
  so results do not depend on the number of threads.
* **Compile time is reported apart**: the kernels are compiled (or loaded from Numba's
  on-disk cache, ``cache=True``) by a warm-up on a tiny scene the first time a process runs
  the backend; ``result.info["compile_s"]`` is that warm-up's time in this run (0 once warm),
  ``result.info["run_s"]`` the simulation itself.
"""
from __future__ import annotations

import importlib.util
import time

import numpy as np

from refdem.backend import BackendBase, Capabilities
from refdem.errors import UnsupportedModelError
from refdem.driver import NO_CONTACTS, Driver, check_finite
from refdem.reference.engine import MaterialTables, max_reach
from refdem.reference.neighbours import NeighbourList
from refdem.reference.state import ParticleState, StateHooks
from refdem.simulation import Simulation, SimulationResult
from refdem.walls import Plane, RevolvedSegment

INSTALL_HINT = "install it with: pip install numba"

#: particles from which NumbaBackend sorts them in space by default (NumbaEngine.reorder):
#: where the particle arrays outgrow the core's cache (2 MB L2 here holds ~20,000 spheres'
#: x, v, ω, F, T), random order costs 40 % at 50,000 particles and little at 10,000
REORDER_ABOVE = 20_000

#: the numba backend's Verlet skin when the simulation leaves it to the backend: this many
#: times Simulation.verlet_skin()'s default (0.3 × the smallest radius).  The skin decides
#: only how often the lists are rebuilt and how many non-touching rows they hold, never the
#: numbers: the touching rows, their order and so every sum are the same for any skin.
#: Measured, one thread (docs/speed/README.md): the 6 mm funnel rebuilds every 3.8 steps at
#: ×1 and every 7 at ×2, 21.4 → 14.2 s for the whole run (×3: 13.9 s); the bench bed is
#: unchanged (its next shell of neighbours lies beyond 2.6 R)
SKIN_FACTOR = 2.0

#: a sphere's share of the skin (NumbaEngine.skin_shares): what it covers in this many steps
#: at its speed at the build, between skin/2 and SKIN_SHARE_CAP × skin/2
SKIN_STEPS = 40
SKIN_SHARE_CAP = 3.0

#: particles from which the force pass is the one compiled for the run's contact model
#: (refdem_numba.loop.specialised_contact_forces: ≈ 1.6× the generic pass on the bench bed,
#: ≈ 6 s to compile once per model and machine; Numba caches it on disk), so that small
#: runs, most of the test suite's among them, never wait for it; 1,000 = the default
#: serial_below, so the 6 mm funnel (≈ 1,200 spheres) has it
SPECIALISE_ABOVE = 1_000

#: the share of the Verlet rows touching at the last step from which the specialised pass
#: runs with its law in vectorised passes (refdem_numba.loop.contact_forces_in_passes; the
#: same bits either way).  Measured (scripts/force_pass_forms.py, one thread, best of 100
#: calls on the same state): on the bench bed, every row touching, the passes take 0.85–0.87
#: of the row-by-row time at 2,000–50,000 spheres; in the 6 mm drum at 20 rpm (36 % of its
#: rows touching) and the 6 mm funnel's pour (27 %) they take 1.03 and 1.08 of it — there the
#: rows that do not touch, not the law, are most of the pass.  Compiling the passes costs
#: ≈ 25 s once per model and machine, so a run that never gets there never pays it.
PASSES_FROM_TOUCHING = 0.5

#: the threaded pass in passes as the blocked scatter (loop.build_blocks; no per-row output,
#: no gather), instead of the two-pass form (per-row output, then the per-particle gather),
#: when at most BLOCKED_MAX_CROSSING of the pair rows cross between blocks.  Measured on the
#: bench bed, two threads (docs/speed/README.md, "The blocked scatter on the law in passes"):
#: 50,000 spheres in Morton order (0.7 % crossing) 1.94–2.03 → 1.68–1.69 s; 10,000 in index
#: order (layer by layer: 21 % crossing) 0.52–0.57 → 0.84–0.89 s.  The bound lies between
#: the two; it is not tuned further.
BLOCKED_SCATTER = True
BLOCKED_MAX_CROSSING = 0.05

_special: dict = {}   # (opts codes, in passes) -> the specialised parallel force pass, per process


def specialised(opts, in_passes: bool) -> tuple:
    """The specialised force pass for the codes ``opts`` (with its law in passes or row by
    row) and the seconds it took to get (compile or load from Numba's cache; 0 once this
    process has it)."""
    from refdem_numba import loop as L

    key = (tuple(int(v) for v in opts), bool(in_passes))
    if key in _special:
        return _special[key], 0.0
    t0 = time.perf_counter()
    f = L.specialised_contact_forces(key[0], True, in_passes=key[1])
    _special[key] = f
    return f, time.perf_counter() - t0

# The sub-models this backend runs: the ones transcribed in refdem_numba.kernels
# (NATIVE; a sub-model added to the reference is not in it, so it is reported as missing
# instead of silently ignored) and every reference sub-model written as scalar kernels,
# which refdem_numba.laws compiles from the reference's own code (JKR).  The option tables
# are generated from what those sub-models declare (SubModel.options); that every declared
# value is implemented is what tests/test_numba_backend.py::test_kernels_match_reference
# proves, on every combination.
NATIVE = {"normal": {"none", "hertz"}, "damping": {"none", "restitution"},
          "tangential": {"none", "mindlin"}, "rolling": {"none", "cdt", "epsd"},
          "cohesion": {"none", "sjkr"}}


def _tables():
    from refdem.contact.submodels import REGISTRY, SLOTS
    from refdem_numba.laws import SCALAR_COHESION

    subs = {s: set(NATIVE[s]) for s in SLOTS}
    subs["cohesion"] |= set(SCALAR_COHESION)
    opts = {(s, name): {o: set(vals) for o, vals in REGISTRY[s][name].options.items()}
            for s in SLOTS for name in sorted(subs[s]) if REGISTRY[s][name].options}
    return subs, opts


SUBMODELS, OPTIONS = _tables()
FEATURES = frozenset({"wall:Plane", "wall:RevolvedSegment", "wall:moving", "insertion:Box", "insertion:CylinderRegion",
                      "insertion:size_distribution", "removal", "stop:callable", "stop:at_rest", "record:contacts",
                      "record:energy"})


def encode_model(model) -> np.ndarray:
    """The contact model as the integer codes of :data:`refdem_numba.kernels.OPT`."""
    from refdem_numba.kernels import N_OPTS, OPT, ROLL_CDT, ROLL_EPSD, ROLL_NONE
    from refdem_numba.laws import OPT_SCALAR, SCALAR_COHESION

    sm = model.submodels
    o = np.zeros(N_OPTS, np.int64)
    o[OPT["normal"]] = {"none": 0, "hertz": 1}[sm["normal"].name]
    o[OPT["damping"]] = {"none": 0, "restitution": 1}[sm["damping"].name]
    o[OPT["limit_force"]] = int(bool(sm["damping"].opts.get("limit_force", False)))
    t = sm["tangential"]
    o[OPT["tangential"]] = {"none": 0, "mindlin": 1}[t.name]
    if t.name == "mindlin":
        o[OPT["coulomb_total"]] = int(t.opts["coulomb_force"] == "total")
        o[OPT["damping_when_sliding"]] = int(bool(t.opts["damping_when_sliding"]))
        o[OPT["restore_length"]] = int(bool(t.opts["restore_length"]))
    r = sm["rolling"]
    o[OPT["rolling"]] = {"none": ROLL_NONE, "cdt": ROLL_CDT, "epsd": ROLL_EPSD}[r.name]
    if r.name == "cdt":
        o[OPT["cdt_omega_own"]] = int(r.opts["omega"] == "own")
        o[OPT["cdt_normal_total"]] = int(r.opts["normal_force"] == "total")
        o[OPT["cdt_lever_particle"]] = int(r.opts["lever"] == "particle")
        o[OPT["cdt_wall_particle"]] = int(r.opts["wall_omega"] == "particle")
        o[OPT["cdt_torsion_torque"]] = int(r.opts["torsion"] == "torque")
    if r.name == "epsd":
        o[OPT["epsd_secant"]] = int(r.opts["stiffness"] == "secant")
        o[OPT["epsd_cap_total"]] = int(r.opts["cap_force"] == "total")
    c = sm["cohesion"]
    o[OPT["cohesion"]] = {"none": 0, "sjkr": 1, **SCALAR_COHESION}[c.name]
    if c.name in SCALAR_COHESION:  # each option's value as its index in the declared tuple
        for k, (opt, allowed) in enumerate(c.options.items()):
            o[OPT_SCALAR + k] = list(allowed).index(c.opts[opt])
    o[OPT["beyond_contact"]] = int(model.beyond_contact)
    return o


def pair_table(tables: MaterialTables) -> np.ndarray:
    """Per material pair constants, (N_TAB, n_mat²): E*, G*, β and the pair coefficients.

    β = ln e/√(ln²e + π²) (paper Eq. 6) is the reference's own per-pair table
    (MaterialTables.beta), not computed per contact."""
    from refdem_numba.kernels import N_TAB_ALL, TAB, TAB_EXTRA

    n2 = tables.n * tables.n
    tab = np.zeros((N_TAB_ALL, n2))
    tab[TAB["E_star"]] = tables.E_star
    tab[TAB["G_star"]] = tables.G_star
    if tables.beta is not None:
        tab[TAB["beta"]] = tables.beta
    for name in ("friction", "rolling_friction", "rolling_damping", "cohesion_energy_density"):
        if name in tables.coef:
            tab[TAB[name]] = tables.coef[name]
    for name, row in TAB_EXTRA.items():  # sub-model-owned coefficients (PairProperties.extra)
        if name in tables.coef:
            tab[row] = tables.coef[name]
    return np.ascontiguousarray(tab)


def pack_walls(walls) -> tuple[np.ndarray, np.ndarray]:
    """Walls as (kind codes, parameter rows) for refdem_numba.loop.wall_contact: the geometry
    at rest and the motion (refdem_numba.loop's W_* columns).  Pack again when a wall's
    motion is replaced (a run phase)."""
    from refdem_numba.loop import PLANE, REVOLVED, W_MOVING, W_SPIN, W_START, W_STOP, W_VEL, WPAR

    kind = np.zeros(len(walls), np.int64)
    par = np.zeros((len(walls), WPAR))
    for k, w in enumerate(walls):
        if isinstance(w, Plane):
            kind[k] = PLANE
            par[k, 0:3] = w.point
            par[k, 3:6] = w.normal
        elif isinstance(w, RevolvedSegment):
            kind[k] = REVOLVED
            par[k, 0:3] = w.origin
            par[k, 3:6] = w.axis
            par[k, 6:9] = w._basis
            par[k, 9:13] = (w.rho0, w.z0, w.rho1, w.z1)
        else:
            raise UnsupportedModelError(f"backend 'numba' has no geometry for wall type {type(w).__name__}")
        if w.motion is not None:
            par[k, W_VEL:W_VEL + 3] = w.motion.velocity
            par[k, W_SPIN] = w.motion.angular_velocity
            par[k, W_START] = w.motion.start
            par[k, W_STOP] = w.motion.stop
            par[k, W_MOVING] = 1.0
    return kind, par


class NumbaNeighbours:
    """Verlet list (pairs + wall candidates), its history, the CSR gather index and the
    per-row buffers; the compiled counterpart of refdem.reference.neighbours.NeighbourList."""

    def __init__(self, skin: float, want_rec: bool, epsd: bool) -> None:
        from refdem_numba.loop import HIST_W, OUT_W, REC_W, no_blocks

        self.skin = float(skin)
        self.margin = 0.0  # extra candidate reach for beyond-contact laws (engine.max_reach)
        self.want_rec = want_rec
        # EPSD keeps a spring torque besides ξ; without it 3 history columns suffice
        HIST_W = HIST_W if epsd else 3
        self.widths = (HIST_W, OUT_W, REC_W)
        z = np.zeros(0, np.int64)
        self.pi, self.pj, self.ww, self.wp, self.keys = z, z, z, z, z
        self.hist = np.zeros((0, HIST_W))
        self.touch = np.zeros(0, np.uint8)
        self.out = np.zeros((0, OUT_W))
        self.rec = np.zeros((0, REC_W))
        self.rowc = np.zeros((0, 3))
        self.off = np.zeros(1, np.int64)
        self.ent = z
        # the blocked scatter of the threaded pass in passes (loop.build_blocks), and the
        # crossing rows' buffer; one empty block when the pass runs without
        self.blocks = no_blocks()
        self.buf = np.zeros((0, OUT_W))
        self.n_particles = 0
        self.two_pass_built = False
        self.x_ref = np.zeros((0, 3))
        self.lim2 = np.zeros(0)        # each sphere's share of the skin, squared (build)
        self.moving_walls: list = []             # (wall, its displacement at the last build)
        self.builds = 0
        self.n_touch = 0
        self.counted = False     # n_touch counts an evaluated step (not before the first)
        self.fused = False
        self.reordered = False   # the particles were permuted in space (NumbaEngine.reorder)

    @property
    def n_pairs(self) -> int:
        return self.pi.shape[0]

    @property
    def active(self) -> np.ndarray:
        return self.touch.astype(bool)

    @property
    def blocked(self) -> bool:
        """The last build cut the particles into blocks (the blocked scatter; build_blocks)."""
        return self.blocks[0].shape[0] > 2

    def two_pass_arrays(self) -> None:
        """The per-row output and the CSR gather index of the two-pass form (loop docstring),
        for the rows of the last build (once per build)."""
        from refdem_numba import loop as L

        if not self.two_pass_built:
            self.off, self.ent = L.build_csr(self.n_particles, self.pi, self.pj, self.wp)
            self.out = np.zeros((self.keys.shape[0], self.widths[1]))
            self.two_pass_built = True

    # the reference's rule for moving walls: rebuild once one moved more than skin/2
    walls_moved = NeighbourList.walls_moved
    remember_walls = NeighbourList.remember_walls

    def build(self, x, radius, mass, inertia, ids, wkind, wpar, k, walls=(), t=0.0, fused=False,
              shares=None, blocks=1) -> None:
        """Rebuild with the kernels ``k`` (refdem_numba.loop.PARALLEL or .SERIAL), the
        walls where they are at time t; ``fused``: the force pass until the next build is the
        one-thread scatter form of :func:`refdem_numba.loop.contact_forces`, which needs neither the
        per-row output nor the gather index.  ``shares`` (N,): each sphere's share h of the skin
        (NumbaEngine.skin_shares; default skin/2 for all): pairs are listed within
        R_i + R_j + h_i + h_j (+ the beyond-contact margin), wall contacts within h_p + skin/2
        (a moving wall's share, walls_moved), and the list holds until a sphere has moved
        more than its own h — so no contact can form unlisted.  ``blocks`` > 1: the particles
        cut into that many blocks for the threaded pass in passes (:func:`refdem_numba.loop.build_blocks`;
        the numbers do not depend on it)."""
        from refdem_numba import loop as L

        HIST_W, OUT_W, REC_W = self.widths
        N = x.shape[0]
        half = 0.5 * self.skin
        h = np.full(N, half) if shares is None else np.asarray(shares, np.float64)
        # with every share skin/2 both reaches are skin + margin to the bit, as before
        # (NeighbourList.build): halving is exact, so 2·fl(s/2 + m/2) = fl(s + m)
        pair_half = h + 0.5 * self.margin
        wall_reach = (h + half) + self.margin
        if N > 1:
            pi, pj = k.build_pairs(x, radius, pair_half, fused)   # one thread: one scan
            if self.reordered:      # index order is no longer id order (NumbaEngine.reorder)
                L.orient_by_id(pi, pj, ids)
        else:
            pi = pj = np.zeros(0, np.int64)
        ww, wp = L.build_wall_rows(x, radius, wkind, wpar, wall_reach, float(t))
        self.lim2 = h * h
        keys = L.row_keys(ids, pi, pj, ww, wp)
        rows = keys.shape[0]
        hist = np.zeros((rows, HIST_W))
        # carried contacts count as touching (a kept neck stays formed); the force pass that
        # always follows a build sets which rows touch now (and clears the history of those
        # that no longer do, as the reference's "ended" contacts)
        touch = np.zeros(rows, np.uint8)
        if self.keys.shape[0] and rows:
            k.carry_history(self.keys, self.touch, self.hist, keys, hist, touch)
        self.pi, self.pj, self.ww, self.wp, self.keys, self.hist, self.touch = pi, pj, ww, wp, keys, hist, touch
        self.fused = fused
        cut = L.build_blocks(N, pi, pj, wp, int(blocks)) if blocks > 1 and not fused else None
        if cut is not None and cut[2].shape[0] <= BLOCKED_MAX_CROSSING * pi.shape[0]:
            self.blocks = cut
            self.buf = np.zeros((cut[2].shape[0], OUT_W))
        else:                     # no blocks, or too many rows cross: the two-pass form
            self.blocks = L.no_blocks()
            self.buf = np.zeros((0, OUT_W))
        # the two-pass form's per-row output and gather index: built by the first step that
        # runs it (two_pass_arrays), never where every step is blocked or on one thread
        self.off, self.ent = np.zeros(1, np.int64), np.zeros(0, np.int64)
        self.out = np.zeros((0, OUT_W))
        self.n_particles = N
        self.two_pass_built = False
        self.rowc = k.row_constants(radius, mass, inertia, pi, pj, wp)
        self.rec = np.zeros((rows if self.want_rec else 0, REC_W))
        self.x_ref = x.copy()
        self.remember_walls(walls, t)
        self.builds += 1


# --------------------------------------------------------------------------- the engine
class NumbaEngine(StateHooks):
    """The compiled physics behind the run driver's hooks (:class:`refdem.driver.StepEngine`).

    Insertion, removal, phases, recording and the stop rules are the driver's
    (:mod:`refdem.driver`), the same code the reference runs, so both backends agree on *when*
    things happen by construction."""

    def __init__(self, sim: Simulation, serial_below: int = 1000, reorder_above: int | None = None,
                 reorder_every: int = 10) -> None:
        self.sim = sim
        self.model = sim.model
        self.tables = MaterialTables(sim, self.model.coefficients)
        self.material_names = self.tables.names
        self.state = ParticleState()
        # the Verlet skin: the simulation's own when it sets one, else SKIN_FACTOR × the default;
        # each sphere's own share of it (skin_shares) only when the backend chooses the skin: a
        # skin the simulation sets is used as the classic list, skin/2 for every sphere (the
        # reference's rebuild schedule, step for step)
        self.skin = sim.verlet_skin() if sim.skin is not None else SKIN_FACTOR * sim.verlet_skin()
        self.skin_per_sphere = sim.skin is None
        self.dt = sim.dt
        self.t = 0.0      # set by the driver
        self.step = 0
        self.serial_below = int(serial_below)
        # spatial reordering (reorder): at ≥ reorder_above particles, every reorder_every builds
        self.reorder_above = reorder_above
        self.reorder_every = max(1, int(reorder_every))
        self.reorders = 0
        self.specialise_s = 0.0
        self._special = {}     # in passes? -> the force pass compiled for this model, once needed
        rec = sim.record
        self.want_rec = bool(rec.contacts or rec.energy_every)
        self.nlist = NumbaNeighbours(self.skin, self.want_rec, self.model["rolling"].name == "epsd")
        self.nlist.margin = max_reach(sim, self.model, self.tables)
        self.opts = encode_model(self.model)
        self.pairtab = pair_table(self.tables)
        self.set_walls(sim.walls)
        self.gravity = np.ascontiguousarray(sim.gravity, dtype=np.float64)
        self.contacts = NO_CONTACTS
        self.elastic_energy = 0.0
        self.hertz = self.model["normal"].name == "hertz"

    def _kernels(self):
        """Parallel kernels, or their serial twins below ``serial_below`` particles (where
        starting threads costs more than it saves; the numbers are the same either way)."""
        from refdem_numba import loop as L

        return L.PARALLEL if len(self.state) >= self.serial_below else L.SERIAL

    # ------------------------------------------------------------------ hooks: particles and walls
    def set_walls(self, walls) -> None:
        self.walls = list(walls)
        self.wkind, self.wpar = pack_walls(self.walls)
        self.wall_mat = np.array([self.tables.index[w.material.name] for w in self.walls], dtype=np.int64)

    # ------------------------------------------------------------------ hooks: the step
    def _fused(self) -> bool:
        """The one-thread force pass (rows adding straight into both particles) when the step
        runs on one thread: below ``serial_below`` particles or with one Numba thread."""
        import numba

        return len(self.state) < self.serial_below or numba.get_num_threads() == 1

    def _blocks(self) -> int:
        """Blocks of the threaded pass in passes: one per thread where the step runs on
        threads and the pass is compiled for the model (from SPECIALISE_ABOVE particles),
        else 1 (none: the pass runs without)."""
        import numba

        if self._fused() or len(self.state) < SPECIALISE_ABOVE or not BLOCKED_SCATTER:
            return 1
        return numba.get_num_threads()

    def reorder(self) -> None:
        """Permute the particles along a Morton curve (:func:`refdem_numba.loop.morton_order`)
        so that neighbours in space are neighbours in memory.  Contact history survives: it
        is keyed by permanent ids, and pair rows keep the smaller id as i
        (:func:`refdem_numba.loop.orient_by_id`).  The physics is unchanged, but each
        particle then sums its contacts in another order, so the numbers equal the
        reference's to round-off rather than to the bit (and chaos grows that difference)."""
        from refdem_numba import loop as L

        s = self.state
        cell = 2.0 * float(s.radius.max()) + self.nlist.skin + self.nlist.margin
        perm = L.morton_order(s.x, cell)
        for f in s.FIELDS:
            setattr(s, f, np.ascontiguousarray(getattr(s, f)[perm]))
        self.nlist.reordered = True
        self.reorders += 1

    def _reorder_due(self) -> bool:
        return (self.reorder_above is not None and len(self.state) >= self.reorder_above
                and self.nlist.builds % self.reorder_every == 0)

    def skin_shares(self) -> np.ndarray | None:
        """Each sphere's share h of the skin for the next list: the distance it covers in
        SKIN_STEPS steps at its speed now, between the even share skin/2 and SKIN_SHARE_CAP
        times that.  The still bulk keeps skin/2; a falling or avalanching sphere gets more,
        so that it no longer forces a rebuild every few steps while the rest have hardly moved
        (the 6 mm funnel: 10 % of the spheres had used 69 % of their skin/2 by each rebuild,
        the median sphere 10 %).  Only how often the lists are rebuilt and how many
        non-touching rows they hold depends on it, never a number (NeighbourList.build).
        None (skin/2 for every sphere) when the simulation set the skin itself."""
        if not self.skin_per_sphere:
            return None
        h0 = 0.5 * self.skin
        v = self.state.v
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        # fmax/fmin: a speed that is not finite gets the even share (never a NaN limit, under
        # which no displacement would ever call for a rebuild)
        return np.fmin(np.fmax(speed * (self.dt * SKIN_STEPS), h0), SKIN_SHARE_CAP * h0)

    def rebuild(self) -> None:
        if self._reorder_due():
            self.reorder()
        s = self.state
        self.nlist.build(s.x, s.radius, s.mass, s.inertia, s.ids, self.wkind, self.wpar, self._kernels(),
                         self.walls, self.t, fused=self._fused(), shares=self.skin_shares(), blocks=self._blocks())

    def kick_drift(self, dt: float) -> bool:
        """Opening kick, drift and the Verlet-list test, in one compiled pass."""
        s = self.state
        moved = self._kernels().kick_drift(s.x, s.v, s.omega, s.force, s.torque, s.mass, s.inertia, dt,
                                           self.nlist.x_ref, self.nlist.lim2)
        # walls where they are at the end of this step (the driver sets t = step·Δt after the drift)
        return bool(moved) or self.nlist.walls_moved((self.step + 1) * dt)

    def forces(self, dt_hist: float, kick: bool) -> None:
        """Forces and torques at the current positions and half-step velocities, then gravity
        and with ``kick`` the closing half-kick: on one thread the rows add straight into both
        particles; on threads either the blocked scatter (the pass in passes, few rows crossing
        between the blocks: loop.contact_forces_in_passes phases 1 and 2) or the two-pass form
        (per-row output, then the per-particle gather)."""
        s, nl, rec = self.state, self.nlist, self.sim.record
        N = len(s)
        self.elastic_energy = 0.0
        self.contacts = NO_CONTACTS
        if N == 0:
            nl.n_touch = 0
            return
        want_contacts = bool(rec.contacts and rec.every and self.step % rec.every == 0)
        want_energy = bool(rec.energy_every and self.step % rec.energy_every == 0 and self.hertz)
        from refdem_numba import loop

        L = self._kernels()
        contact_forces = L.contact_forces
        if N >= SPECIALISE_ABOVE and L is loop.PARALLEL:   # compiled for this contact model
            # its law in passes where most rows touch (PASSES_FROM_TOUCHING; the last step's count)
            # (before the first step no count exists: in passes where the blocked scatter is
            # ready, so that the two-pass form's per-row output is never built for a bed that
            # touches throughout; elsewhere row by row, which compiles in seconds)
            in_passes = (nl.n_touch >= PASSES_FROM_TOUCHING * (nl.n_pairs + nl.ww.shape[0])
                         or (not nl.counted and nl.blocked))
            if in_passes not in self._special:
                self._special[in_passes], dt_compile = specialised(self.opts, in_passes)
                self.specialise_s += dt_compile
            contact_forces = self._special[in_passes]
        else:
            in_passes = False
        args = (s.x, s.v, s.omega, s.radius, s.mat, nl.rowc, nl.pi, nl.pj, nl.ww, nl.wp,
                self.wkind, self.wpar, self.wall_mat, float(self.t), self.tables.n, self.pairtab, self.opts,
                float(dt_hist), nl.hist, nl.touch)
        rest = (nl.rec, want_contacts, want_energy)
        blocked = in_passes and nl.blocked   # threads, in passes, more than one block
        if not (nl.fused or blocked):
            nl.two_pass_arrays()             # threads without blocks: per-row output, then the gather
        if blocked:
            # the blocked scatter (loop.contact_forces_in_passes): the crossing rows into nl.buf,
            # then each block into its own particles; then gravity and the kick
            n_touch = 0
            if nl.buf.shape[0]:
                n_touch = contact_forces(*args, nl.buf, *rest, False, s.force, s.torque, 1, nl.blocks)
            nl.n_touch = n_touch + contact_forces(*args, nl.buf, *rest, False, s.force, s.torque, 2, nl.blocks)
        elif in_passes:
            nl.n_touch = contact_forces(*args, nl.out, *rest, nl.fused, s.force, s.torque, 0, nl.blocks)
        else:
            # one thread (nl.fused): rows add straight into both particles; threads: per-row output
            nl.n_touch = contact_forces(*args, nl.out, *rest, nl.fused, s.force, s.torque)
        nl.counted = True
        if nl.fused or blocked:   # then gravity and the kick
            bad = L.finish_and_kick(s.mass, s.inertia, self.gravity, s.force, s.torque, s.x, s.v, s.omega,
                                    0.5 * self.dt, kick)
        else:          # then the per-particle gather and the kick (loop docstring)
            bad = L.gather_and_kick(nl.off, nl.ent, nl.touch, nl.out, s.mass, s.inertia, self.gravity,
                                    s.force, s.torque, s.x, s.v, s.omega, 0.5 * self.dt, kick)
        if bad:
            check_finite(s, self.step, self.t, self.dt)
        if want_contacts or want_energy:
            rows = np.flatnonzero(nl.touch)   # pairs in (i, j) order, then walls: the reference's order
        if want_energy:
            self.elastic_energy = float(nl.rec[rows, 6].sum())
        if want_contacts:
            P = nl.n_pairs
            pr, wr = rows[rows < P], rows[rows >= P] - P
            if nl.reordered:   # the reference's order: pairs by (id_i, id_j), walls by (wall, id)
                pr = pr[np.argsort(nl.keys[pr], kind="stable")]
                wr = wr[np.lexsort((s.ids[nl.wp[wr]], nl.ww[wr]))]
                rows = np.concatenate([pr, wr + P])
            self.contacts = {
                "i": np.concatenate([s.ids[nl.pi[pr]], s.ids[nl.wp[wr]]]),
                "j": np.concatenate([s.ids[nl.pj[pr]], -1 - nl.ww[wr]]),
                "delta": nl.rec[rows, 0].copy(), "normal_force": nl.rec[rows, 1].copy(),
                "tangential_force": nl.rec[rows, 2:5].copy(), "sliding": nl.rec[rows, 5] > 0.5}

    def run_info(self) -> dict:
        return {"neighbour_builds": self.nlist.builds, "skin": self.skin, "contacts": int(self.nlist.n_touch),
                "reorders": self.reorders, "specialise_s": self.specialise_s}


def _run(sim: Simulation, seed: int, progress, serial_below: int, reorder_above: int | None = None,
         reorder_every: int = 10) -> SimulationResult:
    engine = NumbaEngine(sim, serial_below=serial_below, reorder_above=reorder_above, reorder_every=reorder_every)
    return Driver(sim, engine, seed, progress, backend="numba").run()


# --------------------------------------------------------------------------- compile / warm-up
_warm = {"done": False, "first_compile_s": None}


def _warm_up() -> float:
    """Compile (or load from cache) every kernel by running a tiny scene through the same
    code path, once per process; returns the seconds it took (0 when already warm).

    The scene has a touching pair, a Plane and a RevolvedSegment contact, rolling, contact
    and energy recording, so every compiled function sees the argument types a real run
    passes (Numba compiles one version per type signature)."""
    if _warm["done"]:
        return 0.0
    import refdem
    from refdem.simulation import Particles, Record, StopRule

    t0 = time.perf_counter()
    soil, steel = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
    r = 0.003
    x = np.array([[0.0, 0.0, r * 0.999], [0.0, 2 * r * 0.999, r * 0.999], [0.02, 0.0, 0.5 * r]])
    sim = Simulation(
        materials=[soil, steel],
        pairs={(soil.name, soil.name): refdem.PairProperties(restitution=0.5, friction=0.5),
               (soil.name, steel.name): refdem.PairProperties(restitution=0.5, friction=0.5)},
        model=refdem.ContactModel(rolling="cdt"), particles=Particles(x=x, radius=r, material=soil.name),
        walls=[Plane(material=steel), refdem.Disc(steel, center=(0.02, 0.0, 0.0), radius=0.01)],
        stop=StopRule(max_time=1.0, max_steps=3), record=Record(every=1, contacts=True, energy_every=1),
        allow_initial_overlap=0.6 * r, check_timestep=False)
    for serial_below in (0, 10**9):  # the parallel kernels and their serial twins
        _run(sim, 0, None, serial_below)
    dt = time.perf_counter() - t0
    _warm["done"] = True
    _warm["first_compile_s"] = dt
    return dt


def _runnable_tasks() -> int | None:
    """Tasks running or ready to run on the machine now, this one included (Linux
    /proc/loadavg, the numerator of its fourth field); None where unknown."""
    try:
        with open("/proc/loadavg") as f:
            return int(f.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        return None


def free_cores(total: int) -> int:
    """Of ``total`` cores, how many no other program is using now: total − (runnable tasks
    − this one), at least 1; ``total`` where the machine does not say (not Linux).  An
    instantaneous count, so a program that starts later is not foreseen; a campaign's
    workers set one thread each and never ask."""
    running = _runnable_tasks()
    if running is None:
        return total
    return max(1, min(total, total - (running - 1)))


class NumbaBackend(BackendBase):
    """``backend="numba"``: the reference's physics compiled with Numba, parallel over threads.

    ``NumbaBackend(workers=2)`` or :meth:`set_workers` picks the thread count.  By default
    each run takes the cores no other program is using when it starts (:func:`free_cores`):
    measured at 50,000 spheres, two threads with one core busy elsewhere run at 0.61× one
    thread (docs/speed/README.md).  Results do not depend on the thread count.  Below ``serial_below``
    particles the kernels run on one thread (starting threads would cost more than it saves).

    Spatial reordering: from ``reorder_above`` particles (default :data:`REORDER_ABOVE`;
    ``None``: never) the particles are sorted along a Morton curve every ``reorder_every``
    neighbour builds (:meth:`NumbaEngine.reorder`).  Measured on the bench bed with its
    particles in random order, one thread: 1.64 → 2.92 M particle-steps/s at 50,000
    (docs/speed/README.md).  Below the threshold the run equals the reference's bit for bit;
    above it, to round-off (each particle sums its contacts in another order).

    Numba's threading layer is left to Numba (TBB where installed).  Measured on the 2-core
    development VM: starting a parallel region costs ≈ 6 µs with OpenMP against 30–120 µs
    with TBB, so ``NUMBA_THREADING_LAYER=omp`` is a few per cent faster on an idle machine;
    but when another program holds a core, OpenMP's spinning threads collapse (10,000
    particles, 2 threads: 0.5 M particle-steps/s with OpenMP, 3.4 M with TBB), so the
    robust choice stays the default.
    """

    name = "numba"
    typical_speed = 3.7e6  # refdem bench, 10,000 spheres, 1 thread (README "Speed")

    def __init__(self, workers: int | None = None, serial_below: int = 1000,
                 reorder_above: int | None = REORDER_ABOVE, reorder_every: int = 10) -> None:
        self.workers = workers
        self.serial_below = int(serial_below)
        if reorder_above is not None and int(reorder_above) < 0:
            raise ValueError(f"numba backend: reorder_above must be ≥ 0 particles or None (never), got {reorder_above}")
        if int(reorder_every) < 1:
            raise ValueError(f"numba backend: reorder_every must be ≥ 1 neighbour build, got {reorder_every}")
        self.reorder_above = None if reorder_above is None else int(reorder_above)
        self.reorder_every = int(reorder_every)

    def set_workers(self, n: int) -> None:
        """Use ``n`` threads (≤ NUMBA_NUM_THREADS, which defaults to the number of cores)."""
        import numba

        n = int(n)
        if not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"numba backend: workers must lie in 1..{numba.config.NUMBA_NUM_THREADS} "
                             f"(set NUMBA_NUM_THREADS before starting Python for more), got {n}")
        self.workers = n
        numba.set_num_threads(n)

    @classmethod
    def available(cls) -> tuple[bool, str]:
        if importlib.util.find_spec("numba") is None:
            return False, f"the numba package is not installed; {INSTALL_HINT}"
        return True, ""

    @classmethod
    def capabilities(cls) -> Capabilities:
        return Capabilities(submodels={k: set(v) for k, v in SUBMODELS.items()}, features=FEATURES,
                            options={k: {o: set(v) for o, v in d.items()} for k, d in OPTIONS.items()},
                            notes="Numba-compiled reference physics, float64, cell-list Verlet list, "
                                  "prange force loop with deterministic (thread-count independent) sums")

    def _extra_problems(self, simulation: Simulation) -> list[str]:
        # an option the reference has but this backend does not know would otherwise pass
        out = []
        for slot, sm in simulation.model.submodels.items():
            known = OPTIONS.get((slot, sm.name), {})
            for opt in sm.opts:
                if opt not in known:
                    out.append(f"{slot} model {sm.name!r} option {opt!r} (not implemented in refdem_numba)")
        return out

    def _run(self, sim: Simulation, *, seed: int, progress) -> SimulationResult:
        import numba

        if self.workers is not None:
            numba.set_num_threads(int(self.workers))
        else:   # every core that no other program is using now (threads waiting for a
            # descheduled partner run slower than one thread: docs/speed/README.md)
            numba.set_num_threads(free_cores(numba.config.NUMBA_NUM_THREADS))
        compile_s = _warm_up()
        t0 = time.perf_counter()
        result = _run(sim, seed, progress, self.serial_below, self.reorder_above, self.reorder_every)
        spec = result.info.get("specialise_s", 0.0)   # the model's own force pass, compiled mid-run
        result.info["run_s"] = time.perf_counter() - t0 - spec
        result.info["compile_s"] = compile_s + spec
        result.info["first_compile_s"] = _warm["first_compile_s"]
        result.info["threads"] = numba.get_num_threads()
        return result
