"""Polynomial response-surface models (first order, 2FI, full quadratic) on statsmodels.

The model is fitted by ordinary least squares (``statsmodels.api.OLS``) in coded units,
as Design-Expert fits it; the same surface in actual units follows by expanding the coded
polynomial (:func:`refdoe.polynomial.coded_to_actual`).  Myers, Montgomery &
Anderson-Cook, *Response Surface Methodology*, 3rd ed., ch. 2–3 and 6.

``fit_response_surface`` returns a :class:`ResponseSurface`; its ANOVA table and fit
statistics are in :mod:`refdoe.anova`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd
import statsmodels.api as sm

from refdoe.factors import Factor
from refdoe.polynomial import (Term, coded_to_actual, coefficient_frame, model_matrix,
                               quadratic_terms, term_name)


@dataclass
class ResponseSurface:
    """A fitted polynomial model of one response in coded factors."""

    names: list[str]
    terms: list[Term]
    x: np.ndarray
    y: np.ndarray
    results: object  # statsmodels RegressionResults
    factors: list[Factor] | None = None
    response: str = "y"
    term_names: list[str] = field(init=False)

    def __post_init__(self) -> None:
        self.term_names = [term_name(t, self.names) for t in self.terms]

    # ------------------------------------------------------------------ coefficients
    @property
    def coefficients(self) -> pd.Series:
        """Coefficients in coded units, indexed by Design-Expert term names."""
        return pd.Series(np.asarray(self.results.params), index=self.term_names)

    @property
    def standard_errors(self) -> pd.Series:
        return pd.Series(np.asarray(self.results.bse), index=self.term_names)

    def actual_coefficients(self) -> pd.Series:
        """Coefficients of the same surface in actual units (needs ``factors``)."""
        if self.factors is None:
            raise ValueError("no factors given: actual units unknown")
        coded = dict(zip(self.terms, np.asarray(self.results.params)))
        act = coded_to_actual(coded, [f.centre for f in self.factors],
                              [f.half_range for f in self.factors])
        return coefficient_frame(act, self.terms, self.names)

    # ------------------------------------------------------------------ prediction
    def _coded(self, x, actual: bool) -> np.ndarray:
        if isinstance(x, pd.DataFrame):
            x = x[self.names].to_numpy(dtype=float)
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if actual:
            if self.factors is None:
                raise ValueError("no factors given: actual units unknown")
            x = np.column_stack([f.to_coded(x[:, j]) for j, f in enumerate(self.factors)])
        return x

    def predict(self, x, actual: bool = False) -> np.ndarray:
        """Predicted mean response at points ``x`` (rows; coded unless ``actual``)."""
        return model_matrix(self._coded(x, actual), self.terms) @ np.asarray(self.results.params)

    def predict_intervals(self, x, actual: bool = False, alpha: float = 0.05) -> pd.DataFrame:
        """Mean, its confidence interval and the prediction interval of one new run
        (Design-Expert's "95% CI" and "95% PI"; Myers et al. §2.7) at points ``x``."""
        xm = model_matrix(self._coded(x, actual), self.terms)
        sf = self.results.get_prediction(xm).summary_frame(alpha=alpha)
        return pd.DataFrame({"mean": sf["mean"].to_numpy(),
                             "se_mean": sf["mean_se"].to_numpy(),
                             "ci_low": sf["mean_ci_lower"].to_numpy(),
                             "ci_high": sf["mean_ci_upper"].to_numpy(),
                             "pi_low": sf["obs_ci_lower"].to_numpy(),
                             "pi_high": sf["obs_ci_upper"].to_numpy()})

    def equation(self, actual: bool = False, digits: int = 4) -> str:
        """The fitted equation as text, e.g. ``y = 0.51 + 0.33 B + ...``."""
        c = self.actual_coefficients() if actual else self.coefficients
        parts = [f"{c.iloc[0]:.{digits}g}"]
        for name, v in c.iloc[1:].items():
            parts.append(f"{'-' if v < 0 else '+'} {abs(v):.{digits}g} {name}")
        return f"{self.response} = " + " ".join(parts)


def fit_response_surface(design: pd.DataFrame, y: Sequence[float],
                         factors: Sequence[Factor] | Sequence[str] | None = None,
                         order: float = 2, terms: Sequence[Term] | None = None,
                         response: str = "y") -> ResponseSurface:
    """Fit a polynomial model to a coded design.

    ``factors``: :class:`~refdoe.factors.Factor` objects (enables actual units) or column
    names; default every column of ``design``.  ``order``: 1, 1.5 (2FI) or 2 (full
    quadratic); ``terms`` overrides it with an explicit (e.g. reduced) term list.
    """
    if factors is None:
        names, fobjs = list(design.columns), None
    elif all(isinstance(f, Factor) for f in factors):
        fobjs = list(factors)
        names = [f.name for f in fobjs]
    else:
        names, fobjs = [str(f) for f in factors], None
    x = design[names].to_numpy(dtype=float)
    yv = np.asarray(y, dtype=float)
    if len(yv) != len(x):
        raise ValueError(f"{len(yv)} responses for {len(x)} runs")
    tl = list(terms) if terms is not None else quadratic_terms(len(names), order)
    xm = model_matrix(x, tl)
    if np.linalg.matrix_rank(xm) < xm.shape[1]:
        raise ValueError("the design cannot estimate this model (rank-deficient)")
    res = sm.OLS(yv, xm).fit()
    return ResponseSurface(names=names, terms=tl, x=x, y=yv, results=res, factors=fobjs,
                           response=response)
