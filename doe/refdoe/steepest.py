"""The path of steepest ascent (or descent) from a first-order model.

Myers, Montgomery & Anderson-Cook, *Response Surface Methodology*, 3rd ed., §5.2: fit
y = b0 + sum b_j x_j in coded units; the path moves from the design centre along the
gradient, x_j proportional to b_j.  Choose a base factor i and its step Delta_i in actual
units; in coded units the base step is Delta_i / half_range_i and every other factor
moves Delta x_j = b_j / (b_i / Delta x_i) per step (§5.2.1, the procedure of Example 5.1).
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import pandas as pd
import statsmodels.api as sm

from refdoe.factors import Factor


def first_order_coefficients(design: pd.DataFrame, y: Sequence[float],
                             columns: Sequence[str] | None = None) -> pd.Series:
    """Least-squares b_j of the first-order model in coded units (statsmodels OLS)."""
    cols = list(design.columns) if columns is None else list(columns)
    x = sm.add_constant(design[cols].to_numpy(dtype=float), has_constant="add")
    res = sm.OLS(np.asarray(y, dtype=float), x).fit()
    return pd.Series(res.params[1:], index=cols)


def steepest_path(coefficients: Mapping[str, float], factors: Sequence[Factor],
                  base: str | None = None, base_step: float | None = None,
                  n_steps: int = 5, descent: bool = False,
                  start: Mapping[str, float] | None = None) -> pd.DataFrame:
    """Points on the path of steepest ascent (``descent=True``: descent).

    ``base`` defaults to the factor with the largest |b|; ``base_step`` (actual units)
    defaults to one half-range of the base factor (one coded unit).  Row 0 is the origin
    (the design centre, or ``start`` in coded units); row s is origin + s * step.
    Columns: ``step``, then ``<name>_coded`` and ``<name>`` (actual) for each factor.
    """
    fac = {f.name: f for f in factors}
    b = pd.Series({n: float(coefficients[n]) for n in fac})
    if np.allclose(b.to_numpy(), 0.0):
        raise ValueError("all first-order coefficients are zero: no direction")
    if descent:
        b = -b
    base = str(b.abs().idxmax()) if base is None else base
    if b[base] == 0:
        raise ValueError(f"base factor {base!r} has a zero coefficient")
    dx_base = 1.0 if base_step is None else abs(base_step) / fac[base].half_range
    dx = b / (abs(b[base]) / dx_base)
    origin = pd.Series({n: (start or {}).get(n, 0.0) for n in fac}, dtype=float)
    rows = []
    for s in range(n_steps + 1):
        row = {"step": s}
        for n, f in fac.items():
            c = origin[n] + s * dx[n]
            row[f"{n}_coded"] = c
            row[n] = float(f.to_actual(c))
        rows.append(row)
    out = pd.DataFrame(rows)
    out.attrs["coded_step"] = dx.to_dict()
    out.attrs["base"] = base
    return out
