"""``refdem calibrate``: the paper's workflow end to end on a stand-in with a known response.

The stand-in (:mod:`calibrate_standin`) answers like the funnel test in the funnel's own
arguments, in microseconds, with a closed-form truth: only B, C and F act, the response is
exactly quadratic, the seed noise is 0.5° per run.  So every choice the workflow makes can be
checked against what the truth says it should be, with tolerances derived from that noise:

* the mean of one design point over the 5 seeds has the standard error σ_m = 0.5/√5 = 0.224°;
* a screening coefficient (13 runs, orthogonal ±1 columns, mean over 2 sizes) has
  SE = σ_m/√2/√12 = 0.046°.

The real 10 mm calibration (165 funnel runs, about an hour on one core) is the slow test at
the end.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import calibrate_standin
from calibrate_standin import true_angle
from refdem.app.calibrate_cli import main as calibrate_main
from refdem.calibration.paper_workflow import (CalibrationConfig, CalibrationError, STAGES,
                                               calibrate_paper, funnel_cost)
from refdem.campaign import RunStore
from refdem.campaign.executors import Executor

NOISE = 0.5                        # deg per run (FunnelStandin.noise)
SIGMA_MEAN = NOISE / math.sqrt(5)  # one design point's mean over 5 seeds
TARGET = 36.99

STANDIN = {"experiment": "FunnelStandin", "backend": "numpy", "modules": ["calibrate_standin"],
           # α = 0.01: the union over two sizes of three null factors gives a false positive with
           # probability 1 - 0.99**6 = 6 % at this α (26 % at 0.05)
           "screening": {"alpha": 0.01},
           # one half-range of B per level: the truth crosses 36.99° between levels 4 and 5
           "climb": {"max_steps": 6, "base_step": 0.1}}


def _config(**over) -> CalibrationConfig:
    return CalibrationConfig.from_dict({**STANDIN, **over}, default_name="standin")


def _truth(actual: dict, d_mm: float) -> float:
    return true_angle(actual["B"], actual["C"], actual["F"], d_mm)


def _eq13(angle):
    return 100.0 * np.abs(TARGET - np.asarray(angle)) / np.asarray(angle)


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """The whole workflow once through the command line, then the Outcome from a second call
    on the same store (which must compute nothing)."""
    d = tmp_path_factory.mktemp("calibrate")
    cfg_path = d / "standin.toml"
    cfg_path.write_text('experiment = "FunnelStandin"\nbackend = "numpy"\nmodules = ["calibrate_standin"]\n'
                        "[screening]\nalpha = 0.01\n[climb]\nmax_steps = 6\nbase_step = 0.1\n")
    store = d / "runs.sqlite"
    rc = calibrate_main([str(cfg_path), "--out", str(d / "out"), "--store", str(store),
                         "--executor", "serial", "--quiet"])
    assert rc == 0
    with RunStore(store) as st:
        again = calibrate_paper(CalibrationConfig.load(cfg_path), st, "serial", progress=False, log=None)
    return {"dir": d, "out": d / "out", "store": store, "outcome": again, "config": cfg_path}


def test_a_second_call_computes_no_run(calibrated):
    o = calibrated["outcome"]
    assert o.done == list(STAGES)
    assert o.computed_total == 0, o.computed
    used = o.runs_used()
    # 13 + 7 + 15 points, 5 seeds, 2 sizes, the Box–Behnken centre's first replicate shared with
    # the climb's best level, 5 confirmation seeds per size
    n_levels = len(o.climb.path)
    assert used["screening"] == 13 * 5 * 2
    assert used["climb"] == n_levels * 5 * 2
    assert used["total"] == (13 + n_levels + 15 - 1) * 5 * 2 + 5 * 2


def test_screening_finds_the_factors_that_act(calibrated):
    sc = calibrated["outcome"].screening
    assert sc.significant == ["B", "C", "F"]
    assert all(v == ["B", "C", "F"] for v in sc.significant_by_size.values()), sc.significant_by_size


def test_climb_follows_the_true_gradient(calibrated):
    cl = calibrated["outcome"].climb
    # true first-order coefficients in the Table 2 coding, mean over 10 and 6 mm: B 3, C 2,
    # F (1.5 + 2.7)/2 = 2.1 (the 6 mm response gains 0.3·4·w); measured errors 0.015, 0.010, 0.085
    se = SIGMA_MEAN / math.sqrt(2) / math.sqrt(12)
    for s, b in {"B": 3.0, "C": 2.0, "F": 2.1}.items():
        assert cl.coefficients[s] == pytest.approx(b, abs=5 * se)
    assert not cl.descent and cl.base == "B"
    assert cl.step["B"] == pytest.approx(0.1)   # one half-range of the base factor


def test_climb_stops_when_the_true_error_turns_up_and_keeps_the_best_level(calibrated):
    o = calibrated["outcome"]
    cl = o.climb
    sizes = o.config.sizes_mm
    truth = np.array([[true_angle(r.B, r.C, r.F, d) for d in sizes] for r in cl.path.itertuples()])
    true_err = _eq13(truth).mean(axis=1)
    best = int(np.argmin(true_err))
    assert cl.best == best
    assert len(cl.path) == best + 2, "the climb stops at the first level whose error turns up"
    assert "turned up" in cl.stop_reason
    # the levels around the best differ by far more than the noise of the measured error
    # (Eq. 13 of a mean angle: about 100 σ_m / θ ≈ 0.6 % per size)
    assert min(true_err[best - 1], true_err[best + 1]) - true_err[best] > 4 * 100 * SIGMA_MEAN / TARGET


def test_box_behnken_is_centred_on_the_best_level_with_the_climb_step(calibrated):
    o = calibrated["outcome"]
    for f in o.bbd.factors:
        assert f.centre == pytest.approx(o.climb.path.loc[o.climb.best, f.name])
        assert f.half_range == pytest.approx(abs(o.climb.step[f.name]))
    assert len(o.bbd.design) == 15


def test_surfaces_recover_the_true_quadratic(calibrated):
    o = calibrated["outcome"]
    # at every Box–Behnken point the fitted surface is within 5 standard errors of the truth
    # (the truth is exactly quadratic: only the noise separates them)
    for d in o.config.sizes_mm:
        m = o.surfaces.models[f"{d:g} mm"]
        iv = m.predict_intervals(o.bbd.design.to_numpy())
        act = {f.name: f.to_actual(o.bbd.design[f.name].to_numpy()) for f in o.bbd.factors}
        truth = true_angle(act["B"], act["C"], act["F"], d)
        se = iv["se_mean"].to_numpy()
        assert np.all(np.abs(iv["mean"].to_numpy() - truth) < 5 * se)


def test_optimum_puts_the_true_angle_at_the_target_at_every_size(calibrated):
    o = calibrated["outcome"]
    op = o.optimum
    assert np.all(np.abs(op.coded.to_numpy()) <= 1.0 + 1e-9)
    for d in o.config.sizes_mm:
        p = op.predictions.loc[f"{d:g} mm"]
        # the target lies inside both sizes' range, so the surfaces reach it exactly
        assert p["predicted"] == pytest.approx(TARGET, abs=1e-3)
        # the truth at the chosen point: off by the surface's error only, whose standard error
        # is (ci_high - ci_low)/2/t(0.975, 5 df) (t = 2.571)
        se = (p["ci_high"] - p["ci_low"]) / 2 / 2.571
        assert abs(_truth(op.actual, d) - TARGET) < 5 * se, (d, _truth(op.actual, d), se)
    assert op.actual["A"] == 0.6 and op.actual["D"] == 0.38 and op.actual["E"] == 0.8  # held (§3.1)


def test_confirmation_measures_the_truth_at_the_optimum(calibrated):
    o = calibrated["outcome"]
    cf = o.confirmation.table
    for d in o.config.sizes_mm:
        r = cf.loc[f"{d:g} mm"]
        assert r["n"] == 5
        assert abs(r["confirmed mean"] - _truth(o.optimum.actual, d)) < 4 * SIGMA_MEAN
        assert r["error (deg)"] == pytest.approx(r["confirmed mean"] - TARGET)
    seeds = set(o.confirmation.runs.frame["seed"])
    assert seeds == {101, 102, 103, 104, 105}


def test_report_csvs_and_optimum_json(calibrated):
    out = calibrated["out"]
    text = (out / "report.md").read_text()
    for heading in ("Screening", "Steepest climb", "Box–Behnken", "response surfaces", "OD normalisation",
                    "Optimum", "Confirmation"):
        assert heading in text
    assert "paper % contribution" in text and "Table 5" in text and "1.045" in text
    for f in ("pareto_screening.png", "contour_od_BF.png", "contour_10mm_CF.png", "screening_runs.csv",
              "climb.csv", "bbd_design.csv", "anova_10mm.csv", "anova_od.csv", "confirmation.csv"):
        assert (out / f).is_file(), f
    j = json.loads((out / "optimum.json").read_text())
    o = calibrated["outcome"]
    assert j["dem_runs"]["total"] == o.runs_used()["total"]
    assert j["parameters"]["B"]["value"] == pytest.approx(o.optimum.actual["B"])
    assert set(j["confirmed"]) == {"10 mm", "6 mm"} and j["confirmed"]["10 mm"]["n"] == 5
    assert j["paper"]["parameters"]["B"] == 1.045


def test_until_stops_there_and_the_next_call_goes_on(tmp_path, calibrated):
    cfg = _config()
    with RunStore(tmp_path / "runs.sqlite") as st:
        a = calibrate_paper(cfg, st, "serial", until="screening", progress=False, log=None)
        assert a.done == ["screening"] and a.climb is None
        assert a.computed == {"screening": 130}
        b = calibrate_paper(cfg, st, "serial", until="bbd", progress=False, log=None)
        assert b.done == ["screening", "climb", "bbd"] and b.surfaces is None
        assert b.computed["screening"] == 0 and b.computed["climb"] > 0 and b.computed["bbd"] > 0
        c = calibrate_paper(cfg, st, "serial", progress=False, log=None)
        assert c.computed["screening"] == c.computed["climb"] == c.computed["bbd"] == 0
        assert c.computed["confirm"] == 10
        # stopping and resuming changes nothing: the same optimum as the uninterrupted calibration
        assert c.optimum.actual == pytest.approx(calibrated["outcome"].optimum.actual, rel=1e-12)


def test_cli_until_writes_the_stages_done(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('experiment = "FunnelStandin"\nbackend = "numpy"\nmodules = ["calibrate_standin"]\n')
    rc = calibrate_main([str(cfg), "--out", str(tmp_path / "o"), "--store", str(tmp_path / "s.sqlite"),
                         "--executor", "serial", "--until", "screening", "--quiet"])
    assert rc == 0
    text = (tmp_path / "o" / "report.md").read_text()
    assert "Plackett–Burman" in text and "Steepest climb" not in text
    assert json.loads((tmp_path / "o" / "optimum.json").read_text())["stages_done"] == ["screening"]


def test_small_sizes_are_refused_without_force(tmp_path):
    cfg = _config(sizes_mm=[2])
    with RunStore(tmp_path / "runs.sqlite") as st:
        with pytest.raises(CalibrationError, match=r"(?s)2 mm: a funnel run generates about [\d,]+ particles.*--force"):
            calibrate_paper(cfg, st, "serial", until="screening", progress=False, log=None)
        assert st.counts() == {"pending": 0, "running": 0, "done": 0, "failed": 0}
        ok = calibrate_paper(cfg, st, "serial", until="screening", force=True, progress=False, log=None)
        assert ok.computed["screening"] == 65 and "particles" in ok.notes[0]


def test_funnel_cost_scales_to_the_measured_runs():
    # the estimate is anchored on the measured 4 mm run; the measured 10 mm and 6 mm runs (21 s,
    # 24 s, README) come out within a factor 2, and smaller sizes cost far more
    assert 0.5 < funnel_cost(10.0)["wall_s"] / 21.0 < 2.0
    assert 0.5 < funnel_cost(6.0)["wall_s"] / 24.0 < 2.0
    c2, c075 = funnel_cost(2.0), funnel_cost(0.75)
    assert c2["particles"] > c2["min_particles"] and c2["wall_s"] > 600
    assert c075["wall_s"] > 50 * c2["wall_s"]


BAD = [
    ({"colour": "red"}, "unknown keys in the calibration config"),
    ({"experiment": "NoSuchTest"}, "unknown experiment 'NoSuchTest'"),
    ({"observable": "height"}, "observable 'height' is not one of"),
    ({"size_argument": "radius"}, "size_argument 'radius' is no argument"),
    ({"factors": {"B": {"argument": "grain.friction", "low": 0.2, "high": 0.4}}}, "has no argument 'grain'"),
    ({"factors": {"B": {"argument": "soil_soil.friction", "low": 0.4, "high": 0.2}}}, "must exceed low"),
    ({"factors": {"A": {"argument": "soil_soil.restitution", "low": 0.2, "high": 0.4, "fixed": 1.5}}},
     "outside its physical range"),
    ({"factors": {"B": {"argument": "soil_soil.friction", "high": 0.4}}}, "needs low"),
    ({"factors": {"V1": {"argument": "soil_soil.friction", "low": 0.2, "high": 0.4}}}, "reserved for the dummy"),
    ({"seeds": [1, 1, 2]}, "distinct integers"),
    ({"sizes_mm": [-1]}, "distinct and > 0"),
    ({"target_deg": "steep"}, "target_deg must be a finite number"),
    ({"screening": {"alpha": 1.5}}, r"alpha must lie in \(0, 1\)"),
    ({"screening": {"rule": "most"}}, "rule must be 'any' or 'all'"),
    ({"screening": {"n_runs": 4}}, "leaves no dummy column"),
    ({"screening": {"n_runs": 10}}, "no Plackett–Burman design for N = 10"),
    ({"screening": {"sigma": 1}}, r"unknown keys in \[screening\]"),
    ({"climb": {"base": "Z"}}, "is not a factor symbol"),
    ({"optimum": {"method": "best"}}, "'desirability' or 'least_squares'"),
    ({"confirm": {"seeds": [101, 102]}}, "at least 5 confirmation runs"),
    ({"confirm": {"seeds": [1, 2, 3, 4, 5]}}, "must differ from seeds"),
    ({"fixed": {"speed": 3}}, r"\[fixed\] names \['speed'\]"),
    ({"fixed": {"particle_diameter": 0.01}}, "sizes_mm sets it"),
]


@pytest.mark.parametrize("over,message", BAD, ids=[m for _, m in BAD])
def test_bad_config_fails_early_saying_what_is_valid(over, message):
    with pytest.raises(CalibrationError, match=message):
        _config(**over)


def test_cli_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys):
    assert calibrate_main([str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no calibration config at" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("experiment = [")
    assert calibrate_main([str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "is not valid TOML" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        calibrate_main([str(bad), "--out", str(tmp_path / "o"), "--until", "lunch"])
    assert e.value.code == 2
    small = tmp_path / "small.toml"
    small.write_text('experiment = "FunnelStandin"\nmodules = ["calibrate_standin"]\nsizes_mm = [10, 0.75]\n')
    store = tmp_path / "s.sqlite"
    assert calibrate_main([str(small), "--out", str(tmp_path / "o"), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert "0.75 mm: a funnel run generates about" in err and "--force" in err
    assert not store.exists(), "a refused calibration leaves no store behind"


def test_example_config_is_the_papers_defaults():
    root = Path(__file__).resolve().parents[1]
    ex = CalibrationConfig.load(root / "examples" / "calibrate.toml")
    default = CalibrationConfig()
    strip = lambda fs: [(f.symbol, f.argument, f.low, f.high, f.fixed, f.min, f.max) for f in fs]  # noqa: E731
    assert strip(ex.factors) == strip(default.factors)
    for k in ("experiment", "observable", "target_deg", "sizes_mm", "seeds", "alpha", "climb_max_steps",
              "bbd_center_points", "confirm_seeds", "optimum_method", "pb_runs", "pb_center_points",
              "climb_base", "climb_base_step", "rule", "fixed"):
        assert getattr(ex, k) == getattr(default, k), k


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured (docs/calibrate.md, numba, 1 seed): in Table 2's screening region 12 of the 13 "
    "Plackett–Burman points give no pile at 10 mm (1–30 spheres left on the disc, the one-layer "
    "angle atan(2d/D) = 8.74°), one point 22.2°; the effects are all of one size, p = 0.363 for "
    "every factor: nothing is significant and the workflow stops after the screening"))
def test_real_10mm_calibration(tmp_path):
    """The paper's workflow at 10 mm on the DEM: 13 + ≤ 5 + 15 points × 5 seeds (≤ 165 runs,
    about an hour on one core, 30 min on 2 workers) + 5 confirmation runs.  The confirmation's
    mean is a new mean of 5 runs at the optimum, which the 10 mm surface's 95 % prediction
    interval covers (the surface is fitted to means of 5)."""
    cfg = CalibrationConfig.from_dict({"name": "slow-10mm", "sizes_mm": [10], "backend": "numba"})
    with RunStore(tmp_path / "runs.sqlite") as st:
        o = calibrate_paper(cfg, st, "processes", workers=2, progress=False)
    assert o.done == list(STAGES)
    assert o.runs_used()["total"] <= 165 + 5
    r = o.confirmation.table.loc["10 mm"]
    assert r["95% PI low"] <= r["confirmed mean"] <= r["95% PI high"], r.to_dict()


@pytest.fixture(scope="module")
def dem_calibration(tmp_path_factory):
    """``examples/calibrate_dem.toml`` run end to end on the DEM (10 and 6 mm, 5 seeds: 310 funnel
    runs, about an hour on 2 workers).  ``REFDEM_CALIBRATION_STORE=PATH`` reuses a store that
    already holds the runs (then nothing is computed)."""
    import os

    root = Path(__file__).resolve().parents[1]
    cfg = CalibrationConfig.load(root / "examples" / "calibrate_dem.toml")
    path = os.environ.get("REFDEM_CALIBRATION_STORE") or tmp_path_factory.mktemp("dem") / "runs.sqlite"
    with RunStore(path) as st:
        return calibrate_paper(cfg, st, "processes", workers=2, progress=False)


def _check_dem_calibration(o) -> None:
    """What a DEM calibration of ``examples/calibrate_dem.toml`` must show, computed or replayed:
    every stage ran within the runs the designs allow, each size's confirmation lies inside its
    95 % prediction interval, and the 10 mm one within 2° of the target."""
    assert o.done == list(STAGES)
    assert o.runs_used()["total"] <= 2 * (13 + 7 + 15) * 5 + 2 * 5
    tab = o.confirmation.table
    for size, r in tab.iterrows():
        assert r["95% PI low"] <= r["confirmed mean"] <= r["95% PI high"], (size, r.to_dict())
    assert abs(tab.loc["10 mm", "error (deg)"]) < 2.0, tab.loc["10 mm"].to_dict()


@pytest.mark.slow
def test_real_calibration_at_levels_where_this_dem_forms_piles(dem_calibration):
    """The paper's workflow on the DEM at 10 and 6 mm with ``examples/calibrate_dem.toml``'s
    screening levels (B, C and F raised to where piles form; A, D, E as Table 2).  Every stage
    must run, each size's confirmation (a new mean of 5 seeds at the optimum) must fall inside
    its surface's 95 % prediction interval, and the 10 mm one near the measured angle.

    Measured (docs/calibrate.md): 310 runs; confirmed 36.09 ± 0.68° at 10 mm (error −0.90°, the
    mean's standard error 0.30°; PI 32.4–41.6°) and 32.19 ± 1.37° at 6 mm (PI 29.6–33.1°).  The
    10 mm bound, 2°, is 3 to 7 standard errors of a 5-seed mean there (its spread per run was
    1.41° in the first confirmation, 0.68° in this one, 8e-6 away in B)."""
    _check_dem_calibration(dem_calibration)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured (docs/calibrate.md): at 6 mm this DEM's funnel angle stays at 27–31.4° over the "
    "whole Box–Behnken cube (B 0.9–1.6, C 0.25–0.69, F 0.25–0.49) while 10 mm reaches 38.3°; "
    "the confirmed 6 mm angle at the optimum is 32.19°, 4.8° below the measured 36.99° (the "
    "paper's EDEM reached 37.4° at 6 mm at B 1.25, C 0.37, F 0.29)"))
def test_real_calibration_reaches_the_measured_angle_at_6mm(dem_calibration):
    r = dem_calibration.confirmation.table.loc["6 mm"]
    assert abs(r["error (deg)"]) < 2.0, r.to_dict()


class _ReplayOnly(Executor):
    """An executor that computes nothing: a run missing from the store fails the test at once
    (instead of starting a DEM run of minutes)."""

    name = "replay-only"

    def submit(self, task):
        raise AssertionError(f"the shipped store lacks a run of this calibration: {task.key[:12]}… — "
                             "rerun `refdem calibrate examples/calibrate_dem.toml` and re-ship the store")

    def wait(self, timeout=None):
        return []


def test_the_shipped_dem_calibration_replays_from_its_store(tmp_path):
    """docs/calibrate_dem/: the DEM calibration of examples/calibrate_dem.toml (310 runs) replayed
    from its shipped store with nothing computed: every decision of the workflow (screening,
    climb, Box–Behnken, surfaces, optimum) is made again from the stored runs and must arrive at
    the optimum the shipped report states, and the slow test's checks hold on it."""
    import shutil

    root = Path(__file__).resolve().parents[1]
    shipped = root / "docs" / "calibrate_dem"
    shutil.copy(shipped / "runs.sqlite", tmp_path / "runs.sqlite")   # opening a store may write to it
    report = json.loads((shipped / "paper" / "optimum.json").read_text())
    cfg = CalibrationConfig.load(root / "examples" / "calibrate_dem.toml")
    with RunStore(tmp_path / "runs.sqlite") as st:
        o = calibrate_paper(cfg, st, _ReplayOnly(), progress=False)
    _check_dem_calibration(o)
    assert o.computed_total == 0
    assert o.screening.significant == report["significant"] == ["B", "C", "F"]
    assert o.climb.best == report["climb_best_level"]
    for s, v in o.optimum.actual.items():
        assert v == pytest.approx(report["parameters"][s]["value"], rel=1e-9), s
    for size, r in o.confirmation.table.iterrows():
        assert r["confirmed mean"] == pytest.approx(report["confirmed"][size]["mean_deg"], rel=1e-12)


def test_method_bayes_runs_the_sequential_calibration_or_says_it_is_missing(tmp_path, capsys):
    try:
        import refdem.calibration.from_config  # noqa: F401 - helper calibrate's module
        available = True
    except ImportError:
        available = False
    cfg = tmp_path / "c.toml"
    cfg.write_text('experiment = "FunnelStandin"\nbackend = "numpy"\nmodules = ["calibrate_standin"]\n'
                   "sizes_mm = [10]\n[bayes]\nmax_evaluations = 12\n"
                   "bounds = { B = [0.3, 1.0], C = [0.05, 0.2], F = [0.05, 0.2] }\n")
    rc = calibrate_main([str(cfg), "--out", str(tmp_path / "o"), "--store", str(tmp_path / "s.sqlite"),
                         "--executor", "serial", "--method", "bayes", "--quiet"])
    if not available:
        assert rc == 2 and "--method bayes is not available yet" in capsys.readouterr().err
        return
    assert rc == 0
    j = json.loads((tmp_path / "o" / "bayes.json").read_text())
    e = j["sizes"]["10"]
    assert e["dem_runs_used"] <= 12 + 5 and e["confirm_runs"] == 5


def test_screening_through_worker_processes_equals_serial(tmp_path, calibrated):
    """The processes executor (the default) gives the same stored results: the stand-in's
    module reaches the workers and the keys are the serial run's."""
    with RunStore(tmp_path / "runs.sqlite") as st:
        o = calibrate_paper(_config(), st, "processes", workers=2, until="screening",
                            progress=False, log=None)
    assert o.computed["screening"] == 130
    ref = calibrated["outcome"].screening.y
    assert np.array_equal(o.screening.y.to_numpy(), ref.to_numpy())


def test_sigterm_midway_keeps_finished_runs_and_the_next_call_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    cfg = tmp_path / "c.toml"
    cfg.write_text('experiment = "FunnelStandin"\nbackend = "numpy"\nmodules = ["calibrate_standin"]\n'
                   "[fixed]\nsleep = 0.03\n")
    store = tmp_path / "s.sqlite"
    cmd = [sys.executable, "-m", "refdem.app.calibrate_cli", str(cfg), "--out", str(tmp_path / "o"),
           "--store", str(store), "--executor", "serial", "--until", "screening", "--quiet"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), *sys.path])}
    p = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
    from refdem.campaign.store import SQLITE_MAGIC

    deadline = time.time() + 60
    while time.time() < deadline:   # wait until some runs are stored, then stop it
        time.sleep(0.2)
        # (the file exists a moment before SQLite has written its header: opening it then
        # is refused as an empty store, which made this test fail once in CI)
        if store.exists() and store.read_bytes()[:len(SQLITE_MAGIC)] == SQLITE_MAGIC:
            with RunStore(store) as st:
                if st.counts()["done"] >= 10:
                    break
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert "run the same command again to resume" in err
    with RunStore(store) as st:
        done = st.counts()["done"]
        assert 10 <= done < 130 and st.counts()["running"] == 0
        o = calibrate_paper(CalibrationConfig.load(cfg), st, "serial", until="screening",
                            progress=False, log=None)
        assert o.computed["screening"] == 130 - done
        assert st.counts() == {"pending": 0, "running": 0, "done": 130, "failed": 0}


def test_no_significant_factor_stops_after_the_screening_with_its_report(tmp_path, capsys):
    """Factors that do nothing (A, D, E), no noise: every screening point gives the same angle,
    a floor like the real funnel's at 10 mm in Table 2's region (one layer of spheres, no
    pile).  The workflow stops there, says why, and still reports the screening."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('experiment = "FunnelStandin"\nbackend = "numpy"\nmodules = ["calibrate_standin"]\n'
                   "[fixed]\nnoise = 0.0\n"
                   '[factors.A]\nargument = "soil_soil.restitution"\nlow = 0.2\nhigh = 0.4\n'
                   '[factors.D]\nargument = "soil_wall.restitution"\nlow = 0.2\nhigh = 0.4\n'
                   '[factors.E]\nargument = "soil_wall.friction"\nlow = 0.4\nhigh = 0.8\n')
    out = tmp_path / "o"
    rc = calibrate_main([str(cfg), "--out", str(out), "--store", str(tmp_path / "s.sqlite"),
                         "--executor", "serial", "--quiet"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "no factor is significant" in err and "13 of 13 screening points give the same" in err
    text = (out / "report.md").read_text()
    assert "The calibration stopped after screening" in text and "Nothing chosen" in text
    assert json.loads((out / "optimum.json").read_text())["stages_done"] == ["screening"]
