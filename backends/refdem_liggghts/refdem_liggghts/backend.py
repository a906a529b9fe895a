"""The LIGGGHTS backend: write a deck, run the binary (optionally under mpirun), parse dumps."""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from refdem.backend import BackendBase, Capabilities
from refdem.errors import BackendError
from refdem.simulation import Simulation, SimulationResult
from refdem_liggghts import deck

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


class LiggghtsBackend(BackendBase):
    """``backend="liggghts"``.  ``LiggghtsBackend(mpi_ranks=2, keep_dir="run/")`` runs under
    ``mpirun -np 2`` and keeps the run folder (deck, data, log, dumps) for inspection."""

    name = "liggghts"

    def __init__(self, mpi_ranks: int = 1, keep_dir: str | os.PathLike | None = None,
                 timeout: float | None = None) -> None:
        self.mpi_ranks = int(mpi_ranks)
        self.keep_dir = keep_dir
        self.timeout = timeout

    def set_workers(self, n: int) -> None:
        self.mpi_ranks = int(n)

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
            features=frozenset({"wall:Plane"}),
            notes="LIGGGHTS-PUBLIC 3.8.0: axis-aligned primitive planes, read_data particles, "
                  "fixed-time runs; its conventions (ContactModel.liggghts()) only")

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
        n_steps = int(np.floor(sim.stop.max_time / sim.dt + 1e-9))
        if sim.stop.max_steps is not None:
            n_steps = min(n_steps, sim.stop.max_steps)
        every = sim.record.every
        tmp = None
        if self.keep_dir is not None:
            run_dir = Path(self.keep_dir)
            run_dir.mkdir(parents=True, exist_ok=True)
        else:
            tmp = tempfile.TemporaryDirectory(prefix="refdem_liggghts_")
            run_dir = Path(tmp.name)
        try:
            (run_dir / "data.refdem").write_text(deck.data_file(sim))
            (run_dir / "in.refdem").write_text(deck.input_deck(sim, n_steps, every))
            cmd = [binary, "-in", "in.refdem", "-echo", "none", "-log", "log.liggghts"]
            if self.mpi_ranks > 1:
                cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(self.mpi_ranks)] + cmd
            proc = subprocess.run(cmd, cwd=run_dir, capture_output=True, text=True, timeout=self.timeout)
            log = (run_dir / "log.liggghts").read_text() if (run_dir / "log.liggghts").exists() else ""
            text = proc.stdout + proc.stderr + log
            if proc.returncode != 0 or "ERROR" in text or not (run_dir / "dump.final").exists():
                tail = "\n".join(text.strip().splitlines()[-15:])
                raise BackendError(f"LIGGGHTS failed (exit {proc.returncode}) in {run_dir}:\n{tail}")
            # "Loop time of T on P procs for N steps": the time-stepping alone, without start-up
            import re

            loops = re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps", log)
            loop_time = float(loops[0][0]) if loops else None
            frames = parse_dump(run_dir / "dump.traj") if every else []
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
        return SimulationResult(backend=self.name, final=final, frames=frames, time=n_steps * sim.dt,
                                steps=n_steps, dt=sim.dt, stop_reason="max_time",
                                info={"mpi_ranks": self.mpi_ranks, "loop_time": loop_time,
                                      "run_dir": str(run_dir) if tmp is None else None})
