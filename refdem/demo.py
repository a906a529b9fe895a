"""The main job: a short demonstration of the reference backend.

1. The two-sphere impact table: simulated contact duration, peak overlap and peak force
   against the Hertz closed form for the paper's black soil and the Chung & Ooi (2011)
   tests 1–2 materials.
2. A small pile of the paper's black soil poured onto a disc, with progress, ending when
   it is at rest; a VTK file of the final state and a PNG of its side view.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from refdem.contact.model import ContactModel
from refdem.experiments.binary_impact import BinaryImpact
from refdem.materials import BLACK_SOIL, STAINLESS_STEEL, Material, PairProperties
from refdem.regions import CylinderRegion
from refdem.simulation import Insertion, Removal, Simulation, StopRule

#: paper §3.1: restitution 0.6 soil–soil, 0.38 soil–steel, steel friction 0.8; the optimum
#: (§3.3.3) μ_s = 1.045, μ_r = 0.464 (soil–soil) and μ_r = 0.215 (soil–steel)
PAPER_SOIL_SOIL = PairProperties(restitution=0.6, friction=1.045, rolling_friction=0.464)
PAPER_SOIL_STEEL = PairProperties(restitution=0.38, friction=0.8, rolling_friction=0.215)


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


def pile_simulation(n_particles: int = 2000, radius: float = 0.003, disc_radius: float = 0.15,
                    model: ContactModel | None = None, max_time: float = 3.0,
                    rest_energy: float = 1e-10) -> Simulation:
    """``n_particles`` black-soil spheres poured onto a steel disc from a cylinder above it.

    Particles fall from 2–12 cm above the disc onto its centre; any that roll off its edge
    (z below the disc) are removed.  The run ends when the mean kinetic energy per particle stays below
    ``rest_energy`` (J) — for 3 mm soil spheres 1e-10 J is an rms speed of about 1 mm/s.
    """
    from refdem.walls import Disc

    soil, steel = BLACK_SOIL, STAINLESS_STEEL
    r_in = 0.025
    insert = Insertion(region=CylinderRegion(center=(0, 0), radius=r_in, z_lo=0.02, z_hi=0.12),
                       radius=radius, material=soil.name, rate=n_particles / 0.5, total=n_particles,
                       velocity=(0.0, 0.0, -1.0))
    keep = CylinderRegion(center=(0, 0), radius=3 * disc_radius, z_lo=-radius, z_hi=1.0)
    return Simulation(
        materials=[soil, steel],
        pairs={(soil.name, soil.name): PAPER_SOIL_SOIL, (soil.name, steel.name): PAPER_SOIL_STEEL},
        model=model or ContactModel(rolling="cdt"),
        walls=[Disc(steel, center=(0, 0, 0), radius=disc_radius, name="disc")],
        insertions=[insert], removals=[Removal(keep=keep, every=50)],
        dt_fraction=0.22,  # the paper's 22 % of the Rayleigh time (§2.4)
        stop=StopRule(max_time=max_time, at_rest=True, kinetic_energy_per_particle=rest_energy,
                      min_time=0.5, check_every=100, rest_checks=3),
        description=f"{n_particles} soil spheres R={radius} m poured onto a disc R={disc_radius} m")


def pile_profile(result, bins: int = 13):
    """Heights of the pile against distance from the axis (max z + R per radial bin)."""
    x = result.final["x"]
    r = np.hypot(x[:, 0], x[:, 1])
    top = x[:, 2] + result.final["radius"]
    edges = np.linspace(0, r.max() + 1e-12, bins + 1)
    k = np.clip(np.digitize(r, edges) - 1, 0, bins - 1)
    h = np.array([top[k == b].max() if np.any(k == b) else math.nan for b in range(bins)])
    return 0.5 * (edges[1:] + edges[:-1]), h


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


def plot_pile(result, path) -> None:
    """Side view of a pile: every particle at (distance from the axis, height), and the
    outline of the highest particle per radial bin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = result.final["x"]
    r = np.hypot(x[:, 0], x[:, 1])
    centre, h = pile_profile(result)
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.scatter(1e3 * r, 1e3 * x[:, 2], s=4, alpha=0.5, label="particle centres")
    ax.plot(1e3 * centre, 1e3 * h, "k-", lw=1.5, label="top of pile (max z + R per bin)")
    ax.set_xlabel("distance from axis (mm)")
    ax.set_ylabel("height (mm)")
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{len(x)} particles at t = {result.time:.2f} s ({result.backend})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
