"""Comparison of a published number with its recomputation, within the published rounding.

A number printed with d decimals stands for any value within half a unit of its last
digit, so a recomputed value *matches* when |computed - published| <= 0.5 * 10^-d
(a tiny relative slack absorbs binary floating point).  A bound such as "<0.0001" matches
when the computed value satisfies it.  Integers (degrees of freedom, ranks) must be equal.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd

COLUMNS = ["table", "row", "column", "published", "computed", "difference", "status"]
_NUM = re.compile(r"^[+-]?(\d+)(?:\.(\d*))?$")


def decimals(text: str) -> int:
    """Number of decimals printed in ``text`` ("0.8450" -> 4, "2" -> 0)."""
    m = _NUM.match(str(text).strip().replace(",", ""))
    if not m:
        raise ValueError(f"not a plain number: {text!r}")
    return len(m.group(2) or "")


def tolerance(text: str) -> float:
    """Half a unit of the last printed digit."""
    return 0.5 * 10.0 ** (-decimals(text))


def compare(published: str, computed: float) -> tuple[float, str]:
    """(difference computed - published, "match" | "mismatch") for one printed cell."""
    p = str(published).strip().replace("\u2212", "-")
    if computed is None or (isinstance(computed, float) and math.isnan(computed)):
        return math.nan, "mismatch"
    c = float(computed)
    for op in ("<=", ">=", "<", ">"):
        if p.startswith(op):
            bound = float(p[len(op):])
            ok = {"<": c < bound, ">": c > bound, "<=": c <= bound, ">=": c >= bound}[op]
            return c - bound, "match" if ok else "mismatch"
    value = float(p.replace(",", ""))
    diff = c - value
    tol = tolerance(p) * (1 + 1e-9) + 1e-12 * max(1.0, abs(value))
    return diff, "match" if abs(diff) <= tol else "mismatch"


def check(table: str, row: str, column: str, published: str, computed: float) -> dict:
    """One row of checks.csv."""
    diff, status = compare(published, computed)
    return {"table": table, "row": str(row), "column": str(column), "published": str(published),
            "computed": float(computed) if computed is not None else math.nan,
            "difference": diff, "status": status}


def frame(rows: list[dict]) -> pd.DataFrame:
    """checks.csv as a DataFrame with exactly the columns ``COLUMNS``."""
    return pd.DataFrame(rows, columns=COLUMNS)


def fmt(x: float, digits: int = 4) -> str:
    """Compact number for the report."""
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "–"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"
