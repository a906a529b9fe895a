"""The LIGGGHTS backend: write a deck, run the binary (optionally under mpirun), parse dumps."""
from __future__ import annotations

import functools
import os
import re
import subprocess
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from refdem.backend import BackendBase, Capabilities
from refdem.driver import Driver
from refdem.errors import BackendError, UnsupportedModelError
from refdem.simulation import Simulation, SimulationResult
from refdem.walls import RevolvedSegment
from refdem_liggghts import deck, mesh
from refdem_liggghts.session import LiggghtsSession

INSTALL_HINT = "install it with: apt-get install -y liggghts (Debian's LIGGGHTS-PUBLIC 3.8.0)"


def find_binary() -> str | None:
    """The LIGGGHTS executable: $REFDEM_LIGGGHTS, else ``liggghts`` or ``lmp_auto`` on PATH."""
    env = os.environ.get("REFDEM_LIGGGHTS")
    if env:
        return env if shutil.which(env) or Path(env).is_file() else None
    return shutil.which("liggghts") or shutil.which("lmp_auto")


def parse_dump(path: Path) -> list[dict]:
    """Frames of a LIGGGHTS ``dump custom`` text file (columns as in ``deck.DUMP_COLUMNS``)."""
    frames = []
    lines = path.read_text().splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step = int(lines[k + 1])
            n = int(lines[k + 3])
            header = lines[k + 8].split()[2:]
            block = np.loadtxt(lines[k + 9:k + 9 + n], ndmin=2) if n else np.zeros((0, len(header)))
            col = {name: block[:, j] for j, name in enumerate(header)}
            frames.append({
                "step": step, "ids": col["id"].astype(np.int64) - 1, "type": col["type"].astype(int),
                "radius": col["radius"],
                "x": np.column_stack([col["x"], col["y"], col["z"]]),
                "v": np.column_stack([col["vx"], col["vy"], col["vz"]]),
                "omega": np.column_stack([col["omegax"], col["omegay"], col["omegaz"]]),
                "force": np.column_stack([col["fx"], col["fy"], col["fz"]]),
            })
            k += 9 + n
        else:
            k += 1
    return frames


#: "Pair  time (%) = T (P)": LIGGGHTS 3.8's timing breakdown after each run (LAMMPS 2013's
#: Finish::end; fixes such as the walls, the integration and the insertion count in "Other")
_TIMING_LINE = re.compile(r"^(Pair|Neigh|Comm|Outpt|Other)\s+time \(%\) = ([0-9.eE+-]+)", re.MULTILINE)


def parse_timing(log: str) -> dict:
    """LIGGGHTS's own timing summed over every ``run`` of a log (s): ``loop`` (the "Loop
    time" lines: the time stepping, without each run's set-up) and its breakdown ``pair``,
    ``neigh``, ``comm``, ``output``, ``other`` (LIGGGHTS 3.8 prints no separate "Modify": the
    fixes — mesh walls, integration, insertion — are in ``other``)."""
    out = {"loop": sum(float(t) for t in re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs", log))}
    names = {"Pair": "pair", "Neigh": "neigh", "Comm": "comm", "Outpt": "output", "Other": "other"}
    for key in names.values():
        out[key] = 0.0
    for name, t in _TIMING_LINE.findall(log):
        out[names[name]] += float(t)
    return out


@functools.lru_cache(maxsize=None)
def _program_version(binary: str | None) -> str:
    """``liggghts -h`` prints "LIGGGHTS (Version …)" first; read once per binary (≈ 0.7 s)."""
    if binary is None:
        return "not found"
    try:
        with tempfile.TemporaryDirectory(prefix="refdem_liggghts_version_") as tmp:  # it writes a log
            out = subprocess.run([binary, "-h"], capture_output=True, text=True, timeout=30,
                                 cwd=tmp).stdout
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unknown ({exc.__class__.__name__})"
    m = re.search(r"\(Version ([^)]*)\)", out)
    return m.group(1) if m else "unknown"


class LiggghtsBackend(BackendBase):
    """``backend="liggghts"``.  ``LiggghtsBackend(mpi_ranks=2, keep_dir="run/")`` runs under
    ``mpirun -np 2`` and keeps the run folder (deck, data, log, dumps) for inspection;
    ``mesh_sector_width`` (a fraction of the smallest radius) sets how finely discs, cylinders
    and cones are cut into triangles (:func:`refdem_liggghts.mesh.facets_for`)."""

    name = "liggghts"
    typical_speed = 3.3e6  # refdem bench, 10,000 spheres, 1 rank, LIGGGHTS's loop time (README "Speed")

    def __init__(self, mpi_ranks: int = 1, keep_dir: str | os.PathLike | None = None,
                 timeout: float | None = None, mesh_sector_width: float | None = None) -> None:
        self.mesh_sector_width = mesh_sector_width  # None: refdem_liggghts.mesh.SECTOR_WIDTH
        self.mpi_ranks = int(mpi_ranks)
        self.keep_dir = keep_dir
        self.timeout = timeout

    def set_workers(self, n: int) -> None:
        self.mpi_ranks = int(n)

    @classmethod
    def program_version(cls) -> str:
        """The LIGGGHTS program's banner, e.g. ``LIGGGHTS-PUBLIC 3.8.0, compiled …`` (part of
        an experiment's content key: another build may give other numbers)."""
        return _program_version(find_binary())

    @classmethod
    def available(cls) -> tuple[bool, str]:
        if find_binary() is None:
            return False, f"the LIGGGHTS program was not found; {INSTALL_HINT}"
        return True, ""

    @classmethod
    def capabilities(cls) -> Capabilities:
        return Capabilities(
            submodels={"normal": {"hertz"}, "damping": {"restitution"}, "tangential": {"mindlin"},
                       "rolling": {"none", "cdt", "epsd"}, "cohesion": {"none", "sjkr"}},
            options={("tangential", "mindlin"): {"coulomb_force": {"total"}, "damping_when_sliding": {False},
                                                 "restore_length": {False}},
                     ("rolling", "cdt"): {"omega": {"relative"}, "normal_force": {"elastic"},
                                          "lever": {"effective"}, "wall_omega": {"particle"},
                                          "torsion": {"torque"}},
                     ("rolling", "epsd"): {"stiffness": {"secant"}, "cap_force": {"total"}}},
            features=frozenset({"wall:Plane", "wall:RevolvedSegment", "wall:moving", "insertion:Box",
                                "insertion:size_distribution",
                                "insertion:CylinderRegion", "removal", "stop:at_rest"}),
            notes="LIGGGHTS-PUBLIC 3.8.0: axis-aligned primitive planes, revolved walls as STL "
                  "meshes, moving walls (fix move/mesh; a moving plane as a rectangle mesh), "
                  "insert/rate/region with size distributions, removal, at-rest stop; its conventions "
                  "(ContactModel.liggghts()) only")

    @classmethod
    def native_model(cls, **choices):
        from refdem.contact.model import ContactModel

        return ContactModel.liggghts(**choices)

    def _extra_problems(self, sim: Simulation) -> list[str]:
        out = []
        for (a, b), props in sim.pairs.items():
            if props.restitution <= 0.05:
                out.append(f"restitution {props.restitution} for {a}–{b} (LIGGGHTS needs e > 0.05)")
        for w in sim.walls:
            n = np.abs(np.asarray(getattr(w, "normal", (0, 0, 1))))
            if not np.isclose(n.max(), 1.0, atol=1e-12):
                out.append(f"plane {w.name!r} not axis-aligned")
        return out

    def _run(self, sim: Simulation, *, seed: int, progress) -> SimulationResult:
        binary = find_binary()
        if binary is None:
            raise BackendError(f"LIGGGHTS not found; {INSTALL_HINT}")
        started = time.perf_counter()
        tmp = None
        if self.keep_dir is not None:
            run_dir = Path(self.keep_dir)
            run_dir.mkdir(parents=True, exist_ok=True)
        else:
            tmp = tempfile.TemporaryDirectory(prefix="refdem_liggghts_")
            run_dir = Path(tmp.name)
        try:
            session = LiggghtsSession(binary, run_dir, self.mpi_ranks, timeout=self.timeout)
            try:
                engine = LiggghtsEngine(sim, session, seed, self.mesh_sector_width)
                out = Driver(sim, engine, seed, progress, backend=self.name).run()
                peak_memory = session.peak_memory_bytes()
                session.close()
            except BaseException:
                session.kill()
                raise
            files_started = time.perf_counter()
            log = (run_dir / "log.liggghts").read_text() if (run_dir / "log.liggghts").exists() else ""
            # "Loop time of T on P procs for N steps": the time-stepping alone, without start-up
            timing = parse_timing(log)
            loop_time = timing["loop"]
            frames = parse_dump(run_dir / "dump.traj") if sim.record.every else []
            final_frames = parse_dump(run_dir / "dump.final")
            files_s = time.perf_counter() - files_started
        finally:
            if tmp is not None:
                tmp.cleanup()
        for fr in frames:
            fr["t"] = fr["step"] * sim.dt
        fin = final_frames[-1]
        names = np.array([m.name for m in sim.materials], dtype=object)
        dens = np.array([m.density for m in sim.materials])[fin["type"] - 1]
        mass = 4.0 / 3.0 * np.pi * fin["radius"] ** 3 * dens
        final = {"ids": fin["ids"], "x": fin["x"], "v": fin["v"], "omega": fin["omega"],
                 "radius": fin["radius"], "mass": mass, "force": fin["force"],
                 "torque": np.full_like(fin["x"], np.nan), "material": names[fin["type"] - 1]}
        if out["removed"] and not sim.removals:
            warnings.warn(f"liggghts backend: {out['removed']} particle(s) left the domain box and were "
                          "lost (the reference keeps them); bound the scene with walls or add a Removal",
                          RuntimeWarning, stacklevel=3)
        return SimulationResult(
            backend=self.name, final=final, frames=frames, time=out["step"] * sim.dt, steps=out["step"],
            dt=sim.dt, inserted=out["inserted"], removed=out["removed"], stop_reason=out["reason"],
            info={"mpi_ranks": self.mpi_ranks, "skin": sim.verlet_skin(), "loop_time": loop_time or None, "pieces": out["pieces"],
                  "peak_memory_bytes": peak_memory,
                  # where the wall time went (s): inside LIGGGHTS ("engine": its work and its
                  # answers through the pipe), refdem's driver between pieces, reading the
                  # log and dumps, and the rest (deck, start and end of the process, result)
                  "time_split_s": {**out["time_split_s"], "files": files_s,
                                   "other": max(0.0, time.perf_counter() - started - files_s
                                                - sum(out["time_split_s"].values()))},
                  "liggghts_timing_s": timing,
                  "particle_steps": out["particle_steps"],
                  "insertion_finished_at": out["insertion_finished_at"], "phases": out["phases"],
                  "run_dir": str(run_dir) if tmp is None else None})


class LiggghtsEngine:
    """LIGGGHTS behind the run driver's piece hooks (:class:`refdem.driver.PieceEngine`).

    The shared driver (:mod:`refdem.driver`) plans the pieces and applies the stop rules
    between them; this class turns each hook into LIGGGHTS commands.  Each ``run`` re-does
    LIGGGHTS's set-up, which evaluates forces once more at the same positions (contact history
    unchanged).  Removal: atoms outside the removal regions are deleted after each piece.
    """

    def __init__(self, sim: Simulation, session: LiggghtsSession, seed: int,
                 sector_width: float | None = None) -> None:
        self.sim, self.session = sim, session
        self.seed = seed
        self.sector_width = mesh.SECTOR_WIDTH if sector_width is None else float(sector_width)
        self.walls = list(sim.walls)
        # A wall's motion runs inside LIGGGHTS, its time window written into the mover's
        # velocity (deck.motion_start_commands), so it needs no piece boundary.  But the set-up
        # at the start of each ``run`` evaluates the wall forces with the mesh velocity zeroed
        # (FixMoveMesh::setup), and the first step of the piece integrates with those forces:
        # a moving wall's friction and dashpots would miss its velocity for one step per piece
        # (measured: a sphere on a sliding plate fell one step behind per piece, 5.7 % of V
        # after 18 pieces of 10 steps).  So when a wall moves, a piece that follows one with
        # nothing changed in between runs as ``run N pre no`` (no set-up, as one long run);
        # after a change — atoms deleted, an insertion stopped, a motion switched — the set-up
        # is needed (LAMMPS ``run`` documentation) and costs that step.
        self.continuous = any(deck.moves_ever(sim, w) for w in sim.walls)
        self.changed = True

    def start(self) -> int:
        setup = deck.setup_commands(self.sim, self.session.run_dir, self.seed, self.sim.record.every,
                                    self.sector_width)
        _, atoms = self.session.query(setup, deck.QUERY_STEP)
        return int(atoms)

    def advance(self, n_steps: int, insertions: list[int]) -> dict:
        values = deck.QUERY_STATE + tuple(f"$(f_ins{i}[1])" for i in insertions)
        pre = " pre no" if self.continuous and not self.changed else ""
        got = self.session.query([f"run {n_steps}{pre}"], values)
        self.changed = False
        self.last = {"step": int(got[0]), "atoms": int(got[1]), "ke": got[2], "erot": got[3],
                     "mass": got[4], "inserted": [int(c) for c in got[5:]]}
        return self.last

    def apply_removals(self) -> dict:
        ses = self.session
        _, atoms = ses.query([f"delete_atoms region outside{r} compress no"
                              for r in range(len(self.sim.removals))], deck.QUERY_STEP)
        if int(atoms) == self.last["atoms"]:
            return self.last
        self.changed = True
        # the kinetic energy must count only the particles kept: evaluate it again
        got = ses.query(["run 0 post no"], deck.QUERY_STATE)
        self.last = {**self.last, "atoms": int(got[1]), "ke": got[2], "erot": got[3], "mass": got[4]}
        return self.last

    def stop_insertion(self, index: int) -> None:
        self.session.send(f"unfix ins{index}")
        self.changed = True

    def set_walls(self, walls, t: float) -> None:
        """A run phase replaced some walls' motions at time ``t``: stop each old motion (the
        mesh stays where it is) and start the new one from the wall's present geometry."""
        commands = []
        for k, (old, new) in enumerate(zip(self.walls, walls)):
            if new.motion == old.motion:
                continue
            if not isinstance(new, RevolvedSegment) and not deck.moves_ever(self.sim, new):
                raise UnsupportedModelError(f"backend 'liggghts': wall {new.name!r} cannot start moving "
                                            f"during the run")
            if deck.wall_motion(old) is not None:
                commands += deck.motion_stop_commands(k, old.motion)
            if deck.wall_motion(new) is not None:
                commands += deck.motion_start_commands(k, new, new.motion, self.sim.dt)
        self.walls = list(walls)
        if commands:
            self.session.send(commands)
            self.changed = True

    def finish(self) -> dict:
        step, atoms = self.session.query(deck.final_commands(self.sim.record.every), deck.QUERY_STEP)
        return {"step": int(step), "atoms": int(atoms)}
