"""Files for looking at results: VTK (ParaView) and CSV."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def write_vtk_particles(path: str | Path, state: dict) -> Path:
    """Write particles as a legacy-VTK POLYDATA file (ASCII) that ParaView opens directly.

    ``state`` is a mapping with at least ``x`` (N, 3) and ``radius`` (N,); ``v``, ``omega``,
    ``force`` and ``ids`` are written as point data when present.  In ParaView, apply the
    *Glyph* filter (sphere, scale by ``radius``, factor 2) to see the spheres.
    """
    path = Path(path)
    x = np.asarray(state["x"], float).reshape(-1, 3)
    n = x.shape[0]
    lines = ["# vtk DataFile Version 3.0", "refdem particles", "ASCII", "DATASET POLYDATA",
             f"POINTS {n} double"]
    lines += [f"{a:.9g} {b:.9g} {c:.9g}" for a, b, c in x]
    lines.append(f"VERTICES {n} {2 * n}")
    lines += [f"1 {k}" for k in range(n)]
    lines.append(f"POINT_DATA {n}")
    lines += ["SCALARS radius double 1", "LOOKUP_TABLE default"]
    lines += [f"{r:.9g}" for r in np.asarray(state["radius"], float).reshape(n)]
    if "ids" in state:
        lines += ["SCALARS id int 1", "LOOKUP_TABLE default"]
        lines += [str(int(i)) for i in np.asarray(state["ids"]).reshape(n)]
    for name in ("v", "omega", "force"):
        if name in state:
            lines.append(f"VECTORS {name} double")
            lines += [f"{a:.9g} {b:.9g} {c:.9g}" for a, b, c in np.asarray(state[name], float).reshape(n, 3)]
    path.write_text("\n".join(lines) + "\n")
    return path
