"""Bounded multi-start optimisation over a design region, with prediction intervals.

Design-Expert's numerical optimisation maximises the overall desirability by the downhill
simplex (Nelder–Mead) from many starting points inside the factor ranges (Stat-Ease,
"Numerical optimization" help; Myers, Montgomery & Anderson-Cook, *Response Surface
Methodology*, 3rd ed., §7.3).  Here: the design centre plus a seeded Latin hypercube of
starts in the box, each run by scipy's bounded Nelder–Mead; the best point is returned with
every response's predicted mean and 95 % confidence and prediction intervals.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import optimize as so
from scipy.stats import qmc

from refdoe.desirability import Goal, overall_desirability
from refdoe.polynomial import model_matrix
from refdoe.rsm import ResponseSurface


@dataclass
class Optimum:
    """The best point found: coded and actual settings, responses, objective."""

    coded: pd.Series
    actual: pd.Series | None
    responses: pd.DataFrame   # index: response; predicted, ci_low, ci_high, pi_low, pi_high[, d]
    objective: float
    desirability: float | None
    n_starts: int


def multistart_minimise(fun: Callable[[np.ndarray], float], bounds: Sequence[tuple[float, float]],
                        n_starts: int = 20, seed: int | None = 0) -> so.OptimizeResult:
    """Minimise ``fun`` in a box from the box centre and ``n_starts - 1`` Latin-hypercube
    starts (seeded); the best local result (bounded Nelder–Mead) is returned."""
    b = np.asarray(bounds, dtype=float)
    lo, hi = b[:, 0], b[:, 1]
    starts = [0.5 * (lo + hi)]
    if n_starts > 1:
        u = qmc.LatinHypercube(d=len(b), seed=np.random.default_rng(seed)).random(n_starts - 1)
        starts += list(qmc.scale(u, lo, hi))
    best = None
    for x0 in starts:
        r = so.minimize(fun, x0, method="Nelder-Mead", bounds=list(map(tuple, b)),
                        options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 4000})
        if best is None or r.fun < best.fun:
            best = r
    return best


def _responses_at(models: Mapping[str, ResponseSurface], x: np.ndarray, alpha: float):
    rows = {}
    for name, m in models.items():
        iv = m.predict_intervals(x[None, :], alpha=alpha).iloc[0]
        rows[name] = {"predicted": iv["mean"], "ci_low": iv["ci_low"], "ci_high": iv["ci_high"],
                      "pi_low": iv["pi_low"], "pi_high": iv["pi_high"]}
    return pd.DataFrame.from_dict(rows, orient="index")


def optimise_responses(models: Mapping[str, ResponseSurface],
                       objective: Callable[[dict[str, float]], float],
                       bounds: Sequence[tuple[float, float]] | None = None,
                       n_starts: int = 20, seed: int | None = 0,
                       alpha: float = 0.05, grid: float | None = None) -> Optimum:
    """Minimise ``objective(predictions)`` over coded factors in ``bounds``
    (default the cube [-1, 1]^k).  All models must share the same factors.

    ``grid``: round the optimum's coded coordinates to multiples of ``grid`` (its responses
    and objective are then those at the rounded point).  Nelder–Mead stops within its
    tolerance of the optimum, and where inside it stops depends on the last bits of the
    objective's values, which differ between CPUs (measured: 2e-8 apart in one factor on an
    Intel and an AMD machine, the same surfaces); a point that is handed on as the input of
    new runs (a confirmation) must be the same everywhere, and a grid far coarser than those
    differences and far finer than the surfaces' own uncertainty makes it so."""
    first = next(iter(models.values()))
    names = first.names
    if any(m.names != names for m in models.values()):
        raise ValueError("models must share the same factors in the same order")
    bounds = [(-1.0, 1.0)] * len(names) if bounds is None else bounds

    keys = list(models)
    if all(m.terms == first.terms for m in models.values()):
        params = np.column_stack([np.asarray(models[k].results.params) for k in keys])

        def predict_all(x):
            return model_matrix(x[None, :], first.terms)[0] @ params
    else:
        def predict_all(x):
            return [float(models[k].predict(x[None, :])[0]) for k in keys]

    def fun(x):
        return float(objective(dict(zip(keys, map(float, predict_all(x))))))

    r = multistart_minimise(fun, bounds, n_starts=n_starts, seed=seed)
    x = np.asarray(r.x, dtype=float)
    value = float(r.fun)
    if grid is not None:
        if not grid > 0:
            raise ValueError(f"grid must be > 0, got {grid!r}")
        lo, hi = np.asarray(bounds, dtype=float).T
        # + 0.0: a coordinate rounded to -0.0 is written as 0
        x = np.clip(np.round(x / grid) * grid, lo, hi) + 0.0
        value = fun(x)
    coded = pd.Series(x, index=names)
    actual = (pd.Series([f.to_actual(v) for f, v in zip(first.factors, x)], index=names)
              if first.factors is not None else None)
    return Optimum(coded=coded, actual=actual, responses=_responses_at(models, x, alpha),
                   objective=value, desirability=None, n_starts=n_starts)


def optimise_desirability(models: Mapping[str, ResponseSurface], goals: Mapping[str, Goal],
                          bounds: Sequence[tuple[float, float]] | None = None,
                          n_starts: int = 30, seed: int | None = 0,
                          alpha: float = 0.05, grid: float | None = None) -> Optimum:
    """Maximise the Derringer–Suich overall desirability of the predicted responses
    (``grid``: as :func:`optimise_responses`)."""
    keys = list(goals)
    imp = [goals[k].importance for k in keys]

    def objective(pred):
        d = [goals[k](pred[k]) for k in keys]
        return -float(overall_desirability(np.array(d), imp))

    opt = optimise_responses({k: models[k] for k in keys}, objective, bounds, n_starts, seed, alpha, grid)
    opt.responses["d"] = [float(goals[k](opt.responses.loc[k, "predicted"])) for k in keys]
    opt.desirability = -opt.objective
    return opt
