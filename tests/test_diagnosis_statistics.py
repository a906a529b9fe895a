"""The diagnosis' statistics on synthetic linear models where the truth is known.

Every model here is exactly linear, so the score statistic has its textbook null
distribution exactly (chi-square with k dof; chi-bar-square when one-sided) and the one-step
estimate is the joint weighted least-squares fit: tolerances come from those closed forms,
not from a run.  Seeds are fixed so a test gives the same answer every time; the Monte Carlo
checks are sized so that a correct implementation passes them except with probability
~1e-3 (binomial bands), while an error in a p-value or a dof fails them.
"""
import numpy as np
import pytest
from scipy import stats

from refdem.diagnosis import statistics as S
from refdem.errors import InvalidParameterError

N = 30
X = np.linspace(0.0, 1.0, N)
J = np.column_stack([np.ones(N), X])          # two free base parameters: offset and slope
SIGMA = 0.05 + 0.05 * X                       # heteroscedastic, known
BUMP = np.exp(-(((X - 0.7) / 0.1) ** 2))      # the hidden effect's fingerprint
WIGGLE = np.sin(2 * np.pi * X) * (X < 0.5)    # a candidate that is not there
STEP = (X > 0.3).astype(float) - 0.5 * (X > 0.9)


def _wls_residual(y, jb=J, sigma=SIGMA):
    """y minus its weighted least-squares fit on jb: the calibrated baseline's residual."""
    w = 1.0 / sigma
    theta = np.linalg.lstsq(jb * w[:, None], y * w, rcond=None)[0]
    return y - jb @ theta


def _projected(col, jb=J, sigma=SIGMA):
    """M s_w by the normal equations (an independent route to eq. (3))."""
    jw, sw = jb / sigma[:, None], col / sigma
    return sw - jw @ np.linalg.solve(jw.T @ jw, jw.T @ sw)


# --------------------------------------------------------------------------- hidden effect
def test_hidden_effect_is_found_ranked_first_and_estimated_within_its_noise():
    rng = np.random.default_rng(11)
    eta_true = 0.6                 # ~11 sd of its estimate (sd = 0.056): lambda ~ 115
    y = J @ [0.4, 0.3] + eta_true * BUMP + rng.normal(0.0, SIGMA)
    r = _wls_residual(y)
    t = S.diagnose(r, SIGMA, J, {"hidden": BUMP, "wiggle": WIGGLE, "step": STEP},
                   {"hidden": [1]}, nulls={"hidden": [0.0]},
                   parameters={"hidden": ["cohesion_energy_density"]})
    assert not t.lack_of_fit.passed()
    ranked = t.frame()
    assert ranked.effect[0] == "hidden"
    hid = next(e for e in t.scores if e.effect == "hidden")
    assert hid.p_adjusted < 1e-6
    assert t.verdicts[[e.effect for e in t.scores].index("hidden")] == S.LIKELY_MISSING
    assert "likely missing: hidden" in t.headline()
    # Known covariance of the one-step estimate: var = 1 / |M s_w|^2 (eq. (6)).
    a = _projected(BUMP)
    sd = 1.0 / np.linalg.norm(a)
    assert hid.shift_std[0] == pytest.approx(sd, rel=1e-10)
    assert abs(hid.estimate["cohesion_energy_density"] - eta_true) < 4 * sd
    # (measured here: the estimate is 0.06 sd from the truth; 4 sd fails with p ~ 6e-5.)
    # In a linear model the one-step estimate is the joint WLS fit (Frisch-Waugh-Lovell)
    # and the LM statistic is the drop in chi2 that fitting the effect gives: identities,
    # measured to agree within 7e-16 relative; rel=1e-9 leaves room for other BLAS builds.
    w = 1.0 / SIGMA
    full = np.column_stack([J, BUMP])
    coef, *_ = np.linalg.lstsq(full * w[:, None], y * w, rcond=None)
    assert hid.shift[0] == pytest.approx(coef[2], rel=1e-9)
    chi2_base = np.sum((r / SIGMA) ** 2)
    chi2_full = np.sum(((y - full @ coef) / SIGMA) ** 2)
    assert hid.statistic == pytest.approx(chi2_base - chi2_full, rel=1e-9)
    assert hid.explained_share == pytest.approx(hid.statistic / chi2_base, rel=1e-12)
    # absorbed fraction, eq. in the EffectScore docstring, from the normal equations
    sw = BUMP / SIGMA
    assert hid.absorbed_fraction == pytest.approx(1 - (a @ a) / (sw @ sw), rel=1e-10)


# --------------------------------------------------------------------------- null distribution
def _binomial_band(n, p, tail=5e-4):
    return stats.binom.ppf(tail, n, p), stats.binom.isf(tail, n, p)


def _null_residuals(rng, draws):
    """``draws`` calibrated residuals (draws, N) of data without any effect."""
    eps = rng.normal(0.0, SIGMA, size=(draws, N))
    w = 1.0 / SIGMA
    jw = J * w[:, None]
    theta = np.linalg.lstsq(jw, (eps * w).T, rcond=None)[0]      # (2, draws)
    return eps - (J @ theta).T


def test_batch_statistics_agree_with_score_tests():
    """score_statistics (used below for 2000 draws) gives what score_tests gives one by one."""
    rng = np.random.default_rng(99)
    res = _null_residuals(rng, 5)
    sens = {"one": BUMP, "two": np.column_stack([WIGGLE, STEP]), "c2": np.column_stack([BUMP, STEP])}
    signs = {"c2": [1, 1], "one": [1]}
    batch = S.score_statistics(res, SIGMA, J, sens, signs)
    for i, r in enumerate(res):
        for e in S.score_tests(r, SIGMA, J, sens, signs, adjust="none"):
            assert e.statistic == pytest.approx(batch[e.effect][0][i], rel=1e-10, abs=1e-14)
            assert e.p_value == pytest.approx(batch[e.effect][1][i], rel=1e-10)


def test_lm_statistic_is_chi2_k_under_the_null():
    """2000 draws without any effect: for a one- and a two-parameter effect the statistics
    follow chi2_1 and chi2_2 (KS test) and the rejection count at alpha = 0.05 lies in the
    99.9 % binomial band.  A wrong dof or a missing projection fails this (without the
    projection the statistic is not chi-square: r_w is confined to the range of M)."""
    rng = np.random.default_rng(2024)
    draws = 2000
    out = S.score_statistics(_null_residuals(rng, draws), SIGMA, J,
                             {"one": BUMP, "two": np.column_stack([WIGGLE, STEP])})
    lo, hi = _binomial_band(draws, 0.05)
    for name, k in (("one", 1), ("two", 2)):
        stat, p = out[name]
        rejected = int(np.sum(p < 0.05))
        assert lo <= rejected <= hi, (name, rejected, lo, hi)
        assert stats.kstest(stat, stats.chi2(k).cdf).pvalue > 1e-3
        np.testing.assert_allclose(p, stats.chi2.sf(stat, k), rtol=1e-12)


def test_one_sided_test_false_alarm_rate_and_point_mass_at_zero():
    """Under the null the one-sided statistic is 0 half of the time (the score has the
    unphysical sign) and rejects at alpha with probability alpha (chi-bar-square,
    Self & Liang 1987).  Also for two sign-constrained parameters, whose p-value uses the
    closed-form weights of Kudo (1963), and for three (Monte Carlo weights)."""
    rng = np.random.default_rng(7)
    draws = 2000
    three = np.column_stack([BUMP, STEP, WIGGLE])
    out = S.score_statistics(_null_residuals(rng, draws), SIGMA, J,
                             {"c": BUMP, "c2": three[:, :2], "c3": three},
                             {"c": [1], "c2": [1, 1], "c3": [1, -1, 1]}, n_draws=4000)
    stat, p = out["c"]
    zeros = int(np.sum(stat == 0))
    lo, hi = _binomial_band(draws, 0.5)
    assert lo <= zeros <= hi, zeros
    assert np.all(p[stat == 0] == 1.0)
    lo, hi = _binomial_band(draws, 0.05)
    for name in ("c", "c2", "c3"):
        rejected = int(np.sum(out[name][1] < 0.05))
        assert lo <= rejected <= hi, (name, rejected, lo, hi)


def test_chi_bar_weights_closed_form_agrees_with_the_cone_projection():
    """The Kudo weights (two constrained parameters) against the face counts of the exact
    cone projection (the Monte Carlo route used for three or more): 40000 draws give a
    standard error below 0.0025 on each weight."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(2, 2)) + np.eye(2)
    signs = np.array([1, -1])
    closed, off = S._chi_bar_weights(a, signs, 0, 0)
    assert off == 0
    z = rng.standard_normal((2, 40000))
    _, _, dim = S._cone_fit(a, z, signs)
    mc = np.bincount(dim, minlength=3) / z.shape[1]
    np.testing.assert_allclose(mc, closed, atol=0.01)


# --------------------------------------------------------------------------- absorbed, twins
def _strong_misfit(seed=5, eta=0.6):
    rng = np.random.default_rng(seed)
    y = J @ [0.4, 0.3] + eta * BUMP + rng.normal(0.0, SIGMA)
    return _wls_residual(y)


def test_combination_of_base_columns_is_absorbed_and_cannot_tell():
    r = _strong_misfit()
    combo = 2 * J[:, 0] - J[:, 1]
    t = S.diagnose(r, SIGMA, J, {"hidden": BUMP, "combo": combo})
    e = next(s for s in t.scores if s.effect == "combo")
    assert e.absorbed_fraction == pytest.approx(1.0, abs=1e-12)
    assert e.statistic == 0.0 and e.p_value == 1.0
    assert "absorbed" in e.note
    assert t.verdicts[1] == S.CANNOT_TELL
    assert t.verdicts[0] == S.LIKELY_MISSING


def test_twins_cannot_tell_and_the_separating_point_is_where_they_differ():
    """Effect b = effect a + a change of the base parameters on the measured points: the
    measurements see them identically.  At three candidate points (another test, not
    measured) b differs from that imitation by 0, 0.5 (sigma 0.1) and 1.0 (sigma 0.5):
    separations 0, 5 and 2 sigma, so the second candidate is the one to measure."""
    r = _strong_misfit()
    c = np.array([0.3, -1.0])
    twin = BUMP + J @ c
    t = S.diagnose(r, SIGMA, J, {"a": BUMP, "b": twin, "step": STEP})
    assert t.similarity.loc["a", "b"] == pytest.approx(1.0, abs=1e-12)
    assert t.verdicts[0] == S.CANNOT_TELL and t.verdicts[1] == S.CANNOT_TELL
    assert ("cannot tell whether a or b is missing" in t.headline()
            or "cannot tell whether b or a is missing" in t.headline())   # a tie: same statistic

    jc = np.array([[1.0, 2.0], [1.0, 3.0], [1.0, 0.5]])     # base sensitivities there
    sa = np.array([0.2, 0.7, 0.1])
    delta = np.array([0.0, 0.5, 1.0])
    sb = sa + jc @ c + delta                                # the imitation fails by delta
    cand = S.Candidates(
        labels=[f"m{i}" for i in range(N)] + ["cand0", "cand1", "cand2"],
        sigma=np.concatenate([SIGMA, [0.2, 0.1, 0.5]]),
        J_base=np.vstack([J, jc]),
        sensitivities={"a": np.concatenate([BUMP, sa]), "b": np.concatenate([twin, sb])},
        measured=np.r_[np.ones(N, bool), np.zeros(3, bool)])
    sep = S.separating_point("a", "b", cand)
    assert sep.best == "cand1"
    # the imitation of a by (base, b) on the measured points is theta = -c, beta = 1 (eq. (10))
    np.testing.assert_allclose(sep.mimic["b"], [[1.0]], atol=1e-10)
    np.testing.assert_allclose(sep.mimic["base"][:, 0], -c, atol=1e-10)
    got = dict(zip(sep.table.label, sep.table.separation))
    assert got["cand1"] == pytest.approx(5.0, rel=1e-9)
    assert got["cand2"] == pytest.approx(2.0, rel=1e-9)
    assert got["cand0"] == pytest.approx(0.0, abs=1e-9)
    assert "m0" not in got                                  # measured points are not candidates


def test_separating_point_against_the_base_parameters():
    """One effect against the base parameters: at a candidate the effect's sensitivity minus
    what the base parameters fitted on the measured points would predict there."""
    jc = np.array([[1.0, 2.0], [1.0, -1.0]])
    sa = np.array([0.3, 5.0])
    cand = S.Candidates(["m"] * N + ["far", "near"], np.concatenate([SIGMA, [0.1, 1.0]]),
                        np.vstack([J, jc]), {"a": np.concatenate([X, sa])},
                        np.r_[np.ones(N, bool), np.zeros(2, bool)])
    sep = S.separating_point("a", None, cand)
    # a = X on the measured points is the slope column itself: theta = (0, 1), so at the
    # candidates the difference is sa - jc @ (0, 1) = (0.3 - 2, 5 + 1) = (-1.7, 6)
    got = dict(zip(sep.table.label, sep.table.difference))
    assert got["far"] == pytest.approx(-1.7, rel=1e-9)
    assert got["near"] == pytest.approx(6.0, rel=1e-9)
    assert sep.best == "far"                                 # 17 sigma against 6 sigma


# --------------------------------------------------------------------------- Holm
def test_holm_against_a_hand_computed_example():
    """Four hypotheses, p = 0.01, 0.04, 0.03, 0.005 (the worked example of the Wikipedia
    article "Holm-Bonferroni method"), by Holm's (1979) definition by hand: sorted
    0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04, then the running
    maximum 0.02, 0.03, 0.06, 0.06.  At alpha = 0.05 the two smallest are rejected."""
    adj = S.holm([0.01, 0.04, 0.03, 0.005])
    np.testing.assert_allclose(adj, [0.03, 0.06, 0.06, 0.02], rtol=1e-12)
    assert list(adj < 0.05) == [True, False, False, True]
    # six p-values, by hand: sorted 0.005 .01 .03 .04 .07 .20 times 6..1 = .03 .05 .12 .12
    # .14 .20 (already non-decreasing); back in the input order:
    adj6 = S.holm([0.01, 0.04, 0.20, 0.03, 0.005, 0.07])
    np.testing.assert_allclose(adj6, [0.05, 0.12, 0.20, 0.12, 0.03, 0.14], rtol=1e-12)
    assert S.holm([0.5, 0.9]).tolist() == [1.0, 1.0]       # capped at 1
    with pytest.raises(InvalidParameterError):
        S.holm([0.1, 1.5])


# --------------------------------------------------------------------------- detectable shift
def _lambda_by_hand(alpha, power):
    """One dof: the test |Z + sqrt(lam)| > z_{1-alpha/2} has power
    Phi(sqrt(lam) - z) + Phi(-sqrt(lam) - z); solved for lam by bisection."""
    from scipy.optimize import brentq
    z = stats.norm.isf(alpha / 2)
    f = lambda m: stats.norm.cdf(m - z) + stats.norm.cdf(-m - z) - power
    return brentq(f, 0.0, 20.0, xtol=1e-14) ** 2


def test_detectable_shift_closed_form_two_points_one_mean():
    """Two points, one free parameter (a common offset): dof 1, and the weighted leverage of
    point i is h_i = w_i / (w_0 + w_1) with w = 1/sigma^2, so eq. (9) gives
    delta_i = sigma_i sqrt(lambda / (1 - h_i)) = sqrt(lambda (sigma_0^2 + sigma_1^2)) at both
    points (the offset takes up the mean, only the difference of the two is tested) with
    lambda from the normal distribution."""
    sigma = np.array([0.1, 0.3])
    lam = _lambda_by_hand(0.05, 0.8)
    assert np.sqrt(lam) == pytest.approx(1.95996 + 0.84162, abs=1e-3)  # z_.975 + z_.8 (far tail ~1e-6)
    got = S.detectable_shift(sigma, np.ones((2, 1)), 0.05, 0.8)
    np.testing.assert_allclose(got, np.sqrt(lam * np.sum(sigma**2)), rtol=1e-8)
    # nothing free, one point: delta = sigma sqrt(lambda)
    np.testing.assert_allclose(S.detectable_shift([0.2], None), [0.2 * np.sqrt(lam)], rtol=1e-8)


def test_detectable_shift_is_infinite_where_the_base_absorbs_the_point():
    """A base parameter that moves only point 0 absorbs any shift of it (leverage 1)."""
    jb = np.column_stack([np.eye(4)[:, 0], np.ones(4)])
    d = S.detectable_shift(np.full(4, 0.1), jb)
    assert np.isinf(d[0]) and np.all(np.isfinite(d[1:]))
    assert np.all(np.isinf(S.detectable_shift([0.1, 0.1], np.eye(2))))   # dof 0


# --------------------------------------------------------------------------- detectable effect
@pytest.mark.parametrize("n_tests", [1, 6])
def test_detectable_effect_of_one_parameter_is_the_closed_form(n_tests):
    """One parameter: the test rejects when the projected score exceeds the normal quantile of
    alpha/K (one-sided) or alpha/(2K) (two-sided; the far tail is ~1e-6), so power 0.8 needs
    t |M s_w| = z_{1-alpha/K} + z_0.8 (Cohen 1988, ch. 12).  The function finds t by Monte
    Carlo (4000 fixed draws): measured 0.8-1.2 % above the closed form here."""
    a = np.linalg.norm(_projected(BUMP))
    got = S.detectable_effect(SIGMA, J, {"up": BUMP, "down": -BUMP, "either": BUMP},
                              {"up": [1], "down": [-1], "either": [0]}, n_tests=n_tests)
    one = (stats.norm.isf(0.05 / n_tests) + stats.norm.ppf(0.8)) / a
    two = (stats.norm.isf(0.05 / (2 * n_tests)) + stats.norm.ppf(0.8)) / a
    np.testing.assert_allclose(got["up"], one, rtol=0.05)
    np.testing.assert_allclose(got["down"], one, rtol=0.05)   # a departure: > 0 either way
    np.testing.assert_allclose(got["either"], two, rtol=0.05)


def test_detectable_effect_has_the_stated_power_for_a_two_parameter_cone():
    """Two sign-constrained parameters (the χ̄² test): at the returned size of each
    parameter alone, fresh data with that effect planted are flagged (p < alpha/K) 80 % of
    the time — checked through score_statistics on 20,000 new draws (measured 0.80, 0.81)."""
    sens = {"pair": np.column_stack([BUMP, STEP])}
    got = S.detectable_effect(SIGMA, J, sens, {"pair": [1, 1]}, n_tests=3)["pair"]
    rng = np.random.default_rng(99)
    for j in range(2):
        y = got[j] * sens["pair"][:, j] + rng.standard_normal((20000, N)) * SIGMA
        r = np.array([_wls_residual(v) for v in y])
        p = S.score_statistics(r, SIGMA, J, sens, {"pair": [1, 1]})["pair"][1]
        assert np.mean(p < 0.05 / 3) == pytest.approx(0.8, abs=0.03)


def test_detectable_effect_is_infinite_for_what_the_base_absorbs():
    got = S.detectable_effect(SIGMA, J, {"mimic": 0.3 + 2.0 * X, "bump": BUMP})
    assert np.isinf(got["mimic"][0]) and np.isfinite(got["bump"][0])
    with pytest.raises(InvalidParameterError, match="power"):
        S.detectable_effect(SIGMA, J, {"bump": BUMP}, power=0.01)


# --------------------------------------------------------------------------- lack of fit, edges
def test_lack_of_fit_closed_form_and_no_dof():
    r = np.array([0.1, -0.2, 0.3])
    s = np.array([0.1, 0.1, 0.2])
    lof = S.lack_of_fit(r, s, 1)
    assert lof.chi2 == pytest.approx(1 + 4 + 2.25)
    assert lof.dof == 2
    assert lof.p_value == pytest.approx(np.exp(-7.25 / 2))   # chi2_2 survival = exp(-x/2)
    assert lof.rms_z == pytest.approx(np.sqrt(7.25 / 3))
    none = S.lack_of_fit(r, s, 3)
    assert np.isnan(none.p_value) and not none.testable and "degrees of freedom" in none.note
    e = S.score_tests(r, s, np.ones((3, 1)), {"x": [1.0, 0.0, 0.0]})
    assert S.verdicts(e, None, none) == [S.CANNOT_TELL]
    with pytest.raises(InvalidParameterError, match="sigma"):
        S.lack_of_fit(r, [0.1, 0.0, 0.1], 1)
    with pytest.raises(InvalidParameterError, match="n_free"):
        S.lack_of_fit(r, s, -1)


def test_passing_fit_says_cannot_tell_for_an_effect_it_could_not_have_seen():
    # the same passing residual; one candidate is a combination of the base columns (the
    # recalibration absorbs it whole): "not indicated" would claim a negative these data
    # cannot support, so its verdict is "cannot tell", and the headline names it
    rng = np.random.default_rng(1)
    r = _wls_residual(rng.normal(0.0, SIGMA))
    t = S.diagnose(r, SIGMA, J, {"hidden": BUMP, "mimic": 0.3 + 2.0 * X})
    assert t.lack_of_fit.passed()
    assert t.verdicts == [S.NOT_INDICATED, S.CANNOT_TELL]
    assert t.headline().startswith("nothing missing")
    assert "could not have shown mimic" in t.headline()


def test_passing_fit_means_nothing_missing():
    rng = np.random.default_rng(1)
    r = _wls_residual(rng.normal(0.0, SIGMA))
    t = S.diagnose(r, SIGMA, J, {"hidden": BUMP, "step": STEP})
    assert t.lack_of_fit.passed()            # seed chosen: p = 0.68
    assert t.verdicts == [S.NOT_INDICATED, S.NOT_INDICATED]
    assert t.headline().startswith("nothing missing")
    assert t.detectable is not None and t.detectable.shape == (N,)


def test_degenerate_inputs_give_defined_results():
    r = _strong_misfit()
    zero = np.column_stack([BUMP, np.zeros(N)])
    (e,) = S.score_tests(r, SIGMA, J, {"z": zero})
    assert np.isfinite(e.statistic) and np.isfinite(e.p_value) and e.rank == 1
    assert "zero sensitivity" in e.note and e.absorbed_by_column[1] == 1.0
    (only_zero,) = S.score_tests(r, SIGMA, J, {"z": np.zeros(N)})
    assert only_zero.statistic == 0 and only_zero.p_value == 1 and only_zero.absorbed_fraction == 1
    # no free base parameters: nothing projected, LM = (s_w' r_w)^2 / |s_w|^2
    sw, rw = BUMP / SIGMA, r / SIGMA
    (free,) = S.score_tests(r, SIGMA, None, {"b": BUMP})
    assert free.statistic == pytest.approx((sw @ rw) ** 2 / (sw @ sw), rel=1e-12)
    assert free.absorbed_fraction == pytest.approx(0.0, abs=1e-15)
    # rank-deficient base (a duplicated column) changes nothing
    (dup,) = S.score_tests(r, SIGMA, np.column_stack([J, J[:, 1]]), {"b": BUMP})
    (ref,) = S.score_tests(r, SIGMA, J, {"b": BUMP})
    assert dup.statistic == pytest.approx(ref.statistic, rel=1e-10)
    sim = S.similarity_matrix([only_zero, ref])
    assert sim.loc["z", "b"] == 0.0


def test_wrong_sign_is_clipped_at_the_null():
    r = _strong_misfit(eta=-0.6)
    (e,) = S.score_tests(r, SIGMA, J, {"c": BUMP}, {"c": [1]}, nulls={"c": [2.0]})
    assert e.statistic == 0.0 and e.p_value == 1.0 and e.estimate == {"c[0]": 2.0}
    (two,) = S.score_tests(r, SIGMA, J, {"c": BUMP})
    assert two.p_value < 1e-6 and two.shift[0] < 0     # the two-sided test sees it


def test_table_columns_and_bad_input():
    r = _strong_misfit()
    t = S.diagnose(r, SIGMA, J, {"hidden": BUMP, "step": STEP})
    df = t.frame(meaning=False)
    assert list(df.columns) == ["effect", "statistic", "p_value", "p_adjusted", "explained_share",
                                "absorbed_fraction", "estimate", "verdict"]
    assert set(df.verdict) <= set(S.VERDICTS)
    assert "H0: hidden absent" in str(t)
    with pytest.raises(InvalidParameterError, match="shape"):
        S.score_tests(r, SIGMA, J, {"x": np.ones(N - 1)})
    with pytest.raises(InvalidParameterError, match="signs"):
        S.score_tests(r, SIGMA, J, {"x": BUMP}, {"x": [2]})
    with pytest.raises(InvalidParameterError, match="valid"):
        S.score_tests(r, SIGMA, J, {"x": BUMP}, {"y": [1]})


def test_unconverged_calibration_does_not_fake_an_effect():
    """A calibration stopped short of the optimum leaves a residual component along J; the
    base parameters, not the effect, account for it, so the statistics are unchanged."""
    r = _strong_misfit()
    off = r + J @ [0.05, -0.08]
    sens = {"hidden": BUMP, "two": np.column_stack([WIGGLE, STEP])}
    for a, b in zip(S.score_tests(r, SIGMA, J, sens), S.score_tests(off, SIGMA, J, sens)):
        assert b.statistic == pytest.approx(a.statistic, rel=1e-10)
        np.testing.assert_allclose(b.shift, a.shift, rtol=1e-10)


def test_a_twin_the_data_contradict_by_sign_does_not_make_the_other_ambiguous():
    """a and b look the same to the measurements, but b can only act with the opposite sign
    to what the data ask: the data single out a (and say so)."""
    r = _strong_misfit()
    twin = BUMP + J @ [0.3, -1.0]
    t = S.diagnose(r, SIGMA, J, {"a": BUMP, "b": twin}, {"a": [1], "b": [-1]})
    assert t.similarity.loc["a", "b"] == pytest.approx(1.0, abs=1e-12)
    assert t.verdicts == [S.LIKELY_MISSING, S.NOT_INDICATED]
    t2 = S.diagnose(r, SIGMA, J, {"a": BUMP, "b": twin, "combo": J[:, 1]})
    assert t2.ambiguous_pairs() == [("a", "b"), ("b", "a"), ("combo", None)]


def test_min_p_adjustment_knows_the_correlation_between_tests():
    """Two identical fingerprints are one test: the min-p adjusted p-value is the unadjusted
    one (Holm doubles it); orthogonal fingerprints are independent tests: it is Sidak's
    1 - (1 - p_min)^2.  Monte Carlo standard error sqrt(p(1-p)/B), B = 8000 draws."""
    rng = np.random.default_rng(4)
    jb = J
    # an effect of moderate size so that p is ~0.005-0.05: visible resolution for 20000 draws
    y = J @ [0.4, 0.3] + 0.15 * BUMP + rng.normal(0.0, SIGMA)
    r = _wls_residual(y)
    twin = BUMP + J @ [0.3, -1.0]
    B = 8000
    a, b = S.score_tests(r, SIGMA, jb, {"a": BUMP, "b": twin}, adjust="minp", n_draws=B)
    se = np.sqrt(a.p_value * (1 - a.p_value) / B)
    assert 0.001 < a.p_value < 0.1
    assert a.p_adjusted == pytest.approx(a.p_value, abs=5 * se + 1 / (B + 1))
    # an effect orthogonal (in the whitened, projected space) to BUMP's projection
    pa = _projected(BUMP)
    other = _projected(STEP)
    other = other - pa * (other @ pa) / (pa @ pa)          # already whitened and projected
    a2, o2 = S.score_tests(r, SIGMA, jb, {"a": BUMP, "o": other * SIGMA}, adjust="minp", n_draws=B)
    pmin = min(a2.p_value, o2.p_value)
    sidak = 1 - (1 - pmin) ** 2
    assert min(a2.p_adjusted, o2.p_adjusted) == pytest.approx(sidak, abs=5 * np.sqrt(sidak / B) + 1 / (B + 1))


# --------------------------------------------------------------------------- estimated sigma
def test_estimated_sigma_bootstrap_keeps_the_false_alarm_rate():
    """sigma from 3 replicates and 3 seeds (2 + 2 dof per point): taken as known, the
    chi-square tests reject a correct model far too often (measured over 400-600 draws: 33 %
    for the lack of fit, 17 % for a score test, at alpha = 0.05); with the NoiseModel
    bootstrap the rates were 3.0 % and 2.5-4.5 % (conservative: the plug-in sigma is noisier
    than the truth).  Here 250 draws: the bootstrap's rejections must stay below the upper
    99.9 % binomial bound of a 5 % test and the naive ones above it (so the check tells them
    apart), and the bootstrap p-values must not be stuck near 1 (measured P(p < 0.5) = 0.41
    for the score test; a p of 1 everywhere would pass the first check)."""
    rng = np.random.default_rng(12)
    n = 13
    x = np.linspace(0, 1, n)
    jb = np.column_stack([np.ones(n), x])
    bump = np.exp(-(((x - 0.7) / 0.15) ** 2))
    nrep, m = 3, 3
    sd, tau = 0.5 * (1 + x), np.full(n, 0.7)
    sig = np.sqrt(sd ** 2 / nrep + tau ** 2 / m)
    draws = 250
    p = {"lof": [], "lof_naive": [], "score": [], "score_naive": []}
    for _ in range(draws):
        sdh = sd * np.sqrt(rng.chisquare(nrep - 1, n) / (nrep - 1))
        tauh = tau * np.sqrt(rng.chisquare(m - 1, n) / (m - 1))
        noise = S.NoiseModel.from_replicates(sdh, np.full(n, nrep), tauh, m)
        sh = noise.sigma
        r = _wls_residual(rng.normal(0.0, sig), jb, sh)
        p["lof"].append(S.lack_of_fit(r, sh, 2, noise=noise, J_base=jb, n_sim=200).p_value)
        p["lof_naive"].append(S.lack_of_fit(r, sh, 2).p_value)
        (e,) = S.score_tests(r, sh, jb, {"b": bump}, noise=noise, n_sim=200)
        (e0,) = S.score_tests(r, sh, jb, {"b": bump})
        p["score"].append(e.p_value)
        p["score_naive"].append(e0.p_value)
    rej = {k: int(np.sum(np.array(v) < 0.05)) for k, v in p.items()}
    hi = stats.binom.isf(5e-4, draws, 0.05)
    assert rej["lof"] <= hi and rej["score"] <= hi, rej
    assert rej["lof_naive"] > hi and rej["score_naive"] > hi, rej
    for k in ("lof", "score"):
        assert 0.25 < np.mean(np.array(p[k]) < 0.5) < 0.6, (k, np.mean(np.array(p[k]) < 0.5))


def test_noise_model_components_and_effective_dof():
    nm = S.NoiseModel.from_replicates([0.3, np.nan, 0.2], [4, 1, 5], [0.4, 0.4, 0.0], 4)
    np.testing.assert_allclose(nm.sigma ** 2, [0.09 / 4 + 0.16 / 4, 0.16 / 4, 0.04 / 5])
    # Satterthwaite by hand: point 0 (v1 = 0.0225 on 3, v2 = 0.04 on 3):
    # (0.0625)^2 / (0.0225^2/3 + 0.04^2/3); point 1 only tau: 3; point 2 only the std: 4
    v1, v2 = 0.0225, 0.04
    np.testing.assert_allclose(nm.effective_dof, [(v1 + v2) ** 2 / (v1 ** 2 / 3 + v2 ** 2 / 3), 3, 4])
    with pytest.raises(InvalidParameterError, match="noise.sigma"):
        S.lack_of_fit(np.zeros(3), np.ones(3), 1, noise=nm, J_base=np.ones((3, 1)))
    with pytest.raises(InvalidParameterError, match="J_base"):
        S.lack_of_fit(np.zeros(3), nm.sigma, 1, noise=nm)


def test_cone_max_equals_the_cone_projection():
    """Statistic (7) two ways: from the score and Gram matrix (the bootstrap's route) and by
    the projection onto the cone (the observed statistic's route)."""
    rng = np.random.default_rng(8)
    for signs in ([1, 1], [1, 0], [0, -1], [1, -1, 0]):
        signs = np.array(signs)
        k = signs.size
        a = rng.normal(size=(6, k))
        b = rng.normal(size=(6, 50))
        _, rss, _ = S._cone_fit(a, b, signs)
        direct = np.sum(b * b, axis=0) - rss
        # restrict to span(a) for the projection route: |b|^2 - rss counts only that part
        qa, _ = np.linalg.qr(a)
        direct = np.sum((qa.T @ b) ** 2, axis=0) - (rss - np.sum((b - qa @ (qa.T @ b)) ** 2, axis=0))
        g = np.repeat((a.T @ a)[None], 50, axis=0)
        u = (a.T @ b).T
        np.testing.assert_allclose(S._cone_max(g, u, signs), direct, rtol=1e-9, atol=1e-12)


def test_markdown_report_and_step_column():
    r = _wls_residual(np.random.default_rng(1).normal(0.0, SIGMA))
    t = S.diagnose(r, SIGMA, J, {"hidden": BUMP, "step": STEP})
    md = t.markdown(labels=[f"x={v:.2f}" for v in X])
    assert md.startswith("**nothing missing")
    assert "| x=0.00 |" in md and "detectable shift" in md
    df = t.frame(meaning=False, step=3)
    assert list(df.columns)[0] == "step" and set(df.step) == {3}
    bad = S.diagnose(_strong_misfit(), SIGMA, J, {"hidden": BUMP, "combo": J[:, 1]})
    md = bad.markdown()
    assert "likely missing" in md and "fully absorbed" in md and "detectable" not in md
    assert "invisible to these measurements: combo" in bad.headline()
    assert bad.similarity.loc["hidden", "combo"] == 0.0    # nothing left of combo to compare


def test_bootstrap_with_well_known_sigma_reproduces_the_closed_forms():
    """With 10^6 dof per variance sigma is as good as known, so the bootstrap p-values must
    agree with chi2 (lack of fit), chi2_1 / chi-bar-square (score tests) and the known-sigma
    min-p within their Monte Carlo error (5 standard errors sqrt(p(1-p)/B))."""
    rng = np.random.default_rng(4)
    y = J @ [0.4, 0.3] + 0.15 * BUMP + rng.normal(0.0, SIGMA)
    r = _wls_residual(y)
    noise = S.NoiseModel(SIGMA[None, :] ** 2, np.full((1, N), 1e6))
    B = 4000
    tol = lambda p: 5 * np.sqrt(p * (1 - p) / B) + 1 / (B + 1)
    lof = S.lack_of_fit(r, SIGMA, 2, noise=noise, J_base=J, n_sim=B)
    ref = S.lack_of_fit(r, SIGMA, 2)
    assert lof.p_value == pytest.approx(ref.p_value, abs=tol(ref.p_value))
    sens = {"a": BUMP, "b": BUMP + J @ [0.3, -1.0], "c": STEP}
    signs = {"a": [1]}
    boot = S.score_tests(r, SIGMA, J, sens, signs, noise=noise, n_sim=B, adjust="minp")
    known = S.score_tests(r, SIGMA, J, sens, signs, adjust="minp", n_draws=B)
    for e, k in zip(boot, known):
        assert e.statistic == k.statistic
        assert e.p_value == pytest.approx(k.p_value, abs=tol(k.p_value))
        assert e.p_adjusted == pytest.approx(k.p_adjusted, abs=2 * tol(k.p_adjusted))


def test_refit_comparison_nested_and_discrete():
    """In a linear model the refit's chi2 drop is the score statistic (both are the
    Frisch-Waugh-Lovell drop); its p-value is chi2_1's (halved one-sided)."""
    rng = np.random.default_rng(11)
    y = J @ [0.4, 0.3] + 0.6 * BUMP + rng.normal(0.0, SIGMA)
    r = _wls_residual(y)
    full = np.column_stack([J, BUMP])
    r_after = _wls_residual(y, full)
    before, after = S.lack_of_fit(r, SIGMA, 2), S.lack_of_fit(r_after, SIGMA, 3)
    (e,) = S.score_tests(r, SIGMA, J, {"b": BUMP})
    c = S.compare_fits(before, after)
    assert c.added == 1 and c.delta_chi2 == pytest.approx(e.statistic, rel=1e-9)
    assert c.p_value == pytest.approx(stats.chi2.sf(c.delta_chi2, 1), rel=1e-12)
    assert S.compare_fits(before, after, one_sided=True).p_value == pytest.approx(c.p_value / 2)
    assert c.rms_drop == pytest.approx(1 - after.rms_z / before.rms_z)
    swap = S.compare_fits(before, S.lack_of_fit(r_after, SIGMA, 2))
    assert np.isnan(swap.p_value) and "not nested" in swap.note and "fits better" in swap.note


# --------------------------------------------------------------------------- fresh seeds
def _fresh_draw(rng, jb, sd, tau, nrep, m, shift=0.0):
    """One data set of the fresh-seed chain: the laboratory's mean (nrep replicates), the
    calibration at m seeds fitting it, the calibrated point's mean at m fresh seeds."""
    n = sd.size
    sdh = sd * np.sqrt(rng.chisquare(nrep - 1, n) / (nrep - 1))
    tauh = tau * np.sqrt(rng.chisquare(m - 1, n) / (m - 1))
    noise = S.NoiseModel.from_replicates(sdh, np.full(n, nrep), tauh, m)
    sh = noise.sigma
    e_lab = rng.normal(0.0, sd / np.sqrt(nrep)) + shift
    e_cal, e_fresh = rng.normal(0.0, tau / np.sqrt(m), (2, n))
    theta = np.linalg.lstsq(jb / sh[:, None], (e_lab - e_cal) / sh, rcond=None)[0]
    return e_lab - e_fresh - jb @ theta, sh, noise, tauh ** 2 / m


def test_fresh_lack_of_fit_keeps_its_level_and_sees_a_misfit():
    """The fresh-seed statistic under the null of a linear model whose sigma is estimated
    (5 replicates, 3 seeds): rejections within the 99.9 % binomial band of a 5 % test, and
    the p-values not piled at either end (measured over 1000 draws at three seeds: 4.1-4.6 %
    rejected, P(p < 0.5) = 0.41-0.44, mean p 0.54-0.56: a little conservative, as the plug-in
    bootstrap of :func:`lack_of_fit` is) — while chi2_{n-p}, its naive reading, rejects too
    often (its mean is about n, not n - p); a bump 6 sigma high is rejected in most draws
    (measured 0.76 over 200 draws; the calibrated chi2's own test 0.90 on the same draws —
    the fresh runs' extra noise is the price where, as here, no selection lowers that chi2)."""
    rng = np.random.default_rng(21)
    n = 13
    x = np.linspace(0, 1, n)
    jb = np.column_stack([np.ones(n), x])
    sd, tau, nrep, m = 0.5 * (1 + x), np.full(n, 0.7), 5, 3
    draws = 250
    p, naive, p_shift = [], [], []
    bump = 6 * np.sqrt(sd ** 2 / nrep + tau ** 2 / m) * np.exp(-(((x - 0.7) / 0.15) ** 2))
    for _ in range(draws):
        r, sh, noise, fv = _fresh_draw(rng, jb, sd, tau, nrep, m)
        lof = S.fresh_lack_of_fit(r, sh, 2, noise=noise, fresh_variance=fv, J_base=jb, n_sim=300)
        p.append(lof.p_value)
        naive.append(stats.chi2.sf(lof.chi2, n - 2))
        r, sh, noise, fv = _fresh_draw(rng, jb, sd, tau, nrep, m, shift=bump)
        p_shift.append(S.fresh_lack_of_fit(r, sh, 2, noise=noise, fresh_variance=fv, J_base=jb,
                                           n_sim=300).p_value)
    p, naive, p_shift = map(np.array, (p, naive, p_shift))
    lo, hi = stats.binom.ppf(5e-4, draws, 0.05), stats.binom.isf(5e-4, draws, 0.05)
    assert lo <= np.sum(p < 0.05) <= hi, np.sum(p < 0.05)
    assert 0.33 < np.mean(p < 0.5) < 0.6, np.mean(p < 0.5)
    assert np.sum(naive < 0.05) > hi, np.sum(naive < 0.05)
    assert np.mean(p_shift < 0.05) > 0.5, np.mean(p_shift < 0.05)


def test_expected_fresh_chi2_is_the_chain_mean():
    """E[chi2_F] = tr((I - P)S_L) + tr(P S_M) + tr(S_F) against the mean of the bootstrap's own
    chain with sigma known (10^6 dof), within 5 standard errors; n when the laboratory's and
    the model's shares are equal and the fresh mean has the calibration's variance."""
    n = N
    lab, model = (0.6 * SIGMA) ** 2, (0.8 * SIGMA) ** 2       # 0.36 + 0.64 = 1: sigma² split
    noise = S.NoiseModel(np.vstack([lab, model]), np.full((2, n), 1e6))
    B = 20000
    sim = S._fresh_chain(noise, J, model, -1, np.random.default_rng(5), B)
    e = S.expected_fresh_chi2(SIGMA, lab, model, model, J)
    assert np.mean(sim) == pytest.approx(e, abs=5 * np.std(sim) / np.sqrt(B))
    half = SIGMA ** 2 / 2
    assert S.expected_fresh_chi2(SIGMA, half, half, half, J) == pytest.approx(n)
    assert S.expected_fresh_chi2(SIGMA, lab, model, model) == pytest.approx(n)   # nothing fitted


def test_fresh_lack_of_fit_bad_input():
    nm = S.NoiseModel.from_replicates([0.3, 0.3, 0.2], [4, 4, 5], [0.4, 0.4, 0.3], 3)
    r = np.zeros(3)
    with pytest.raises(InvalidParameterError, match="fresh_variance"):
        S.fresh_lack_of_fit(r, nm.sigma, 1, noise=nm, fresh_variance=[0.1, 0.1], J_base=np.ones((3, 1)))
    with pytest.raises(InvalidParameterError, match="J_base"):
        S.fresh_lack_of_fit(r, nm.sigma, 1, noise=nm, fresh_variance=np.full(3, 0.05))
    one = S.NoiseModel(nm.sigma[None] ** 2, np.full((1, 3), 4.0))
    with pytest.raises(InvalidParameterError, match="components"):
        S.fresh_lack_of_fit(r, nm.sigma, 1, noise=one, fresh_variance=np.full(3, 0.05), J_base=np.ones((3, 1)))


def test_fresh_lack_of_fit_without_dof_is_not_a_test():
    """As many free parameters as points: the fresh residual is then the model's seed noise
    against itself (e_C - e_F), which says nothing about the model: p is nan, as in lack_of_fit."""
    nm = S.NoiseModel.from_replicates([0.3, 0.3], [4, 4], [0.4, 0.4], 3)
    lof = S.fresh_lack_of_fit([0.5, -0.2], nm.sigma, 2, noise=nm, fresh_variance=np.full(2, 0.05),
                              J_base=np.eye(2))
    assert np.isnan(lof.p_value) and not lof.testable and "cannot test" in lof.note


def test_both_lack_of_fit_tests_on_the_dem_negative_controls_shape():
    """The DEM negative control's shape (docs/diagnosis/study.md, "Judged at fresh seeds"):
    8 points in two observables of 4 conditions, 3 free parameters, 5 laboratory replicates,
    the model's τ from 3 seeds pooled over each observable's 4 points.  In a linear model of
    that shape both bootstraps keep their level, so the DEM's high p-values (mean 0.67-0.72
    calibrated, 0.65 at fresh seeds) are not the bootstrap's: measured here, 250 draws, mean p
    0.508 (calibrated) and 0.543 (fresh), 6.4 % and 6.8 % below 0.05 (400 draws in another
    order: 0.505 and 0.540, 7.2 % and 3.7 %).  Asserted: rejections within the 99.9 % binomial
    band of a 5 % test, mean p within 0.43-0.62 (10× the measured offsets from 0.5 and more)."""
    rng = np.random.default_rng(11)
    n, nrep, m = 8, 5, 3
    x = np.linspace(0, 1, 4)
    first = np.r_[np.ones(4), np.zeros(4)]
    jb = np.column_stack([first, 1 - first, np.r_[x, x]])
    sd = np.r_[np.full(4, 2.0), np.full(4, 5.0)]
    draws = 250
    p_cal, p_fresh = [], []
    for _ in range(draws):
        sdh = sd * np.sqrt(rng.chisquare(nrep - 1, n) / (nrep - 1))
        per_seed = rng.normal(0.0, sd, (m, n))           # the model's seed spread = the lab's
        v = np.var(per_seed, axis=0, ddof=1)
        tauh = np.sqrt(np.r_[np.full(4, v[:4].mean()), np.full(4, v[4:].mean())])
        noise = S.NoiseModel(np.vstack([sdh ** 2 / nrep, tauh ** 2 / m]),
                             np.vstack([np.full(n, nrep - 1.0), np.full(n, 4 * (m - 1.0))]))
        sh = noise.sigma
        e_lab, e_cal = rng.normal(0.0, sd / np.sqrt(nrep)), per_seed.mean(axis=0)
        e_fresh = rng.normal(0.0, sd / np.sqrt(m))
        theta = np.linalg.lstsq(jb / sh[:, None], (e_lab - e_cal) / sh, rcond=None)[0]
        p_cal.append(S.lack_of_fit(e_lab - e_cal - jb @ theta, sh, 3, noise=noise, J_base=jb,
                                   n_sim=300).p_value)
        p_fresh.append(S.fresh_lack_of_fit(e_lab - e_fresh - jb @ theta, sh, 3, noise=noise,
                                           fresh_variance=tauh ** 2 / m, J_base=jb, n_sim=300).p_value)
    lo, hi = stats.binom.ppf(5e-4, draws, 0.05), stats.binom.isf(5e-4, draws, 0.05)
    for p in (np.array(p_cal), np.array(p_fresh)):
        assert lo <= np.sum(p < 0.05) <= hi, np.sum(p < 0.05)
        assert 0.43 < p.mean() < 0.62, p.mean()


def test_a_bootstrap_p_at_its_floor_is_printed_as_a_bound():
    """No bootstrap draw as large as the observed χ²: p is below 1/(1 + N), not equal to it.
    (The 13-condition DEM loop printed "chi2 = 357.80 on 18 dof, p = 5e-05"; χ² 358 on 18 dof
    is far beyond any of 20,000 draws.)"""
    from refdem.diagnosis import statistics as st

    sigma = np.ones(6)
    noise = st.NoiseModel(np.ones((1, 6)), np.full((1, 6), 4.0))
    far = st.lack_of_fit(np.full(6, 30.0), sigma, 0, noise=noise, n_sim=999)
    assert far.p_floor == 1e-3 and far.p_value == 1e-3
    assert far.p_text() == "< 0.001" and "p < 0.001" in far.summary()
    near = st.lack_of_fit(np.full(6, 1.0), sigma, 0, noise=noise, n_sim=999)
    assert near.p_value > 0.01 and near.p_text() == f"{near.p_value:.3g}" and "p = " in near.summary()
    # the χ² distribution has no floor: its p is printed as it is, however small
    exact = st.lack_of_fit(np.full(6, 30.0), sigma, 0)
    assert exact.p_floor == 0 and exact.p_text() == f"{exact.p_value:.3g}"


def test_score_p_values_at_the_bootstrap_floor_are_printed_as_bounds():
    """A score statistic beyond every bootstrap draw: p is below 1/(1 + n_sim), and the Holm
    adjustment of it a bound too; an ordinary p is printed as it is."""
    from refdem.diagnosis import statistics as st

    n = 8
    sigma = np.ones(n)
    noise = st.NoiseModel(np.ones((1, n)), np.full((1, n), 4.0))
    loud = np.zeros(n)
    loud[0] = 1.0
    quiet = np.zeros(n)
    quiet[-1] = 1.0
    residual = 12.0 * loud + 0.3 * quiet
    scores = st.score_tests(residual, sigma, None, {"loud": loud[:, None], "quiet": quiet[:, None]},
                            noise=noise, n_sim=999)
    by = {e.effect: e for e in scores}
    assert by["loud"].p_floor == 1e-3 and by["loud"].at_floor
    # Holm over two effects: twice the floor, a bound as well
    assert by["loud"].p_text() == "< 0.001" and by["loud"].p_adjusted_text() == "< 0.002"
    assert not by["quiet"].at_floor and by["quiet"].p_text() == f"{by['quiet'].p_value:.3g}"
    # without a noise model the p-values are the closed-form ones: no floor
    exact = {e.effect: e for e in st.score_tests(residual, sigma, None, {"loud": loud[:, None]})}
    assert exact["loud"].p_floor == 0 and not exact["loud"].at_floor
