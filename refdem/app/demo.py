"""The main job: a short demonstration of the reference backend.

1. The two-sphere impact table: simulated contact duration, peak overlap and peak force
   against the Hertz closed form for the paper's black soil and the Chung & Ooi (2011)
   tests 1–2 materials.
2. A small pile of the paper's black soil poured onto a disc, with progress, ending when
   it is at rest; a VTK file of the final state and a PNG of its side view.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from refdem.experiments.binary_impact import BinaryImpact
from refdem.experiments.pile_scene import pile_profile, pile_simulation
from refdem.experiments.plots import plot_pile
from refdem.materials import BLACK_SOIL, Material, PairProperties


def impact_cases() -> list[tuple[str, BinaryImpact]]:
    elastic = PairProperties(restitution=1.0, friction=0.0)
    glass = Material("glass", density=2800.0, youngs_modulus=4.8e10, poisson_ratio=0.20)
    limestone = Material("limestone", density=2500.0, youngs_modulus=2.0e10, poisson_ratio=0.25)
    al = Material("aluminium_alloy", density=2699.0, youngs_modulus=7.0e10, poisson_ratio=0.30)
    mg = Material("magnesium_alloy", density=1800.0, youngs_modulus=4.0e10, poisson_ratio=0.35)
    return [
        ("black soil R=5 mm, 1 m/s (paper Table 1)",
         BinaryImpact(radius=0.005, material=BLACK_SOIL, speed=1.0, properties=elastic)),
        ("glass R=10 mm, ±10 m/s (C&O test 1)",
         BinaryImpact(radius=0.010, material=glass, speed=20.0, properties=elastic)),
        ("limestone R=10 mm, ±10 m/s (C&O test 1)",
         BinaryImpact(radius=0.010, material=limestone, speed=20.0, properties=elastic)),
        ("Al alloy R=0.1 m on wall, 0.2 m/s (C&O test 2)",
         BinaryImpact(radius=0.10, material=al, speed=0.2, target="wall", properties=elastic)),
        ("Mg alloy R=0.1 m on wall, 0.2 m/s (C&O test 2)",
         BinaryImpact(radius=0.10, material=mg, speed=0.2, target="wall", properties=elastic)),
    ]


def impact_table(backend="numpy") -> list[dict]:
    rows = []
    for label, imp in impact_cases():
        obs = imp.run(backend=backend)
        ref = imp.closed_form()
        row = {"case": label}
        for k in ("contact_duration", "max_overlap", "max_normal_force"):
            row[k] = obs[k]
            row[k + "_closed_form"] = float(ref[k])
            row[k + "_error_pct"] = 100.0 * (obs[k] / ref[k] - 1.0)
        rows.append(row)
    return rows


def main(out_dir: str | Path = "out/demo", n_particles: int = 2000, backend="numpy", seed: int = 1) -> None:
    from refdem.backend import get_backend
    from refdem.output import write_vtk_particles

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    print("Two-sphere impacts: simulated vs closed form (Hertz, e = 1)")
    print(f"{'case':48s} {'t_c (µs)':>10s} {'err %':>8s} {'δmax (µm)':>10s} {'err %':>8s} "
          f"{'Fmax (N)':>10s} {'err %':>8s}")
    rows = impact_table(backend)
    for r in rows:
        print(f"{r['case']:48s} {1e6 * r['contact_duration']:10.3f} {r['contact_duration_error_pct']:8.4f} "
              f"{1e6 * r['max_overlap']:10.3f} {r['max_overlap_error_pct']:8.4f} "
              f"{r['max_normal_force']:10.4g} {r['max_normal_force_error_pct']:8.4f}")
    import csv

    with (out / "impact_table.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    sim = pile_simulation(n_particles)
    print(f"\nPile: {sim.description}; dt = {sim.dt:.3g} s")
    res = get_backend(backend).run(sim, seed=seed, progress=True)
    n = len(res.final["x"])
    centre, h = pile_profile(res)
    H = float(np.nanmax(h))
    print(f"finished ({res.stop_reason}) at t = {res.time:.3f} s after {res.steps} steps, "
          f"{res.wall_time:.1f} s wall")
    print(f"{n} particles on the disc, {res.removed} fell off; pile height {1e3 * H:.1f} mm, "
          f"base diameter {1e3 * 2 * np.nanmax(np.where(np.isfinite(h), centre, np.nan)):.0f} mm")
    write_vtk_particles(out / "pile_final.vtk", res.final)
    plot_pile(res, out / "pile_profile.png")
    print(f"wrote {out / 'impact_table.csv'}, {out / 'pile_final.vtk'} (open in ParaView) "
          f"and {out / 'pile_profile.png'}")
