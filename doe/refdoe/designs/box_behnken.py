"""Box–Behnken three-level response-surface designs.

G. E. P. Box and D. W. Behnken, "Some new three level designs for the study of
quantitative variables", *Technometrics* 2 (1960) 455–475; Myers, Montgomery &
Anderson-Cook, *Response Surface Methodology*, 3rd ed., §7.4.7.

``method="pairs"`` (default, what Design-Expert builds for 3–5 factors and pyDOE3 for any
k): a 2^2 factorial in every pair of factors with the others at 0, i.e. 4 C(k, 2) =
2k(k - 1) edge-midpoint runs plus the centre points.  ``method="bibd"`` takes Box &
Behnken's original incomplete-block plans for 6 factors (six blocks of three, 48 runs)
and 7 factors (the seven blocks of three of a balanced incomplete block design, 56 runs),
each block a 2^3 factorial.
"""
from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np
import pandas as pd

from refdoe.designs._names import factor_names

#: Box & Behnken (1960) blocks for k = 6 and 7 (factor indices from 0).
BLOCKS = {
    6: [(0, 1, 3), (1, 2, 4), (2, 3, 5), (0, 3, 4), (1, 4, 5), (0, 2, 5)],
    7: [(3, 4, 5), (0, 5, 6), (1, 4, 6), (0, 1, 3), (2, 3, 6), (0, 2, 4), (1, 2, 5)],
}


def box_behnken(factors: int | Sequence[str], center_points: int = 3,
                method: str = "pairs") -> pd.DataFrame:
    """A Box–Behnken design in coded units with ``center_points`` centre runs at the end."""
    names = factor_names(factors)
    k = len(names)
    if not 3 <= k <= 7:
        raise ValueError(f"Box–Behnken designs here take 3 to 7 factors, not {k}")
    if center_points < 0:
        raise ValueError("center_points must be >= 0")
    if method == "pairs":
        blocks = list(itertools.combinations(range(k), 2))
    elif method == "bibd":
        if k not in BLOCKS:
            raise ValueError("method='bibd' exists for 6 and 7 factors; use 'pairs'")
        blocks = BLOCKS[k]
    else:
        raise ValueError(f"unknown method {method!r}")
    rows = []
    for block in blocks:
        for signs in itertools.product((-1.0, 1.0), repeat=len(block)):
            r = np.zeros(k)
            r[list(block)] = signs
            rows.append(r)
    rows.extend(np.zeros(k) for _ in range(center_points))
    return pd.DataFrame(np.vstack(rows), columns=names)
