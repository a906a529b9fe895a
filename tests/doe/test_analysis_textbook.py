"""Analysis against textbook examples with known answers, and against statsmodels.

D. C. Montgomery, *Design and Analysis of Experiments*, 8th ed., Wiley 2013:
* Example 6.2 — the unreplicated 2^4 pilot-plant filtration-rate experiment: effects
  A = 21.625, C = 9.875, D = 14.625, AC = -18.125, AD = 16.625; SS_A = 1870.5625; total
  SS = 5730.9375; A is 32.64 % of the total.
* Examples 11.1/11.2 — the chemical-process yield: first-order fit
  yhat = 40.44 + 0.775 x1 + 0.325 x2 and its steepest-ascent path (time step 5 min,
  temperature step 2 °F); then the central composite design (alpha = 1.414, five centre
  runs) with yhat = 79.94 + 0.995 x1 + 0.515 x2 + 0.25 x1x2 - 1.376 x1^2 - 1.001 x2^2,
  model SS 28.25 (5 df), residual 0.50 (7 df), lack of fit 0.28 (3 df), pure error 0.21
  (4 df), R^2 = 0.9827, adjusted R^2 = 0.9704.
"""
import itertools

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from statsmodels.stats.anova import anova_lm

from refdoe.anova import anova_table, fit_statistics
from refdoe.designs import full_factorial
from refdoe.factors import Factor
from refdoe.rsm import fit_response_surface
from refdoe.screening import effects
from refdoe.steepest import first_order_coefficients, steepest_path

FILTRATION = [45, 71, 48, 65, 68, 60, 80, 65, 43, 100, 45, 104, 75, 86, 70, 96]
CCD_X = [[-1, -1], [1, -1], [-1, 1], [1, 1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0],
         [1.414, 0], [-1.414, 0], [0, 1.414], [0, -1.414]]
CCD_Y = [76.5, 78.0, 77.0, 79.5, 79.9, 80.3, 80.0, 79.7, 79.8, 78.4, 75.6, 78.5, 77.0]


@pytest.fixture(scope="module")
def ccd():
    x = pd.DataFrame(CCD_X, columns=["A", "B"], dtype=float)
    return x, fit_response_surface(x, CCD_Y)


def test_montgomery_example_6_2_effects():
    terms = ["".join(c) for r in range(1, 5) for c in itertools.combinations("ABCD", r)]
    e = effects(full_factorial(4), FILTRATION, terms=terms)
    for t, v in {"A": 21.625, "B": 3.125, "C": 9.875, "D": 14.625, "AC": -18.125,
                 "AD": 16.625, "AB": 0.125}.items():
        assert e.loc[t, "effect"] == pytest.approx(v)
    assert e.loc["A", "sum_of_squares"] == pytest.approx(1870.5625)
    assert e.attrs["total_ss"] == pytest.approx(5730.9375)
    assert e.loc["A", "pct_contribution"] == pytest.approx(32.64, abs=0.005)
    assert e["sum_of_squares"].sum() == pytest.approx(5730.9375)   # saturated: all SS
    assert e["pct_contribution"].sum() == pytest.approx(100.0)


def test_montgomery_example_11_2_model_and_anova(ccd):
    _, m = ccd
    c = m.coefficients
    for t, v in {"Intercept": 79.94, "A": 0.995, "B": 0.515, "AB": 0.25, "A^2": -1.376,
                 "B^2": -1.001}.items():
        assert c[t] == pytest.approx(v, abs=0.0015)
    a = anova_table(m)
    assert a.loc["Model", "Sum of Squares"] == pytest.approx(28.25, abs=0.005)
    assert a.loc["Model", "df"] == 5
    assert a.loc["Residual", "Sum of Squares"] == pytest.approx(0.50, abs=0.005)
    assert a.loc["Residual", "df"] == 7
    assert a.loc["Lack of Fit", "Sum of Squares"] == pytest.approx(0.28, abs=0.005)
    assert a.loc["Lack of Fit", "df"] == 3
    assert a.loc["Pure Error", "Sum of Squares"] == pytest.approx(0.212, abs=1e-9)
    assert a.loc["Pure Error", "df"] == 4
    assert a.loc["Cor Total", "df"] == 12
    s = fit_statistics(m)
    assert s["r2"] == pytest.approx(0.9827, abs=5e-5)
    assert s["adj_r2"] == pytest.approx(0.9704, abs=5e-5)


def test_montgomery_example_11_1_steepest_ascent():
    x = pd.DataFrame([[-1, -1], [-1, 1], [1, -1], [1, 1]] + [[0, 0]] * 5, columns=["x1", "x2"],
                     dtype=float)
    y = [39.3, 40.0, 40.9, 41.5, 40.3, 40.5, 40.7, 40.2, 40.6]
    b = first_order_coefficients(x, y)
    assert b["x1"] == pytest.approx(0.775) and b["x2"] == pytest.approx(0.325)
    time, temp = Factor("x1", 30, 40, "min"), Factor("x2", 150, 160, "degF")
    path = steepest_path(b, [time, temp], base="x1", base_step=5.0, n_steps=3)
    assert path.attrs["coded_step"]["x2"] == pytest.approx(0.325 / 0.775)   # 0.42
    np.testing.assert_allclose(path["x1"], [35, 40, 45, 50])
    np.testing.assert_allclose(np.diff(path["x2"]), 5 * 0.325 / 0.775)      # ~2 degF
    down = steepest_path(b, [time, temp], descent=True, n_steps=1)
    assert down.loc[1, "x1"] < 35 and down.loc[1, "x2"] < 155


def test_anova_agrees_with_statsmodels_type3(ccd):
    x, m = ccd
    df = x.assign(y=CCD_Y)
    r = smf.ols("y ~ A + B + A:B + I(A**2) + I(B**2)", df).fit()
    sm_a = anova_lm(r, typ=3)
    a = anova_table(m)
    for ours, theirs in [("A", "A"), ("B", "B"), ("AB", "A:B"), ("A^2", "I(A ** 2)"), ("B^2", "I(B ** 2)")]:
        assert a.loc[ours, "Sum of Squares"] == pytest.approx(sm_a.loc[theirs, "sum_sq"], rel=1e-10)
        assert a.loc[ours, "p-value"] == pytest.approx(sm_a.loc[theirs, "PR(>F)"], rel=1e-8)
    assert a.loc["Residual", "Sum of Squares"] == pytest.approx(r.ssr, rel=1e-12)
    assert a.loc["Model", "F-value"] == pytest.approx(r.fvalue, rel=1e-10)
    np.testing.assert_allclose(m.predict(x), r.fittedvalues, rtol=1e-12)


def test_press_and_adequate_precision_by_definition(ccd):
    x, m = ccd
    y = np.array(CCD_Y)
    press = 0.0
    for i in range(len(y)):                      # leave-one-out refits
        keep = np.arange(len(y)) != i
        mi = fit_response_surface(x[keep], y[keep])
        press += (y[i] - mi.predict(x.iloc[[i]])[0]) ** 2
    s = fit_statistics(m)
    assert s["press"] == pytest.approx(press, rel=1e-9)
    assert s["pred_r2"] == pytest.approx(1 - press / ((y - y.mean()) ** 2).sum(), rel=1e-9)
    xm = np.column_stack([np.ones(13), x.A, x.B, x.A * x.B, x.A ** 2, x.B ** 2])
    v = np.einsum("ij,jk,ik->i", xm, np.linalg.inv(xm.T @ xm), xm) * m.results.mse_resid
    yhat = m.predict(x)
    assert s["adeq_precision"] == pytest.approx((yhat.max() - yhat.min()) / np.sqrt(v.mean()), rel=1e-10)


def test_actual_units_equal_a_fit_in_actual_units():
    rng = np.random.default_rng(3)
    from refdoe.designs import box_behnken
    d = box_behnken(["B", "C", "F"], center_points=3)
    f = [Factor.from_centre("B", 1.25, 0.35), Factor.from_centre("C", 0.37, 0.12),
         Factor.from_centre("F", 0.29, 0.08)]
    y = rng.normal(size=len(d))
    m = fit_response_surface(d, y, factors=f)
    act = pd.DataFrame({g.name: g.to_actual(d[g.name]) for g in f}).assign(y=y)
    r = smf.ols("y ~ B + C + F + B:C + B:F + C:F + I(B**2) + I(C**2) + I(F**2)", act).fit()
    np.testing.assert_allclose(m.actual_coefficients().to_numpy(), r.params.to_numpy(), rtol=1e-8, atol=1e-10)
    pt = np.array([[1.045, 0.464, 0.215]])
    assert m.predict(pt, actual=True)[0] == pytest.approx(r.predict(pd.DataFrame(pt, columns=list("BCF")))[0])


def test_prediction_interval_formula(ccd):
    x, m = ccd
    pt = np.array([[0.3, -0.7]])
    iv = m.predict_intervals(pt, alpha=0.05).iloc[0]
    from scipy import stats
    xm = np.array([1, 0.3, -0.7, -0.21, 0.09, 0.49])
    xx = np.column_stack([np.ones(13), x.A, x.B, x.A * x.B, x.A ** 2, x.B ** 2])
    s2 = m.results.mse_resid
    half = stats.t.ppf(0.975, 7) * np.sqrt(s2 * (1 + xm @ np.linalg.inv(xx.T @ xx) @ xm))
    assert iv["pi_high"] - iv["mean"] == pytest.approx(half, rel=1e-10)
    assert iv["ci_high"] - iv["mean"] < half


def test_rank_deficient_model_is_refused():
    x = pd.DataFrame([[-1, -1], [1, -1], [-1, 1], [1, 1]], columns=["A", "B"], dtype=float)
    with pytest.raises(ValueError):
        fit_response_surface(x, [1, 2, 3, 4], order=2)   # squares not estimable
