"""refdem campaign verify: rerun a sample of a store's runs, compare results and run times."""
from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

import campaign_standin  # noqa: F401 - registers Parabola
from refdem.app.campaign_cli import main as campaign_main
from refdem.campaign import RunStore, Spec, run_campaign
from refdem.campaign.verify import compare_values, condition_of, verify_store

ROOT = Path(__file__).resolve().parents[1]

SPEC = """
name = "verify"
experiment = "Parabola"
backend = "numpy"
modules = ["campaign_standin"]
seeds = 3
[fixed]
a = 2.0
noise = 0.1
[factors]
x = [0.0, 1.0]
"""


@pytest.fixture
def store(tmp_path):
    (tmp_path / "spec.toml").write_text(SPEC)
    with RunStore(tmp_path / "runs.sqlite") as s:
        run_campaign(Spec.load(tmp_path / "spec.toml"), s, "serial", progress=False)
    return tmp_path / "runs.sqlite"


def test_a_store_made_by_this_code_is_reproduced_and_every_condition_is_sampled(store):
    with RunStore(store) as s:
        v = verify_store(s, per_condition=2, executor="serial", progress=None)
    t = v.table()
    # the factor x makes two conditions of three seeds each; two reruns drawn from each
    assert list(t.runs) == [3, 3] and list(t.sampled) == [2, 2] and list(t.identical) == [2, 2]
    assert v.reproduced
    assert all(r.ok and r.new_s > 0 for r in v.reruns)
    stored, here, runs = v.totals()
    assert stored > 0 and here > 0 and runs == 6


def test_a_stored_result_the_code_no_longer_makes_is_found_and_the_command_fails(store, capsys):
    con = sqlite3.connect(store)
    key, obs = con.execute("SELECT key, observables FROM runs ORDER BY key LIMIT 1").fetchone()
    obs = json.loads(obs)
    obs["values"]["y_noisy"] += 1e-9          # a last-digit change is a change
    con.execute("UPDATE runs SET observables = ? WHERE key = ?", (json.dumps(obs), key))
    con.commit()
    con.close()
    # three runs per condition: every run is rerun
    code = campaign_main(["verify", "--store", str(store), "--per-condition", "3",
                          "--executor", "serial", "--quiet"])
    out = capsys.readouterr().out
    assert code == 1
    assert f"{key[:12]}" in out and "differs, most in y_noisy" in out
    assert "5 of 6 reruns identical" in out


def test_a_run_is_verified_at_the_arguments_it_was_computed_at(tmp_path):
    """Experiment.run computes its arguments as the key rounds them (Experiment.as_keyed), and
    the store's task holds them as the caller gave them.  verify reruns what was computed (the
    stored observables' info["experiment"], verify.computed_arguments), not the task's floats:
    here v_n = cos 30 deg, which differs from its key's in the 11th digit, and the impact's
    numbers follow it in their last bits."""
    from refdem.campaign.runner import run_tasks
    from refdem.campaign.task import Task, execute
    from refdem.campaign.verify import compare_values, computed_arguments
    from refdem.experiments import BinaryImpact
    from refdem.materials import BLACK_SOIL

    exp = BinaryImpact(0.005, BLACK_SOIL, 1.0, angle_deg=30.0)
    assert exp.as_keyed() != exp
    task = Task(key=exp.key("numpy", 0), arguments=exp.to_dict(), backend="numpy", seed=0)
    with RunStore(tmp_path / "runs.sqlite") as s:
        run_tasks([task], s, "serial", name="impact", progress=False)
        v = verify_store(s, per_condition=1, executor="serial", progress=None, warmup=False)
        row = s.rows(state="done")[0]
    assert len(v.reruns) == 1 and v.reproduced, v.summary()
    assert computed_arguments(row) == exp.as_keyed().to_dict() != row["arguments"]
    # the same run at the task's own floats is another run, to the last bits
    at_given = execute(Task(key=task.key, arguments=row["arguments"], backend="numpy", seed=0, as_given=True))
    assert not compare_values(at_given["observables"]["values"], row["observables"]["values"])[0]


def test_compare_values_ignores_the_run_time_and_names_what_moved():
    assert compare_values({"a": 1.0, "wall_time": 3.0}, {"a": 1.0, "wall_time": 9.0}) == (True, "", 0.0)
    assert compare_values({"a": float("nan")}, {"a": float("nan")})[0]
    same, worst, rel = compare_values({"a": 1.0, "b": 2.0}, {"a": 1.0, "b": 2.2})
    assert not same and worst == "b" and rel == pytest.approx(0.2 / 2.2)
    assert compare_values({"a": 1.0}, {})[1:] == ("a", float("inf"))


def test_a_condition_is_the_experiment_without_its_model_parameters():
    from refdem.experiments.rotating_drum import RotatingDrum

    d = RotatingDrum(particle_diameter=0.008, rpm=10.0).to_dict()
    cond = condition_of("RotatingDrum", d)
    assert "particle_diameter=0.008" in cond and "rpm=10.0" in cond
    assert "friction" not in cond and "youngs_modulus" not in cond and "hertz" not in cond
    # a change of a pair property leaves the condition as it was
    d2 = json.loads(json.dumps(d))
    d2["soil_soil"]["friction"] = 0.3
    assert condition_of("RotatingDrum", d2) == cond


def test_bad_requests_are_refused(store):
    with RunStore(store) as s:
        with pytest.raises(ValueError, match="per_condition"):
            verify_store(s, per_condition=0, executor="serial", progress=None)
        with pytest.raises(ValueError, match="there are"):
            verify_store(s, match="no such condition", executor="serial", progress=None)


def test_the_shipped_three_test_store_still_holds_what_the_engine_computes(tmp_path):
    """docs/diagnosis/dem_three_tests/runs.sqlite is replayed by the DEM tutorial: its runs must
    still be what numba computes, to the last bit (one run of its cheapest condition, ~5 s)."""
    pytest.importorskip("numba")
    import shutil

    copy = tmp_path / "runs.sqlite"          # the shipped file is never opened for writing
    shutil.copy(ROOT / "docs" / "diagnosis" / "dem_three_tests" / "runs.sqlite", copy)
    with RunStore(copy) as s:
        v = verify_store(s, per_condition=1, match=["LiftedCylinder", "cylinder_diameter=0.05", "particle_diameter=0.006"],
                         executor="processes", workers=1, progress=None)
    assert len(v.reruns) == 1 and v.reruns[0].ok, v.summary()
    assert v.reproduced, v.summary()
