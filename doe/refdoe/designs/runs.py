"""Run-level operations on a design: centre points, replicates, randomised run order.

A design is a DataFrame of coded levels, one row per run; its index is the standard
order (Design-Expert's "Std"), kept through replication and randomisation so that the
run order (Design-Expert's "Run") is the row position.  Randomising the run order is the
basic protection against time trends and uncontrolled variables (Montgomery, *Design and
Analysis of Experiments*, 8th ed., §1.3).
"""
from __future__ import annotations

import numpy as np
import pandas as pd


def _std(design: pd.DataFrame) -> pd.DataFrame:
    out = design.reset_index(drop=True)
    out.index = pd.RangeIndex(1, len(out) + 1, name="std")
    return out


def add_centre_points(design: pd.DataFrame, n: int) -> pd.DataFrame:
    """``design`` with ``n`` runs at the centre (all coded levels 0) appended."""
    if n < 0:
        raise ValueError("n must be >= 0")
    centre = pd.DataFrame(np.zeros((n, design.shape[1])), columns=design.columns)
    return _std(pd.concat([design, centre], ignore_index=True))


def replicate(design: pd.DataFrame, n: int) -> pd.DataFrame:
    """``n`` complete replicates of ``design`` (n * runs rows) in standard order."""
    if n < 1:
        raise ValueError("n must be >= 1")
    return _std(pd.concat([design] * n, ignore_index=True))


def randomise(design: pd.DataFrame, seed: int | None) -> pd.DataFrame:
    """The rows of ``design`` in a random run order drawn from ``seed``.

    The index (standard order) travels with each row; the same seed gives the same order.
    """
    d = design if design.index.name == "std" else _std(design)
    order = np.random.default_rng(seed).permutation(len(d))
    return d.iloc[order]


randomize = randomise
