"""The designs agree with pyDOE3 (a test-only dependency)."""
import itertools

import numpy as np
import pytest

pyDOE3 = pytest.importorskip("pyDOE3")

from refdoe.designs import box_behnken, central_composite, fractional_factorial, full_factorial, plackett_burman


def rows(x):
    return sorted(tuple(np.round(r, 9)) for r in np.asarray(x, dtype=float))


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_full_factorial_matches_ff2n(k):
    assert rows(full_factorial(k)) == rows(pyDOE3.ff2n(k))


@pytest.mark.parametrize("gen", ["a b ab", "a b c abc", "a b c ab ac", "a b c d abc bcd"])
def test_fractional_matches_fracfact(gen):
    ours = fractional_factorial(gen).to_numpy()
    theirs = pyDOE3.fracfact(gen)
    assert ours.shape == theirs.shape
    assert rows(ours) == rows(theirs)


@pytest.mark.parametrize("k", [3, 4, 5, 6, 7])
def test_box_behnken_matches_bbdesign(k):
    assert rows(box_behnken(k, center_points=3)) == rows(pyDOE3.bbdesign(k, center=3))


@pytest.mark.parametrize("k", [2, 3, 4])
def test_ccd_matches_ccdesign(k):
    ours = central_composite(k, alpha="rotatable", center_points=4)
    theirs = pyDOE3.ccdesign(k, center=(2, 2), alpha="rotatable", face="circumscribed")
    assert rows(ours) == rows(theirs)
    f_ours = central_composite(k, face="faced", center_points=2)
    f_theirs = pyDOE3.ccdesign(k, center=(1, 1), face="ccf")
    assert rows(f_ours) == rows(f_theirs)


def _triples(x):
    """|sum of the product of three columns| over all column triples: unchanged by row
    and column permutations and sign flips (Hadamard equivalence)."""
    return sorted(abs(int(round((x[:, i] * x[:, j] * x[:, k]).sum())))
                  for i, j, k in itertools.combinations(range(x.shape[1]), 3))


@pytest.mark.parametrize("n", [8, 12])
def test_plackett_burman_equivalent_to_pbdesign(n):
    ours = plackett_burman(n - 1, n_runs=n).to_numpy()
    theirs = pyDOE3.pbdesign(n - 1)
    assert ours.shape == theirs.shape
    np.testing.assert_array_equal(theirs.T @ theirs, n * np.eye(n - 1))
    assert _triples(ours) == _triples(theirs)


@pytest.mark.parametrize("k", range(1, 20))
def test_plackett_burman_run_count_matches_pbdesign(k):
    assert plackett_burman(k).shape[0] == pyDOE3.pbdesign(k).shape[0]
