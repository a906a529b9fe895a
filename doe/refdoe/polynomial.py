"""Polynomial model terms in Design-Expert's notation and the coded -> actual conversion.

A term is a tuple of exponents, one per factor: for factors (A, B, C), ``(1, 0, 0)`` is A,
``(1, 1, 0)`` is AB and ``(2, 0, 0)`` is A^2; ``(0, 0, 0)`` is the intercept.  Terms are
listed as Design-Expert lists them: intercept, main effects, two-factor interactions,
squares.

A model fitted in coded units x = (X - centre) / half_range is the same surface as a
model in actual units X; substituting x into every monomial and expanding gives the
actual-unit coefficients (Design-Expert's "Final Equation in Terms of Actual Factors";
Myers, Montgomery & Anderson-Cook, *Response Surface Methodology*, 3rd ed., §2.8).
"""
from __future__ import annotations

import itertools
from math import comb
from typing import Sequence

import numpy as np
import pandas as pd

Term = tuple[int, ...]


def quadratic_terms(k: int, order: int = 2) -> list[Term]:
    """Terms of the full model: ``order`` 1 = linear, 1.5 = linear + 2FI, 2 = quadratic."""
    if order not in (1, 1.5, 2):
        raise ValueError("order is 1, 1.5 or 2")
    unit = np.eye(k, dtype=int)
    terms: list[Term] = [tuple([0] * k)]
    terms += [tuple(u) for u in unit]
    if order >= 1.5:
        terms += [tuple(unit[i] + unit[j]) for i, j in itertools.combinations(range(k), 2)]
    if order == 2:
        terms += [tuple(2 * u) for u in unit]
    return terms


def term_name(term: Term, names: Sequence[str]) -> str:
    """Design-Expert's name of a term: ``Intercept``, ``A``, ``AB``, ``A^2``."""
    if not any(term):
        return "Intercept"
    parts = []
    for e, n in zip(term, names):
        if e == 1:
            parts.append(n)
        elif e > 1:
            parts.append(f"{n}^{e}")
    sep = "" if all(len(n) == 1 for n in names) else "*"
    return sep.join(parts)


def model_matrix(x: np.ndarray, terms: Sequence[Term]) -> np.ndarray:
    """The n x p matrix of the monomials ``terms`` evaluated at the rows of ``x``."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    e = np.asarray(terms, dtype=float)  # p x k exponents
    if x.shape[1] != e.shape[1]:
        raise ValueError(f"points have {x.shape[1]} factors, terms {e.shape[1]}")
    return np.prod(x[:, None, :] ** e[None, :, :], axis=2)


def coded_to_actual(coefs: dict[Term, float], centre: Sequence[float],
                    half_range: Sequence[float]) -> dict[Term, float]:
    """Coefficients in actual units of the polynomial given in coded units.

    Each coded monomial prod_i ((X_i - c_i)/h_i)^e_i is expanded binomially; the
    result has the same set of exponents or lower ones.
    """
    out: dict[Term, float] = {}
    c = np.asarray(centre, dtype=float)
    h = np.asarray(half_range, dtype=float)
    for term, b in coefs.items():
        # per factor: list of (exponent in X, coefficient) of ((X - c)/h)^e
        pieces = []
        for e, ci, hi in zip(term, c, h):
            pieces.append([(j, comb(e, j) * (-ci) ** (e - j) / hi ** e) for j in range(e + 1)])
        for combo in itertools.product(*pieces):
            t = tuple(j for j, _ in combo)
            out[t] = out.get(t, 0.0) + b * float(np.prod([a for _, a in combo]))
    return out


def coefficient_frame(coefs: dict[Term, float], terms: Sequence[Term],
                      names: Sequence[str]) -> pd.Series:
    """Coefficients as a Series indexed by term name, in ``terms`` order."""
    return pd.Series([coefs.get(t, 0.0) for t in terms],
                     index=[term_name(t, names) for t in terms], dtype=float)
