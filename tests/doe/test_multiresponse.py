"""Derringer–Suich desirability, the paper's OD, and the bounded multi-start optimiser."""
import numpy as np
import pandas as pd
import pytest

from refdoe.designs import box_behnken
from refdoe.desirability import Goal, maximise, minimise, overall_desirability, target
from refdoe.od import normalised, od_values
from refdoe.optimize import multistart_minimise, optimise_desirability, optimise_responses
from refdoe.rsm import fit_response_surface


def test_one_sided_desirabilities():
    g = maximise(10, 20)
    np.testing.assert_allclose(g([5, 10, 15, 20, 25]), [0, 0, 0.5, 1, 1])
    assert maximise(10, 20, weight=2)(15) == pytest.approx(0.25)
    assert maximise(10, 20, weight=0.5)(15) == pytest.approx(np.sqrt(0.5))
    np.testing.assert_allclose(minimise(10, 20)([5, 15, 25]), [1, 0.5, 0])


def test_target_desirability():
    g = target(30, 36.99, 40)
    assert g(36.99) == pytest.approx(1.0)
    assert g(30) == 0 and g(40) == 0 and g(29) == 0 and g(41) == 0
    assert g((30 + 36.99) / 2) == pytest.approx(0.5)
    assert target(30, 36.99, 40, weight_high=2)(36.99 + (40 - 36.99) / 2) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        Goal("target", 30, 40, target=50)


def test_overall_desirability_weighted_geometric_mean():
    assert overall_desirability([0.25, 1.0]) == pytest.approx(0.5)
    assert overall_desirability([0.5, 0.0, 1.0]) == 0.0
    assert overall_desirability([0.25, 1.0], importances=[3, 1]) == pytest.approx(0.25 ** 0.75)


def test_od_is_geometric_mean_of_min_max_normalised_columns():
    y = np.array([[1.0, 10.0], [2.0, 30.0], [3.0, 20.0]])
    np.testing.assert_allclose(normalised(y), [[0, 0], [0.5, 1], [1, 0.5]])
    np.testing.assert_allclose(od_values(y), [0, np.sqrt(0.5), np.sqrt(0.5)])
    np.testing.assert_allclose(od_values(y, mean="arithmetic"), [0, 0.75, 0.75])
    np.testing.assert_allclose(normalised(y, scope="global"), (y - 1) / 29)
    # OD = Derringer–Suich maximise with limits at the observed range, geometric mean
    d = np.column_stack([maximise(y[:, j].min(), y[:, j].max())(y[:, j]) for j in range(2)])
    np.testing.assert_allclose(overall_desirability(d), od_values(y))


def test_multistart_finds_global_minimum_in_box():
    f = lambda x: np.sin(3 * x[0]) + (x[0] - 0.5) ** 2 + (x[1] + 0.3) ** 2
    r = multistart_minimise(f, [(-2, 2), (-1, 1)], n_starts=15, seed=0)
    grid = np.linspace(-2, 2, 4001)
    g = np.sin(3 * grid) + (grid - 0.5) ** 2
    # the grid locates the minimum only to its spacing (1e-3): measured 4.6e-4
    assert r.x[0] == pytest.approx(grid[np.argmin(g)], abs=1e-3)
    assert r.x[1] == pytest.approx(-0.3, abs=2e-7)  # measured 1.4e-8


def _models():
    d = box_behnken(3, center_points=3)
    x = d.to_numpy()
    rng = np.random.default_rng(0)
    y1 = 10 - (x[:, 0] - 0.4) ** 2 - (x[:, 1] + 0.2) ** 2 - x[:, 2] ** 2 + rng.normal(0, 0.01, len(x))
    y2 = 5 + 2 * x[:, 0] + x[:, 1] + rng.normal(0, 0.01, len(x))
    return {"y1": fit_response_surface(d, y1), "y2": fit_response_surface(d, y2)}


def test_optimiser_returns_optimum_predictions_and_intervals():
    m = _models()
    opt = optimise_responses({"y1": m["y1"]}, lambda p: -p["y1"], n_starts=10, seed=1)
    # the fitted surface carries the 0.01 noise, so its vertex is not the true one: measured
    # 7.4e-3 at this seed; kept at 0.02 (10x the measured would loosen it)
    np.testing.assert_allclose(opt.coded.to_numpy(), [0.4, -0.2, 0.0], atol=0.02)
    r = opt.responses.loc["y1"]
    assert r["pi_low"] < r["ci_low"] < r["predicted"] < r["ci_high"] < r["pi_high"]
    assert r["predicted"] == pytest.approx(10, abs=0.05)  # measured 8.9e-3 (noise, as above)
    # unconstrained maximum of y2 lies outside: the optimum sits on the bounds
    up = optimise_responses({"y2": m["y2"]}, lambda p: -p["y2"], n_starts=5, seed=1)
    np.testing.assert_allclose(up.coded.to_numpy()[:2], [1.0, 1.0], atol=1e-6)


def test_desirability_optimum_hits_a_reachable_target():
    m = _models()
    goals = {"y2": target(2.0, 6.0, 8.0), "y1": maximise(7.0, 9.0)}   # both reachable at once
    opt = optimise_desirability(m, goals, n_starts=20, seed=4)
    # both targets are reached exactly: measured 0 for each
    assert opt.desirability == pytest.approx(1.0, abs=1e-6)
    assert opt.responses.loc["y2", "predicted"] == pytest.approx(6.0, abs=1e-6)
    assert set(opt.responses.columns) >= {"predicted", "pi_low", "pi_high", "d"}
    assert np.all(np.abs(opt.coded.to_numpy()) <= 1 + 1e-12)


def test_optimum_on_a_grid():
    """``grid``: the optimum's coded coordinates are multiples of it, within half a step of
    the optimum found, and its predictions and objective are those at the rounded point (a
    point handed on to new runs must not depend on where inside its tolerance Nelder–Mead
    stopped: on two CPUs one DEM calibration's optimum differed by 2e-8)."""
    m = _models()
    on = optimise_responses({"y1": m["y1"]}, lambda p: -p["y1"], n_starts=10, seed=1, grid=1e-4)
    free = optimise_responses({"y1": m["y1"]}, lambda p: -p["y1"], n_starts=10, seed=1)
    x = on.coded.to_numpy()
    np.testing.assert_allclose(x / 1e-4, np.round(x / 1e-4), rtol=0, atol=1e-6)
    assert np.max(np.abs(x - free.coded.to_numpy())) <= 0.5e-4 + 1e-12
    assert not np.array_equal(x, free.coded.to_numpy())
    assert on.responses.loc["y1", "predicted"] == pytest.approx(float(m["y1"].predict(x[None, :])[0]), rel=1e-12)
    assert on.objective == pytest.approx(-on.responses.loc["y1", "predicted"], rel=1e-12)
    # a corner optimum stays on the bounds
    up = optimise_responses({"y2": m["y2"]}, lambda p: -p["y2"], n_starts=5, seed=1, grid=1e-4)
    np.testing.assert_array_equal(up.coded.to_numpy()[:2], [1.0, 1.0])
    with pytest.raises(ValueError, match="grid"):
        optimise_responses({"y1": m["y1"]}, lambda p: -p["y1"], n_starts=2, grid=0.0)
