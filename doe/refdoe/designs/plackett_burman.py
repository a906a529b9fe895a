"""Plackett–Burman two-level screening designs.

R. L. Plackett and J. P. Burman, "The design of optimum multifactorial experiments",
*Biometrika* 33 (1946) 305–325: for N = 8, 12, 16, 20, 24 the design is the N - 1 cyclic
shifts of the generating row printed there, plus a row of minus signs; every pair of
columns is orthogonal and each column holds N/2 plus and N/2 minus signs.  For N a power
of two above 24 the design is taken from Sylvester's Hadamard matrix (same properties).

Columns not needed for real factors are *dummy* factors (Design-Expert: "dummy" or
"virtual" factors; the paper's V1–V5): their effects estimate the experimental error in a
screening analysis (:mod:`refdoe.screening`).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd
from scipy.linalg import hadamard

from refdoe.designs._names import factor_names

#: Generating rows of Plackett & Burman (1946), "+" = +1, "-" = -1.
GENERATORS = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}


def _matrix(n_runs: int) -> np.ndarray:
    """The N x (N - 1) Plackett–Burman matrix of +-1."""
    if n_runs in GENERATORS:
        g = np.array([1.0 if c == "+" else -1.0 for c in GENERATORS[n_runs]])
        rows = [np.roll(g, i) for i in range(n_runs - 1)]
        rows.append(-np.ones(n_runs - 1))
        return np.vstack(rows)
    if n_runs >= 4 and n_runs & (n_runs - 1) == 0:
        h = hadamard(n_runs).astype(float)
        return -h[:, 1:]  # drop the column of ones; row 0 becomes the row of minuses
    raise ValueError(f"no Plackett–Burman design for N = {n_runs} here "
                     f"(have {sorted(GENERATORS)} and powers of two)")


def plackett_burman(factors: int | Sequence[str], n_runs: int | None = None,
                    dummy_prefix: str = "V") -> pd.DataFrame:
    """A Plackett–Burman design for ``factors`` with every spare column as a dummy factor.

    ``n_runs`` defaults to the smallest N (a multiple of 4) with N - 1 >= number of
    factors.  The real factors take the first columns; the remaining N - 1 - k columns are
    named ``V1``, ``V2``, ... (``dummy_prefix``).  Add centre points with
    :func:`refdoe.designs.add_centre_points`.
    """
    names = factor_names(factors)
    k = len(names)
    if n_runs is None:
        n_runs = 4 * (k // 4 + 1)
        while n_runs not in GENERATORS and n_runs & (n_runs - 1):
            n_runs += 4
    if n_runs - 1 < k:
        raise ValueError(f"N = {n_runs} runs hold at most {n_runs - 1} factors, not {k}")
    m = _matrix(n_runs)
    dummies = [f"{dummy_prefix}{i + 1}" for i in range(n_runs - 1 - k)]
    clash = set(dummies) & set(names)
    if clash:
        raise ValueError(f"dummy names {sorted(clash)} clash with factor names")
    return pd.DataFrame(m, columns=names + dummies)


def dummy_columns(design: pd.DataFrame, dummy_prefix: str = "V") -> list[str]:
    """Columns of ``design`` named like dummies (``V1``, ``V2``, ...)."""
    return [c for c in design.columns
            if c.startswith(dummy_prefix) and c[len(dummy_prefix):].isdigit()]
