"""The Predictor: a model's mean and seed-to-seed spread at measured points, through the
campaign store (refdem.diagnosis.predict; CONTRACT section 4, issue 11 item 3).

The expected values are closed forms of the stand-in experiments (tests/predict_standin.py):
y = a (x - b)² + noise·z(seed) and y = a x + noise·z(seed), z(seed) the seed's standard normal.
"""
from __future__ import annotations

import numpy as np
import pytest

import campaign_standin  # noqa: F401 - registers Parabola
import predict_standin  # noqa: F401 - registers Ramp
from predict_standin import StandinSpec, seed_normal
from refdem.campaign import RunStore
from refdem.diagnosis.measurements import Measurements, MeasuredPoint, Point
from refdem.diagnosis.predict import Predictor, RunFailedError, RunsMissingError
from refdem.errors import InvalidParameterError

SEEDS = (1001, 1002, 1003)


def point(experiment, observable, **conditions):
    return Point(experiment, conditions, observable)


def starts(log) -> list[str]:
    """Keys of the runs computed, one entry per computation (the stand-ins' log)."""
    if not log.exists():
        return []
    return [ln.split()[1] for ln in log.read_text().splitlines() if ln.startswith("start")]


def test_means_and_stds_are_those_of_the_seeds(tmp_path):
    pts = [point("Parabola", "y_noisy", x=x) for x in (0.0, 1.0, 2.5)]
    spec = StandinSpec(a=2.0, b=0.5, noise=0.3)
    with Predictor(pts, backend="numpy", seeds=SEEDS, store=tmp_path / "s.sqlite", progress=False) as pr:
        p = pr.predict(spec)
    z = np.array([seed_normal(s) for s in SEEDS])
    expected = np.array([[2.0 * (x - 0.5) ** 2 + 0.3 * zs for x in (0.0, 1.0, 2.5)] for zs in z])
    assert p.seeds == SEEDS and p.per_seed.shape == (3, 3)
    np.testing.assert_allclose(p.per_seed, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.mean, expected.mean(axis=0), rtol=0, atol=1e-12)
    # τ: the sample std over seeds (ddof = 1), the same at every x (the noise does not depend on x)
    np.testing.assert_allclose(p.std, np.full(3, 0.3 * z.std(ddof=1)), rtol=1e-12)
    assert p.computed == 3 * 3
    df = p.to_frame()
    assert list(df["observable"]) == ["y_noisy"] * 3 and list(df["x"]) == [0.0, 1.0, 2.5]


def test_one_seed_gives_zero_std(tmp_path):
    with Predictor([point("Parabola", "y", x=1.0)], backend="numpy", seeds=(7,), progress=False) as pr:
        p = pr.predict(StandinSpec(a=3.0, b=0.0))
    assert p.mean[0] == 3.0 and p.std[0] == 0.0 and p.m == 1


def test_nothing_is_computed_twice(tmp_path):
    log = tmp_path / "runs.log"
    spec = StandinSpec(a=1.5, noise=0.1, log=str(log))
    # two observables at one condition: one run serves both
    pts = [point("Parabola", "y", x=1.0), point("Parabola", "y_noisy", x=1.0), point("Parabola", "y", x=2.0)]
    store = tmp_path / "s.sqlite"
    with Predictor(pts, backend="numpy", seeds=SEEDS, store=store, progress=False) as pr:
        first = pr.predict(spec)
        assert first.computed == 2 * 3 and len(starts(log)) == 6 and len(set(starts(log))) == 6
        again = pr.predict(spec)
        assert again.computed == 0 and len(starts(log)) == 6
        np.testing.assert_array_equal(again.per_seed, first.per_seed)
        assert pr.runs_used == {"predict": 6}
    # another predictor on the same store file (a resumed session) finds them all
    with Predictor(pts, backend="numpy", seeds=SEEDS, store=RunStore(store), progress=False) as pr:
        assert pr.predict(spec).computed == 0 and pr.runs_used == {"predict": 0}
        # ... and still counts them as needed: a loop's cost, the same when it replays a store
        assert pr.runs_needed == {"predict": 6} and pr.runs_needed_total() == 6
        pr.predict(spec)
        assert pr.runs_needed == {"predict": 6}    # asked for again: not needed twice
    assert len(starts(log)) == 6


def test_heterogeneous_experiments_in_one_batch(tmp_path):
    log = tmp_path / "runs.log"
    pts = [point("Parabola", "y", x=2.0), point("Ramp", "y", x=3.0), point("Ramp", "slope_seen", x=3.0)]
    # b changes the Parabola only: the two models share their Ramp runs
    specs = [StandinSpec(a=2.0, b=0.0, log=str(log)), StandinSpec(a=2.0, b=1.0, log=str(log))]
    with Predictor(pts, backend="numpy", seeds=SEEDS, progress=False) as pr:
        p0, p1 = pr.predict_many(specs)
        np.testing.assert_allclose(p0.mean, [8.0, 6.0, 2.0], rtol=1e-12)
        np.testing.assert_allclose(p1.mean, [2.0, 6.0, 2.0], rtol=1e-12)
        # first model: 2 groups x 3 seeds; the second adds only its 3 Parabola runs
        assert (p0.computed, p1.computed) == (6, 3)
        assert len(starts(log)) == 9 == len(set(starts(log)))
        assert pr.runs_used == {"predict": 9}
        assert set(pr.store.results("predict:predict")["experiment"]) == {"Parabola", "Ramp"}


def test_common_seeds_cancel_the_noise_in_a_difference(tmp_path):
    pts = [point("Parabola", "y_noisy", x=1.0)]
    with Predictor(pts, backend="numpy", seeds=SEEDS, progress=False) as pr:
        lo, hi = pr.predict_many([StandinSpec(a=1.0, noise=5.0), StandinSpec(a=1.1, noise=5.0)])
    # the same seeds on both sides: each seed's difference is the exact 0.1·x², the noise
    # (std 5, 50x the effect) gone; a fixed seed list is what makes this so
    np.testing.assert_allclose(hi.per_seed - lo.per_seed, 0.1, rtol=1e-9)
    assert lo.std[0] > 1.0
    # other seeds give other noise
    with Predictor(pts, backend="numpy", seeds=(1, 2, 3), progress=False) as pr:
        other = pr.predict(StandinSpec(a=1.0, noise=5.0))
    assert np.all(other.per_seed != lo.per_seed)


def test_runs_used_counts_per_label(tmp_path):
    pts = [point("Parabola", "y", x=1.0), point("Ramp", "y", x=1.0)]
    with Predictor(pts, backend="numpy", seeds=(1, 2), progress=False, label="calibration") as pr:
        pr.predict(StandinSpec(a=1.0))
        pr.predict(StandinSpec(a=2.0))
        pr.label = "sensitivities"
        pr.predict_many([StandinSpec(a=2.0), StandinSpec(a=2.0, b=0.1)])  # a=2.0: in the store
        pr.predict(StandinSpec(a=3.0), label="refit", seeds=(1, 2, 3))
        assert pr.runs_used == {"calibration": 8, "sensitivities": 2, "refit": 6}
        assert pr.runs_needed == {"calibration": 8, "sensitivities": 2, "refit": 6}
        assert set(pr.wall_used) == {"calibration", "sensitivities", "refit"}


def test_a_failing_run_names_its_point_and_seed(tmp_path):
    pts = [point("Parabola", "y", x=1.0), point("Parabola", "y", x=2.0)]
    with Predictor(pts, backend="numpy", seeds=(5, 6), store=tmp_path / "s.sqlite", progress=False) as pr:
        with pytest.raises(RunFailedError) as info:
            pr.predict(StandinSpec(fail_at=2.0))
        msg = str(info.value)
        assert "Parabola x=2: y" in msg, msg   # the point's label
        assert "seed 5" in msg and "Parabola asked to fail at x = 2.0" in msg
        assert "Traceback" in msg and info.value.seed == 5 and info.value.traceback
        # the runs that succeeded are kept; the failed one is not retried silently
        assert pr.store.counts() == {"pending": 0, "running": 0, "done": 2, "failed": 2}
        with pytest.raises(RunFailedError, match="retry_failed"):
            pr.predict(StandinSpec(fail_at=2.0))


@pytest.mark.parametrize("kwargs, match", [
    ({"seeds": ()}, "non-empty"), ({"seeds": (1, 1)}, "repeat"), ({"seeds": (-1,)}, ">= 0"),
    ({"executor": "threads"}, "serial, processes, dask"),
    ({"executor": "serial", "workers": 2}, "serial executor runs one"),
])
def test_bad_arguments_fail_early(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        Predictor([point("Parabola", "y", x=1.0)], backend="numpy", **kwargs)


def test_bad_points_fail_early():
    with pytest.raises(InvalidParameterError, match="no observable 'angle'.*valid: \\['y', 'y_noisy'\\]"):
        Predictor([point("Parabola", "angle", x=1.0)], backend="numpy")
    with pytest.raises(InvalidParameterError, match="unknown experiment 'Nope'"):
        Predictor([point("Nope", "y", x=1.0)], backend="numpy")
    with pytest.raises(InvalidParameterError, match="at least one point"):
        Predictor([], backend="numpy")


@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_parallel_executors_give_the_serial_values(tmp_path, executor):
    from refdem.campaign import dask_available

    if executor == "dask" and not dask_available()[0]:
        pytest.skip(dask_available()[1])
    pts = [point("Parabola", "y_noisy", x=x) for x in (0.0, 1.0)] + [point("Ramp", "y", x=2.0)]
    spec = StandinSpec(a=1.0, noise=0.2)
    with Predictor(pts, backend="numpy", seeds=SEEDS, executor=executor, workers=2,
                   progress=False) as pr:
        par = pr.predict(spec)
        # the workers are kept between calls: a second model reuses them
        assert pr.predict(StandinSpec(a=2.0, noise=0.2)).computed == 9
    with Predictor(pts, backend="numpy", seeds=SEEDS, progress=False) as pr:
        ser = pr.predict(spec)
    np.testing.assert_array_equal(par.per_seed, ser.per_seed)
    assert par.computed == ser.computed == 9


class TinyCylinderSpec:
    """The real lifted cylinder, at the cheapest setting (0.4 s on numba)."""

    def experiment(self, name, conditions):
        from refdem.experiments import EXPERIMENTS

        return EXPERIMENTS[name](lift_speed=0.2, **conditions)


def test_a_real_dem_run_through_the_processes_executor(tmp_path):
    from refdem.campaign.task import backend_for
    from refdem.experiments import LiftedCylinder

    pts = [point("LiftedCylinder", "angle_height_deg", particle_diameter=0.012, cylinder_diameter=0.05),
           point("LiftedCylinder", "particles_on_disc", particle_diameter=0.012, cylinder_diameter=0.05)]
    with Predictor(pts, backend="numba", seeds=(1,), executor="processes", workers=1,
                   store=tmp_path / "s.sqlite", progress=False) as pr:
        p = pr.predict(TinyCylinderSpec())
        assert p.computed == 1 and pr.predict(TinyCylinderSpec()).computed == 0
    # the same run here, at one thread as the worker ran it: the same observables exactly
    direct = LiftedCylinder(0.012, 0.05, lift_speed=0.2).run(backend=backend_for("numba", True), seed=1)
    assert p.per_seed[0, 0] == direct["angle_height_deg"]
    assert p.per_seed[0, 1] == direct["particles_on_disc"] > 0


def test_measurements_are_points(tmp_path):
    """A Measurements (of helper effects' module) is what a Predictor is usually given."""
    meas = Measurements([MeasuredPoint("Parabola", {"x": 1.0}, "y", value=1.2, std=0.1, n=3, unit="m"),
                         MeasuredPoint("Ramp", {"x": 2.0}, "y", value=2.2, std=0.1, n=3, unit="m")])
    with Predictor(meas, backend="numpy", seeds=(1, 2), progress=False) as pr:
        p = pr.predict(StandinSpec(a=1.5))
    np.testing.assert_allclose(p.mean, [1.5, 3.0], rtol=1e-12)
    assert p.points == tuple(meas)


def test_store_only_replays_a_store_and_refuses_to_compute(tmp_path):
    pts = [point("Parabola", "y_noisy", x=x) for x in (0.0, 1.0)]
    spec = StandinSpec(a=2.0, b=0.5, noise=0.3)
    with Predictor(pts, backend="numpy", seeds=SEEDS, store=tmp_path / "s.sqlite", progress=False) as pr:
        first = pr.predict(spec)
    with Predictor(pts, backend="numpy", seeds=SEEDS, store=tmp_path / "s.sqlite", progress=False,
                   store_only=True) as pr:
        again = pr.predict(spec)
        assert np.array_equal(again.per_seed, first.per_seed) and again.computed == 0
        with pytest.raises(RunsMissingError, match="6 of the 6 DEM runs") as err:
            pr.predict(spec, seeds=(7, 8, 9))
        assert len(err.value.missing) == 6      # 2 conditions × 3 seeds
        assert sum(pr.runs_used.values()) == 0


def test_failed_runs_as_nan_for_callers_that_judge_each_model_apart(tmp_path):
    pts = [point("Parabola", "y", x=1.0), point("Parabola", "y", x=2.0)]
    with Predictor(pts, backend="numpy", seeds=(5, 6), store=tmp_path / "s.sqlite", progress=False) as pr:
        ok, bad = pr.predict_many([StandinSpec(), StandinSpec(fail_at=2.0)], failed="nan")
        assert np.isfinite(ok.per_seed).all()
        assert np.isfinite(bad.per_seed[:, 0]).all() and np.isnan(bad.per_seed[:, 1]).all()
        assert len(pr.failures) == 2
        assert all("asked to fail" in err for _, _, err in pr.failures.values())
        with pytest.raises(InvalidParameterError, match="'raise' or 'nan'"):
            pr.predict_many([StandinSpec()], failed="skip")
