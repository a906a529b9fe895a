"""The LIGGGHTS backend: write a deck, run the binary (optionally under mpirun), parse dumps."""
from __future__ import annotations

import functools
import os
import re
import subprocess
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from refdem.backend import BackendBase, Capabilities
from refdem.errors import BackendError
from refdem.progress import Progress
from refdem.simulation import OverflowMonitor, Simulation, SimulationResult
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
                                          "lever": {"effective"}},
                     ("rolling", "epsd"): {"stiffness": {"secant"}, "cap_force": {"total"}}},
            features=frozenset({"wall:Plane", "wall:RevolvedSegment", "insertion:Box",
                                "insertion:CylinderRegion", "removal", "stop:at_rest"}),
            notes="LIGGGHTS-PUBLIC 3.8.0: axis-aligned primitive planes, revolved walls as STL "
                  "meshes, insert/rate/region, removal, at-rest stop; its conventions "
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
                out = _Driver(sim, session, seed, Progress.make(progress, sim.stop.max_time),
                              self.mesh_sector_width).run()
                peak_memory = session.peak_memory_bytes()
                session.close()
            except BaseException:
                session.kill()
                raise
            log = (run_dir / "log.liggghts").read_text() if (run_dir / "log.liggghts").exists() else ""
            # "Loop time of T on P procs for N steps": the time-stepping alone, without start-up
            loop_time = sum(float(t) for t in re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs", log))
            frames = parse_dump(run_dir / "dump.traj") if sim.record.every else []
            final_frames = parse_dump(run_dir / "dump.final")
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
            info={"mpi_ranks": self.mpi_ranks, "loop_time": loop_time or None, "pieces": out["pieces"],
                  "peak_memory_bytes": peak_memory,
                  "insertion_finished_at": out["insertion_finished_at"],
                  "run_dir": str(run_dir) if tmp is None else None})


class _Driver:
    """Runs a simulation in pieces and applies the stop rules between them.

    Without state-dependent rules (insertion, removal, at rest) the whole run is one
    ``run N``.  Otherwise it goes in pieces of ``StopRule.check_every`` steps (at rest) or
    ``PIECE_STEPS``; after each piece: atoms outside the removal regions are deleted, each
    insertion's stop conditions are checked (:class:`refdem.simulation.OverflowMonitor`, the
    rule the reference uses), and the at-rest test is made.  The reference applies the same
    rules every step (removal every ``Removal.every`` steps); here they act at the ends of
    pieces, so a stop can come up to one piece later.  Each ``run`` re-does LIGGGHTS's set-up,
    which evaluates forces once more at the same positions (contact history unchanged).
    """

    PIECE_STEPS = 200

    def __init__(self, sim: Simulation, session: LiggghtsSession, seed: int, progress,
                 sector_width: float | None = None) -> None:
        self.sim, self.session, self.progress = sim, session, progress
        self.seed = seed
        self.sector_width = mesh.SECTOR_WIDTH if sector_width is None else float(sector_width)

    def run(self) -> dict:
        sim, ses, stop = self.sim, self.session, self.sim.stop
        every = sim.record.every
        n_time = int(np.floor(stop.max_time / sim.dt + 1e-9))
        n_end = n_time if stop.max_steps is None else min(n_time, stop.max_steps)
        setup = deck.setup_commands(sim, ses.run_dir, self.seed, every, self.sector_width)
        step, atoms = ses.query(setup, deck.QUERY_STEP)
        initial = int(atoms)
        rules = bool(sim.insertions or sim.removals or stop.at_rest)
        piece = stop.check_every if stop.at_rest else self.PIECE_STEPS
        if not rules:
            piece = max(n_end, 1)
        active = list(range(len(sim.insertions)))
        done_count = [0] * len(sim.insertions)
        finished_at: list = [None] * len(sim.insertions)
        monitors = [OverflowMonitor(ins) for ins in sim.insertions]
        reason, rest_count, pieces, step = "max_time", 0, 0, 0
        while step < n_end:
            k = min(piece, n_end - step)
            values = deck.QUERY_STATE + tuple(f"$(f_ins{i}[1])" for i in active)
            got = ses.query([f"run {k}"], values)
            pieces += 1
            step, atoms, ke, erot = int(got[0]), int(got[1]), got[2], got[3]
            for i, c in zip(active, got[4:]):
                done_count[i] = int(c)
            t = step * sim.dt
            if sim.removals:
                before = atoms
                _, atoms = ses.query([f"delete_atoms region outside{r} compress no"
                                      for r in range(len(sim.removals))], deck.QUERY_STEP)
                atoms = int(atoms)
                if atoms != before and stop.at_rest:  # ke must count only the particles kept
                    got = ses.query(["run 0 post no"], deck.QUERY_STATE)
                    ke, erot = got[2], got[3]
            removed = initial + sum(done_count) - atoms
            for i in list(active):
                ins = sim.insertions[i]
                end = (t >= ins.stop_time or (ins.total is not None and done_count[i] >= ins.total)
                       or (ins.stop_after_removed is not None and removed >= ins.stop_after_removed)
                       or (ins.stop_on_overflow and monitors[i].update(t, done_count[i], removed)))
                if end:
                    ses.send(f"unfix ins{i}")
                    active.remove(i)
                    finished_at[i] = t
            if self.progress:
                self.progress.update(t, atoms, ke + erot)
            if stop.at_rest and step % stop.check_every == 0 and t >= stop.min_time and not active \
                    and atoms:
                e = (ke + erot if stop.include_rotation else ke) / atoms
                rest_count = rest_count + 1 if e < stop.kinetic_energy_per_particle else 0
                if rest_count >= stop.rest_checks:
                    reason = "at_rest"
                    break
        else:
            if stop.max_steps is not None and step >= stop.max_steps and stop.max_steps < n_time:
                reason = "max_steps"
        step, atoms = ses.query(deck.final_commands(every), deck.QUERY_STEP)
        if self.progress:
            self.progress.finish(step * sim.dt, int(atoms), 0.0)
        return {"step": int(step), "reason": reason, "inserted": sum(done_count),
                "removed": initial + sum(done_count) - int(atoms), "pieces": pieces,
                "insertion_finished_at": finished_at}
