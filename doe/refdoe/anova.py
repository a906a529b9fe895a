"""ANOVA table and fit statistics of a response-surface model, as Design-Expert reports them.

Design-Expert (Stat-Ease, "ANOVA output" and "Fit statistics" help pages) lists for a
polynomial model: Model, each term, Residual, Lack of Fit, Pure Error, Cor Total, with
Sum of Squares, df, Mean Square, F-value, p-value.  Term sums of squares are the partial
("Type III") ones, SS_j = b_j^2 / [(X'X)^-1]_jj = t_j^2 * MS_residual, which equal the
sequential ones whenever the term is orthogonal to the rest.  Lack of fit splits the
residual into pure error (within groups of runs at identical settings) and the rest
(Myers, Montgomery & Anderson-Cook, *Response Surface Methodology*, 3rd ed., §6.4;
Montgomery, *Design and Analysis of Experiments*, 8th ed., §11.3).

Fit statistics: Std. Dev. = sqrt(MS_res); C.V. % = 100 Std. Dev. / mean; R^2;
adjusted R^2 = 1 - (SS_res/df_res) / (SS_tot/df_tot); predicted R^2 = 1 - PRESS / SS_tot
with PRESS = sum (e_i / (1 - h_ii))^2; adequate precision = (max yhat - min yhat) /
sqrt(mean V(yhat)), mean V(yhat) = p MS_res / n over the design points (Design-Expert's
"Adeq Precision", a signal-to-noise ratio; > 4 is desirable).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from refdoe.rsm import ResponseSurface

COLUMNS = ["Sum of Squares", "df", "Mean Square", "F-value", "p-value"]


def pure_error(x: np.ndarray, y: np.ndarray, decimals: int = 9) -> tuple[float, int]:
    """Pure-error SS and df from groups of runs at identical settings."""
    keys = [tuple(r) for r in np.round(np.asarray(x, dtype=float), decimals)]
    groups: dict[tuple, list[float]] = {}
    for k, v in zip(keys, y):
        groups.setdefault(k, []).append(float(v))
    ss = sum(float(((np.array(g) - np.mean(g)) ** 2).sum()) for g in groups.values())
    return ss, len(y) - len(groups)


def _row(ss, df, ms_err, df_err):
    ms = ss / df if df > 0 else np.nan
    if df_err > 0 and ms_err > 0 and df > 0:
        f = ms / ms_err
        p = float(stats.f.sf(f, df, df_err))
    else:
        f = p = np.nan
    return [ss, df, ms, f, p]


def anova_table(model: ResponseSurface) -> pd.DataFrame:
    """Design-Expert-style ANOVA of ``model`` (index: Model, terms, Residual, Lack of Fit,
    Pure Error, Cor Total)."""
    res = model.results
    n = len(model.y)
    df_res = int(round(res.df_resid))
    ss_res = float(res.ssr)
    ms_res = ss_res / df_res if df_res > 0 else np.nan
    sst = float(((model.y - model.y.mean()) ** 2).sum())
    has_icpt = not any(model.terms[0])
    rows = {}
    df_model = len(model.terms) - (1 if has_icpt else 0)
    rows["Model"] = _row(sst - ss_res, df_model, ms_res, df_res)
    t2 = np.asarray(res.tvalues) ** 2 if df_res > 0 else np.full(len(model.terms), np.nan)
    for name, term, tt in zip(model.term_names, model.terms, t2):
        if not any(term):
            continue
        rows[name] = _row(float(tt * ms_res), 1, ms_res, df_res)
    rows["Residual"] = [ss_res, df_res, ms_res, np.nan, np.nan]
    ss_pe, df_pe = pure_error(model.x, model.y)
    df_lof = df_res - df_pe
    if df_pe > 0 and df_lof > 0:
        ms_pe = ss_pe / df_pe
        rows["Lack of Fit"] = _row(ss_res - ss_pe, df_lof, ms_pe, df_pe)
        rows["Pure Error"] = [ss_pe, df_pe, ms_pe, np.nan, np.nan]
    rows["Cor Total"] = [sst, n - 1, np.nan, np.nan, np.nan]
    return pd.DataFrame.from_dict(rows, orient="index", columns=COLUMNS)


def fit_statistics(model: ResponseSurface) -> dict[str, float]:
    """Std. Dev., Mean, C.V. %, R^2, adjusted R^2, predicted R^2, PRESS, adequate precision."""
    res = model.results
    y = model.y
    n, p = len(y), len(model.terms)
    sst = float(((y - y.mean()) ** 2).sum())
    ss_res = float(res.ssr)
    df_res = n - p
    ms_res = ss_res / df_res if df_res > 0 else np.nan
    h = res.get_influence().hat_matrix_diag
    with np.errstate(divide="ignore", invalid="ignore"):
        press = float(((np.asarray(res.resid) / (1.0 - h)) ** 2).sum())
    yhat = np.asarray(res.fittedvalues)
    mean_var = float(np.mean(h) * ms_res)
    sd = float(np.sqrt(ms_res))
    return {
        "std_dev": sd,
        "mean": float(y.mean()),
        "cv_pct": 100.0 * sd / float(y.mean()) if y.mean() != 0 else np.nan,
        "r2": 1.0 - ss_res / sst,
        "adj_r2": 1.0 - (ss_res / df_res) / (sst / (n - 1)) if df_res > 0 else np.nan,
        "pred_r2": 1.0 - press / sst,
        "press": press,
        "adeq_precision": float((yhat.max() - yhat.min()) / np.sqrt(mean_var)),
    }
