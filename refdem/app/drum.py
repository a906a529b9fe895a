"""``refdem drum``: the rotating-drum test (:class:`refdem.experiments.RotatingDrum`) over
several seeds, with pictures, VTK frames and the observables of each run.

    refdem drum --diameter-mm 6 --rpm 20 --seeds 1,2,3 --backend numba --out out/drum
    refdem drum --diameter-mm 6 --end-wall-friction 0.3 --end-wall-rolling-friction 0.05  # e.g. glass ends

Per seed, in ``OUT/seed<k>/``: ``side.png`` (the last sample in side view with its fitted
line), ``angle.png`` (the sampled angle against time), ``observables.json``, ``final.vtk``
and ``snapshot_*.vtk`` (every 0.05 s).  ``OUT/summary.json`` holds the mean and spread of the
dynamic angle over the seeds.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def add_subparser(sub) -> None:
    """Register ``refdem drum`` on an argparse sub-parser collection."""
    p = sub.add_parser("drum", help="the rotating-drum test (dynamic angle of repose, issue 14)")
    p.add_argument("--diameter-mm", type=float, default=6.0, help="particle diameter, mm (default 6)")
    p.add_argument("--rpm", type=float, default=20.0, help="drum speed, rev/min; the sign is the sense "
                   "about +y (default 20)")
    p.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    p.add_argument("--backend", default="auto", help="backend name, or 'auto' (default): the fastest "
                   "installed one that runs the model as given")
    p.add_argument("--workers", type=int, default=None, help="numba threads (default: numba's)")
    p.add_argument("--model", choices=("reference", "native"), default="reference",
                   help="contact conventions: the reference's on every backend (default), or the "
                        "chosen backend's own")
    p.add_argument("--end-walls", choices=("turning", "still"), default="turning",
                   help="the end discs turn with the drum (issue 14's drum, default) or stand still")
    p.add_argument("--end-wall-friction", type=float, default=None, metavar="MU_S",
                   help="soil–end-disc sliding friction (default: the soil–steel pair's); with "
                        "--end-wall-rolling-friction, a drum with end plates of another material")
    p.add_argument("--end-wall-rolling-friction", type=float, default=None, metavar="MU_R",
                   help="soil–end-disc rolling friction (default: the soil–steel pair's)")
    p.add_argument("--no-vtk", action="store_true", help="skip the VTK frames")
    p.add_argument("--out", default="out/drum")
    p.set_defaults(func=main)


def end_wall_options(args) -> dict:
    """RotatingDrum's end-disc arguments from the command line: ``end_walls``, and a soil–end-disc
    pair of its own when either friction is given (the rest of the soil–steel pair kept)."""
    import dataclasses

    from refdem import paper

    out = {"end_walls": args.end_walls} if args.end_walls != "turning" else {}
    change = {k: v for k, v in (("friction", args.end_wall_friction),
                                ("rolling_friction", args.end_wall_rolling_friction)) if v is not None}
    if change:
        out["soil_end_wall"] = dataclasses.replace(paper.soil_steel_properties(), **change)
    return out


def _backend(name: str, workers):
    if workers is None:
        return name
    from refdem.backend import get_backend

    be = get_backend(name)
    if not hasattr(be, "set_workers"):
        raise SystemExit(f"--workers applies to the numba backend only, not {name!r}")
    be.set_workers(workers)
    return be


def main(args) -> int:
    from refdem.experiments import RotatingDrum
    from refdem.experiments.plots import plot_drum_angle, plot_drum_side, write_vtk

    seeds = [int(t) for t in args.seeds.split(",") if t.strip()]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex = RotatingDrum(args.diameter_mm / 1e3, rpm=args.rpm,
                      model=None if args.model == "reference" else args.model, **end_wall_options(args))
    backend = _backend(args.backend, args.workers)
    runs = []
    for seed in seeds:
        obs = ex.run(backend=backend, seed=seed, progress=True)
        print(f"seed {seed} ({obs.info['backend']}):\n{obs.table()}")
        folder = out / f"seed{seed}"
        folder.mkdir(parents=True, exist_ok=True)
        if not args.no_vtk:
            write_vtk(obs, folder)
        if obs["n_samples"]:
            plot_drum_side(ex, obs, folder / "side.png")
            plot_drum_angle(ex, obs, folder / "angle.png")
        (folder / "observables.json").write_text(json.dumps(obs.to_dict(), indent=2))
        runs.append(obs)
    a = np.array([o["dynamic_angle_deg"] for o in runs])
    summary = {"experiment": ex.to_dict(), "seeds": seeds, "backend": runs[0].info["backend"],
               "dynamic_angle_deg": a.tolist(), "mean_deg": float(a.mean()),
               "std_deg": float(a.std(ddof=1)) if len(a) > 1 else None,
               "wall_time_s": [o["wall_time"] for o in runs]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    sd = f" ± {a.std(ddof=1):.2f}" if len(a) > 1 else ""
    print(f"dynamic_angle_deg: mean {a.mean():.2f}{sd} over {len(a)} seed(s); results in {out}/")
    return 0


def compare_drum(backends=("numba", "liggghts"), d_mm: float = 12.0, rpm: float = 30.0, seeds=(1, 2, 3),
                 conventions: str | None = None, out_dir=None, progress=False, **drum_options) -> dict:
    """Cross-validate backends on the rotating drum: the same experiment, contact model and
    seeds (hence the same fill) on each; returns ``{"runs", "summary", "difference_deg",
    "spread_deg", "agree"}``.  ``conventions``: the backend whose native contact conventions
    every backend runs (default: the last named), so that only the solvers differ.  They agree
    when their mean dynamic angles differ by no more than the larger replicate standard
    deviation (the rule of :func:`refdem.app.studies.compare_funnel`).  ``drum_options``:
    further :class:`~refdem.experiments.RotatingDrum` arguments (e.g. ``soil_end_wall``,
    ``end_walls``), the same on every backend."""
    from refdem.app.studies import summarise_comparison
    from refdem.backend import get_backend
    from refdem.experiments import RotatingDrum

    model = type(get_backend(conventions or backends[-1])).native_model(rolling="cdt")
    ex = RotatingDrum(d_mm / 1e3, rpm=rpm, model=model, **drum_options)
    runs = []
    for b in backends:
        for seed in seeds:
            obs = ex.run(backend=b, seed=seed, progress=progress)
            runs.append({"backend": b, "seed": seed, "size_mm": d_mm, "rpm": rpm,
                         "dynamic_angle_deg": obs["dynamic_angle_deg"],
                         "dynamic_angle_std_deg": obs["dynamic_angle_std_deg"],
                         "n_samples": obs["n_samples"], "mean_slope": obs["mean_slope"],
                         "particles": obs["particles"], "lost": obs["lost"], "wall_time": obs["wall_time"]})
            print(f"  {b} {d_mm:g} mm {rpm:g} rpm seed {seed}: {obs['dynamic_angle_deg']:.2f}° "
                  f"(± {obs['dynamic_angle_std_deg']:.2f}° over the revolution), {obs['wall_time']:.0f} s wall",
                  flush=True)
    return summarise_comparison(runs, backends, "dynamic_angle_deg", out_dir,
                                f"drum_compare_{d_mm:g}mm_{rpm:g}rpm")
