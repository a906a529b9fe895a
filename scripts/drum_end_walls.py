"""Do the drum's end discs carry numba's residual against LIGGGHTS?  (issue 14 item 7)

    python scripts/drum_end_walls.py --variants turning,smooth,still --backends numba,liggghts \
        --seeds 1,2,3,4,5,6 [--d-mm 12 --rpm 30] [--disc-sectors N] [--out CSV]

After the two CDT conventions were matched, numba's 12 mm, 30 rpm drum stays 1.5 ± 0.5° below
LIGGGHTS's (16 and 6 seeds) and its angle fluctuates more within a revolution (11.5° against
7.5°); the faceting of LIGGGHTS's shell was measured and is not the cause
(docs/rotating_drum/README.md).  The drum is 0.04 m long: at d = 12 mm it holds 3.3 particle
diameters between its end discs, so a large share of the grains touch a disc, and the discs —
flat steel walls turning with the drum, 91-sector meshes in LIGGGHTS, exact discs in the engine
— were never varied.  This runs the same test (the same fills, models and seeds as
``refdem.app.drum.compare_drum``, LIGGGHTS's conventions on both) with the end discs changed,
alike on every backend:

* ``turning``: as issue 14 defines the drum (the discs turn with it; steel);
* ``smooth``: the discs turn but are frictionless: an extra wall material, steel's elastic
  constants, whose pair with the soil has μ_s = μ_r = 0 (restitution as soil–steel), so the
  discs push only along their normal and neither their spin nor any tangential or rolling
  convention at a flat wall can matter;
* ``still``: the discs are steel but stand still while the shell turns;
* ``still_planes``: as ``still``, the discs replaced by planes at rest (for the engine the
  same contacts inside the drum; for LIGGGHTS primitive walls instead of 91-sector meshes);
* ``no_rolling``, ``no_sliding``: the discs turn, their own material, with only μ_r = 0 or
  only μ_s = 0 against the soil (which part of the discs' friction carries the residual).

If the residual is made at the discs, it changes (or vanishes) in ``smooth``; if it stays, it
is made in the shell or between the grains.  ``--disc-sectors N`` cuts LIGGGHTS's flat discs
into N sectors (the default's sagitta rule gives 91 at these sizes), ``--cdt k=v,...`` changes
the CDT conventions of both (a convention study; LIGGGHTS can only run its own, so use it with
``--backends numba``).  Every run goes to the CSV (one row per backend, variant and seed) and
the summary prints the mean ± sd per backend and variant and the numba − LIGGGHTS difference
with its standard error.

Results (23 Dec 2026, 206 runs, docs/rotating_drum/end_walls.md): frictionless discs agree to
+0.21 ± 0.38°, still discs as planes to +0.23 ± 0.70°; with the steel discs turning,
−0.89 ± 0.61° over 16 numba and 12 LIGGGHTS seeds, inside the spread of LIGGGHTS's own meshes
of the discs (12/24/91/364 sectors: 50.83, 50.46, 52.20, 51.36° on seeds 1–6).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import time

import numpy as np

from refdem import paper
from refdem.backend import get_backend
from refdem.experiments import RotatingDrum
from refdem.experiments.rotating_drum import DRUM_LENGTH
from refdem.walls import Plane

VARIANTS = ("turning", "smooth", "still", "still_planes", "no_rolling", "no_sliding")
#: the soil–disc pair of the variants that give the discs their own (RotatingDrum.soil_end_wall)
DISC_PAIR = {"smooth": dict(friction=0.0, rolling_friction=0.0), "no_rolling": dict(rolling_friction=0.0),
             "no_sliding": dict(friction=0.0)}


def experiment(variant: str, d_mm: float, rpm: float, model) -> RotatingDrum:
    """The drum of ``variant`` (RotatingDrum's end-disc options; ``still_planes`` as ``still``)."""
    if variant not in VARIANTS:
        raise SystemExit(f"unknown variant {variant!r}; valid: {', '.join(VARIANTS)}")
    kw = {}
    if variant in DISC_PAIR:
        kw["soil_end_wall"] = dataclasses.replace(paper.soil_steel_properties(), **DISC_PAIR[variant])
    if variant.startswith("still"):
        kw["end_walls"] = "still"
    return RotatingDrum(d_mm / 1e3, rpm=rpm, model=model, **kw)


def drum_simulation(ex: RotatingDrum, backend, seed: int, variant: str):
    """``ex``'s simulation on ``backend`` for ``seed``; for ``still_planes`` the discs at rest
    become planes (the same contacts inside the drum; LIGGGHTS's primitive walls, no mesh)."""
    sim = ex.simulation_for(backend, seed)
    if variant == "still_planes":
        L = 0.5 * DRUM_LENGTH
        planes = {"end_back": Plane(ex.wall_material, name="end_back", point=(0.0, -L, 0.0), normal=(0, 1, 0)),
                  "end_front": Plane(ex.wall_material, name="end_front", point=(0.0, L, 0.0), normal=(0, -1, 0))}
        sim.walls = [planes.get(w.name, w) for w in sim.walls]
    return sim


def main(variants, backends, seeds, d_mm: float, rpm: float, out, disc_sectors: int = 0, cdt: str = "") -> None:
    from refdem_liggghts import mesh
    from refdem_liggghts.backend import LiggghtsBackend

    if disc_sectors:   # LIGGGHTS: the flat discs cut into this many sectors (default: the sagitta rule, 91)
        default_facets = mesh.facets_for

        def facets_for(wall, r_min, *args, **kwargs):
            return disc_sectors if wall.z1 == wall.z0 else default_facets(wall, r_min, *args, **kwargs)
        mesh.facets_for = facets_for

    model = LiggghtsBackend.native_model(rolling="cdt")
    if cdt:   # a convention study on the engines (LIGGGHTS can run only its own)
        from refdem.contact.model import ContactModel
        opts = model["rolling"].opts | dict(kv.split("=") for kv in cdt.split(","))
        model = ContactModel(normal=model["normal"], damping=model["damping"], tangential=model["tangential"],
                             rolling=("cdt", opts), cohesion="none")
    rows = []
    for variant in variants:
        ex = experiment(variant, d_mm, rpm, model)
        disc = next(w for w in ex.walls() if w.name.startswith("end_"))
        liggghts_sectors = mesh.facets_for(disc, ex.distribution.min_radius)   # what its deck cuts
        for b in backends:
            be = get_backend(b)
            if hasattr(be, "set_workers"):
                be.set_workers(1)
            for seed in seeds:
                t0 = time.perf_counter()
                result = be.run(drum_simulation(ex, be, seed, variant), seed=seed)
                obs = ex.observables(result)
                row = {"variant": variant, "backend": b,
                       "disc_sectors": liggghts_sectors if b == "liggghts" else "exact", "cdt": cdt or "liggghts", "seed": seed, "size_mm": d_mm, "rpm": rpm,
                       "dynamic_angle_deg": obs["dynamic_angle_deg"],
                       "dynamic_angle_std_deg": obs["dynamic_angle_std_deg"],
                       "n_samples": obs["n_samples"], "lost": obs["lost"],
                       "wall_s": time.perf_counter() - t0}
                rows.append(row)
                print(f"{variant:8s} {b:9s} seed {seed}: {row['dynamic_angle_deg']:.2f}° "
                      f"(± {row['dynamic_angle_std_deg']:.2f}° within), {row['wall_s']:.0f} s", flush=True)
                if out:
                    with open(out, "w", newline="") as f:
                        w = csv.DictWriter(f, fieldnames=list(rows[0]))
                        w.writeheader()
                        w.writerows(rows)
    summarise(rows)


def summarise(rows) -> None:
    def values(variant, b, key="dynamic_angle_deg"):
        return np.array([r[key] for r in rows if r["variant"] == variant and r["backend"] == b], float)

    print("\nvariant   backend    n   angle mean ± sd    within-revolution sd")
    for variant in dict.fromkeys(r["variant"] for r in rows):
        for b in dict.fromkeys(r["backend"] for r in rows):
            a = values(variant, b)
            if len(a):
                s = values(variant, b, "dynamic_angle_std_deg")
                print(f"{variant:8s}  {b:9s} {len(a):2d}   {a.mean():6.2f} ± {a.std(ddof=1) if len(a) > 1 else 0:.2f}"
                      f"      {s.mean():.2f}")
        bs = list(dict.fromkeys(r["backend"] for r in rows))
        if len(bs) == 2:
            a, c = values(variant, bs[0]), values(variant, bs[1])
            if len(a) > 1 and len(c) > 1:
                se = math.sqrt(a.var(ddof=1) / len(a) + c.var(ddof=1) / len(c))
                print(f"{variant:8s}  {bs[0]} − {bs[1]}: {a.mean() - c.mean():+.2f} ± {se:.2f}° (s.e.)")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variants", default="turning,smooth,still")
    p.add_argument("--backends", default="numba,liggghts")
    p.add_argument("--seeds", default="1,2,3,4,5,6")
    p.add_argument("--d-mm", type=float, default=12.0)
    p.add_argument("--rpm", type=float, default=30.0)
    p.add_argument("--out", default=None)
    p.add_argument("--cdt", default="",
                   help="override CDT options of the LIGGGHTS conventions, e.g. wall_omega=relative,torsion=spin")
    p.add_argument("--disc-sectors", type=int, default=0,
                   help="LIGGGHTS only: sectors of the flat end discs' meshes (default 0: the sagitta rule's 91)")
    a = p.parse_args()
    main(a.variants.split(","), a.backends.split(","), [int(s) for s in a.seeds.split(",")], a.d_mm, a.rpm, a.out, a.disc_sectors, a.cdt)
