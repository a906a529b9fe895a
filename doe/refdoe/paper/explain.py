"""Likeliest explanations of a published cell that its recomputation does not match.

Heuristics, each stated as a possibility only: the value was truncated rather than
rounded; two digits were transposed; the difference is within what rounding of the
published *inputs* can cause; or the cell equals another cell of the same table.
"""
from __future__ import annotations

import math

import numpy as np

from refdoe.checks import decimals


def _digits(s: str) -> str:
    return "".join(ch for ch in s if ch.isdigit())


def explain(published: str, computed: float, input_range: tuple[float, float] | None = None,
            others: dict[str, str] | None = None) -> str:
    """A short text: why ``published`` may differ from ``computed``."""
    reasons = []
    p = published.strip()
    try:
        d = decimals(p)
        value = float(p)
    except ValueError:
        return ""
    scale = 10.0 ** d
    if math.floor(abs(computed) * scale + 1e-9) / scale == abs(value) and abs(value) != round(abs(computed), d):
        reasons.append(f"truncated instead of rounded ({computed:.{d + 2}f} cut to {p})")
    as_printed = f"{computed:.{d}f}"
    if sorted(_digits(as_printed)) == sorted(_digits(p)) and as_printed != p:
        reasons.append(f"digits transposed (recomputed {as_printed}, printed {p})")
    if input_range is not None:
        lo, hi = input_range
        tol = 0.5 * 10.0 ** (-d)
        if lo - tol <= value <= hi + tol:
            reasons.append("within what the rounding of the published inputs allows "
                           f"(recomputed range {lo:.{d + 1}f} to {hi:.{d + 1}f})")
    for where, text in (others or {}).items():
        if text.strip() == as_printed:
            reasons.append(f"the recomputed value is printed in {where}")
    return "; ".join(reasons)


def input_range(samples: np.ndarray) -> tuple[float, float]:
    """The range of a result over rounding draws of its inputs."""
    return float(np.min(samples)), float(np.max(samples))
