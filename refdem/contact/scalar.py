"""Primitives for physics written once, for one contact or for many.

A kernel written with these (plus ``np.sqrt``, ``np.cbrt``, ``np.cos``, ``np.arccos``,
``np.maximum``, arithmetic) works on NumPy arrays, where the reference evaluates it for a
whole batch of contacts, and on floats, where ``numba.njit`` compiles it into the numba
backend's contact loop (``refdem_numba.kernels`` registers the scalar versions of these
primitives with Numba).  One statement of the physics, two evaluators: every operation is
the same IEEE operation in both, so the two agree bit for bit.

Rules for such a kernel: no Python ``if`` on a value (use :func:`select`, which evaluates
both branches: keep both finite, e.g. take ``sqrt(max(x, 0))``), no in-place writes, no
attributes of arrays.
"""
from __future__ import annotations

import numpy as np


def select(cond, a, b):
    """``a`` where ``cond`` holds, else ``b`` (np.where; on floats in Numba: a if cond else b)."""
    return np.where(cond, a, b)


def clip_unit(x):
    """x clipped to [−1, 1] (the domain of arccos, against rounding)."""
    return np.minimum(np.maximum(x, -1.0), 1.0)
