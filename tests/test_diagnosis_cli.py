"""refdem compare | diagnose | investigate | add | effects on the stand-in tutorial data."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from refdem.app.cli import main
from refdem.campaign import RunStore

ROOT = Path(__file__).resolve().parents[1]
DATA = str(ROOT / "docs" / "diagnosis" / "tutorial_measurements.csv")
MODEL = str(ROOT / "docs" / "diagnosis" / "tutorial_model.toml")


def _args(cmd, out, store, *extra):
    return [cmd, *extra, DATA, "--model", MODEL, "--out", str(out), "--store", str(store),
            "--backend", "numpy", "--executor", "serial", "--modules", "refdem.diagnosis.standins"]


def _done(store) -> int:
    with RunStore(store) as s:
        return int(s.results(state="done").shape[0])


def test_investigate_then_compare_the_final_model(tmp_path, capsys):
    store = tmp_path / "runs.sqlite"
    assert main(_args("investigate", tmp_path / "inv", store, "--fresh-seeds", "2001,2002,2003")) == 0
    h = pd.read_csv(tmp_path / "inv" / "history.csv")
    assert h.model.iloc[-1] == "baseline + cohesion" and h.p_value.iloc[-1] > 0.05
    # the final model judged at fresh seeds too (it decides nothing: the history is the same
    # without it, below)
    assert "The final model judged at fresh seeds [2001, 2002, 2003]" in (tmp_path / "inv" / "report.md").read_text()
    # every run is in the store: the same investigation again computes nothing, and the final
    # model judged as it is (no recalibration) needs no new run either
    n = _done(store)
    # (--close-z 2 spelled out: the default, so the same loop)
    assert main(_args("investigate", tmp_path / "inv2", store, "--close-z", "2")) == 0
    assert _done(store) == n
    h2 = pd.read_csv(tmp_path / "inv2" / "history.csv")
    # history.csv's dem_runs is what the loop needed, found in the store or computed: the same
    assert h2.equals(h) and h.dem_runs.iloc[-1] > 0
    # without the race between contenders (--race-z -1) the same models, never fewer runs
    assert main(_args("investigate", tmp_path / "inv3", store, "--race-z", "-1")) == 0
    h3 = pd.read_csv(tmp_path / "inv3" / "history.csv")
    assert h3.model.equals(h.model) and h3.chi2.equals(h.chi2) and (h3.dem_runs >= h.dem_runs).all()
    n = _done(store)
    out = tmp_path / "again"
    assert main([a if a != MODEL else str(tmp_path / "inv" / "MODEL.toml")
                 for a in _args("compare", out, store, "--no-calibrate")]) == 0
    assert _done(store) == n
    printed = capsys.readouterr().out
    assert "fits within the noise" in printed
    # investigate says first what the loop will cost (refdem.diagnosis.plan; its counts are
    # tested in tests/test_diagnosis_plan.py): one model is a run per condition and seed
    import re

    said = re.findall(r"plan: one model = (\d+) DEM runs; the loop about ([\d,]+)–([\d,]+) runs", printed)
    conditions = pd.read_csv(DATA).drop(columns=["observable", "value", "std", "n", "unit"]).drop_duplicates()
    assert said and all(int(one) == 3 * len(conditions) for one, _, _ in said)


def test_diagnose_and_add_by_hand(tmp_path, capsys):
    store = tmp_path / "runs.sqlite"
    assert main(_args("diagnose", tmp_path / "d", store, )) == 0
    d = pd.read_csv(tmp_path / "d" / "diagnosis.csv")
    assert d.effect.iloc[0] == "cohesion" and d.verdict.iloc[0] == "likely missing"
    assert main(_args("add", tmp_path / "a", store, "cohesion")) == 0
    assert 'cohesion = "sjkr"' in (tmp_path / "a" / "MODEL.toml").read_text()
    assert main(["effects"]) == 0
    assert "polydispersity" in capsys.readouterr().out


def test_study_case_names_may_hold_a_comma():
    """``--cases "cohesion, funnel only,negative control"``: the study's own case name holds a
    comma, and a plain split made it unselectable."""
    from refdem.app.diagnosis_cli import _case_names
    from refdem.diagnosis import study

    valid = [c.name for c in study.standin_cases()]
    assert "cohesion, funnel only" in valid
    assert _case_names("cohesion, funnel only,negative control", valid) == ["cohesion, funnel only",
                                                                            "negative control"]
    assert _case_names("cohesion,polydispersity", valid) == ["cohesion", "polydispersity"]
    assert _case_names("cohesion, nonsense", valid) == ["cohesion", "nonsense"]


def test_compare_judged_at_fresh_seeds(tmp_path, capsys):
    """``--fresh-seeds``: the calibrated point run again at seeds the calibration did not use
    (one run per condition and seed), judged against the fresh statistic's own null; seeds that
    overlap the calibration's are refused."""
    import pytest

    from refdem.errors import InvalidParameterError

    store = tmp_path / "runs.sqlite"
    assert main(_args("compare", tmp_path / "c", store)) == 0
    n = _done(store)
    assert main(_args("compare", tmp_path / "f", store, "--fresh-seeds", "2001,2002")) == 0
    conditions = pd.read_csv(DATA).drop(columns=["observable", "value", "std", "n", "unit"]).drop_duplicates()
    assert _done(store) == n + 2 * len(conditions)      # the calibration itself was found stored
    pts = pd.read_csv(tmp_path / "f" / "points.csv")
    assert {"model_fresh", "z_fresh"} <= set(pts.columns)
    assert not pts.model_fresh.equals(pts.model)       # other seeds, other means
    report = (tmp_path / "f" / "report.md").read_text()
    assert "## Judged at fresh seeds" in report and "[2001, 2002]" in report
    assert "at fresh seeds [2001, 2002]" in capsys.readouterr().out
    with pytest.raises(InvalidParameterError, match="none of the calibration's"):
        main(_args("compare", tmp_path / "g", store, "--fresh-seeds", "1003,2001"))


def test_diagnose_says_where_to_measure_next_when_the_model_fits(tmp_path, capsys):
    """``refdem diagnose --next-tests`` on data the model fits (a smoother wall hidden in the
    funnel and the drum, tests/test_diagnosis_loop.py): next_tests.csv, and wall friction's
    row pointing at a lifted cylinder; ``--no-suggest`` leaves no candidate to run."""
    from test_diagnosis_loop import DRUM, FUNNEL, smooth_wall, synthetic

    csv = tmp_path / "meas.csv"
    synthetic(FUNNEL + DRUM, smooth_wall()).to_csv(csv)
    common = ["--store", str(tmp_path / "runs.sqlite"), "--backend", "numpy", "--executor", "serial",
              "--modules", "refdem.diagnosis.standins"]
    assert main(["diagnose", str(csv), "--out", str(tmp_path / "d"), "--next-tests", *common]) == 0
    t = pd.read_csv(tmp_path / "d" / "next_tests.csv")
    rows = t[t.effect == "wall_friction"]
    wall = rows.loc[rows.separation.idxmax()]
    assert wall.best_test.startswith("StandinCylinder")
    assert "## Where to measure next" in (tmp_path / "d" / "report.md").read_text()
    assert f"wall_friction (soil_wall.friction = {wall['size']:.4g}" in capsys.readouterr().out
    import pytest

    with pytest.raises(SystemExit, match="--next-tests needs candidate tests"):
        main(["diagnose", str(csv), "--out", str(tmp_path / "e"), "--next-tests", "--no-suggest", *common])
    # candidates of the user's choosing, in next_measurements.csv's form: only the drum, at a
    # speed not measured — then every best test is that point
    todo = pd.read_csv(tmp_path / "d" / "next_measurements.csv").iloc[:0]
    cands = pd.concat([todo, pd.DataFrame([{"experiment": "StandinDrum", "particle_diameter": 0.008,
                                            "rpm": 20.0, "observable": "dynamic_angle_deg", "unit": "deg"}])])
    cands.to_csv(tmp_path / "cands.csv", index=False)
    assert main(["diagnose", str(csv), "--out", str(tmp_path / "f"), "--next-tests",
                 "--candidates", str(tmp_path / "cands.csv"), *common]) == 0
    t = pd.read_csv(tmp_path / "f" / "next_tests.csv")
    assert set(t.best_test.dropna()) == {"StandinDrum d=8 mm 20 rpm: dynamic_angle_deg"} and (t.candidates == 1).all()


def test_diagnosis_study_command_runs_one_draw(tmp_path, capsys):
    """``refdem diagnosis-study``: one draw of the stand-ins' negative control, end to end
    through the command line (its options reach run_study)."""
    assert main(["diagnosis-study", "--world", "standin", "--draws", "1", "--cases", "negative control",
                 "--out", str(tmp_path / "study")]) == 0
    assert "negative control" in capsys.readouterr().out


def test_noise_tol_auto_is_on_for_dem_tests_and_off_for_the_stand_ins(capsys):
    """``--noise-tol`` defaults to auto: 0.5 where every measured test is a DEM test (the
    DEM negative controls' p-values are uniform with it), off where a closed-form stand-in is
    measured (it makes their test anti-conservative); "off" and a number are taken as given."""
    import pytest

    import refdem.diagnosis.standins  # noqa: F401
    from refdem.app.diagnosis_cli import DEM_NOISE_TOL, _tol_value, noise_tol_for
    from refdem.diagnosis import Measurements

    dem = Measurements.from_csv(ROOT / "docs" / "diagnosis" / "dem_three_tests" / "measurements.csv")
    standin = Measurements.from_csv(DATA)
    assert noise_tol_for("auto", dem) == DEM_NOISE_TOL == 0.5
    assert noise_tol_for("auto", standin) is None
    assert noise_tol_for("off", dem) is None and noise_tol_for(0.25, standin) == 0.25
    assert _tol_value("OFF") == "off" and _tol_value("0.3") == 0.3
    for bad in ("half", "-0.5", "nan", "inf"):
        with pytest.raises(Exception, match="'auto' or 'off'"):
            _tol_value(bad)
