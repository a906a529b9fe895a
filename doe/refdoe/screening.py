"""Effects, sums of squares and % contributions of two-level designs; screening tests.

For an orthogonal two-level design (factorial or Plackett–Burman) with N_F factorial runs
and optional centre runs (Montgomery, *Design and Analysis of Experiments*, 8th ed.,
§6.2, §6.8):

* effect          = mean(y at +1) - mean(y at -1), over the factorial runs;
* coefficient     = effect / 2 (coded units);
* sum of squares  = N_F * effect^2 / 4;
* curvature SS    = N_F * N_C * (ybar_F - ybar_C)^2 / (N_F + N_C) with N_C centre runs;
* % contribution  = 100 * SS / (corrected total SS of *all* runs, centre runs included),
  which is Design-Expert's "% Contribution" column of its Effects list.

Screening significance with dummy factors (Plackett & Burman, *Biometrika* 33, 1946; the
paper's V1–V5): the dummy columns carry no real factor, so their mean square estimates the
error; each real effect is tested by F = SS / MS_dummy on (1, n_dummy) degrees of freedom.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from refdoe.designs.plackett_burman import dummy_columns


def _term_columns(term: str | tuple[str, ...], design: pd.DataFrame) -> tuple[str, ...]:
    if isinstance(term, tuple):
        return term
    if term in design.columns:
        return (term,)
    if all(c in design.columns for c in term):  # "AC" -> (A, C) for one-letter names
        return tuple(term)
    raise KeyError(f"term {term!r} names no column of the design")


def effects(design: pd.DataFrame, y: Sequence[float],
            terms: Sequence[str | tuple[str, ...]] | None = None,
            dummy_prefix: str = "V") -> pd.DataFrame:
    """Effect, coefficient, SS and % contribution of each term, plus curvature and pure error.

    ``terms`` default to every column (main effects, dummies included); give e.g.
    ``["A", "B", "AB"]`` for interactions of one-letter factors.  Rows whose levels are
    all 0 are centre runs; every other row must be at +-1.
    """
    x = design.to_numpy(dtype=float)
    y = np.asarray(y, dtype=float)
    if len(y) != len(x):
        raise ValueError(f"{len(y)} responses for {len(x)} runs")
    centre = np.all(x == 0, axis=1)
    fact = ~centre
    if not np.all(np.isin(x[fact], (-1.0, 1.0))):
        raise ValueError("non-centre runs must be at coded levels -1 and +1")
    terms = list(design.columns) if terms is None else list(terms)
    yf = y[fact]
    n_f, n_c = int(fact.sum()), int(centre.sum())
    sst = float(((y - y.mean()) ** 2).sum())
    dummies = set(dummy_columns(design, dummy_prefix))
    rows = []
    for t in terms:
        cols = _term_columns(t, design)
        contrast = np.prod(design.loc[fact, list(cols)].to_numpy(dtype=float), axis=1)
        eff = float(contrast @ yf) / (n_f / 2)
        ss = n_f * eff ** 2 / 4
        name = "".join(cols) if all(len(c) == 1 for c in cols) else "*".join(cols)
        kind = "dummy" if (len(cols) == 1 and cols[0] in dummies) else "term"
        rows.append((name, kind, eff, eff / 2, ss, 1))
    if n_c:
        curv = n_f * n_c * (yf.mean() - y[centre].mean()) ** 2 / (n_f + n_c)
        rows.append(("Curvature", "curvature", np.nan, np.nan, curv, 1))
        if n_c > 1:
            pe = float(((y[centre] - y[centre].mean()) ** 2).sum())
            rows.append(("Pure Error", "pure error", np.nan, np.nan, pe, n_c - 1))
    out = pd.DataFrame(rows, columns=["term", "kind", "effect", "coefficient",
                                      "sum_of_squares", "df"]).set_index("term")
    out["pct_contribution"] = 100.0 * out["sum_of_squares"] / sst if sst > 0 else np.nan
    out.attrs["total_ss"] = sst
    out.attrs["n_runs"] = len(y)
    return out


def dummy_error_test(effects_table: pd.DataFrame) -> pd.DataFrame:
    """F and p of every real term with the pooled dummy mean square as the error.

    Returns the real terms with columns ``sum_of_squares, pct_contribution, F, p, rank``
    (rank 1 = largest contribution), and ``attrs["ms_error"]``, ``attrs["df_error"]``.
    """
    dum = effects_table[effects_table["kind"] == "dummy"]
    if dum.empty:
        raise ValueError("no dummy columns: nothing to estimate the error from")
    df_e = int(dum["df"].sum())
    ms_e = float(dum["sum_of_squares"].sum()) / df_e
    real = effects_table[effects_table["kind"] == "term"].copy()
    real["F"] = real["sum_of_squares"] / ms_e if ms_e > 0 else np.inf
    real["p"] = stats.f.sf(real["F"], 1, df_e)
    real["rank"] = real["sum_of_squares"].rank(ascending=False, method="min").astype(int)
    real.attrs.update(ms_error=ms_e, df_error=df_e)
    return real[["effect", "sum_of_squares", "pct_contribution", "F", "p", "rank"]]
