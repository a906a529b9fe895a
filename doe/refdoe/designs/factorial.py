"""Two-level full and fractional factorial designs in coded units (-1, +1).

Rows are in Yates' standard order (the first factor alternates fastest), the order
Design-Expert lists as "Std" (Montgomery, *Design and Analysis of Experiments*, 8th ed.,
Wiley 2013, §6.2).  A fractional factorial 2^(k-p) is written with generators
(Box, Hunter & Hunter, *Statistics for Experimenters*, 2nd ed., 2005, ch. 6;
Montgomery §8.2): ``"A B C AB AC"`` makes a 2^(5-2) whose fourth column is the product of
columns A and B and whose fifth is AC; a leading ``-`` flips a generated column
(``"A B C -ABC"``, the other half fraction).
"""
from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np
import pandas as pd

from refdoe.designs._names import factor_names


def full_factorial(factors: int | Sequence[str]) -> pd.DataFrame:
    """The 2^k full factorial, one row per run, in standard order."""
    names = factor_names(factors)
    k = len(names)
    rows = [list(reversed(bits)) for bits in itertools.product((-1.0, 1.0), repeat=k)]
    return pd.DataFrame(rows, columns=names)


def fractional_factorial(generators: str, names: Sequence[str] | None = None) -> pd.DataFrame:
    """A 2^(k-p) fractional factorial from a generator string.

    ``generators`` holds one word per column: a single letter is a base factor, a word of
    several letters the product of those base columns, optionally negated with ``-``.
    Letters are case-insensitive.  ``names`` renames the columns (default: the words).
    """
    words = generators.split()
    if not words:
        raise ValueError("empty generator string")
    base = [w.upper() for w in words if len(w.lstrip("+-")) == 1 and not w.startswith("-")]
    if len(set(base)) != len(base):
        raise ValueError(f"base factors repeat in {generators!r}")
    core = full_factorial(base)
    cols = {}
    for w in words:
        sign = -1.0 if w.startswith("-") else 1.0
        letters = w.lstrip("+-").upper()
        missing = [c for c in letters if c not in core]
        if missing:
            raise ValueError(f"generator {w!r} uses {missing}, which are not base factors")
        cols[w.upper()] = sign * np.prod(core[list(letters)].to_numpy(), axis=1)
    out = pd.DataFrame(cols)
    if names is not None:
        if len(names) != len(words):
            raise ValueError(f"{len(names)} names for {len(words)} columns")
        out.columns = list(names)
    return out
