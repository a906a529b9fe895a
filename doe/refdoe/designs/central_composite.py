"""Central composite designs (Box & Wilson 1951).

Myers, Montgomery & Anderson-Cook, *Response Surface Methodology*, 3rd ed., §7.4: a
two-level factorial (or fraction) with n_F runs, 2k axial runs at distance alpha and
n_0 centre runs.  The design is rotatable for alpha = n_F^(1/4), i.e. (2^k)^(1/4) for the
full factorial (§8.3.1).  ``face``: "circumscribed" (axial points at +-alpha, the CCC),
"inscribed" (the CCC scaled so the axial points sit at +-1, the CCI) or "faced"
(alpha = 1, the CCF / face-centred design).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from refdoe.designs._names import factor_names
from refdoe.designs.factorial import fractional_factorial, full_factorial


def rotatable_alpha(n_factorial: int) -> float:
    """alpha = n_F^(1/4), which makes the CCD rotatable."""
    return float(n_factorial) ** 0.25


def central_composite(factors: int | Sequence[str], alpha: str | float = "rotatable",
                      center_points: int = 4, face: str = "circumscribed",
                      generators: str | None = None) -> pd.DataFrame:
    """A CCD in coded units: factorial block, then axial pairs (-alpha, +alpha) per factor,
    then ``center_points`` centre runs.

    ``alpha`` is "rotatable", "spherical" (sqrt(k)) or a number; ignored for
    ``face="faced"``.  ``generators`` (e.g. ``"A B C D ABCD"``) makes the factorial part a
    fraction (:func:`refdoe.designs.fractional_factorial`); its words must number k.
    """
    names = factor_names(factors)
    k = len(names)
    if k < 2:
        raise ValueError("a CCD needs at least 2 factors")
    if generators is None:
        cube = full_factorial(names).to_numpy()
    else:
        cube = fractional_factorial(generators, names=names).to_numpy()
    n_f = cube.shape[0]
    if face == "faced":
        a = 1.0
    elif alpha == "rotatable":
        a = rotatable_alpha(n_f)
    elif alpha == "spherical":
        a = float(np.sqrt(k))
    elif isinstance(alpha, (int, float)) and alpha > 0:
        a = float(alpha)
    else:
        raise ValueError(f"unknown alpha {alpha!r}")
    axial = np.zeros((2 * k, k))
    for j in range(k):
        axial[2 * j, j], axial[2 * j + 1, j] = -a, a
    runs = np.vstack([cube, axial, np.zeros((center_points, k))])
    if face == "inscribed":
        runs = runs / a
    elif face not in ("circumscribed", "faced"):
        raise ValueError(f"unknown face {face!r}")
    return pd.DataFrame(runs, columns=names)
