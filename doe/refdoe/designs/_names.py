"""Default factor names: A, B, C, ... (Design-Expert skips the letter I, and so do we)."""
from __future__ import annotations

from typing import Sequence

_LETTERS = [c for c in "ABCDEFGHJKLMNOPQRSTUVWXYZ"]


def factor_names(factors: int | Sequence[str]) -> list[str]:
    """Names for ``factors``: given names as they are, or the first ``factors`` letters."""
    if isinstance(factors, int):
        if factors < 1:
            raise ValueError("need at least one factor")
        if factors <= len(_LETTERS):
            return _LETTERS[:factors]
        return [f"X{i + 1}" for i in range(factors)]
    names = [str(n) for n in factors]
    if len(set(names)) != len(names):
        raise ValueError(f"factor names repeat: {names}")
    if not names:
        raise ValueError("need at least one factor")
    return names
