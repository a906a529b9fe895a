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
        (folder / "observables.json").write_text(json.dumps(obs.to_dict(), indent=2, allow_nan=False))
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


def compare_lifted_cylinder(backends=("numba", "liggghts"), diameter_mm: float = 10.0, cylinder_mm: float = 50.0,
                            seeds=(1, 2, 3), conventions: str | None = None, lift_speed: float = 0.05,
                            out_dir=None, echo=print) -> dict:
    """The lifted cylinder on several backends with one contact model and the same seeds.

    Every backend runs the contact model of ``conventions`` (a backend name, default the last
    one named: ``native_model(rolling="cdt")``, so LIGGGHTS runs its own conventions and the
    others match them).  Each angle agrees when the backends' means differ by no more than the
    larger replicate standard deviation (the funnel comparison's rule,
    :func:`refdem.app.studies.compare_funnel`).  Returns ``{"runs", "summary", "agree"}`` and
    with ``out_dir`` writes ``cross_validation.csv`` (per run) and ``cross_validation.md``.
    """
    from refdem.backend import get_backend
    from refdem.experiments import LiftedCylinder

    conv = conventions or backends[-1]
    model = type(get_backend(conv)).native_model(**LiftedCylinder.MODEL_CHOICES)
    ex = LiftedCylinder(diameter_mm / 1e3, cylinder_mm / 1e3, lift_speed, model=model)
    runs = []
    for b in backends:
        for seed in seeds:
            obs = ex.run(backend=b, seed=seed, progress=False)
            runs.append({"backend": b, "seed": seed, **{k: obs[k] for k in SUMMARY}})
            echo(f"{b} seed {seed}: fit {obs['angle_fit_deg']:.2f}°, height {obs['angle_height_deg']:.2f}°, "
                 f"{obs['particles_on_disc']} on the disc, {obs['wall_time']:.0f} s")
    summary, agree = {}, {}
    for k in ("angle_fit_deg", "angle_height_deg", "heap_height", "spread_radius"):
        per = {b: np.array([r[k] for r in runs if r["backend"] == b], float) for b in backends}
        summary[k] = {b: (float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan"))
                      for b, v in per.items()}
        means = [m for m, _ in summary[k].values()]
        spread = max(s for _, s in summary[k].values())
        agree[k] = bool(max(means) - min(means) <= spread)
    result = {"runs": runs, "summary": summary, "agree": agree, "experiment": ex.to_dict()}
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "cross_validation.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=["backend", "seed", *SUMMARY])
            w.writeheader()
            w.writerows(runs)
        lines = [f"Lifted cylinder, d = {diameter_mm:g} mm, Dc = {cylinder_mm:g} mm, lift {lift_speed:g} m/s, "
                 f"seeds {list(seeds)}, contact model: {conv}'s conventions (CDT rolling).", "",
                 "| observable | " + " | ".join(f"{b} mean ± sd" for b in backends) + " | difference of means | larger sd | agree |",
                 "|---|" + "---|" * (len(backends) + 3)]
        for k, s in summary.items():
            means = [m for m, _ in s.values()]
            lines.append(f"| {k} | " + " | ".join(f"{m:.4g} ± {sd:.2g}" for m, sd in s.values())
                         + f" | {max(means) - min(means):.3g} | {max(sd for _, sd in s.values()):.3g} | "
                         f"{'yes' if agree[k] else 'NO'} |")
        (out / "cross_validation.md").write_text("\n".join(lines) + "\n")
    return result
