"""``refdem speed-e2e``: whole experiments, end to end, on several backends side by side.

Issue 12 item 3 asks how fast a whole test runs — the funnel at d = 6 mm on numba against
the same test on LIGGGHTS — and how much of that time is spent outside the force loop
(insertion, removal, stop checks, Python).  ``refdem bench`` times the force loop on a fixed
bed; this command times everything a user waits for:

    refdem speed-e2e [--experiment funnel|lifted-cylinder|drum] [--particle-diameter 0.006]
                     [--backends numba,liggghts] [--seeds 1] [--workers 1] [--json OUT]

For each backend and seed it builds the experiment, runs it and computes its observables,
and times that whole run (``wall_s``).  Every backend runs the *same* contact conventions,
LIGGGHTS's (``ContactModel.liggghts(rolling="cdt")``, what the cross-validation
``refdem funnel-compare`` uses: LIGGGHTS can run no other), at ``--workers`` threads or MPI
ranks (default one), so that only the solvers differ.

Columns (the JSON holds the same, and the full time splits):

* ``wall_s`` — the whole run (s): simulation set-up, the backend's run, the observables;
* ``time_s`` (simulated, s), ``steps``, ``particles`` (at the end);
* ``Mps_per_s`` — particle-steps per second, 10⁶/s: the particles present summed over the
  steps (``SimulationResult.info["particle_steps"]``) over ``wall_s``;
* ``outside`` — the share of ``wall_s`` outside the force loop: on a step engine the force
  loop is ``kick_drift + rebuild + forces`` of :mod:`refdem.driver`'s time split; on LIGGGHTS
  it is the program's own "Loop time" (which also holds its insertion, walls and output);
* ``vs_<versus>`` — how many times faster than the ``--versus`` backend (default LIGGGHTS)
  on the same experiment and seed: its ``wall_s`` over this one's (> 1: faster).  The runs may
  stop at different steps (an at-rest rule is checked between LIGGGHTS's pieces), so the JSON
  also gives the ratio of particle-steps per second (``speed_ratio``).

``--max-time`` caps every phase of the run (s) — for a quick check of the command itself (the
observables are then those of a cut run and mean nothing).
"""
from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

from refdem.errors import InvalidParameterError

EXPERIMENTS = ("funnel", "lifted-cylinder", "drum")

#: the table: (JSON key, header with units, format)
COLUMNS = (("experiment", "experiment", "{}"), ("condition", "condition", "{}"), ("backend", "backend", "{}"),
           ("seed", "seed", "{}"), ("wall_s", "wall (s)", "{:.1f}"), ("time_s", "simulated (s)", "{:.3f}"),
           ("steps", "steps", "{}"), ("particles", "particles", "{}"),
           ("Mps_per_s", "10^6 particle-steps/s", "{:.3f}"), ("outside", "outside force loop", "{:.1%}"))


def conventions_model():
    """LIGGGHTS's contact conventions (with CDT rolling), the ones every backend can run."""
    from refdem.contact.model import ContactModel

    return ContactModel.liggghts(rolling="cdt")


def make_experiment(name: str, particle_diameter: float, cylinder_diameter: float = 0.08,
                    rpm: float = 20.0, model=None):
    """The experiment ``name`` (one of :data:`EXPERIMENTS`) at ``particle_diameter`` (m);
    ``cylinder_diameter`` (m) for the lifted cylinder, ``rpm`` (rev/min) for the drum."""
    from refdem.experiments import FunnelRepose, LiftedCylinder, RotatingDrum

    if not (particle_diameter > 0 and math.isfinite(particle_diameter)):
        raise InvalidParameterError(f"particle diameter must be a positive length in m, got {particle_diameter}")
    model = conventions_model() if model is None else model
    if name == "funnel":
        return FunnelRepose(particle_diameter=particle_diameter, model=model), f"d = {1e3 * particle_diameter:g} mm"
    if name == "lifted-cylinder":
        return (LiftedCylinder(particle_diameter=particle_diameter, cylinder_diameter=cylinder_diameter, model=model),
                f"Dc = {cylinder_diameter:g} m, d = {1e3 * particle_diameter:g} mm")
    if name == "drum":
        return (RotatingDrum(particle_diameter=particle_diameter, rpm=rpm, model=model),
                f"{rpm:g} rpm, d = {1e3 * particle_diameter:g} mm")
    raise InvalidParameterError(f"unknown experiment {name!r}; valid: {', '.join(EXPERIMENTS)}")


def _simulation(ex, be, seed: int, max_time: float | None):
    """The experiment's simulation for backend ``be`` (the drum's fill depends on the seed),
    every phase capped at ``max_time`` (s) when given."""
    from refdem.experiments import RotatingDrum

    sim = ex.simulation_for(be, seed) if isinstance(ex, RotatingDrum) else ex.simulation_for(be)
    if max_time is not None:
        sim.stop = replace(sim.stop, max_time=min(sim.stop.max_time, max_time))
        sim.phases = [replace(ph, stop=replace(ph.stop, max_time=min(ph.stop.max_time, max_time)))
                      for ph in sim.phases]
    return sim


def force_loop_s(result) -> float | None:
    """Seconds of ``result``'s run in the force loop: the driver's kick_drift + rebuild +
    forces on a step engine, LIGGGHTS's own "Loop time" on LIGGGHTS; None when unknown."""
    from refdem.driver import FORCE_LOOP

    split = result.info.get("time_split_s") or {}
    if all(k in split for k in FORCE_LOOP):
        return float(sum(split[k] for k in FORCE_LOOP))
    loop = result.info.get("loop_time")
    return float(loop) if loop else None


def run_one(experiment: str, backend: str, seed: int, particle_diameter: float = 0.006, workers: int = 1,
            cylinder_diameter: float = 0.08, rpm: float = 20.0, max_time: float | None = None,
            progress=True) -> dict:
    """One whole run, timed: a JSON-ready row (see the module docstring for the columns)."""
    from refdem.backend import get_backend

    ex, condition = make_experiment(experiment, particle_diameter, cylinder_diameter, rpm)
    be = get_backend(backend)
    if hasattr(be, "set_workers"):
        be.set_workers(int(workers))   # numba threads, LIGGGHTS MPI ranks
    t0 = time.perf_counter()
    sim = _simulation(ex, be, seed, max_time)
    result = be.run(sim, seed=seed, progress=progress)
    values = ex.observables(result)
    wall = time.perf_counter() - t0
    loop = force_loop_s(result)
    info = result.info
    ps = info.get("particle_steps")
    angle = next((values[k] for k in ("angle_height_deg", "dynamic_angle_deg") if k in values), math.nan)
    return {"experiment": experiment, "condition": condition, "backend": backend, "seed": int(seed),
            "workers": int(workers), "wall_s": wall, "run_s": float(result.wall_time),
            "time_s": float(result.time), "steps": int(result.steps),
            "particles": int(result.final["x"].shape[0]), "particle_steps": ps,
            "Mps_per_s": ps / wall / 1e6 if ps else None,
            "force_loop_s": loop, "outside": 1.0 - loop / wall if loop is not None else None,
            "time_split_s": info.get("time_split_s"), "time_outside_split_s": info.get("time_outside_split_s"),
            "liggghts_timing_s": info.get("liggghts_timing_s"),
            "neighbour_builds": info.get("neighbour_builds"), "pieces": info.get("pieces"),
            "stop_reason": result.stop_reason, "phases": info.get("phases"),
            "angle_deg": float(angle), "max_time_cap_s": max_time}


def add_ratios(rows: list[dict], versus: str) -> None:
    """``vs``: the ``versus`` backend's wall time on the same experiment and seed over the
    row's (> 1: faster than it); ``speed_ratio``: the same with particle-steps per second."""
    ref = {(r["experiment"], r["seed"]): r for r in rows if r["backend"] == versus}
    for r in rows:
        other = ref.get((r["experiment"], r["seed"]))
        r["versus"] = versus
        r["vs"] = other["wall_s"] / r["wall_s"] if other else None
        r["speed_ratio"] = (r["Mps_per_s"] / other["Mps_per_s"]
                            if other and r["Mps_per_s"] and other["Mps_per_s"] else None)


def machine() -> dict:
    """Where the numbers were taken (the load average says whether the machine was busy)."""
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table (units in the headers)."""
    versus = rows[0]["versus"] if rows else "liggghts"
    cols = list(COLUMNS) + [("vs", f"× {versus} (wall ratio)", "{:.2f}")]
    head = "| " + " | ".join(h for _, h, _ in cols) + " |"
    rule = "|" + "|".join("---" for _ in cols) + "|"
    lines = [head, rule]
    for r in rows:
        cells = ["-" if r.get(k) is None else fmt.format(r[k]) for k, _, fmt in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def split_table(rows: list[dict]) -> str:
    """Each run's time split (s) as a Markdown table."""
    keys = []
    for r in rows:
        for k in (r["time_split_s"] or {}):
            if k not in keys:
                keys.append(k)
    lines = ["| backend | seed | " + " | ".join(f"{k} (s)" for k in keys) + " |",
             "|---|---|" + "|".join("---" for _ in keys) + "|"]
    for r in rows:
        s = r["time_split_s"] or {}
        lines.append(f"| {r['backend']} | {r['seed']} | "
                     + " | ".join(f"{s[k]:.2f}" if k in s else "-" for k in keys) + " |")
    return "\n".join(lines)


def main(experiment: str = "funnel", backends=("numba", "liggghts"), seeds=(1,), particle_diameter: float = 0.006,
         workers: int = 1, cylinder_diameter: float = 0.08, rpm: float = 20.0, versus: str = "liggghts",
         max_time: float | None = None, json_path=None, progress=True, command: str | None = None) -> dict:
    """Run every backend and seed, one run at a time; print and return
    ``{"command", "machine", "rows"}`` (and write it to ``json_path``)."""
    if experiment not in EXPERIMENTS:
        raise InvalidParameterError(f"unknown experiment {experiment!r}; valid: {', '.join(EXPERIMENTS)}")
    if max_time is not None and not max_time > 0:
        raise InvalidParameterError(f"--max-time must be a positive time in s, got {max_time}")
    rows = []
    for b in backends:
        for seed in seeds:
            print(f"  {experiment} on {b}, seed {seed} ...", file=sys.stderr, flush=True)
            r = run_one(experiment, b, seed, particle_diameter, workers, cylinder_diameter, rpm, max_time, progress)
            rows.append(r)
            print(f"  {experiment} on {b}, seed {seed}: {r['wall_s']:.1f} s wall, {r['steps']} steps, "
                  f"{r['particles']} particles", file=sys.stderr, flush=True)
    add_ratios(rows, versus)
    out = {"command": command,
           "machine": machine(), "conventions": "ContactModel.liggghts(rolling='cdt')", "rows": rows}
    print(table(rows))
    print()
    print(split_table(rows))
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2))
    return out


def add_subparser(sub) -> None:
    """Register ``refdem speed-e2e`` on an argparse sub-parser collection."""
    p = sub.add_parser("speed-e2e", help="whole experiments timed end to end on several backends, same "
                       "contact conventions (issue 12 item 3)")
    p.add_argument("--experiment", default="funnel", choices=EXPERIMENTS)
    p.add_argument("--particle-diameter", type=float, default=0.006, help="m (default 0.006)")
    p.add_argument("--cylinder-diameter", type=float, default=0.08, help="lifted cylinder Dc, m (default 0.08)")
    p.add_argument("--rpm", type=float, default=20.0, help="drum speed, rev/min (default 20)")
    p.add_argument("--backends", default="numba,liggghts", help="comma-separated (default numba,liggghts)")
    p.add_argument("--versus", default="liggghts", help="backend the ratio column compares with")
    p.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    p.add_argument("--workers", type=int, default=1, help="threads (numba) or MPI ranks (LIGGGHTS); default 1")
    p.add_argument("--max-time", type=float, default=None,
                   help="cap every phase at this simulated time, s (a quick check; the observables mean nothing)")
    p.add_argument("--json", default=None, help="write the rows to this JSON file")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd, command_line=None)


def _cmd(args) -> int:
    main(args.experiment, [b for b in args.backends.split(",") if b], [int(s) for s in args.seeds.split(",") if s],
         args.particle_diameter, args.workers, args.cylinder_diameter, args.rpm, args.versus, args.max_time,
         args.json, progress=not args.quiet, command=args.command_line)
    return 0
