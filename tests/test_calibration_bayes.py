"""Sequential calibration (refdem.calibration, issue 10 items 6-8) on a cheap noisy stand-in.

The stand-in (tests/calibration_standin.py) has closed-form observables of two parameters, so
the parameters that reach given targets are known exactly; the calibration only sees noisy
means (0.3° seed noise, the order of a funnel angle's at 10 mm).
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import calibration_standin  # noqa: E402,F401 - registers CalibrationStandin
from calibration_standin import exact  # noqa: E402

from refdem.calibration import Target, calibrate_bayes  # noqa: E402
from refdem.errors import InvalidParameterError  # noqa: E402

NAMES = ["a", "b"]
BOUNDS = [(0.2, 1.2), (0.05, 0.6)]
NOISE = 0.3          # seed noise of one run, degrees
TOL = 0.5            # the default angle tolerance of issue 10 item 6


def noisy_evaluate(observables, m=3, noise=NOISE, log=None):
    """evaluate(points) -> (mean, tau, m) per point: m noisy runs of the stand-in's formulas
    (the noise stream advances with every run, as new seeds would)."""
    count = [0]

    def evaluate(points):
        out = []
        for p in points:
            runs = []
            for _ in range(m):
                count[0] += 1
                rng = np.random.default_rng(count[0])
                e = exact(p["a"], p["b"])
                runs.append([e[o] + noise * rng.standard_normal() for o in observables])
            runs = np.array(runs)
            out.append((runs.mean(0), runs.std(0, ddof=1) if m > 1 else np.zeros(len(observables)), m))
        if log is not None:
            log.append(len(points))
        return out
    return evaluate


def targets_at(a, b, observables=("angle", "angle2"), tol=TOL):
    e = exact(a, b)
    return [Target(o, e[o], 0.0, tol) for o in observables]


def jacobian_exact(a, b):
    """d(angle, angle2)/d(a, b) of the stand-in's formulas."""
    return np.array([[40 * np.exp(-2 * a), 25 - 30 * b], [12 + 6 * b, -18 + 6 * a]])


@pytest.mark.parametrize("truth, batch, m, seed", [((0.7, 0.25), 1, 3, 0), ((0.4, 0.5), 2, 3, 1),
                                                   ((1.0, 0.1), 2, 1, 2)])
def test_reaches_the_known_optimum(truth, batch, m, seed):
    calls = []
    result = calibrate_bayes(noisy_evaluate(["angle", "angle2"], m=m, log=calls), NAMES, BOUNDS,
                             targets_at(*truth), batch=batch, max_evaluations=20, seed=seed,
                             noise=NOISE if m == 1 else None)
    assert result.converged and result.evaluations <= 20
    assert result.runs == m * result.evaluations
    assert all(n <= max(batch, 5) for n in calls[1:])      # rounds after the design: one batch
    # the *true* observables at the calibrated point reach the targets within the tolerance
    # (scripts/bayes_standin_study.py --noise, 12 calibrations: at most 0.37°)
    e = exact(result.best["a"], result.best["b"])
    for t in result.targets:
        assert abs(e[t.label] - t.value) < t.tolerance, (t.label, e[t.label], t.value)
    # ... so the parameters are where the linearised inverse puts an error of one tolerance
    Jinv = np.linalg.inv(jacobian_exact(*truth))
    reach = np.abs(Jinv) @ np.full(2, TOL)
    assert np.all(np.abs(result.best_vector - np.array(truth)) <= reach)
    # the surrogate's prediction and its std satisfy the stop rule
    assert np.all(np.abs(result.predicted - result.values) < TOL)
    assert np.all(result.predicted_std < TOL)
    # the history has one row per evaluation with every column the report needs
    h = result.history
    assert len(h) == result.evaluations
    for col in ["round", "a", "b", "mean:angle", "tau:angle", "m", "error", "chi2"]:
        assert col in h.columns


def test_jacobian_of_the_surrogate_matches_the_formulas():
    result = calibrate_bayes(noisy_evaluate(["angle", "angle2"]), NAMES, BOUNDS,
                             targets_at(0.7, 0.25), seed=0)
    J = result.jacobian()
    assert J.shape == (2, 2)
    Ja = jacobian_exact(result.best["a"], result.best["b"])
    # a GP on 6-11 noisy points: measured relative (Frobenius) error 0.08-0.26 over 24 runs
    # (scripts/bayes_standin_study.py)
    assert np.linalg.norm(J - Ja) / np.linalg.norm(Ja) < 0.5
    # signs of every entry right (what the diagnosis' projections rely on)
    assert np.all(np.sign(J) == np.sign(Ja))
    # at another point, given explicitly
    J2 = result.jacobian(at={"a": 0.5, "b": 0.3})
    assert J2.shape == (2, 2) and not np.allclose(J2, J)


def test_reproducible_with_seed():
    def run(seed):
        return calibrate_bayes(noisy_evaluate(["angle", "angle2"]), NAMES, BOUNDS,
                               targets_at(0.7, 0.25), batch=2, seed=seed)
    r1, r2, r3 = run(3), run(3), run(4)
    assert r1.best == r2.best
    assert r1.history.equals(r2.history)
    # another seed, another initial design
    assert not np.allclose(r1.history[NAMES].to_numpy()[1:5], r3.history[NAMES].to_numpy()[1:5])


def test_progress_lines_per_round():
    lines = []
    r = calibrate_bayes(noisy_evaluate(["angle", "angle2"]), NAMES, BOUNDS, targets_at(0.7, 0.25),
                        seed=0, progress=lines.append)
    assert len(lines) == r.rounds + 1
    assert lines[-1].startswith(f"calibrate round {r.rounds}:") and "targets reached" in lines[-1]


def test_budget_exhausted_is_reported_not_converged():
    r = calibrate_bayes(noisy_evaluate(["angle", "angle2"]), NAMES, BOUNDS, targets_at(0.7, 0.25),
                        max_evaluations=5, seed=0)
    assert not r.converged and r.evaluations == 5 and r.stop_reason == "budget spent"
    assert "NOT converged (budget spent)" in r.summary()


def test_unreachable_targets_stop_at_the_located_minimum():
    """A model that cannot reach its targets (what the diagnosis calibrates before it looks for
    the missing effect): the calibration stops when no further improvement is expected, at the
    minimiser of the weighted error."""
    from scipy.optimize import minimize

    targets = [Target("angle", 50.0, 0.0, 0.5), Target("angle2", 30.0, 0.0, 0.5)]  # angle ≤ 45.8 in the box

    def S(x):
        e = exact(*x)
        return ((e["angle"] - 50.0) / 0.5) ** 2 + ((e["angle2"] - 30.0) / 0.5) ** 2
    s_min = min(minimize(S, x0, bounds=BOUNDS).fun for x0 in [(0.5, 0.3), (1.1, 0.55), (0.3, 0.1)])
    r = calibrate_bayes(noisy_evaluate(["angle", "angle2"]), NAMES, BOUNDS, targets, batch=2, seed=0)
    assert not r.converged and r.stop_reason == "no further improvement expected"
    assert r.evaluations < 20
    # measured over 4 seeds: S at the answer within 0.05-1.6 % of the true minimum
    assert S(r.best_vector) < 1.1 * s_min


@pytest.mark.parametrize("kwargs, match", [
    (dict(bounds=[(0.2, 1.2)]), "bounds must be 2"),
    (dict(bounds=[(0.2, 1.2), (0.6, 0.05)]), "high > low"),
    (dict(bounds=[(0.2, np.inf), (0.05, 0.6)]), "finite"),
    (dict(names=["a", "a"]), "distinct"),
    (dict(names="a"), "non-empty list"),
    (dict(targets=[]), "non-empty list"),
    (dict(targets=[Target("x", 1.0, 0.0, 0.5), Target("x", 2.0, 0.0, 0.5)]), "distinct"),
    (dict(start={"a": 5.0, "b": 0.3}), "outside its bounds"),
    (dict(start={"a": 0.5}), "exactly the names"),
    (dict(batch=0), "batch must be an integer"),
    (dict(max_evaluations=1), "max_evaluations"),
    (dict(tolerance={"nope": 1.0}), "unknown targets"),
    (dict(noise=-1.0), "noise must be > 0"),
])
def test_bad_input_fails_early(kwargs, match):
    args = dict(evaluate=noisy_evaluate(["angle", "angle2"]), names=NAMES, bounds=BOUNDS,
                targets=targets_at(0.7, 0.25))
    args.update(kwargs)
    with pytest.raises(InvalidParameterError, match=match):
        calibrate_bayes(args.pop("evaluate"), args.pop("names"), args.pop("bounds"),
                        args.pop("targets"), **args)


@pytest.mark.parametrize("field, value, match", [("sigma", -0.1, "sigma must be ≥ 0"),
                                                 ("tolerance", 0.0, "tolerance must be > 0"),
                                                 ("value", float("nan"), "finite number")])
def test_bad_target_fails_early(field, value, match):
    args = dict(label="angle", value=36.99, sigma=0.2, tolerance=0.5)
    args[field] = value
    with pytest.raises(InvalidParameterError, match=match):
        Target(**args)


def test_evaluate_returning_the_wrong_shape_fails_with_a_message():
    def bad(points):
        return [(np.zeros(3), np.zeros(3), 2) for _ in points]
    with pytest.raises(InvalidParameterError, match="2 means and taus"):
        calibrate_bayes(bad, NAMES, BOUNDS, targets_at(0.7, 0.25))


# -- the valley (issue 10 item 7) ------------------------------------------------------------------
UNIT_BOX = [(0.0, 1.0), (0.0, 1.0)]


def test_one_target_leaves_a_valley_and_says_so(tmp_path):
    obs = ["sum_angle"]           # 20 + 10 (a + b): only a + b is seen
    r = calibrate_bayes(noisy_evaluate(obs), NAMES, UNIT_BOX, targets_at(0.4, 0.6, obs), seed=0)
    assert r.converged
    v = r.valley(out=tmp_path / "valley.png")
    assert v.pair == ("a", "b")
    # along a + b = const, Δb/Δa = -1 (measured on the surrogate: -1.06)
    assert v.direction["b"] / v.direction["a"] == pytest.approx(-1.0, abs=0.3)
    # a + b = 1 crosses the whole unit box: neither is pinned (measured ranges 98-100 %)
    assert not v.pinned["a"] and not v.pinned["b"] and v.unpinned == ["a", "b"]
    for n in NAMES:
        lo, hi = v.ranges[n]
        assert hi - lo > 0.8
    assert "a and b trade off" in v.summary
    assert "cannot pin a" in v.summary and "cannot pin b" in v.summary
    # the smallest eigenvalue of the Gauss–Newton Hessian is ~0 (one target, two parameters)
    assert v.eigenvalues[0] < 1e-6 * v.eigenvalues[1]
    png = tmp_path / "valley.png"
    assert png.exists() and png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert "| a |" in v.to_markdown() and "valley.png" in v.to_markdown()


def test_a_second_target_breaks_the_valley():
    obs = ["sum_angle", "diff_angle"]   # + 30 + 8 (a − b): pins both
    r = calibrate_bayes(noisy_evaluate(obs), NAMES, UNIT_BOX, targets_at(0.4, 0.6, obs), seed=0)
    assert r.converged
    v = r.valley()
    assert v.pinned["a"] and v.pinned["b"] and v.unpinned == []
    assert "cannot pin" not in v.summary and "pin a and b together" in v.summary
    # the band |Δ(a+b)| ≤ 0.05, |Δ(a−b)| ≤ 0.0625 gives |Δa|, |Δb| ≤ 0.056: ranges ≈ 0.11 wide,
    # holding the truth (measured: a in [0.364, 0.451], b in [0.531, 0.637])
    for n, truth in zip(NAMES, (0.4, 0.6)):
        lo, hi = v.ranges[n]
        assert lo <= truth <= hi and hi - lo < 0.25


def test_a_parameter_no_target_depends_on_is_named():
    obs = ["sum_angle", "diff_angle"]
    ev = noisy_evaluate(obs)
    r = calibrate_bayes(lambda pts: ev([{"a": p["a"], "b": p["b"]} for p in pts]),
                        ["a", "b", "c"], [(0, 1), (0, 1), (0, 5)], targets_at(0.4, 0.6, obs),
                        seed=1, max_evaluations=20)
    v = r.valley()
    assert v.unpinned == ["c"] and "cannot pin c" in v.summary
    assert "c" in v.pair


def test_unreachable_targets_give_an_empty_valley():
    obs = ["sum_angle"]
    r = calibrate_bayes(noisy_evaluate(obs), NAMES, UNIT_BOX, [Target("sum_angle", 60.0, 0.0, 0.5)],
                        seed=0, max_evaluations=7)
    assert not r.converged
    v = r.valley()
    assert v.fraction == 0.0 and all(x is None for x in v.ranges.values())
    assert "No parameter values" in v.summary


# -- through the campaign store ------------------------------------------------------------------
def test_experiment_evaluator_stores_runs_and_never_computes_twice(tmp_path):
    from refdem.calibration.adapters import ExperimentEvaluator

    obs = [("CalibrationStandin", {"noise": NOISE}, "angle"),
           ("CalibrationStandin", {"noise": NOISE}, "angle2")]
    truth = targets_at(0.7, 0.25)
    store = tmp_path / "runs.sqlite"
    ev = ExperimentEvaluator(obs, NAMES, seeds=(11, 12, 13), store=store,
                             modules=("calibration_standin",), backend="numpy")
    r1 = calibrate_bayes(ev, NAMES, BOUNDS, truth, batch=2, seed=0)
    assert r1.converged
    # two observables of one experiment share its runs: 3 seeds per point
    assert ev.computed == ev.requested == 3 * r1.evaluations == r1.runs
    e = exact(r1.best["a"], r1.best["b"])
    assert all(abs(e[t.label] - t.value) < t.tolerance for t in r1.targets)
    # again, from a fresh evaluator on the same store: the same points, no new run
    ev2 = ExperimentEvaluator(obs, NAMES, seeds=(11, 12, 13), store=store,
                              modules=("calibration_standin",), backend="numpy")
    r2 = calibrate_bayes(ev2, NAMES, BOUNDS, truth, batch=2, seed=0)
    assert ev2.computed == 0 and ev2.requested == r2.runs
    assert r2.best == r1.best


def test_experiment_evaluator_rejects_unknown_names():
    from refdem.calibration.adapters import ExperimentEvaluator

    with pytest.raises(InvalidParameterError, match="no numeric argument.*valid dotted names"):
        ExperimentEvaluator([("CalibrationStandin", {}, "angle")], ["soil_soil.friction"])
    with pytest.raises(InvalidParameterError, match="no observable 'nope'"):
        ExperimentEvaluator([("CalibrationStandin", {}, "nope")], ["a"])
    with pytest.raises(InvalidParameterError, match="seeds must be distinct"):
        ExperimentEvaluator([("CalibrationStandin", {}, "angle")], ["a"], seeds=(1, 1))


def test_predictor_evaluator_with_a_duck_typed_predictor():
    from types import SimpleNamespace

    from refdem.calibration.adapters import calibrate_spec

    class Spec:
        """The ModelSpec calls calibrate_spec uses."""
        def __init__(self, values):
            self._values = dict(values)
        def free_names(self):
            return ["a", "b"]
        def bounds(self):
            return np.array(BOUNDS)
        def values(self):
            return dict(self._values)
        def with_values(self, values):
            return Spec({**self._values, **values})

    seen = []

    class Predictor:
        def predict_many(self, specs, seeds=None):
            seen.append(len(specs))
            ev = noisy_evaluate(["angle", "angle2"])
            return [SimpleNamespace(mean=mu, std=tau, seeds=(1, 2, 3))
                    for mu, tau, _ in ev([s.values() for s in specs])]

    result, calibrated = calibrate_spec(Predictor(), Spec({"a": 0.5, "b": 0.3}), targets_at(0.7, 0.25),
                                        batch=2, seed=0)
    assert result.converged and result.history.iloc[0][["a", "b"]].tolist() == [0.5, 0.3]
    assert calibrated.values() == result.best
    assert seen[0] == 5 and all(n <= 2 for n in seen[1:])


def test_targets_from_measurements():
    from types import SimpleNamespace

    from refdem.calibration.adapters import targets_from_measurements

    pts = [SimpleNamespace(label=lambda: "funnel 10 mm", value=36.99, std=0.8, n=4, unit="deg"),
           SimpleNamespace(label=lambda: "height", value=0.05, std=0.002, n=4, unit="m")]
    t = targets_from_measurements(pts)
    assert t[0].sigma == pytest.approx(0.4) and t[0].tolerance == 0.5
    assert t[1].tolerance == pytest.approx(2 * 0.001)
    with pytest.raises(InvalidParameterError, match="no tolerance given"):
        targets_from_measurements([SimpleNamespace(label=lambda: "h", value=1.0, std=float("nan"),
                                                   n=1, unit="m")])


def test_calibrate_from_config_per_size_with_confirmation(tmp_path):
    """What `refdem calibrate --method bayes` runs, on the stand-in: per size, confirmation
    runs at the optimum, the valley, the report files."""
    import json

    from calibration_standin import size_shift

    from refdem.calibration.from_config import calibrate_from_config

    config = {"name": "standin", "experiment": "CalibrationStandin", "backend": "numpy",
              "observable": "angle", "target_deg": 36.0, "sizes_mm": [10, 12],
              "modules": ["calibration_standin"], "seeds": [1, 2, 3],
              "factors": {"A": {"argument": "a", "low": 0.2, "high": 1.2},
                          "B": {"argument": "b", "low": 0.05, "high": 0.6, "fixed": 0.3},
                          "N": {"argument": "noise", "low": 0.3, "high": 0.3}},
              "confirm": {"seeds": [101, 102, 103, 104, 105]},
              "bayes": {"free": ["A"], "bounds": {"A": [0.2, 1.2]}, "seeds_per_point": 3}}
    lines = []
    rep = calibrate_from_config(config, tmp_path / "out", store=tmp_path / "runs.sqlite",
                                executor="serial", log=lines.append)
    assert set(rep["sizes"]) == {"10", "12"} and rep["fixed"] == {"b": 0.3, "noise": 0.3}
    for size, e in rep["sizes"].items():
        assert e["converged"]
        # the true angle at the calibrated a (b fixed at 0.3) is within the 0.5° tolerance
        a = e["parameters"]["a"]
        true = exact(a, 0.3)["angle"] + size_shift(float(size) / 1000)
        assert abs(true - 36.0) < 0.5
        # 5 confirmation runs: their mean scatters by 0.3/√5 around the truth
        assert abs(e["confirmed_deg"] - true) < 4 * 0.3 / np.sqrt(5)
        lo, hi = e["prediction_interval_95_deg"]
        assert lo < e["predicted_deg"] < hi
        assert e["dem_runs_used"] == e["calibration_runs"] + 5
    assert rep["sizes"]["10"]["parameters"] != rep["sizes"]["12"]["parameters"]
    out = tmp_path / "out"
    for f in ["bayes.md", "bayes.json", "bayes_history_10mm.csv", "bayes_valley_12mm.png"]:
        assert (out / f).exists(), f
    assert json.loads((out / "bayes.json").read_text())["method"] == "bayes"
    assert any(line.startswith("calibrate round") for line in lines)
    # the same config again: everything comes from the store
    rep2 = calibrate_from_config(config, tmp_path / "out2", store=tmp_path / "runs.sqlite",
                                 executor="serial", progress=False)
    assert all(e["computed_now"] == 0 for e in rep2["sizes"].values())


def test_calibrate_from_config_rejects_bad_settings():
    from refdem.calibration.from_config import settings

    with pytest.raises(InvalidParameterError, match="unknown keys in \\[bayes\\]"):
        settings({"bayes": {"nope": 1}})
    with pytest.raises(InvalidParameterError, match="free names 'Z'"):
        settings({"bayes": {"free": ["Z"]}})
    s = settings({})   # the paper's defaults: B, C, F free over Table 5's climb range
    assert s["names"] == ["soil_soil.friction", "soil_soil.rolling_friction", "soil_wall.rolling_friction"]
    assert s["bounds"] == [(0.2, 1.6), (0.01, 0.49), (0.05, 0.37)]
    assert s["fixed"] == {"soil_soil.restitution": 0.6, "soil_wall.restitution": 0.38,
                          "soil_wall.friction": 0.8}


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason=(
    "not yet run to the end (a shared two-core machine); expected to fail to converge: the 10 mm "
    "funnel is bistable (docs/funnel_compare: 22.7 ± 9.6° over 5 seeds at the paper's optimum, a "
    "pile at 32-39° or one layer at 15-16°; a 3-point trial here gave 15.5°, 33.5° and 8.7°), so "
    "a 0.5° tolerance cannot be confirmed from ≤ 20 single-seed runs"))
def test_funnel_10mm_bayes_calibration(tmp_path):
    """The real calibration (issue 10 items 6 and 8): the paper's funnel at 10 mm, μ_s, μ_r
    soil–soil and μ_r soil–steel free over Table 5's climb range, target 36.99°, one seed per
    point, 2 workers; confirmed with 5 new seeds.  Goal: the paper's accuracy in ≤ 20 DEM runs
    (the paper's workflow: 165 per size).  About 20 runs × 20 s on two idle cores ≈ 4 min, plus
    the confirmation."""
    from refdem.calibration.from_config import calibrate_from_config

    config = {"name": "funnel10", "sizes_mm": [10], "backend": "numba",
              "bayes": {"max_evaluations": 20, "seeds_per_point": 1, "batch": 2}}
    rep = calibrate_from_config(config, tmp_path / "out", store=tmp_path / "runs.sqlite",
                                executor="processes", workers=2, progress=False)
    e = rep["sizes"]["10"]
    assert e["calibration_runs"] <= 20
    assert e["converged"], e
    # the confirmation's mean over 5 seeds reaches the target within the tolerance, up to the
    # scatter of that mean (2 standard errors)
    assert abs(e["error_deg"]) < 0.5 + 2 * e["confirmed_std_deg"] / np.sqrt(e["confirm_runs"])
    lo, hi = e["prediction_interval_95_deg"]
    assert lo <= e["confirmed_deg"] <= hi


def test_points_where_an_observable_is_undefined_are_left_out_of_its_surrogate():
    """A NaN observable (a funnel run with no pile has no fitted angle) is not an error: that
    point is left out of that target's GP, the other targets still use it."""
    inner = noisy_evaluate(["angle", "angle2"])
    lines = []

    def evaluate(points):
        out = inner(points)
        return [((np.array([np.nan, mu[1]]), tau, m) if p["a"] > 0.9 else (mu, tau, m))
                for p, (mu, tau, m) in zip(points, out)]
    r = calibrate_bayes(evaluate, NAMES, BOUNDS, targets_at(0.7, 0.25), batch=2, seed=0,
                        progress=lines.append)
    assert r.converged
    assert r.history["mean:angle"].isna().any() and not r.history["mean:angle2"].isna().any()
    assert any("without a value (NaN)" in line for line in lines)
    e = exact(r.best["a"], r.best["b"])
    assert all(abs(e[t.label] - t.value) < t.tolerance for t in r.targets)
    with pytest.raises(InvalidParameterError, match="infinite mean"):
        calibrate_bayes(lambda pts: [(np.array([np.inf, 1.0]), np.zeros(2), 2) for _ in pts],
                        NAMES, BOUNDS, targets_at(0.7, 0.25))
    with pytest.raises(InvalidParameterError, match="at least 2 are needed"):
        calibrate_bayes(lambda pts: [(np.array([np.nan, 1.0]), np.zeros(2), 2) for _ in pts],
                        NAMES, BOUNDS, targets_at(0.7, 0.25))


def test_targets_are_weighted_by_their_uncertainty():
    """Two measurements of the same observable that disagree (29° ± 0.2 and 31° ± 0.6): the
    calibrated model lands on their inverse-variance weighted mean,
    (29/0.2² + 31/0.6²)/(1/0.2² + 1/0.6²) = 29.2°, the least-squares answer of issue 11 item 3."""
    inner = noisy_evaluate(["sum_angle"])

    def evaluate(points):
        return [(np.repeat(mu, 2), np.repeat(tau, 2), m) for mu, tau, m in inner(points)]
    targets = [Target("sum_angle test 1", 29.0, 0.2, 0.5), Target("sum_angle test 2", 31.0, 0.6, 0.5)]
    r = calibrate_bayes(evaluate, NAMES, UNIT_BOX, targets, batch=2, seed=0)
    weighted = (29.0 / 0.2**2 + 31.0 / 0.6**2) / (1 / 0.2**2 + 1 / 0.6**2)
    # 31° is 1.8° from the answer: not reached within 0.5°; the minimum is located instead
    assert not r.converged and r.stop_reason == "no further improvement expected"
    true_value = exact(r.best["a"], r.best["b"])["sum_angle"]
    # measured over seeds 0-3: predicted 29.20° every time (the surrogate's minimum), the true
    # value there 29.10-29.33° (the surrogate's posterior std 0.07-0.11°)
    assert r.predicted[0] == pytest.approx(weighted, abs=0.1)
    assert true_value == pytest.approx(weighted, abs=0.3)


def assert_closed(store) -> None:
    import sqlite3

    with pytest.raises(sqlite3.ProgrammingError, match="closed"):
        store.counts()


def test_an_evaluator_without_a_store_removes_its_temporary_store(tmp_path):
    """Without ``store`` the evaluator makes a private one; closing it (or dropping the
    evaluator) removes it, so a test suite or a notebook leaves nothing in /tmp."""
    import gc

    from refdem.calibration.adapters import ExperimentEvaluator

    obs = [("CalibrationStandin", {"noise": NOISE}, "angle")]
    with ExperimentEvaluator(obs, NAMES, seeds=(11,), modules=("calibration_standin",),
                             backend="numpy") as ev:
        folder = Path(ev.store.path).parent
        ev([{"a": 0.7, "b": 0.25}])
        assert ev.computed == 1 and folder.is_dir()
    assert not folder.exists()
    assert_closed(ev.store)
    # dropped without close(): the store is closed too (the folder alone would also go with the
    # TemporaryDirectory's own finalizer; the open store would not)
    ev2 = ExperimentEvaluator(obs, NAMES, seeds=(11,), modules=("calibration_standin",),
                              backend="numpy")
    store2 = ev2.store
    folder2 = Path(store2.path).parent
    del ev2
    gc.collect()
    assert not folder2.exists()
    assert_closed(store2)
    # a store the caller gave is the caller's: left open and in place
    with ExperimentEvaluator(obs, NAMES, seeds=(11,), modules=("calibration_standin",),
                             backend="numpy", store=tmp_path / "kept.sqlite") as ev3:
        kept = ev3.store
    assert Path(kept.path).exists() and kept.counts()["done"] == 0
    kept.close()
