"""Derringer–Suich desirability functions and the overall desirability.

G. Derringer and R. Suich, "Simultaneous optimization of several response variables",
*Journal of Quality Technology* 12 (1980) 214–219, Eqs. (1)–(4); Myers, Montgomery &
Anderson-Cook, *Response Surface Methodology*, 3rd ed., §7.3.  For limits L < U:

* maximise:  d = 0 below L, ((y - L)/(U - L))^r on [L, U], 1 above U;
* minimise:  d = 1 below L, ((U - y)/(U - L))^r on [L, U], 0 above U;
* target T:  d = ((y - L)/(T - L))^s on [L, T], ((U - y)/(U - T))^t on [T, U], 0 outside.

The overall desirability is the geometric mean D = (prod d_i)^(1/m); with Design-Expert's
importances w_i (1–5) it is the weighted geometric mean (prod d_i^w_i)^(1 / sum w_i).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class Goal:
    """One response's goal: ``kind`` is "maximise", "minimise" or "target"."""

    kind: str
    low: float
    high: float
    target: float | None = None
    weight: float = 1.0          # r (max/min) or s (target, lower side)
    weight_high: float = 1.0     # t (target, upper side)
    importance: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ("maximise", "minimise", "target"):
            raise ValueError(f"unknown goal {self.kind!r}")
        if not self.high > self.low:
            raise ValueError("high must exceed low")
        if self.kind == "target" and not (self.target is not None
                                          and self.low <= self.target <= self.high):
            raise ValueError("a target goal needs low <= target <= high")
        if self.weight <= 0 or self.weight_high <= 0 or self.importance <= 0:
            raise ValueError("weights and importance must be positive")

    def __call__(self, y):
        """Desirability d(y) in [0, 1] (array in, array out)."""
        y = np.asarray(y, dtype=float)
        lo, hi = self.low, self.high
        if self.kind == "maximise":
            return np.clip((y - lo) / (hi - lo), 0.0, 1.0) ** self.weight
        if self.kind == "minimise":
            return np.clip((hi - y) / (hi - lo), 0.0, 1.0) ** self.weight
        t = float(self.target)
        below = np.clip((y - lo) / (t - lo), 0.0, 1.0) ** self.weight if t > lo else (y >= lo) * 1.0
        above = np.clip((hi - y) / (hi - t), 0.0, 1.0) ** self.weight_high if hi > t else (y <= hi) * 1.0
        return np.where(y <= t, below, above)


def maximise(low: float, high: float, weight: float = 1.0, importance: float = 1.0) -> Goal:
    return Goal("maximise", low, high, weight=weight, importance=importance)


def minimise(low: float, high: float, weight: float = 1.0, importance: float = 1.0) -> Goal:
    return Goal("minimise", low, high, weight=weight, importance=importance)


def target(low: float, target: float, high: float, weight_low: float = 1.0,
           weight_high: float = 1.0, importance: float = 1.0) -> Goal:
    return Goal("target", low, high, target=target, weight=weight_low,
                weight_high=weight_high, importance=importance)


def overall_desirability(d: Sequence | np.ndarray, importances: Sequence[float] | None = None):
    """Weighted geometric mean of individual desirabilities along the last axis."""
    d = np.asarray(d, dtype=float)
    w = np.ones(d.shape[-1]) if importances is None else np.asarray(importances, dtype=float)
    if w.shape != (d.shape[-1],):
        raise ValueError("one importance per response")
    with np.errstate(divide="ignore"):
        logd = np.where(d > 0, np.log(np.where(d > 0, d, 1.0)), -np.inf)
    return np.exp((logd * w).sum(axis=-1) / w.sum())


def desirabilities(predictions: Mapping[str, float], goals: Mapping[str, Goal]) -> dict[str, float]:
    """d_i of each predicted response that has a goal."""
    return {k: float(g(predictions[k])) for k, g in goals.items()}
