"""Does the faceting of LIGGGHTS's drum explain its residual against numba?  (issue 14 item 7)

    python scripts/drum_faceting.py --sectors 180 --seeds 1,2,3,4,5,6 [--out CSV]

After the two CDT conventions were matched, numba's 12 mm, 30 rpm drum stays 1.5 ± 0.5° below
LIGGGHTS's (docs/rotating_drum/README.md); LIGGGHTS's drum is a triangulated shell and two
triangulated end discs, the engine's are exact surfaces, and the faceting was the untested
candidate.  LIGGGHTS's shell has 720 sectors by default (refdem_liggghts.mesh.facets_for: the
cap; facets 0.87 mm wide, 0.15 r at d = 12 mm).  This runs the same drum on LIGGGHTS with
coarser facets (``--sectors``: the shell's sector count, set through
``LiggghtsBackend(mesh_sector_width=...)``): if the faceting raises the angle, fewer sectors
raise it more, and the trend says how much of the residual the default's 720 can hold.
Same experiment, model (LIGGGHTS's conventions) and seeds as ``compare_drum``, so the fill
is the same particle set as docs/rotating_drum/drum_compare_12mm_30rpm.csv's runs.
"""
from __future__ import annotations

import argparse
import csv
import math

import numpy as np

from refdem.experiments import RotatingDrum
from refdem.experiments.rotating_drum import DRUM_DIAMETER
from refdem_liggghts.backend import LiggghtsBackend


def main(d_mm: float, rpm: float, sectors: int, seeds, out) -> None:
    r = d_mm / 2e3
    # facets_for's curved-wall rule: n = ceil(2π ρ / (width · r_min)); the shell's ρ is the drum's
    width = math.pi * DRUM_DIAMETER / (sectors * r) * (1 + 1e-9)
    be = LiggghtsBackend(mesh_sector_width=width)
    ex = RotatingDrum(d_mm / 1e3, rpm=rpm, model=LiggghtsBackend.native_model(rolling="cdt"))
    rows = []
    for seed in seeds:
        obs = ex.run(backend=be, seed=seed)
        rows.append({"backend": "liggghts", "sectors": sectors, "seed": seed, "size_mm": d_mm, "rpm": rpm,
                     "dynamic_angle_deg": obs["dynamic_angle_deg"],
                     "dynamic_angle_std_deg": obs["dynamic_angle_std_deg"],
                     "n_samples": obs["n_samples"], "wall_time": obs["wall_time"]})
        print(f"  {sectors} sectors seed {seed}: {obs['dynamic_angle_deg']:.2f}°, {obs['wall_time']:.0f} s", flush=True)
    a = np.array([x["dynamic_angle_deg"] for x in rows])
    print(f"{sectors} sectors: {a.mean():.2f} ± {a.std(ddof=1):.2f}° over {len(a)} seeds "
          f"(standard error {a.std(ddof=1) / math.sqrt(len(a)):.2f}°)")
    if out:
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-mm", type=float, default=12.0)
    ap.add_argument("--rpm", type=float, default=30.0)
    ap.add_argument("--sectors", type=int, default=180)
    ap.add_argument("--seeds", default="1,2,3,4,5,6")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    main(a.size_mm, a.rpm, a.sectors, [int(s) for s in a.seeds.split(",")], a.out)
