"""Does the faceting of LIGGGHTS's meshed walls explain its residual against numba?  (issue 14 item 7)

    python scripts/mesh_faceting.py drum   --sectors 180 --seeds 1,2,3,4,5,6 [--out CSV]
    python scripts/mesh_faceting.py funnel --sectors 180 --seeds 11,12,13,14,15 [--out CSV]

After the two CDT conventions were matched, two residuals stay between the engines
(docs/funnel_compare/gap.md): numba's 12 mm, 30 rpm drum 1.5 ± 0.5° below LIGGGHTS's, and
numba's 6 mm funnel 0.46° below it.  LIGGGHTS's walls are triangulated (the drum's shell and end
discs; the funnel's cone and sump disc), the engine's are exact surfaces, and the faceting was
an untested candidate.  A curved wall gets 720 sectors by default at these sizes
(refdem_liggghts.mesh.facets_for: the cap).  This runs the same test on LIGGGHTS with coarser
facets on its curved walls (``--sectors``: the sector count at the wall's narrow end — the
drum's shell, the funnel's cone at its outlet — set through
``LiggghtsBackend(mesh_sector_width=...)``; flat discs keep their count): if the faceting
moves the angle, fewer sectors move it more, and the trend says how much of the residual the
default can hold.  ``--sectors 0`` runs the default mesh (to pair seeds measured elsewhere); a
count above the default cap (``refdem_liggghts.mesh.MAX_SECTORS``, 720) lifts the cap for the
run.  Results (180, 360, 720, 1440 sectors on the 6 mm funnel; 180 on the drum):
docs/funnel_compare/gap.md.

Same experiments, models (LIGGGHTS's conventions) and seeds as the comparisons they pair with:
the drum as ``compare_drum`` (so the fill is the particle set of
docs/rotating_drum/drum_compare_12mm_30rpm.csv's runs), the funnel at issue 14 item 7's
properties as ``scripts/cdt_convention_shares.py`` (soil–soil μ_s 0.6, μ_r 0.2; soil–steel
μ_r 0.1).
"""
from __future__ import annotations

import argparse
import csv
import math

import numpy as np

from refdem import paper
from refdem.experiments import FunnelRepose, RotatingDrum
from refdem.experiments.rotating_drum import DRUM_DIAMETER
from refdem_liggghts import mesh
from refdem_liggghts.backend import LiggghtsBackend


def experiment(test: str, d_mm: float, rpm: float, model):
    """(the experiment, the observables to record, ρ of its curved walls' narrow end (m))."""
    if test == "drum":
        return (RotatingDrum(d_mm / 1e3, rpm=rpm, model=model),
                ("dynamic_angle_deg", "dynamic_angle_std_deg", "n_samples"), 0.5 * DRUM_DIAMETER)
    ss = paper.soil_soil_properties(friction=0.6, rolling_friction=0.2)
    sw = paper.soil_steel_properties(rolling_friction=0.1)
    ex = FunnelRepose(d_mm / 1e3, soil_soil=ss, soil_wall=sw, model=model)
    return ex, ("angle_height_deg", "angle_fit_deg"), 0.5 * ex.outlet_diameter


def main(test: str, d_mm: float, rpm: float, sectors: int, seeds, out) -> None:
    r = d_mm / 2e3
    ex, names, rho = experiment(test, d_mm, rpm, LiggghtsBackend.native_model(rolling="cdt"))
    # facets_for's curved-wall rule: n = ceil(2π ρ / (width · r_min)), ρ at the narrow end
    width = 2.0 * math.pi * rho / (sectors * r) * (1 + 1e-9) if sectors else None
    if sectors > mesh.MAX_SECTORS:   # finer than the default cap: lifted for this study
        mesh.MAX_SECTORS = sectors
    be = LiggghtsBackend(mesh_sector_width=width)
    label = sectors or "default"
    rows = []
    for seed in seeds:
        obs = ex.run(backend=be, seed=seed, progress=False)
        rows.append({"test": test, "backend": "liggghts", "sectors": label, "seed": seed,
                     "size_mm": d_mm, "rpm": rpm if test == "drum" else "",
                     **{n: obs[n] for n in names}, "wall_time": obs["wall_time"]})
        print(f"  {label} sectors seed {seed}: {obs[names[0]]:.2f}°, {obs['wall_time']:.0f} s", flush=True)
        if out:   # written after every run: a long sweep stopped half-way keeps what it did
            with open(out, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
    a = np.array([x[names[0]] for x in rows])
    sd = a.std(ddof=1) if a.size > 1 else float("nan")
    print(f"{label} sectors: {names[0]} {a.mean():.2f} ± {sd:.2f}° over {len(a)} seeds "
          f"(standard error {sd / math.sqrt(len(a)):.2f}°)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("test", choices=("drum", "funnel"))
    ap.add_argument("--size-mm", type=float, default=None, help="default: drum 12, funnel 6")
    ap.add_argument("--rpm", type=float, default=30.0, help="the drum's speed")
    ap.add_argument("--sectors", type=int, default=180, help="0: LIGGGHTS's default mesh")
    ap.add_argument("--seeds", default=None, help="default: drum 1-6, funnel 11-15")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    size = a.size_mm or (12.0 if a.test == "drum" else 6.0)
    seeds = a.seeds or ("1,2,3,4,5,6" if a.test == "drum" else "11,12,13,14,15")
    main(a.test, size, a.rpm, a.sectors, [int(s) for s in seeds.split(",")], a.out)
