"""Campaign specs (TOML) and the ``refdem campaign`` command line (issue 10 item 4)."""
from __future__ import annotations

import pandas as pd
import pytest

import campaign_standin  # noqa: F401 - registers Parabola
from refdem.campaign import RunStore, Spec, SpecError
from refdem.app.campaign_cli import main

BASE = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"]}


def test_full_grid_expands_every_combination_and_seed():
    s = Spec.from_dict({**BASE, "seeds": [3, 5], "factors": {"x": [0.0, 1.0, 2.0], "a": [1.0, 2.0]}})
    tasks = s.tasks()
    assert len(tasks) == 3 * 2 * 2 and len({t.key for t in tasks}) == 12
    assert {(t.point["x"], t.point["a"], t.seed) for t in tasks} == {
        (x, a, seed) for x in (0.0, 1.0, 2.0) for a in (1.0, 2.0) for seed in (3, 5)}
    assert all(t.arguments["x"] == t.point["x"] for t in tasks)


def test_box_behnken_design_in_actual_units():
    s = Spec.from_dict({**BASE, "design": {"type": "box_behnken", "center_points": 3,
                                           "factors": {"a": [1.0, 3.0], "b": [-1.0, 1.0],
                                                       "x": [0.0, 10.0]}}})
    pts = pd.DataFrame(s.points())
    assert len(pts) == 2 * 3 * 2 + 3       # 2k(k-1) edge midpoints + 3 centre points, k = 3
    assert set(pts["a"]) == {1.0, 2.0, 3.0} and set(pts["x"]) == {0.0, 5.0, 10.0}
    # repeated centre points with one seed are one run (same key): computed once
    assert len({t.key for t in s.tasks()}) == 13


def test_plackett_burman_drops_dummy_columns():
    s = Spec.from_dict({**BASE, "design": {"type": "plackett_burman", "n_runs": 12,
                                           "factors": {"a": [1.0, 2.0], "x": [0.0, 1.0]}}})
    pts = s.points()
    assert len(pts) == 12 and all(set(p) == {"a", "x"} for p in pts)


@pytest.mark.parametrize("bad, match", [
    ({"experiment": "NoSuch"}, "unknown experiment 'NoSuch'"),
    ({**BASE, "factors": {"x": [1.0]}, "design": {"type": "box_behnken"}}, "either"),
    ({**BASE, "design": {"type": "latin", "factors": {"x": [0, 1]}}}, "type must be one of"),
    ({**BASE, "design": {"type": "box_behnken", "factors": {"x": [1.0, 0.0]}}}, "must exceed"),
    ({**BASE, "seeds": 0}, "seeds must be"),
    ({**BASE, "seeds": [1, 1]}, "seeds repeat"),
    ({**BASE, "factors": {"x": []}}, "non-empty list"),
    ({**BASE, "sedes": 3}, "unknown keys.*sedes"),
    ({**BASE, "fixed": {"nonsense": 1.0}}, "no argument"),
])
def test_bad_specs_fail_early_with_a_clear_message(bad, match):
    with pytest.raises(SpecError, match=match):
        Spec.from_dict(bad).tasks()


def test_command_line_run_status_results(tmp_path, capsys):
    spec = tmp_path / "grid.toml"
    spec.write_text('experiment = "Parabola"\nbackend = "numpy"\nmodules = ["campaign_standin"]\n'
                    'seeds = 2\n[fixed]\na = 2.0\n[factors]\nx = [0.0, 1.0, 3.0]\n')
    store = str(tmp_path / "runs.sqlite")
    assert main(["run", str(spec), "--store", store, "--executor", "serial", "--quiet"]) == 0
    assert "computed 6" in capsys.readouterr().out
    assert main(["run", str(spec), "--store", store, "--executor", "serial", "--quiet"]) == 0
    assert "computed 0, failed 0, already done 6" in capsys.readouterr().out
    assert main(["status", "--store", store]) == 0
    assert "grid: 6 runs — pending 0, running 0, done 6, failed 0" in capsys.readouterr().out
    csv = tmp_path / "out.csv"
    assert main(["results", "--store", store, "--campaign", "grid", "--csv", str(csv)]) == 0
    df = pd.read_csv(csv)
    assert len(df) == 6 and (df["y"] == 2.0 * df["x"] ** 2).all()
    # errors are one line and exit code 2
    assert main(["status", "--store", str(tmp_path / "none.sqlite")]) == 2
    assert "no run store" in capsys.readouterr().err
    assert main(["run", str(spec), "--store", store, "--executor", "serial", "--workers", "3"]) == 2


def test_command_line_reports_failures(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('experiment = "Parabola"\nbackend = "numpy"\nmodules = ["campaign_standin"]\n'
                    '[fixed]\nfail = true\n')
    store = str(tmp_path / "runs.sqlite")
    assert main(["run", str(spec), "--store", store, "--executor", "serial", "--quiet"]) == 1
    assert "asked to fail" in capsys.readouterr().out
    assert main(["status", "--store", store, "--traceback"]) == 0
    out = capsys.readouterr().out
    assert "failed 1" in out and "Traceback" in out
    with RunStore(store) as s:
        assert s.counts()["failed"] == 1


def _doc_blocks() -> list[str]:
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "campaigns.md").read_text()
    return re.findall(r"```toml\n(.*?)```", text, flags=re.S)


def test_the_documented_example_specs_expand_and_run(tmp_path):
    """The two TOML examples of docs/campaigns.md are valid: the grid and the design variant."""
    import tomllib

    grid_text, design_text = _doc_blocks()
    grid = Spec.from_dict(tomllib.loads(grid_text))
    tasks = grid.tasks()
    assert grid.name == "impact-speed-angle" and len(tasks) == 27 == len({t.key for t in tasks})
    d = tomllib.loads(grid_text)
    del d["factors"]
    d.update(tomllib.loads(design_text))
    design = Spec.from_dict(d)
    assert len(design.points()) == 2 * 3 * 2 + 3
    assert {p["properties.friction"] for p in design.points()} == {0.1, 0.3, 0.5}
    assert len({t.key for t in design.tasks()}) == 13 * 3
    # one documented run computed for real (BinaryImpact on the numpy backend)
    del d["design"]
    d.update(name="one", seeds=[0])
    d["fixed"].update(speed=1.0, angle_deg=30.0)
    one = Spec.from_dict(d)
    with RunStore(tmp_path / "runs.sqlite") as store:
        from refdem.campaign import run_campaign

        assert run_campaign(one, store, "serial", progress=False).computed == 1
        df = store.results("one")
    assert 0.0 < df["restitution"].iloc[0] < 1.0 and df["properties.friction"].iloc[0] == 0.3


def test_add_subparser_plugs_into_the_refdem_command(tmp_path, capsys):
    import argparse

    parser = argparse.ArgumentParser(prog="refdem")
    from refdem.app.campaign_cli import add_subparser

    add_subparser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["campaign", "status", "--store", str(tmp_path / "none.sqlite")])
    assert args.func(args) == 2 and "no run store" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["campaign", "run", "x.toml", "--executor", "threads"])
