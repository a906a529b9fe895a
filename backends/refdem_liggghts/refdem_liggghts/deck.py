"""Translate a refdem :class:`~refdem.simulation.Simulation` into a LIGGGHTS input deck.

Mapping (LIGGGHTS-PUBLIC 3.8.0):

* every material is an atom type; particles carry their material's type and so do walls;
* ``youngsModulus``/``poissonsRatio`` per type and ``coefficientRestitution``,
  ``coefficientFriction``, ``coefficientRollingFriction``,
  ``coefficientRollingViscousDamping`` per type pair (``fix property/global``);
* ``pair_style gran model hertz tangential history [rolling_friction cdt|epsd]
  [limitForce on]``, the same models for ``fix wall/gran``;
* an axis-aligned :class:`~refdem.walls.Plane` becomes a primitive wall
  (``primitive type T xplane|yplane|zplane``); other walls are not translated yet;
* particles come in through ``read_data`` (positions, diameters, densities, velocities
  and spins);
* gravity with ``fix gravity``; integration with ``fix nve/sphere``;
* dumps of id, type, radius, x, v, ω and f every ``Record.every`` steps and at the end.

A rigid material (E = ∞) cannot be given to LIGGGHTS: it becomes 10⁴ × the stiffest
particle's modulus, which changes E* by about 1e-4 of itself.  LIGGGHTS also needs
``soft_particles yes`` below E = 5e6 Pa and ``hard_particles yes`` above 1e9 Pa.
"""
from __future__ import annotations

import math

import numpy as np

from refdem.errors import InvalidParameterError, UnsupportedModelError
from refdem.simulation import Simulation
from refdem.walls import Plane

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


def domain_box(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """A box that holds every particle for the whole run (``boundary f f f``), as small as
    that allows: LIGGGHTS bins the whole box, so a needlessly large one costs memory.

    Each side reaches as far as the fastest particle could travel, plus the free fall in the
    direction of gravity; a plane facing into the box bounds it on its side.
    """
    p = sim.particles
    t = sim.stop.max_time
    if sim.stop.max_steps is not None:
        t = min(t, sim.stop.max_steps * sim.dt)
    if not len(p):
        return -np.ones(3), np.ones(3)
    rmax = float(p.radius.max())
    margin = 4.0 * rmax + 1e-6
    vmax = float(np.sqrt(np.max(np.sum(p.v**2, axis=1))))
    g = np.asarray(sim.gravity, float)
    travel = vmax * t + margin
    lo = p.x.min(axis=0) - travel + np.minimum(0.5 * g * t * t, 0.0)
    hi = p.x.max(axis=0) + travel + np.maximum(0.5 * g * t * t, 0.0)
    for w in sim.walls:  # particles stay on the inner side of each plane
        if isinstance(w, Plane):
            k = int(np.argmax(np.abs(w.normal)))
            if w.normal[k] > 0:
                lo[k] = max(lo[k], w.point[k] - margin)
            else:
                hi[k] = min(hi[k], w.point[k] + margin)
    return lo, hi


def data_file(sim: Simulation) -> str:
    """``read_data`` file: box, atom types, atoms (granular style) and velocities."""
    p = sim.particles
    index = {m.name: k + 1 for k, m in enumerate(sim.materials)}
    lo, hi = domain_box(sim)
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


def input_deck(sim: Simulation, n_steps: int, dump_every: int) -> str:
    E = material_moduli(sim)
    nu = [m.poisson_ratio for m in sim.materials]
    n = len(sim.materials)
    skin = sim.skin if sim.skin is not None else 0.3 * min(r for r, _ in sim.particle_kinds())
    out = [
        "# written by refdem (refdem_liggghts.deck)",
        "atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
        "communicate single vel yes", "units si",
    ]
    if min(E) < 5e6:
        out.append("soft_particles yes")
    if max(E) > 1e9:
        out.append("hard_particles yes")
    out += [
        "read_data data.refdem",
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
    index = {m.name: k + 1 for k, m in enumerate(sim.materials)}
    for k, w in enumerate(sim.walls):
        if not isinstance(w, Plane):
            raise UnsupportedModelError(f"liggghts backend: wall type {type(w).__name__} not translated")
        out.append(f"fix wall{k} all wall/gran {model} primitive type {index[w.material.name]} "
                   f"{plane_primitive(w)} {keywords}".rstrip())
    g = np.asarray(sim.gravity, float)
    gm = float(np.linalg.norm(g))
    if gm > 0:
        d = g / gm
        out.append(f"fix grav all gravity {_fmt(gm)} vector {_fmt(d[0])} {_fmt(d[1])} {_fmt(d[2])}")
    out.append("fix integr all nve/sphere")
    cols = " ".join(DUMP_COLUMNS)
    fmt = '"' + " ".join(["%d", "%d"] + ["%.17g"] * (len(DUMP_COLUMNS) - 2)) + '"'
    if dump_every:
        out += [f"dump traj all custom {dump_every} dump.traj {cols}", f"dump_modify traj sort id format {fmt}"]
    out += ["thermo_style custom step atoms ke", f"thermo {max(n_steps // 10, 1)}",
            f"run {n_steps}"]
    if dump_every:
        out.append("undump traj")
    out += [f"dump fin all custom 1 dump.final {cols}", f"dump_modify fin sort id format {fmt}", "run 0"]
    return "\n".join(out) + "\n"
