"""Translate a refdem :class:`~refdem.simulation.Simulation` into a LIGGGHTS input deck.

Mapping (LIGGGHTS-PUBLIC 3.8.0):

* every material is an atom type; particles carry their material's type and so do walls;
* ``youngsModulus``/``poissonsRatio`` per type and ``coefficientRestitution``,
  ``coefficientFriction``, ``coefficientRollingFriction``,
  ``coefficientRollingViscousDamping`` per type pair (``fix property/global``);
* ``pair_style gran model hertz tangential history [rolling_friction cdt|epsd]
  [limitForce on]``, the same models for ``fix wall/gran``;
* an axis-aligned :class:`~refdem.walls.Plane` becomes a primitive wall
  (``primitive type T xplane|yplane|zplane``); a :class:`~refdem.walls.RevolvedSegment`
  (disc, cylinder, cone) a generated STL mesh (:mod:`refdem_liggghts.mesh`; ``fix
  mesh/surface`` + one ``fix wall/gran ... mesh``); tilted planes are refused;
* given particles come in through ``read_data`` (positions, diameters, densities,
  velocities and spins); an :class:`~refdem.simulation.Insertion` becomes ``fix
  insert/rate/region`` with a ``particletemplate/sphere`` and a one-kind
  ``particledistribution/discrete``; a :class:`~refdem.simulation.Removal` a ``side out``
  region whose atoms are deleted between pieces of the run (and the box its bounding box);
* gravity with ``fix gravity``; integration with ``fix nve/sphere``;
* dumps of id, type, radius, x, v, ω and f every ``Record.every`` steps and at the end.

The stop rules are not written in LIGGGHTS's script language: the backend runs the
simulation in pieces and applies the rules shared with the reference between them
(:mod:`refdem_liggghts.backend`).

A rigid material (E = ∞) cannot be given to LIGGGHTS: it becomes 10⁴ × the stiffest
particle's modulus, which changes E* by about 1e-4 of itself.  LIGGGHTS also needs
``soft_particles yes`` below E = 5e6 Pa and ``hard_particles yes`` above 1e9 Pa.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from refdem.errors import InvalidParameterError, UnsupportedModelError
from refdem.regions import Box, CylinderRegion
from refdem.simulation import Simulation
from refdem.walls import Plane, RevolvedSegment
from refdem_liggghts import mesh

DUMP_COLUMNS = ("id", "type", "radius", "x", "y", "z", "vx", "vy", "vz",
                "omegax", "omegay", "omegaz", "fx", "fy", "fz")
RIGID_FACTOR = 1e4


def _fmt(v: float) -> str:
    return repr(float(v))


def material_moduli(sim: Simulation) -> list[float]:
    finite = [m.youngs_modulus for m in sim.materials if math.isfinite(m.youngs_modulus)]
    stiff = max(finite) if finite else 1e9
    return [m.youngs_modulus if math.isfinite(m.youngs_modulus) else RIGID_FACTOR * stiff
            for m in sim.materials]


def _pair_matrix(sim: Simulation, field: str, fallback: float) -> list[float]:
    names = [m.name for m in sim.materials]
    out = []
    for a in names:
        for b in names:
            try:
                out.append(getattr(sim.pairs[(a, b)], field))
            except InvalidParameterError:
                out.append(fallback)  # a pair that never meets (wall–wall)
    return out


def gran_model_args(sim: Simulation) -> tuple[str, str]:
    """(model words, keyword words): pair_style takes both in a row; fix wall/gran takes the
    keywords only after the wall's own arguments."""
    m = sim.model
    words = ["model", "hertz", "tangential", "history"]
    rolling = m["rolling"].name
    if m["cohesion"].name == "sjkr":
        words += ["cohesion", "sjkr"]
    if rolling in ("cdt", "epsd"):
        words += ["rolling_friction", rolling]
    keywords = ["limitForce", "on"] if m["damping"].opts.get("limit_force") else []
    return " ".join(words), " ".join(keywords)


def plane_primitive(wall: Plane) -> str:
    n = np.asarray(wall.normal)
    k = int(np.argmax(np.abs(n)))
    if not np.isclose(abs(n[k]), 1.0, atol=1e-12):
        raise UnsupportedModelError(
            f"liggghts backend: plane {wall.name!r} is not axis-aligned (normal {n}); only "
            "xplane/yplane/zplane primitives are translated")
    return f"{'xyz'[k]}plane {_fmt(wall.point[k])}"


def liggghts_seeds(seed: int, k: int) -> list[int]:
    """``k`` distinct primes above 10000 for LIGGGHTS's random generators (it rejects other
    seeds), a fixed function of refdem's ``seed`` so that a seed always gives the same run."""
    def is_prime(p):
        if p % 2 == 0:
            return False
        f = 3
        while f * f <= p:
            if p % f == 0:
                return False
            f += 2
        return True

    out, p = [], 10007 + 104729 * (int(seed) % 10007)
    while len(out) < k:
        if is_prime(p):
            out.append(p)
        p += 1
    return out


def _run_time(sim: Simulation) -> float:
    t = sim.stop.max_time
    if sim.stop.max_steps is not None:
        t = min(t, sim.stop.max_steps * sim.dt)
    return t


def radius_range(sim: Simulation) -> tuple[float, float]:
    """(smallest, largest) radius, m, of every particle that can appear: the given ones and,
    for each insertion, its size distribution's bounds (``Insertion.distribution``) or its
    one radius.  The mesh fineness and the skin follow the smallest, the domain margin
    and the neighbour bins the largest."""
    radii = [float(r) for r in sim.particles.radius]
    for ins in sim.insertions:
        dist = getattr(ins, "distribution", None)
        if dist is not None:
            radii += [float(dist.min_radius), float(dist.max_radius)]
        else:
            radii.append(float(ins.radius))
    if not radii:
        raise InvalidParameterError("the simulation has no particles and no insertion")
    return min(radii), max(radii)


def _largest_radius(sim: Simulation) -> float:
    return radius_range(sim)[1]


def domain_box(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """A box that holds every particle for the whole run (``boundary f f f``), as small as
    that allows: LIGGGHTS bins the whole box, so a needlessly large one costs memory.

    With removals, particles live inside the removal regions (``keep``), so their bounding
    box, with the walls, is the domain: a particle leaving the box is lost there, which is
    the removal a little earlier.  Without removals, each side reaches as far as the fastest
    particle (given or inserted) could travel, plus the free fall along gravity.  Either way a
    plane facing into the box bounds it on its side.
    """
    rmax = _largest_radius(sim)
    skin = sim.verlet_skin()
    margin = 4.0 * rmax + skin + 1e-6
    p = sim.particles
    boxes = []  # (lo, hi) of everything that must lie inside
    t_end = _run_time(sim)
    for w in sim.walls:
        # a moving wall's meshes must stay inside the box (LIGGGHTS stops with an error when
        # mesh elements leave a fixed boundary): its place at the start and at the run's end
        for b in (w.bounds(), w.at_time(t_end).bounds() if wall_motion(w) else None):
            if b is not None:
                boxes.append(b)
    if sim.removals:
        boxes += [rem.keep.bounds() for rem in sim.removals]
    else:
        t = _run_time(sim)
        speeds = [float(np.sqrt(np.max(np.sum(p.v**2, axis=1))))] if len(p) else []
        speeds += [float(np.linalg.norm(ins.velocity)) for ins in sim.insertions]
        vmax = max(speeds, default=0.0)
        g = np.asarray(sim.gravity, float)
        reach = vmax * t
        fall_lo, fall_hi = np.minimum(0.5 * g * t * t, 0.0), np.maximum(0.5 * g * t * t, 0.0)
        sources = [(p.x.min(axis=0), p.x.max(axis=0))] if len(p) else []
        sources += [ins.region.bounds() for ins in sim.insertions]
        boxes += [(lo - reach + fall_lo, hi + reach + fall_hi) for lo, hi in sources]
    if not boxes:
        return -np.ones(3), np.ones(3)
    lo = np.min([b[0] for b in boxes], axis=0) - margin
    hi = np.max([b[1] for b in boxes], axis=0) + margin
    for w in sim.walls:  # particles stay on the inner side of each plane
        if isinstance(w, Plane):
            k = int(np.argmax(np.abs(w.normal)))
            ends = (w.point[k],)  # where it starts, and where it ends if it moves
            if wall_motion(w):
                ends += (w.at_time(t_end).point[k],)
            if w.normal[k] > 0:
                lo[k] = max(lo[k], min(ends) - margin)
            else:
                hi[k] = min(hi[k], max(ends) + margin)
    for w in sim.walls:  # a moving plane's rectangle slides in its plane: room for the slide
        if isinstance(w, Plane) and wall_motion(w):
            d = np.abs(w.displacement(t_end))
            k = int(np.argmax(np.abs(w.normal)))
            for j in range(3):
                if j != k:
                    lo[j] -= d[j]
                    hi[j] += d[j]
    return lo, hi


#: the most neighbour bins a domain may need before the backend refuses it (~ GBs of memory)
MAX_BINS = 2e7


def check_domain(sim: Simulation, lo: np.ndarray, hi: np.ndarray) -> None:
    """Refuse a domain LIGGGHTS would need gigabytes to bin (an unbounded fall, say)."""
    rmax = _largest_radius(sim)
    skin = sim.verlet_skin()
    bins = float(np.prod(np.maximum((hi - lo) / (2.0 * rmax + skin), 1.0)))
    if bins > MAX_BINS:
        raise UnsupportedModelError(
            f"liggghts backend: the domain {lo} – {hi} m would need {bins:.3g} neighbour bins; "
            "particles can travel too far (long fall without walls). Add walls or a Removal region")


def data_file(sim: Simulation, lo: np.ndarray, hi: np.ndarray) -> str:
    """``read_data`` file: box, atom types, atoms (granular style) and velocities."""
    p = sim.particles
    index = {m.name: k + 1 for k, m in enumerate(sim.materials)}
    lines = ["refdem particles", "", f"{len(p)} atoms", f"{len(sim.materials)} atom types", ""]
    for k, ax in enumerate("xyz"):
        lines.append(f"{_fmt(lo[k])} {_fmt(hi[k])} {ax}lo {ax}hi")
    if len(p):
        lines += ["", "Atoms", ""]
        dens = {m.name: m.density for m in sim.materials}
        for i in range(len(p)):
            mat = p.material[i]
            lines.append(f"{i + 1} {index[mat]} {_fmt(2 * p.radius[i])} {_fmt(dens[mat])} "
                         f"{_fmt(p.x[i, 0])} {_fmt(p.x[i, 1])} {_fmt(p.x[i, 2])}")
        lines += ["", "Velocities", ""]
        for i in range(len(p)):
            v, w = p.v[i], p.omega[i]
            lines.append(f"{i + 1} {_fmt(v[0])} {_fmt(v[1])} {_fmt(v[2])} {_fmt(w[0])} {_fmt(w[1])} {_fmt(w[2])}")
    return "\n".join(lines) + "\n"


def region_command(name: str, region, side_out: bool = False) -> str:
    """``region`` command for a refdem region (``side out``: everything outside it)."""
    side = " side out" if side_out else ""
    if isinstance(region, Box):
        lo, hi = region.lo, region.hi
        return (f"region {name} block {_fmt(lo[0])} {_fmt(hi[0])} {_fmt(lo[1])} {_fmt(hi[1])} "
                f"{_fmt(lo[2])} {_fmt(hi[2])}{side} units box")
    if isinstance(region, CylinderRegion):
        c = region.center
        return (f"region {name} cylinder z {_fmt(c[0])} {_fmt(c[1])} {_fmt(region.radius)} "
                f"{_fmt(region.z_lo)} {_fmt(region.z_hi)}{side} units box")
    raise UnsupportedModelError(f"liggghts backend: region {type(region).__name__} not translated")


def wall_commands(sim: Simulation, run_dir: Path, model: str, keywords: str,
                  sector_width: float = mesh.SECTOR_WIDTH, box=None) -> list[str]:
    """Primitive planes, and STL meshes (written into ``run_dir``) for revolved walls and
    moving planes; then ``fix move/mesh`` for the walls that move (their windows inside).

    Wall k's mesh is ``mesh{k}``.  A plane at rest is a primitive wall; a moving plane is
    a rectangle mesh (two triangles, :func:`plane_rectangle`) spanning the domain ``box``
    (``(lo, hi)`` from :func:`domain_box`), because LIGGGHTS moves only meshes (``fix
    move/mesh``); its primitive ``shear`` keyword gives a surface velocity along one axis
    but can neither be switched off without deleting the wall (and its contact history) nor
    move the plane along its normal.
    """
    index = {m.name: k + 1 for k, m in enumerate(sim.materials)}
    out, meshes = [], []
    r_min = radius_range(sim)[0]
    for k, w in enumerate(sim.walls):
        name = f"mesh{k}"
        if isinstance(w, Plane) and not moves_ever(sim, w):
            out.append(f"fix wall{k} all wall/gran {model} primitive type {index[w.material.name]} "
                       f"{plane_primitive(w)} {keywords}".rstrip())
            continue
        if isinstance(w, Plane):
            plane_primitive(w)  # refuses a tilted plane by name
            if box is None:
                raise InvalidParameterError("wall_commands: a moving plane needs the domain box")
            tris = plane_rectangle(w, box[0], box[1], _run_time(sim))
            curvature = f"{mesh.DEFAULT_CURVATURE_DEG:.6g}"
        elif isinstance(w, RevolvedSegment):
            n = mesh.facets_for(w, r_min, sector_width)
            tris = mesh.revolved_triangles(w, n)
            curvature = f"{mesh.curvature_deg(w, n, tris):.6g}"
        else:
            raise UnsupportedModelError(f"liggghts backend: wall type {type(w).__name__} not translated")
        (run_dir / f"{name}.stl").write_text(mesh.stl_text(w.name or name, tris))
        out.append(f"fix {name} all mesh/surface file {name}.stl type {index[w.material.name]} "
                   f"curvature {curvature}")
        meshes.append(name)
    if meshes:
        out.append(f"fix meshwalls all wall/gran {model} mesh n_meshes {len(meshes)} meshes "
                   f"{' '.join(meshes)} {keywords}".rstrip())
    for k, w in enumerate(sim.walls):
        m = wall_motion(w)
        if m is not None:
            out += motion_start_commands(k, w, m, sim.dt)
    return out


# ---------------------------------------------------------------------------- moving walls
#
# LIGGGHTS moves a mesh with ``fix move/mesh`` (src/fix_move_mesh.cpp): each step, in
# ``initial_integrate`` (before the forces), the movers displace the nodes by V·dt
# (``linear``, mesh_mover_linear.cpp) or turn them by Ω·dt about an axis (``rotate``,
# mesh_mover_rotation.cpp, right-hand rule about ``axis``, Ω = 2π/period), and store the
# nodes' velocities (V, Ω â × (node − origin)) in the mesh property ``v``.  ``fix wall/gran``
# interpolates ``v`` at the contact point (barycentric coordinates of the triangle,
# fix_wall_gran.cpp ``post_force_mesh``) and passes it to the contact model as the wall's
# velocity, so the normal and tangential dashpots, the tangential spring and the rolling
# model see the wall's surface velocity.  ``unfix`` sets ``v`` back to zero and leaves the
# nodes where they are, which is how a motion stops.
#
# LIGGGHTS has no time window, so the window is written into the velocity: the movers
# ``linear/variable`` and ``rotate/variable`` take V and Ω from equal-style variables,
# evaluated every step, and step k moves the mesh by V·dt·f_k, with f_k the fraction of the
# step's interval (t_{k−1}, t_k] inside [start, stop):
#
#     f_k = c(k − start/dt) − c(k − stop/dt),   c(u) = clip(u, 0, 1).
#
# So after step k the wall has moved V · clip(t_k − start, 0, stop − start), the reference's
# ``WallMotion.displacement(t_k)`` to round-off, whatever the window's alignment with the
# steps, and the run needs no piece boundary at the window's edges (each ``run`` re-does the
# set-up, see backend._Driver).  The mesh velocity the contacts see is V f_k: V inside the
# window, partial in the steps that straddle an edge, 0 outside.  Superposed movers act in
# order, the later ones in the frame carried by the earlier (doc/fix_move_mesh.txt): the
# translation comes first, so the spin axis travels with the wall; they are deleted in
# reverse order, as LIGGGHTS requires.


def wall_motion(wall):
    """The wall's :class:`~refdem.kinematics.WallMotion`, or None when it stays at rest
    (a motion with neither velocity nor spin counts as rest)."""
    m = getattr(wall, "motion", None)
    if m is None or (not any(m.velocity) and m.angular_velocity == 0.0):
        return None
    return m


def moves_ever(sim: Simulation, wall) -> bool:
    """Whether ``wall`` moves in this run: by its own motion, or by a run phase naming it
    (``Simulation.phases``, ``Phase.motions`` keyed by wall name).  Such a plane must be a
    mesh from the start, since only meshes move.  The domain box covers a wall's own motion
    (:func:`domain_box`), not a phase's, whose length the deck cannot know."""
    if wall_motion(wall) is not None:
        return True
    return any(wall.name in (getattr(ph, "motions", None) or {}) for ph in getattr(sim, "phases", None) or ())


def window_fraction(motion, dt: float) -> str:
    """LIGGGHTS formula (equal-style variable) of the fraction f_k of step ``step``'s
    interval inside the motion's window (see the note above)."""
    def clip(a: float) -> str:  # c(step − a); LIGGGHTS's formulas have no min()/max()
        return f"((step-{a!r})*(step>{a!r})*(step<{a + 1.0!r})+(step>={a + 1.0!r}))"

    f = clip(motion.start / dt)
    if math.isfinite(motion.stop):
        f = f"({f}-{clip(motion.stop / dt)})"
    return f


def motion_start_commands(k: int, wall, motion, dt: float) -> list[str]:
    """Commands that move wall ``k``'s mesh ``mesh{k}`` with ``motion`` during its window
    (``motion.start``–``motion.stop``, absolute simulation times, s; ``dt`` the time step, s).

    They may be sent at set-up or between pieces of a run (a run phase that changes the
    motion: send :func:`motion_stop_commands` for the old motion first).  ``wall`` must be
    the wall's geometry where it is when they are sent (``wall.at_time(t)``): the spin axis
    goes through its ``origin`` along its ``axis``.  Variables ``mv{k}x/y/z`` and ``om{k}``
    hold the velocity; fixes ``move{k}`` (translation) and ``spin{k}`` (spin about the
    wall's axis, right-hand rule, as Ω in rad/s).  A Plane may only translate.
    """
    out = []
    f = window_fraction(motion, dt)
    v = motion.velocity
    if any(v):
        for c, name in enumerate("xyz"):
            out.append(f"variable mv{k}{name} equal {_fmt(v[c])}*{f}" if v[c] else f"variable mv{k}{name} equal 0.0")
        out.append(f"fix move{k} all move/mesh mesh mesh{k} linear/variable v_mv{k}x v_mv{k}y v_mv{k}z")
    w = motion.angular_velocity
    if w != 0.0:
        if not isinstance(wall, RevolvedSegment):
            raise UnsupportedModelError(
                f"liggghts backend: wall {wall.name!r} ({type(wall).__name__}) cannot spin; only a "
                "RevolvedSegment (disc, cylinder, cone) spins about its own axis")
        o, a = np.asarray(wall.origin, float), np.asarray(wall.axis, float)
        out += [f"variable om{k} equal {_fmt(w)}*{f}",
                f"fix spin{k} all move/mesh mesh mesh{k} rotate/variable origin {_fmt(o[0])} {_fmt(o[1])} "
                f"{_fmt(o[2])} axis {_fmt(a[0])} {_fmt(a[1])} {_fmt(a[2])} omega v_om{k}"]
    return out


def motion_stop_commands(k: int, motion) -> list[str]:
    """Commands that end wall ``k``'s ``motion`` now (started by :func:`motion_start_commands`),
    whatever its window says: its fixes deleted in reverse order; the mesh stays where it
    is, its velocity set to zero (``FixMoveMesh::pre_delete``)."""
    out = []
    if motion.angular_velocity != 0.0:
        out.append(f"unfix spin{k}")
    if any(motion.velocity):
        out.append(f"unfix move{k}")
    return out


def plane_rectangle(wall: Plane, lo: np.ndarray, hi: np.ndarray, t_end: float) -> np.ndarray:
    """Two triangles (2, 3, 3) standing for a moving axis-aligned ``wall`` in the box
    lo–hi: a rectangle that covers the box's cross-section wherever the plane's in-plane
    slide (its displacement by ``t_end``) takes it, and stays inside the box (which
    :func:`domain_box` widened by that slide)."""
    k = int(np.argmax(np.abs(wall.normal)))
    d = wall.displacement(t_end)
    inset = 1e-6 * float(np.max(hi - lo))
    a_lo, a_hi = lo.astype(float).copy(), hi.astype(float).copy()
    for j in range(3):  # it starts at the end opposite to its slide: [lo, hi − d] or [lo − d, hi]
        if j != k:
            a_lo[j] = lo[j] + max(-d[j], 0.0) + inset
            a_hi[j] = hi[j] - max(d[j], 0.0) - inset
    i, j = [c for c in range(3) if c != k]
    corners = []
    for u, v in ((a_lo[i], a_lo[j]), (a_hi[i], a_lo[j]), (a_hi[i], a_hi[j]), (a_lo[i], a_hi[j])):
        p = np.empty(3)
        p[k], p[i], p[j] = wall.point[k], u, v
        corners.append(p)
    c = np.array(corners)
    return np.stack([c[[0, 1, 2]], c[[0, 2, 3]]])


#: size classes LIGGGHTS gets for a continuous size distribution (one template each)
N_CLASSES = 20


def size_classes(ins, n: int = N_CLASSES) -> tuple[np.ndarray, np.ndarray]:
    """(radii, number fractions) LIGGGHTS inserts for ``ins``.

    One radius: itself.  Discrete sizes (``DiscreteSizes``): its classes, exactly
    (``SizeDistribution.classes()``).  A continuous distribution (uniform, sieve curve):
    ``n`` classes of equal number fraction 1/n, class i at the radius where the number CDF
    reaches (i + ½)/n (found by bisection on ``dist.cdf``), so that the staircase LIGGGHTS
    draws from is never more than 1/(2n) from the true CDF (the Kolmogorov–Smirnov
    distance of the approximation itself).
    """
    from refdem.distributions import DiscreteSizes

    dist = ins.distribution
    if dist.is_monodisperse:
        return np.array([dist.min_radius]), np.array([1.0])
    if isinstance(dist, DiscreteSizes):
        radii, fractions = dist.classes()
        keep = np.asarray(fractions) > 0
        return np.asarray(radii, float)[keep], np.asarray(fractions, float)[keep]
    target = (np.arange(n) + 0.5) / n
    lo, hi = np.full(n, float(dist.min_radius)), np.full(n, float(dist.max_radius))
    for _ in range(60):  # bisection: the interval shrinks 2^60-fold
        mid = 0.5 * (lo + hi)
        below = np.asarray(dist.cdf(mid)) < target
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi), np.full(n, 1.0 / n)


def insertion_commands(sim: Simulation, seeds: list[int]) -> list[str]:
    """One ``fix insert/rate/region`` per :class:`~refdem.simulation.Insertion` (ids ins0, …).

    The rate and the insertion interval are the reference's (``Insertion.interval_for``);
    LIGGGHTS then places ``rate × interval`` particles per insertion at random without
    overlap (``overlapcheck yes``, ``maxattempt``) wholly inside the region (``all_in yes``).

    Sizes: one ``particletemplate/sphere`` per size class (:func:`size_classes`) and one
    ``particledistribution/discrete/numberbased`` over them.  LIGGGHTS-PUBLIC 3.8.0 reads the
    weights of plain ``particledistribution/discrete`` (alias ``.../massbased``) as mass
    fractions and converts them to number fractions by dividing by each template's expected
    mass (src/fix_particledistribution_discrete.cpp); the ``numberbased`` style takes number
    fractions as they are, which is what ``SizeDistribution.classes()`` gives, so no conversion
    is made here.  Each insertion then draws ``int(n w_i + u)`` particles of class i (u
    uniform in [0, 1)), largest first.  ``seeds`` holds three per insertion (template,
    distribution, insertion: the first class uses the template seed), then one more per
    further size class.
    """
    index = {m.name: k + 1 for k, m in enumerate(sim.materials)}
    out = []
    t_run = _run_time(sim)
    extra = 3 * len(sim.insertions)
    for k, ins in enumerate(sim.insertions):
        s_tmpl, s_dist, s_ins = seeds[3 * k:3 * k + 3]
        every = max(1, int(round(ins.interval_for(sim.gravity, sim.dt) / sim.dt)))
        if ins.total is not None:
            n = int(ins.total)
        else:  # LIGGGHTS wants a count; the run ends before this many are due
            n = int(math.ceil(ins.rate * (min(ins.stop_time, t_run) - ins.start_time))) + 1
        v = ins.velocity
        start = max(int(math.ceil(ins.start_time / sim.dt - 1e-9)), 1)
        density = _fmt(sim.material(ins.material).density)
        radii, fractions = size_classes(ins)
        if len(radii) == 1:
            out += [
                f"fix tmpl{k} all particletemplate/sphere {s_tmpl} atom_type {index[ins.material]} "
                f"density constant {density} radius constant {_fmt(radii[0])}",
                f"fix dist{k} all particledistribution/discrete {s_dist} 1 tmpl{k} 1.0",
            ]
        else:
            names = []
            for c, r in enumerate(radii):
                name = f"tmpl{k}_{c}"
                seed_c = s_tmpl if c == 0 else seeds[extra]
                extra += 0 if c == 0 else 1
                out.append(f"fix {name} all particletemplate/sphere {seed_c} atom_type {index[ins.material]} "
                           f"density constant {density} radius constant {_fmt(r)}")
                names.append(name)
            out.append(f"fix dist{k} all particledistribution/discrete/numberbased {s_dist} {len(names)} "
                       + " ".join(f"{nm} {_fmt(f)}" for nm, f in zip(names, fractions)))
        out += [
            region_command(f"insreg{k}", ins.region),
            f"fix ins{k} all insert/rate/region seed {s_ins} distributiontemplate dist{k} "
            f"nparticles {n} particlerate {_fmt(ins.rate)} insert_every {every} start {start} "
            f"overlapcheck yes maxattempt {int(ins.max_attempts)} all_in yes "
            f"vel constant {_fmt(v[0])} {_fmt(v[1])} {_fmt(v[2])} region insreg{k}",
        ]
    return out


def n_seeds(sim: Simulation) -> int:
    """How many LIGGGHTS seeds :func:`insertion_commands` needs."""
    return sum(2 + len(size_classes(ins)[0]) for ins in sim.insertions)


#: LIGGGHTS variables the backend reads back between pieces of a run
QUERY_STEP = ("${refdem_step}", "${refdem_atoms}")
QUERY_STATE = QUERY_STEP + ("${refdem_ke}", "${refdem_erot}", "${refdem_mass}")


def setup_commands(sim: Simulation, run_dir: Path, seed: int, dump_every: int,
                   sector_width: float = mesh.SECTOR_WIDTH) -> list[str]:
    """Everything before the first ``run``; writes the data file and meshes into ``run_dir``."""
    E = material_moduli(sim)
    nu = [m.poisson_ratio for m in sim.materials]
    n = len(sim.materials)
    skin = sim.verlet_skin()
    lo, hi = domain_box(sim)
    check_domain(sim, lo, hi)
    out = [
        "atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
        "communicate single vel yes", "units si",
    ]
    if min(E) < 5e6:
        out.append("soft_particles yes")
    if max(E) > 1e9:
        out.append("hard_particles yes")
    if len(sim.particles):
        (run_dir / "data.refdem").write_text(data_file(sim, lo, hi))
        out.append("read_data data.refdem")
    else:
        out += [f"region domain block {_fmt(lo[0])} {_fmt(hi[0])} {_fmt(lo[1])} {_fmt(hi[1])} "
                f"{_fmt(lo[2])} {_fmt(hi[2])} units box", f"create_box {n} domain"]
    out += [
        f"neighbor {_fmt(skin)} bin", "neigh_modify delay 0",
        f"fix m1 all property/global youngsModulus peratomtype {' '.join(map(_fmt, E))}",
        f"fix m2 all property/global poissonsRatio peratomtype {' '.join(map(_fmt, nu))}",
        f"fix m3 all property/global coefficientRestitution peratomtypepair {n} "
        + " ".join(map(_fmt, _pair_matrix(sim, "restitution", 0.5))),
        f"fix m4 all property/global coefficientFriction peratomtypepair {n} "
        + " ".join(map(_fmt, _pair_matrix(sim, "friction", 0.5))),
    ]
    rolling = sim.model["rolling"].name
    if rolling in ("cdt", "epsd"):
        out.append(f"fix m5 all property/global coefficientRollingFriction peratomtypepair {n} "
                   + " ".join(map(_fmt, _pair_matrix(sim, "rolling_friction", 0.0))))
    if rolling == "epsd":
        out.append(f"fix m6 all property/global coefficientRollingViscousDamping peratomtypepair {n} "
                   + " ".join(map(_fmt, _pair_matrix(sim, "rolling_damping", 0.0))))
    if sim.model["cohesion"].name == "sjkr":
        out.append(f"fix m7 all property/global cohesionEnergyDensity peratomtypepair {n} "
                   + " ".join(map(_fmt, _pair_matrix(sim, "cohesion_energy_density", 0.0))))
    model, keywords = gran_model_args(sim)
    out += [f"pair_style gran {model} {keywords}".rstrip(), "pair_coeff * *", f"timestep {_fmt(sim.dt)}"]
    out += wall_commands(sim, run_dir, model, keywords, sector_width, box=(lo, hi))
    g = np.asarray(sim.gravity, float)
    gm = float(np.linalg.norm(g))
    if gm > 0:
        d = g / gm
        out.append(f"fix grav all gravity {_fmt(gm)} vector {_fmt(d[0])} {_fmt(d[1])} {_fmt(d[2])}")
    out.append("fix integr all nve/sphere")
    out += insertion_commands(sim, liggghts_seeds(seed, n_seeds(sim)))
    for k, rem in enumerate(sim.removals):
        out.append(region_command(f"outside{k}", rem.keep, side_out=True))
    out += [
        "compute refdem_rot all erotate/sphere",
        "thermo_style custom step atoms ke c_refdem_rot",
        # lost ignore: with removals the box is the removal regions' bounding box (domain_box)
        "thermo_modify lost ignore norm no",
        "thermo 100000000",  # thermo prints at each run's end, which the queries need
        "variable refdem_step equal step", "variable refdem_atoms equal atoms",
        "variable refdem_ke equal ke", "variable refdem_erot equal c_refdem_rot",
        # total particle mass (LAMMPS group function mass(group)), for StopRule.rms_speed
        "variable refdem_mass equal mass(all)",
    ]
    if dump_every:
        out += [f"dump traj all custom {dump_every} dump.traj {' '.join(DUMP_COLUMNS)}",
                f"dump_modify traj sort id format {DUMP_FORMAT}"]
    return out


DUMP_FORMAT = '"' + " ".join(["%d", "%d"] + ["%.17g"] * (len(DUMP_COLUMNS) - 2)) + '"'


def final_commands(dump_every: int) -> list[str]:
    """Dump the final state (``run 0`` writes a dump at its set-up)."""
    out = ["undump traj"] if dump_every else []
    return out + [f"dump fin all custom 1 dump.final {' '.join(DUMP_COLUMNS)}",
                  f"dump_modify fin sort id format {DUMP_FORMAT}", "run 0", "undump fin"]
