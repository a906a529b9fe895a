"""Primitives for physics written once, for one contact or for many.

A kernel written with these (plus ``np.sqrt``, ``np.maximum``, ``np.minimum`` and the four
arithmetic operations) works on NumPy arrays, where the reference evaluates it for a whole
batch of contacts, and on floats, where ``numba.njit`` compiles it into the numba backend's
contact loop (``refdem_numba.laws`` swaps in the scalar versions of these primitives).  One
statement of the physics, two evaluators, the same IEEE operations in both, so the two agree
bit for bit.

Why the transcendental functions are primitives: NumPy evaluates ``np.cbrt``, ``np.arccos``
(…) on arrays with its own SIMD loops, which differ from the C library's ``cbrt``/``acos``
in the last bit for some arguments (measured: half of 10⁵ random cube roots), while Numba
calls the C library.  So here they map the C library's function (Python's ``math``) over the
elements: slower than NumPy's loop, exact to the bit the same as the compiled kernel.
(+, −, ×, ÷ and √ are correctly rounded by IEEE 754 everywhere.)

Rules for such a kernel: no Python ``if`` on a value (use :func:`select`, which evaluates
both branches: keep both finite, e.g. take ``sqrt(max(x, 0))``), no ``**`` (write x*x*x:
NumPy's and Numba's ``pow`` need not agree), no in-place writes, no attributes of arrays;
helper functions it calls must live in the same module (they are compiled with it).
"""
from __future__ import annotations

import math

import numpy as np

_cbrt = np.frompyfunc(math.cbrt, 1, 1)
_acos = np.frompyfunc(math.acos, 1, 1)
_cos = np.frompyfunc(math.cos, 1, 1)


def select(cond, a, b):
    """``a`` where ``cond`` holds, else ``b`` (np.where; on floats in Numba: a if cond else b)."""
    return np.where(cond, a, b)


def clip_unit(x):
    """x clipped to [−1, 1] (the domain of arccos, against rounding)."""
    return np.minimum(np.maximum(x, -1.0), 1.0)


def cbrt(x):
    """Real cube root, the C library's (math.cbrt) element by element."""
    return np.asarray(_cbrt(x), dtype=float)


def acos(x):
    """arccos, the C library's (math.acos) element by element."""
    return np.asarray(_acos(x), dtype=float)


def cos(x):
    """cos, the C library's (math.cos) element by element."""
    return np.asarray(_cos(x), dtype=float)
