"""Defining properties of the designs (refdoe.designs) and of the factor coding."""
import itertools

import numpy as np
import pytest

from refdoe.designs import (add_centre_points, box_behnken, central_composite, dummy_columns,
                            fractional_factorial, full_factorial, plackett_burman, randomise,
                            replicate, rotatable_alpha)
from refdoe.factors import Factor, to_actual, to_coded


@pytest.mark.parametrize("n", [8, 12, 16, 20, 24, 32])
def test_plackett_burman_orthogonal_and_balanced(n):
    x = plackett_burman(n - 1, n_runs=n).to_numpy()
    assert x.shape == (n, n - 1)
    assert set(np.unique(x)) == {-1.0, 1.0}
    np.testing.assert_array_equal(x.T @ x, n * np.eye(n - 1))   # orthogonal columns
    np.testing.assert_array_equal(x.sum(axis=0), 0)              # N/2 plus, N/2 minus


def test_plackett_burman_12_is_the_1946_cyclic_design():
    x = plackett_burman(11, n_runs=12).to_numpy()
    gen = np.array([1 if c == "+" else -1 for c in "++-+++---+-"])
    for i in range(11):
        np.testing.assert_array_equal(x[i], np.roll(gen, i))
    np.testing.assert_array_equal(x[11], -np.ones(11))


def test_plackett_burman_dummies_and_centre_points():
    d = plackett_burman(list("ABCDEF"), n_runs=12)
    assert list(d.columns) == list("ABCDEF") + ["V1", "V2", "V3", "V4", "V5"]
    assert dummy_columns(d) == ["V1", "V2", "V3", "V4", "V5"]
    dc = add_centre_points(d, 1)
    assert len(dc) == 13 and (dc.iloc[-1] == 0).all()
    assert plackett_burman(6).shape == (8, 7)          # default: smallest N
    with pytest.raises(ValueError):
        plackett_burman(12, n_runs=12)


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_full_factorial(k):
    x = full_factorial(k).to_numpy()
    assert x.shape == (2 ** k, k)
    assert len({tuple(r) for r in x}) == 2 ** k
    np.testing.assert_array_equal(x.T @ x, 2 ** k * np.eye(k))
    np.testing.assert_array_equal(x[:2, 0], [-1, 1])   # standard order: A fastest


def test_fractional_factorial_generators():
    d = fractional_factorial("A B C AB AC")
    assert d.shape == (8, 5)
    np.testing.assert_array_equal(d["AB"], d["A"] * d["B"])
    np.testing.assert_array_equal(d["AC"], d["A"] * d["C"])
    x = d.to_numpy()
    np.testing.assert_array_equal(x.T @ x, 8 * np.eye(5))
    half = fractional_factorial("A B C -ABC", names=list("ABCD"))
    np.testing.assert_array_equal(half.prod(axis=1), -np.ones(8))   # I = -ABCD
    with pytest.raises(ValueError):
        fractional_factorial("A B AD")


@pytest.mark.parametrize("k", [3, 4, 5, 6, 7])
@pytest.mark.parametrize("c", [0, 1, 3])
def test_box_behnken_runs_levels_and_centres(k, c):
    x = box_behnken(k, center_points=c).to_numpy()
    assert x.shape == (2 * k * (k - 1) + c, k)
    assert set(np.unique(x)) <= {-1.0, 0.0, 1.0}
    edge = x[: 2 * k * (k - 1)]
    assert np.all((edge != 0).sum(axis=1) == 2)            # edge midpoints
    assert len({tuple(r) for r in edge}) == len(edge)
    assert np.all(x[2 * k * (k - 1):] == 0)
    np.testing.assert_array_equal(edge.sum(axis=0), 0)
    # a full quadratic model is estimable once there is a centre run
    if c:
        cols = [np.ones(len(x))] + [x[:, i] for i in range(k)] + \
               [x[:, i] * x[:, j] for i, j in itertools.combinations(range(k), 2)] + \
               [x[:, i] ** 2 for i in range(k)]
        m = np.column_stack(cols)
        assert np.linalg.matrix_rank(m) == m.shape[1]


@pytest.mark.parametrize("k,runs", [(6, 48), (7, 56)])
def test_box_behnken_original_plans(k, runs):
    x = box_behnken(k, center_points=6, method="bibd").to_numpy()
    assert x.shape == (runs + 6, k)
    body = x[:runs]
    assert np.all((body != 0).sum(axis=1) == 3)
    pairs = {(i, j) for r in body for i, j in itertools.combinations(np.flatnonzero(r), 2)}
    assert len(pairs) == k * (k - 1) // 2                   # every pair of factors varied


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_ccd_rotatable_alpha_and_moments(k):
    d = central_composite(k, alpha="rotatable", center_points=5).to_numpy()
    alpha = (2 ** k) ** 0.25
    assert rotatable_alpha(2 ** k) == pytest.approx(alpha)
    assert d.shape == (2 ** k + 2 * k + 5, k)
    axial = d[2 ** k: 2 ** k + 2 * k]
    np.testing.assert_allclose(np.abs(axial).max(axis=1), alpha)
    # rotatability (Myers et al. §8.3): pure fourth moment = 3 x mixed fourth moment
    np.testing.assert_allclose((d[:, 0] ** 4).sum(), 3 * (d[:, 0] ** 2 * d[:, 1] ** 2).sum())


def test_ccd_faces_and_fraction():
    f = central_composite(3, face="faced", center_points=2).to_numpy()
    assert np.abs(f).max() == 1.0
    i = central_composite(3, face="inscribed", center_points=0).to_numpy()
    assert np.abs(i).max() == pytest.approx(1.0)
    assert np.abs(i[:8]).max() == pytest.approx(1 / 8 ** 0.25)
    frac = central_composite(5, generators="A B C D ABCD", center_points=1)
    assert frac.shape == (16 + 10 + 1, 5)
    assert np.abs(frac.to_numpy()).max() == pytest.approx(16 ** 0.25)


def test_replicate_and_randomise():
    d = box_behnken(3, center_points=3)
    r = replicate(d, 5)
    assert len(r) == 75 and list(r.index[:2]) == [1, 2]
    a, b, c = randomise(r, seed=7), randomise(r, seed=7), randomise(r, seed=8)
    assert list(a.index) == list(b.index)
    assert list(a.index) != list(c.index)
    assert sorted(a.index) == list(r.index)
    assert (a.loc[a.index[0]] == r.loc[a.index[0]]).all()


def test_factor_coding_round_trip():
    f = Factor("B", 0.9, 1.6)
    assert f.centre == pytest.approx(1.25) and f.half_range == pytest.approx(0.35)
    assert f.to_coded(1.045) == pytest.approx(-0.585714, abs=1e-6)
    assert f.to_actual(-1) == pytest.approx(0.9)
    g = Factor.from_centre("F", 0.29, 0.08)
    assert (g.low, g.high) == pytest.approx((0.21, 0.37))
    d = box_behnken(["B", "F", "C"], center_points=1)
    back = to_coded(to_actual(d, [f, g]), [f, g])
    np.testing.assert_allclose(back.to_numpy(), d.to_numpy(), atol=1e-12)
    with pytest.raises(ValueError):
        Factor("X", 1.0, 1.0)
