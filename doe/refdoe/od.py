"""The paper's multi-objective normalisation OD (its Eqs. 14–15, "Hassan's method").

    D_i = (Y_i - Y_min) / (Y_max - Y_min)          (Eq. 15)
    OD  = (D_1 D_2 ... D_n)^(1/n)                   (Eq. 14)

with Y_min, Y_max "the minimum and maximum value of the stacking angle for each particle
size", i.e. of each response over the runs.  This is Derringer & Suich's (1980) one-sided
"maximise" desirability with r = 1 and limits at the observed range, combined by the
geometric mean (:mod:`refdoe.desirability`).  The text leaves the scope of Y_min/Y_max
and the mean open, so the alternatives are offered: ``scope="column"`` (each response's
own range, the reading of Eq. 15) or ``"global"`` (one range over all responses), and
``mean="geometric"`` (Eq. 14) or ``"arithmetic"``.
"""
from __future__ import annotations

import numpy as np
import pandas as pd


def normalised(Y, scope: str = "column") -> np.ndarray:
    """The D_i of Eq. 15 for a runs x responses array."""
    y = np.asarray(Y, dtype=float)
    if y.ndim != 2:
        raise ValueError("Y must be runs x responses")
    if scope == "column":
        lo, hi = y.min(axis=0), y.max(axis=0)
    elif scope == "global":
        lo, hi = y.min(), y.max()
    else:
        raise ValueError(f"unknown scope {scope!r}")
    span = np.asarray(hi - lo, dtype=float)
    if np.any(span == 0):
        raise ValueError("a response is constant: Eq. 15 divides by zero")
    return (y - lo) / span


def od_values(Y, scope: str = "column", mean: str = "geometric") -> np.ndarray:
    """OD of each run (Eq. 14) from the responses ``Y`` (runs x responses)."""
    d = normalised(Y.to_numpy() if isinstance(Y, pd.DataFrame) else Y, scope)
    if mean == "geometric":
        return np.prod(d, axis=1) ** (1.0 / d.shape[1])
    if mean == "arithmetic":
        return d.mean(axis=1)
    raise ValueError(f"unknown mean {mean!r}")
