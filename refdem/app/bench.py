"""Throughput benchmark: a dense bed of N spheres at rest under gravity, the same scene for
every backend.

The bed: N black-soil spheres (paper Table 1) on a face-centred cubic lattice (packing 0.74,
12 neighbours each), in a square box (floor and four side planes, stainless steel), with
Hertz–Mindlin and CDT rolling friction and gravity.  Spheres start a hair's breadth apart
(overlap 0.05 % of R) so the bed is already packed; ``settle_steps`` untimed steps load the
contacts, then ``steps`` timed steps give particle-steps per second.
"""
from __future__ import annotations

import json
import math
import platform
import resource
import time
import tracemalloc
from pathlib import Path

import numpy as np

from refdem import paper
from refdem.backend import get_backend
from refdem.contact.model import ContactModel
from refdem.materials import BLACK_SOIL, STAINLESS_STEEL
from refdem.simulation import Particles, Simulation, StopRule
from refdem.walls import Plane


def fcc_bed(n: int, radius: float) -> tuple[np.ndarray, float]:
    """At least ``n`` FCC lattice sites for spheres of ``radius`` in a square column; returns
    the first n positions (lowest layers first) and the box half-width."""
    a = 2.0 * radius * math.sqrt(2.0) * (1.0 - 5e-4)  # cubic cell edge; nearest neighbours 2R(1−5e-4)
    per_layer_cells = max(2, int(math.ceil(math.sqrt(n / 8.0))))
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    layers = int(math.ceil(n / (4 * per_layer_cells**2))) + 1
    g = np.arange(per_layer_cells)
    cells = np.array(np.meshgrid(g, g, np.arange(layers), indexing="ij")).reshape(3, -1).T
    pts = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3) * a
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0], pts[:, 2]))][:n]
    # centres span [0, (cells − ½)a]; a box [0, cells·a + R] holds them with ≥ 0.4 R to spare
    half = 0.5 * (per_layer_cells * a + radius)
    pts[:, :2] += radius - half
    pts[:, 2] += radius
    return pts, half


def bed_simulation(n: int, radius: float = 0.003, steps: int = 200, model: ContactModel | None = None) -> Simulation:
    x, half = fcc_bed(n, radius)
    soil, steel = BLACK_SOIL, STAINLESS_STEEL
    walls = [Plane(material=steel, name="floor", point=(0, 0, 0), normal=(0, 0, 1))]
    for k, sgn in ((0, 1), (0, -1), (1, 1), (1, -1)):
        nrm = np.zeros(3)
        nrm[k] = sgn
        walls.append(Plane(material=steel, name=f"side{k}{sgn:+d}", point=-half * nrm, normal=nrm))
    sim = Simulation(
        materials=[soil, steel],
        pairs={(soil.name, soil.name): paper.SOIL_SOIL, (soil.name, steel.name): paper.SOIL_STEEL},
        model=model or ContactModel(rolling="cdt"),
        particles=Particles(x=x, radius=radius, material=soil.name),
        walls=walls, dt_fraction=paper.DT_FRACTION, stop=StopRule(max_time=1.0, max_steps=steps),
        skin=0.3 * radius, description=f"dense FCC bed of {n} spheres")
    sim.stop.max_time = (steps + 0.5) * sim.dt
    return sim


def settled_bed_simulation(backend, n: int, steps: int = 200, settle_steps: int = 100,
                           radius: float = 0.003) -> Simulation:
    """The bed after ``settle_steps`` untimed steps on ``backend`` (its own conventions),
    ready to time ``steps`` more."""
    be = get_backend(backend)
    model = type(be).native_model(rolling="cdt")  # each backend in its own conventions
    sim = bed_simulation(n, radius=radius, steps=steps, model=model)
    if settle_steps:
        settled = be.run(bed_simulation(n, radius=radius, steps=settle_steps, model=model), seed=0)
        f = settled.final
        sim.particles = Particles(x=f["x"], radius=f["radius"], material=BLACK_SOIL.name,
                                  v=f["v"], omega=f["omega"])
        sim.allow_initial_overlap = 0.05 * radius  # the loaded contacts of the settled bed
    return sim


def fastest(timed):
    """The fastest of the repeats ``timed`` ((wall, loop, ...) tuples): by the program's own
    loop time when every repeat tells one (what the bench compares for an external program),
    else by wall time — never one repeat's loop time against another's wall time."""
    if all(t[1] is not None for t in timed):
        return min(timed, key=lambda t: t[1])
    return min(timed, key=lambda t: t[0])


def run_bed(backend: str, n: int, steps: int = 200, settle_steps: int = 100, workers: int = 1,
            measure_memory: bool = False, repeats: int = 1) -> dict:
    """Settle, then time ``steps`` steps ``repeats`` times from the same settled bed; returns a
    JSON-ready record of the fastest repeat, with every repeat's figures beside it.

    Why the best of several: on a shared machine a run is slowed, never sped up, by what else
    runs, so the fastest repeat is the closest to what the code can do.  It matters most for an
    external program: LIGGGHTS's own loop figure moved by 1.6x between two calls a minute apart
    on 25 Dec 2026 (docs/speed/README.md), while numba's repeated within 2 %.  The spread of the
    repeats is kept (``repeat_*``) so that a reader sees how noisy the figure was."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    be = get_backend(backend)
    if hasattr(be, "set_workers"):
        be.set_workers(workers)
    sim = settled_bed_simulation(be, n, steps=steps, settle_steps=settle_steps)
    timed = []   # (wall, loop, result, peak) per repeat
    for _ in range(repeats):
        if measure_memory:
            tracemalloc.start()
        t0 = time.perf_counter()
        res = be.run(sim, seed=0)
        wall = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] if measure_memory else None
        if measure_memory:
            tracemalloc.stop()
        timed.append((wall, res.info.get("loop_time"), res, peak))
    wall, loop, res, peak = fastest(timed)
    # (loop: an external program's own time-stepping time, if it tells)
    # an external program's peak resident memory (all ranks), else the traced NumPy/Python peak
    solver_peak = res.info.get("peak_memory_bytes") or peak
    return {"backend": backend, "workers": workers, "particles": n, "steps": res.steps,
            "wall_s": wall, "particle_steps_per_s": n * res.steps / wall,
            "loop_s": loop, "loop_particle_steps_per_s": n * res.steps / loop if loop else None,
            "repeats": repeats, "repeat_wall_s": [t[0] for t in timed],
            "repeat_loop_s": [t[1] for t in timed],
            "peak_python_memory_bytes": peak, "peak_memory_bytes": solver_peak,
            "memory_per_particle_bytes": solver_peak / n if solver_peak else None,
            "max_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
            "neighbour_builds": res.info.get("neighbour_builds"),
            "time_split_s": res.info.get("time_split_s"),   # the run driver's split, where it has one
            "contacts_per_particle": (res.info["contacts"] / n) if "contacts" in res.info else None, "machine": platform.processor() or platform.machine()}


def main(backends: list[str], particles: list[int], workers: list[int], steps: int, json_path: str | None,
         measure_memory: bool = False, repeats: int = 1) -> list[dict]:
    records = []
    print(f"{'backend':>10s} {'workers':>7s} {'particles':>9s} {'steps':>6s} {'wall s':>8s} "
          f"{'particle-steps/s':>17s} {'(loop only)':>12s} {'contacts/particle':>18s} {'peak MB':>8s}")
    for n in particles:
        for b in backends:
            for w in workers:
                r = run_bed(b, n, steps=steps, workers=w, measure_memory=measure_memory, repeats=repeats)
                records.append(r)
                cpp = r["contacts_per_particle"]
                peak = r["peak_memory_bytes"]
                print(f"{r['backend']:>10s} {r['workers']:7d} {r['particles']:9d} {r['steps']:6d} "
                      f"{r['wall_s']:8.2f} {r['particle_steps_per_s']:17.4g} "
                      f"{'-' if r['loop_particle_steps_per_s'] is None else format(r['loop_particle_steps_per_s'], '.4g'):>12s} "
                      f"{cpp if cpp is None else round(cpp, 2)!s:>18s} "
                      f"{'-' if peak is None else f'{peak / 1e6:.0f}':>8s}", flush=True)
    if json_path:
        Path(json_path).write_text(json.dumps(records, indent=2))
    return records
