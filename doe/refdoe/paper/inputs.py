"""The paper's published inputs, read through :func:`refdoe.data.load_table`, and the
factor coding of its Box–Behnken design.

The Box–Behnken actual levels are not printed.  §3.2 puts the centre at level 4 of the
steepest-ascent path (Table 5: B = 1.25, C = 0.37, F = 0.29); the half-ranges are taken
as the steepest-ascent step (0.35, 0.12, 0.08) — an inference, confirmed when Eq. 16
(actual units) follows from Table 6 with this coding.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from refdoe.checks import tolerance
from refdoe.data import load_table
from refdoe.factors import Factor

SIZES = ["0.75mm", "2mm", "4mm", "6mm", "8mm", "10mm"]
ANGLES = [f"angle_{s}" for s in SIZES]
PB_COLUMNS = list("ABCDEF") + [f"V{i}" for i in range(1, 6)]
REAL = list("ABCDEF")


@dataclass
class PaperInputs:
    text: dict[str, pd.DataFrame]      # every table with cells as printed
    num: dict[str, pd.DataFrame]       # the same, numeric where that makes sense
    factors: list[Factor]              # B, C, F of the Box–Behnken design
    optimum_actual: dict[str, float]
    measured_angle: float
    target_angle_333: float


def _numeric(df: pd.DataFrame) -> pd.DataFrame:
    out = df.copy()
    for c in out.columns:
        conv = pd.to_numeric(out[c].str.replace(",", "", regex=False), errors="coerce")
        if conv.notna().sum() == (out[c] != "").sum() and (out[c] != "").any():
            out[c] = conv
    return out


def load_inputs() -> PaperInputs:
    names = ["table1", "table2", "table3", "table4", "table5", "table6", "table7",
             "angle_of_repose", "reported_values", "errors_normalisation", "eq16",
             "sieve_fractions"]
    text = {n: load_table(f"paper/{n}", dtype=str).data for n in names}
    num = {n: _numeric(t) for n, t in text.items()}
    t5 = num["table5"]
    centre = t5.iloc[3]
    steps = t5.iloc[1] - t5.iloc[0]
    cols = ["B_static_friction_soil_soil", "C_rolling_friction_soil_soil",
            "F_rolling_friction_soil_steel"]
    factors = [Factor.from_centre(n, float(centre[c]), float(steps[c]))
               for n, c in zip("BCF", cols)]
    rv = text["reported_values"].set_index("quantity")["value"]
    opt = {k: float(rv[q]) for k, q in zip("BCF", [
        "optimum soil–soil static friction coefficient (B)",
        "optimum soil–soil rolling friction coefficient (C)",
        "optimum soil–steel rolling friction coefficient (F)"])}
    ang = num["angle_of_repose"]["value"].to_numpy()
    return PaperInputs(text=text, num=num, factors=factors, optimum_actual=opt,
                       measured_angle=float(ang[0]), target_angle_333=float(ang[1]))


def half_units(text: pd.DataFrame) -> np.ndarray:
    """Half a unit of the last printed digit of every cell of ``text``."""
    return np.vectorize(tolerance)(text.to_numpy())


def rounding_draws(values: np.ndarray, half: np.ndarray, n: int = 2000, seed: int = 0) -> np.ndarray:
    """``n`` copies of ``values``, each cell moved uniformly within +-``half`` (its printed
    rounding): how far rounding of the published inputs alone can move a result."""
    rng = np.random.default_rng(seed)
    return values[None, ...] + rng.uniform(-1.0, 1.0, size=(n,) + values.shape) * half
