"""Plackett–Burman screening with dummy factors as the error estimate."""
import numpy as np
import pytest
from scipy import stats

from refdoe.designs import add_centre_points, plackett_burman
from refdoe.screening import dummy_error_test, effects


def test_dummy_error_test_on_constructed_response():
    d = plackett_burman(list("ABCDEF"), n_runs=12)
    x = d.to_numpy()
    # y = 20 + 3A - 1.5C + 0.2 V1 + 0.1 V3: real effects 6 and -3; the "noise" lives in dummies
    y = 20 + 3 * x[:, 0] - 1.5 * x[:, 2] + 0.2 * x[:, 6] + 0.1 * x[:, 8]
    e = effects(d, y)
    assert e.loc["A", "effect"] == pytest.approx(6.0)
    assert e.loc["C", "effect"] == pytest.approx(-3.0)
    assert e.loc["B", "effect"] == pytest.approx(0.0, abs=1e-12)
    t = dummy_error_test(e)
    ms_e = 12 * (0.4 ** 2 + 0.2 ** 2) / 4 / 5
    assert t.attrs["ms_error"] == pytest.approx(ms_e)
    assert t.attrs["df_error"] == 5
    assert t.loc["A", "F"] == pytest.approx(12 * 36 / 4 / ms_e)
    assert t.loc["A", "p"] == pytest.approx(stats.f.sf(12 * 36 / 4 / ms_e, 1, 5))
    assert t.loc["A", "rank"] == 1 and t.loc["C", "rank"] == 2
    assert set(t.index) == set("ABCDEF")


def test_centre_point_gives_curvature_and_the_total_includes_it():
    d = add_centre_points(plackett_burman(11, n_runs=12), 1)
    x = d.to_numpy()
    y = 5 + x[:, 0] + np.where((x == 0).all(axis=1), 2.0, 0.0)
    e = effects(d, y)
    # curvature SS = nF nC (ybarF - ybarC)^2 / (nF + nC) = 12 * 1 * 4 / 13
    assert e.loc["Curvature", "sum_of_squares"] == pytest.approx(48 / 13)
    assert e["sum_of_squares"].sum() == pytest.approx(e.attrs["total_ss"])
    assert e["pct_contribution"].sum() == pytest.approx(100.0)


def test_effects_refuse_non_two_level_rows():
    d = plackett_burman(3, n_runs=4)
    d.iloc[0, 0] = 0.5
    with pytest.raises(ValueError):
        effects(d, [1, 2, 3, 4])
    with pytest.raises(ValueError):
        dummy_error_test(effects(plackett_burman(3, n_runs=4), [1, 2, 3, 4]))
