"""``refdem lifted-cylinder``: the lifted-cylinder test over seeds, with pictures and files.

For each seed: ``seed<N>/profile.png`` (side view with the measured lines,
:func:`refdem.experiments.plots.plot_lifted_cylinder`), ``seed<N>/final.vtk`` (and
``snapshot_*.vtk`` with ``snapshot_every``), ``seed<N>/observables.json``; over all seeds
``summary.csv`` (one row per seed) and the mean ± standard deviation of each angle printed.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

#: the observables written to summary.csv, in order
SUMMARY = ("angle_fit_deg", "angle_height_deg", "heap_height", "spread_radius", "fit_bins",
           "particles_on_disc", "mass_on_disc", "stuck_in_cylinder", "fill_settled", "heap_settled",
           "physical_time", "wall_time")


def run_lifted_cylinder(diameter_mm: float, cylinder_mm: float = 80.0, seeds=(1,), backend="auto",
                        out_dir="out/lifted_cylinder", lift_speed: float = 0.05, model=None,
                        snapshot_every: int = 0, progress=True, echo=print) -> list[dict]:
    """Run :class:`~refdem.experiments.LiftedCylinder` (d and Dc in mm) once per seed; write the
    files above into ``out_dir``; return one dict per seed (``seed``, ``backend`` and the
    observables)."""
    from refdem.experiments import LiftedCylinder
    from refdem.experiments.plots import plot_lifted_cylinder, write_vtk

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ex = LiftedCylinder(diameter_mm / 1e3, cylinder_mm / 1e3, lift_speed, model=model,
                        snapshot_every=snapshot_every)
    echo(f"lifted cylinder: Dc = {cylinder_mm:g} mm, d = {diameter_mm:g} mm, N = {ex.fill_count()} particles, "
         f"lift {ex.lift_time:.2f} s at {lift_speed:g} m/s")
    rows = []
    for seed in seeds:
        obs = ex.run(backend=backend, seed=seed, progress=progress)
        echo(f"seed {seed} ({obs.info['backend']}):\n{obs.table()}")
        folder = out / f"seed{seed}"
        write_vtk(obs, folder)
        plot_lifted_cylinder(ex, obs, folder / "profile.png")
        (folder / "observables.json").write_text(json.dumps(obs.to_dict(), indent=2, allow_nan=True))
        rows.append({"seed": seed, "backend": obs.info["backend"], **{k: obs[k] for k in SUMMARY}})
    with open(out / "summary.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["seed", "backend", *SUMMARY])
        w.writeheader()
        w.writerows(rows)
    for k in ("angle_fit_deg", "angle_height_deg"):
        v = np.array([r[k] for r in rows], float)
        sd = f" ± {np.nanstd(v, ddof=1):.2f}" if len(v) > 1 else ""
        echo(f"{k}: mean {np.nanmean(v):.2f}{sd} over {len(v)} seed(s)")
    echo(f"results in {out}/ (summary.csv, seed*/profile.png, final.vtk, observables.json)")
    return rows
