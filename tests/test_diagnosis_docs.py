"""The diagnosis's documentation pages run, and say what they claim (issue 11 item 9)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(script: str, out: Path, *args) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "doe"), str(ROOT / "backends" / "refdem_numba"),
                                         env.get("PYTHONPATH", "")])
    # a subprocess, as a reader runs it: the page registers its own effect, which must not
    # leak into the registry of the other tests
    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "diagnosis" / script), "--out", str(out), *args],
                          capture_output=True, text=True, env=env, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


def _dem_case():
    """scripts/diagnosis_dem_case.py as a module (a script, not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("diagnosis_dem_case", ROOT / "scripts" / "diagnosis_dem_case.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_by_hand_page_finds_the_smoother_wall(tmp_path):
    s = _run("by_hand.py", tmp_path)
    assert s["top"] == "wall_sliding" and s["verdict"] == "likely missing"
    assert s["p_before"] < 0.05 < s["p_after"]
    assert s["rms_z_after"] <= 0.5 * s["rms_z_before"]
    # the hidden truth is 0.2 and the model started at 0.8: the refit must cover more than half
    # the way (measured: 0.33; the noise of 9 points and 3 seeds does not pin it closer)
    assert abs(s["wall_friction"] - 0.2) < 0.5 * abs(0.8 - 0.2)
    assert (tmp_path / "diagnose" / "report.md").stat().st_size > 0


def test_tutorial_finds_the_hidden_cohesion(tmp_path):
    s = _run("tutorial.py", tmp_path)
    truth = json.loads((ROOT / "docs" / "diagnosis" / "tutorial_truth.json").read_text())
    assert s["truth"] == truth["effect"] == s["top"] and s["verdict"] == "likely missing"
    assert s["p_before"] < 0.05
    assert s["rms_z_after"] <= 0.5 * s["rms_z_before"]
    k = truth["values"]["soil_soil.cohesion_energy_density"]
    assert abs(s["fitted"]["soil_soil.cohesion_energy_density"] - k) < 0.5 * k
    for f in ("1_compare/parity.png", "1_compare/residuals.png", "2_diagnose/fingerprints.png",
              "2_diagnose/report.md", "history/history.png", "history/history.csv"):
        assert (tmp_path / f).stat().st_size > 0, f
    # step 8: the model with cohesion fits, and each remaining effect is given a test to look at
    assert s["after_fit"] and set(s["next_tests"]) <= {"polydispersity", "wall_friction", "rolling_law", "restitution"}
    import refdem.diagnosis.standins  # noqa: F401 - the tutorial data are stand-in tests
    from refdem.diagnosis import Measurements

    measured = {q.label() for q in Measurements.from_csv(ROOT / "docs" / "diagnosis" / "tutorial_measurements.csv")}
    assert s["next_tests"] and not set(s["next_tests"].values()) & measured
    assert "## Where to measure next" in (tmp_path / "4_diagnose_after" / "report.md").read_text()


def test_tutorial_data_is_what_its_script_makes(tmp_path, monkeypatch):
    """The shipped measurements are reproduced by make_tutorial_data.py (nothing edited by hand)."""
    import importlib.util

    import pandas as pd

    spec = importlib.util.spec_from_file_location("make_tutorial_data", ROOT / "docs" / "diagnosis" / "make_tutorial_data.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr(mod, "HERE", tmp_path)
    (tmp_path / "tutorial_model.toml").write_text((ROOT / "docs" / "diagnosis" / "tutorial_model.toml").read_text())
    made = mod.main()
    shipped = pd.read_csv(ROOT / "docs" / "diagnosis" / "tutorial_measurements.csv")
    pd.testing.assert_frame_equal(made.reset_index(drop=True), shipped, check_dtype=False)


# ----------------------------------------------------------------------- the DEM tutorial
DEM_CASE = ROOT / "docs" / "diagnosis" / "dem_three_tests"


@pytest.fixture(scope="module")
def dem_tutorial(tmp_path_factory):
    return _run("dem_tutorial.py", tmp_path_factory.mktemp("dem_tutorial"))


def test_dem_tutorial_replays_the_loop_and_says_what_the_funnel_cannot_tell(dem_tutorial):
    """Issue 11 item 7 on the DEM itself, in the default suite: the shipped store holds every
    numba run of the loop (docs/diagnosis/dem_tutorial.py says how it was made), so the page
    replays it in seconds and computes nothing."""
    s = dem_tutorial
    assert s["computed"] == 0
    # the three tests see that something is missing ...
    assert s["p"][0] < 0.05
    # ... and the funnel alone cannot tell: said plainly, not guessed
    assert s["funnel_verdict"] == "cannot tell with these measurements"
    assert "nothing missing" in s["funnel_stopped"]


def test_dem_loop_adds_the_hidden_effect_and_rejects_the_local_leader(dem_tutorial):
    """Issue 11 on the DEM: the local score test at the calibrated point names the rolling law
    (the calibration absorbed the cohesion into mu_r 0.81, where its step is below its noise);
    the second look from the start point nominates cohesion in both forms; the DEM refits
    decide (measured, docs/diagnosis/dem_three_tests/README.md: chi2 127.2 -> rolling law
    116.1, JKR 27.4, SJKR 4.6; with the race between contenders the rolling law's refit stops
    at its start, chi2 179, since it cannot come near SJKR's)."""
    s = dem_tutorial
    assert s["top"] == "rolling_law"                 # the local test alone is wrong here
    assert "cohesion" in s["nominated_from_start"] and "cohesion_jkr" in s["nominated_from_start"]
    trials = {t["effect"]: t for t in s["trials"]}
    chosen = [t for t in s["trials"] if t["chosen"]]
    assert len(chosen) == 1 and chosen[0]["source"] == "start point"
    assert not trials["rolling_law"]["chosen"]
    # the leader's refit is far behind the chosen one's (measured: dAIC 9.1 against 118.5)
    assert chosen[0]["delta_aic"] - trials["rolling_law"]["delta_aic"] > 10 * 2
    # the refit freed the soil-soil energy density at its start (noise at the null value)
    assert chosen[0]["freed_at_start"] == ["soil_soil.cohesion_energy_density"]
    # refitted first by its promise at the start, SJKR outruns the rolling law after that
    # refit's first 63 runs (study.md, "The race between contenders"; 231 without the race)
    assert s["trials"][0]["effect"] == "cohesion"
    assert trials["rolling_law"]["stopped_because"].startswith("outrun by cohesion's refit")
    assert trials["rolling_law"]["runs"] == 63


def test_dem_tutorial_names_the_hidden_cohesion_and_the_error_falls(dem_tutorial):
    """The issue's criterion on the DEM (item 7): the hidden effect added; after adding it
    p > 0.05 and the RMS z at least 50 % lower.  Measured on the shipped data: SJKR added,
    chi2 127.2 on 8 dof -> 4.6 on 6, p 5e-5 -> 0.67, RMS z 3.57 -> 0.68 (81 % lower)."""
    s = dem_tutorial
    assert s["added"] == s["hidden"] == "cohesion"
    assert s["p"][-1] > 0.05
    assert s["rms_z"][-1] <= 0.5 * s["rms_z"][0]
    # and the fitted values lie near the laboratory's: a claim about what 10 points pin down,
    # not a numerical tolerance (the replay is exact; a changed number is a missing run).
    # Measured: the energy densities 25 % and 8 % off, the sliding friction 1 %, the rolling
    # friction 10 % (mu_r trades against the cohesion, not checked)
    for name, true in s["truth_values"].items():
        assert abs(s["fitted"][name] / true - 1) < 0.3, (name, s["fitted"][name], true)
    assert abs(s["fitted"]["soil_soil.friction"] / 1.045 - 1) < 0.1


def test_dem_negative_control_adds_nothing(dem_tutorial):
    """Issue 11 item 7's negative control on the DEM: laboratory runs of the model under test
    itself (the same three tests, seeds 501-505, nothing hidden) must give "nothing missing"
    and no effect added (docs/diagnosis/dem_three_tests/README.md)."""
    s = dem_tutorial
    assert s["negative_p"] > 0.05
    assert s["negative_added"] == []
    assert "nothing missing" in s["negative_stopped"]
    assert s["negative_verdicts"] and "likely missing" not in s["negative_verdicts"].values()


LIFTED = ("LiftedCylinder", ("angle_height_deg", "spread_radius", "heap_height", "particles_on_disc"))


@pytest.mark.parametrize("case, kind", [
    ("dem_three_tests", LIFTED), ("liggghts_blind", LIFTED), ("dem_polydispersity/cylinder_and_funnel", LIFTED),
    # its cheapest cylinder runs are the first case's: its drum runs instead
    ("dem_polydispersity/with_drum", ("RotatingDrum", ("dynamic_angle_deg", "mean_slope", "particles", "steps")))])
def test_the_shipped_dem_store_is_what_the_code_computes(case, kind):
    """Stored runs of a shipped store computed again, here: the store is only worth replaying
    while the engine still gives its numbers.  If this fails, the engine's numbers changed:
    make the store again (dem_tutorial.py's docstring, or liggghts_blind/README.md).

    Two runs, the cheapest lifted cylinder (or drum) of each kind (a few seconds):

    * one whose stored arguments are already what its key rounds them to, through
      ``Experiment.run``, the path every new run takes;
    * the cheapest of all, at its stored arguments as they are (``Experiment.run_as_given``).  These stores
      were made before ``Experiment.run`` computed the key's own arguments
      (``Experiment.as_keyed``, 25 Dec 2026), and most of their runs (1,800 of the 1,950 of
      dem_three_tests, whose calibration proposed them) were computed at floats that differ
      from their key's in the last bits: for those, ``run`` now computes another sample of the
      same key (a DEM run is chaotic in its inputs' last bits), and the engine's own numbers
      are checked at the floats that made them."""
    import sqlite3

    from refdem.campaign import api
    from refdem.campaign.task import backend_for
    from refdem.serialize import from_jsonable, key_rounded

    # immutable: the stores are in WAL mode, and a plain read-only open would still write
    # its -shm file beside the tracked store
    con = sqlite3.connect(f"file:{ROOT / 'docs' / 'diagnosis' / case / 'runs.sqlite'}?mode=ro&immutable=1",
                          uri=True)
    experiment, observables = kind
    rows = con.execute("SELECT key, arguments, modules, backend, seed, observables, provenance "
                       "FROM runs WHERE state = 'done' AND experiment = ?", (experiment,)).fetchall()
    con.close()
    assert rows, f"the shipped store holds no {experiment} run"

    def cheapest(rs):
        return min(rs, key=lambda r: json.loads(r[6])["wall_time"])

    keyed = [r for r in rows if key_rounded(json.loads(r[1])) == json.loads(r[1])]
    assert keyed, f"the shipped store holds no {experiment} run at its key's own arguments"
    for row, through_run in ((cheapest(keyed), True), (cheapest(rows), False)):
        key, args, modules, backend, seed, obs, prov = row
        exp = api.from_dict(json.loads(args), json.loads(modules))
        assert exp.key(backend, seed) == key
        # as a campaign worker runs it: one thread (tests/test_numba_backend.py: the same numbers
        # at every thread count; one thread is what the store was made with)
        be = backend_for(backend, True)
        if through_run:
            ran = exp.run(backend=be, seed=seed)
        else:
            ran = exp.run_as_given(backend=be, seed=seed)     # the drum draws its fill from the seed
        stored = from_jsonable(json.loads(obs)["values"])
        for name in observables:
            assert ran[name] == stored[name], (through_run, name, ran[name], stored[name])


# ------------------------------------------- measurements from another DEM code (item 8)
BLIND = ROOT / "docs" / "diagnosis" / "liggghts_blind"
#: case of scripts/diagnosis_dem_case.py -> its folder in BLIND
BLIND_CASES = {"liggghts_cohesion": "cohesion", "liggghts_negative": "negative"}


@pytest.fixture(scope="module")
def blind(tmp_path_factory):
    """The shipped loops replayed from their store (store_only: nothing computed, a
    changed engine or decision is a missing run)."""
    import shutil

    mod = _dem_case()
    tmp = tmp_path_factory.mktemp("blind")
    store = tmp / "runs.sqlite"
    shutil.copy(BLIND / "runs.sqlite", store)
    return {case: mod.main(case, tmp / folder, "serial", 1, store, 1, 6, replay=BLIND / folder)
            for case, folder in BLIND_CASES.items()}


@pytest.mark.parametrize("case", sorted(BLIND_CASES))
def test_another_codes_measurements_get_no_wrong_effect(blind, case):
    """Issue 11 item 8: LIGGGHTS is the laboratory, numba the model, each in its own
    conventions (docs/diagnosis/liggghts_blind/README.md).  The codes differ by 1.6-2.2 deg on
    the height angles at the same parameters, and the hidden cohesion (liggghts_cohesion)
    shifts them by about the same amount everywhere; the calibration absorbs both.  Measured:
    cohesion hidden chi2 13.37 on 5 dof (p 0.078), nothing hidden 9.61 on 5 (p 0.198), both
    "nothing missing" with no effect named.  The answer for the cohesion data is a miss the
    report states through the smallest shift each point could have revealed; what must never
    come out of these points is a wrongly named effect."""
    inv = blind[case]
    cmp, diag, added = inv.steps[0]
    assert len(inv.steps) == 1 and added is None
    assert cmp.lof.p_value > 0.05 and "nothing missing" in inv.stopped_because
    assert diag is not None and diag.verdicts
    assert "likely missing" not in diag.verdicts.values(), diag.verdicts
    # the smallest revealed shift is reported for every point (what the miss is measured by)
    shifts = np.asarray(diag.detectable, dtype=float)
    assert shifts.shape == (len(cmp.measurements),) and np.all(shifts > 0)


def test_the_loop_stopped_within_the_noise_names_cohesion_with_fewer_runs(tmp_path):
    """docs/diagnosis/study.md, "Stop within the noise": the shipped three-test DEM data
    (cohesion hidden) run through the same loop with ``--noise-tol 0.5``, replayed from its
    shipped store (computing nothing: a changed decision is a missing run).  Measured: the
    first calibration stops after one step (mu_r 0.63 instead of 0.81: less of the cohesion
    absorbed), the calibrated point's own test ranks cohesion first, the rolling law 0.76
    standard errors of the noise behind it (study.md, "A runner-up close behind the leader"),
    so both are refitted: cohesion's first, by their promise at the start (study.md, "The race
    between contenders"), and it fits (chi2 290 -> 7.1, p 0.41, RMS z 5.39 -> 0.84); the
    rolling law's, raced against it, gives up after its first 63 runs (its linearised optimum
    chi2 99) — in 630 runs (861 without the race, 567 with cohesion's refit alone) against the
    loop without the stop's 1,512."""
    import shutil

    import pandas as pd

    case = ROOT / "docs" / "diagnosis" / "study_noise_tol" / "dem_three_tests"
    shutil.copy(case / "runs.sqlite", tmp_path / "runs.sqlite")   # opening a store writes to it
    mod = _dem_case()
    inv = mod.main("three_tests_cohesion", tmp_path / "out", "serial", None, tmp_path / "runs.sqlite", 1,
                   refit_max_iterations=6, replay=case, noise_tol=0.5)
    cmp0, diag0, _ = inv.steps[0]
    assert cmp0.fit.stopped_because.startswith("converged within the noise")
    assert diag0.top_missing() == "cohesion"
    assert diag0.close_runners_up() == ["rolling_law"]
    assert [a for _, _, a in inv.steps[1:]] == ["cohesion"]
    refits = {t.effect: t for t in inv.trials}
    assert set(refits) == {"cohesion", "rolling_law"} and refits["cohesion"].chosen
    assert refits["rolling_law"].comparison.lof.p_value < 0.05 < refits["cohesion"].comparison.lof.p_value
    assert [t.effect for t in inv.trials] == ["cohesion", "rolling_law"]
    assert refits["rolling_law"].comparison.fit.stopped_because.startswith("outrun by cohesion's refit")
    assert refits["rolling_law"].runs == 63            # its start and one Jacobian: 3 x 21
    h = inv.history()
    assert h.p_value.iloc[0] < 0.05 < h.p_value.iloc[-1]
    assert h.rms_z.iloc[-1] <= 0.5 * h.rms_z.iloc[0]
    without = pd.read_csv(ROOT / "docs" / "diagnosis" / "dem_three_tests" / "investigate" / "history.csv")
    # measured: 630 runs, 0.42 of the 1,512 (861, 0.57, without the race)
    assert h.dem_runs.iloc[-1] < 0.45 * without.dem_runs.iloc[-1]
    truth = json.loads((ROOT / "docs" / "diagnosis" / "dem_three_tests" / "truth.json").read_text())
    fitted = inv.final_spec.values()
    for name, true in truth["values"].items():
        assert abs(fitted[name] / true - 1) < 0.3, (name, fitted[name], true)


def test_the_thirteen_condition_data_repeat_the_three_test_data_where_they_meet():
    """docs/diagnosis/dem_thirteen_conditions/README.md: the 13-condition laboratory (made
    25 Dec 2026) shares 10 points, seeds and truth with dem_three_tests' (15 Dec 2026), and the
    engine gave the same numbers: every mean and std to the last bit except the 6 mm funnel's
    fitted angle (mean and std: a line fit's round-off) and the 6 mm drum's std at 30 rpm,
    which differ in their 16th digit.  Also checks the case's points are the data's."""

    import pandas as pd

    mod = _dem_case()
    cols = ["experiment", "particle_diameter", "cylinder_diameter", "rpm", "observable"]
    thirteen = pd.read_csv(ROOT / "docs" / "diagnosis" / "dem_thirteen_conditions" / "measurements.csv")
    three = pd.read_csv(ROOT / "docs" / "diagnosis" / "dem_three_tests" / "measurements.csv")
    assert len(thirteen) == len(mod.CASES["thirteen_conditions_cohesion"][3]) == 20
    assert len(thirteen.drop_duplicates(cols[:4])) == 13
    both = three.merge(thirteen, on=cols, suffixes=("_3", "_13"))
    assert len(both) == len(three) == 10
    for q in ("value", "std"):
        assert np.allclose(both[f"{q}_13"], both[f"{q}_3"], rtol=1e-14, atol=0), q
    assert (both.value_13 == both.value_3).sum() == 9 and (both.std_13 == both.std_3).sum() == 8


def _replay_dem_case(case: str, folder: Path, tmp_path, **kw):
    """A shipped DEM case folder replayed from a copy of its store (opening a store writes to
    it), computing nothing: a changed engine or decision shows up as missing runs."""
    import shutil

    shutil.copy(folder / "runs.sqlite", tmp_path / "runs.sqlite")
    return _dem_case().main(case, tmp_path / "out", "serial", None, tmp_path / "runs.sqlite", 1,
                            refit_max_iterations=6, replay=folder, noise_tol=0.5, **kw)


def test_a_hidden_size_spread_in_the_cylinder_and_funnel_is_told_but_not_singled_out(tmp_path):
    """docs/diagnosis/dem_polydispersity/README.md, first case: radii uniform in r(1 ± 0.2)
    hidden in the lifted cylinder at d = 6 mm (Dc = 80, 120 mm) and the funnel (d = 6, 8 mm),
    made 25 Dec 2026 on numba.  Measured: the model without the spread fails (chi2 69.8 on
    6 dof, p 0.00055; the 120 mm cylinder's points at z = 4.1-4.8), the calibration stops at
    its start (the next step promised 6.9 against a comparison noise of 24.1); the spread's
    one-step estimate is 0.230 (truth 0.2) and its score p (Holm) < 0.0015, but its projected
    fingerprint is the rolling law's and JKR cohesion's (|cos| 0.965 each): "cannot tell",
    nothing named, the loop stops and says so.  An honest "cannot tell", not a wrong effect."""
    from refdem.diagnosis.diagnose import CANNOT_TELL, LIKELY

    folder = ROOT / "docs" / "diagnosis" / "dem_polydispersity" / "cylinder_and_funnel"
    inv = _replay_dem_case("polydispersity", folder, tmp_path)
    cmp0, diag0, _ = inv.steps[0]
    assert cmp0.lof.p_value < 0.01
    assert cmp0.fit.stopped_because.startswith("converged within the noise")
    assert diag0.top_missing() is None
    assert LIKELY not in diag0.verdicts.values()          # no effect wrongly named
    for e in ("polydispersity", "rolling_law", "cohesion_jkr"):
        assert diag0.verdicts[e] == CANNOT_TELL
    sim = diag0.similarity
    assert sim.loc["polydispersity", "rolling_law"] >= 0.95 and sim.loc["polydispersity", "cohesion_jkr"] >= 0.95
    spread = diag0.estimates["polydispersity"]["size.relative_spread"]
    truth = json.loads((folder / "truth.json").read_text())["values"]["size.relative_spread"]
    assert abs(spread / truth - 1) < 0.3, spread            # measured 0.230 against 0.2
    assert inv.stopped_because.startswith("no effect is likely missing; cannot tell")
    assert len(inv.steps) == 1
    # the three leaders' score p-values are at the bootstrap's floor (4,000 draws): printed as
    # bounds, never as values, and nowhere as "p = <"
    report = (tmp_path / "out" / "step0" / "diagnose" / "report.md").read_text()
    for e in ("polydispersity", "rolling_law", "cohesion_jkr"):
        assert diag0.scores[[s.effect for s in diag0.scores].index(e)].at_floor
    assert report.count("| < 0.00025 | < 0.0015 |") == 3
    for md in (tmp_path / "out").rglob("*.md"):
        assert "= <" not in md.read_text(), md
    # the first step alone (scripts/diagnosis_dem_case.py's replay_first_step, for a loop whose
    # refits are not stored yet) is the loop's own: the same numbers and the same runs
    import shutil

    shutil.copy(folder / "runs.sqlite", tmp_path / "again.sqlite")
    cmp_b, diag_b, keys = _dem_case().replay_first_step(folder, tmp_path / "again.sqlite", noise_tol=0.5)
    assert cmp_b.lof.chi2 == cmp0.lof.chi2 and diag_b.verdicts == diag0.verdicts
    assert keys == sorted(json.loads((folder / "keys.json").read_text()))


def test_a_hidden_size_spread_is_found_once_the_drum_is_measured(tmp_path):
    """docs/diagnosis/dem_polydispersity/README.md, second case: the first case's points and
    the drum at 30 rpm (d = 6, 8 mm), the same hidden spread r(1 ± 0.2), made 25 Dec 2026 on
    numba.  Measured: the calibration takes much of the spread into mu_s (1.045 -> 1.352) and
    leaves chi2 25.0 on 8 dof (p 0.038); at the calibrated point no effect is indicated (the
    least p (Holm) 0.085); the second look from the start point nominates the rolling law
    (linear ΔAIC 57.4), the spread (51.0) and JKR cohesion (16.1); on the DEM the spread's refit
    ends at chi2 5.4 (p 0.70, spread 0.223 against the truth 0.2) and the rolling law's at 57.3,
    so the spread is added, RMS z falls 1.58 -> 0.74 (53 %) and the loop stops: nothing missing."""
    from refdem.diagnosis.diagnose import LIKELY

    folder = ROOT / "docs" / "diagnosis" / "dem_polydispersity" / "with_drum"
    inv = _replay_dem_case("polydispersity_with_drum", folder, tmp_path)
    (cmp0, diag0, _), (cmp1, _, added) = inv.steps
    assert cmp0.lof.p_value < 0.05
    assert LIKELY not in diag0.verdicts.values()    # the calibrated point alone cannot see it
    look = diag0.second_look
    assert "polydispersity" in look.indicated and "rolling_law" in look.indicated
    # the linearisation from the start ranks the rolling law first (57.4 against 51.0);
    # the refits on the DEM decide, and they say the spread
    assert look.delta_aic("rolling_law") > look.delta_aic("polydispersity") > 20
    trials = {t.effect: t for t in inv.trials}
    assert trials["polydispersity"].chosen and not trials["rolling_law"].chosen
    assert trials["rolling_law"].comparison.lof.chi2 > 5 * trials["polydispersity"].comparison.lof.chi2
    assert added == "polydispersity"
    # issue 11 item 7: after adding it, p > 0.05 and RMS z at least 50 % lower
    assert cmp1.lof.p_value > 0.05
    assert cmp1.lof.rms_z <= 0.5 * cmp0.lof.rms_z                 # measured 0.74 against 1.58
    spread = cmp1.spec.values()["size.relative_spread"]
    truth = json.loads((folder / "truth.json").read_text())["values"]["size.relative_spread"]
    assert abs(spread / truth - 1) < 0.3, spread                  # measured 0.223 against 0.2
    assert inv.stopped_because.startswith("the lack-of-fit test passes")
    h = inv.history()
    assert h.dem_runs.iloc[-1] == len(json.loads((folder / "keys.json").read_text()))


def test_a_fit_on_the_dem_says_where_to_measure_next_and_what_no_test_here_would_see(tmp_path):
    """docs/diagnosis/dem_wall_friction/next_test/README.md, made 25 Dec 2026 on numba: a
    smoother wall (soil–steel mu_s 0.3) hidden in the lifted cylinder at d = 10 mm.  Measured:
    the model fits (chi2 2.48 on 4 dof); with --next-tests the soil–steel mu_s is seen above
    its noise at none of the six candidates at 10 mm (so no test is offered for it), the
    wall's rolling friction at the 120 mm cylinder (4.6 standard errors), the soil–steel
    cohesion at the funnel (9.0); the three suggested points measured, the model still fits
    (chi2 19.2 on 7 dof, p 0.062) and the one candidate left sees nothing."""
    import shutil

    import pandas as pd

    folder = ROOT / "docs" / "diagnosis" / "dem_wall_friction" / "next_test"
    shutil.copy(folder / "runs.sqlite", tmp_path / "runs.sqlite")
    mod = _dem_case()
    inv = mod.main("wall_friction", tmp_path / "first", "serial", None, tmp_path / "runs.sqlite", 1,
                   replay=folder / "first", next_tests=True)
    cmp0, diag0, _ = inv.steps[0]
    assert len(inv.steps) == 1 and cmp0.lof.p_value > 0.05 and diag0.nothing_missing
    t = diag0.next_tests.set_index("parameter")
    assert t.loc["soil_wall.friction", "candidates_seen"] == 0 and t.loc["soil_wall.friction", "best_test"] == ""
    assert "wall_friction" in diag0.next_test_points          # through its rolling-friction row
    assert t.loc["soil_wall.rolling_friction", "best_test"] == "LiftedCylinder d=10 mm Dc=120 mm: angle_fit_deg"
    assert t.loc["soil_wall.cohesion_energy_density", "best_test"] == "FunnelRepose d=10 mm: angle_fit_deg"
    assert t.loc["soil_wall.cohesion_energy_density", "size_is"] == "largest missed"
    shipped = pd.read_csv(folder / "first" / "step0" / "diagnose" / "next_tests.csv")
    assert np.allclose(shipped.separation, diag0.next_tests.separation, equal_nan=True)
    # the suggested points, measured by the same laboratory: the loop on nine points
    inv2 = mod.main("wall_friction", tmp_path / "next", "serial", None, tmp_path / "runs.sqlite", 1,
                    replay=folder / "measured_next", next_tests=True, add_next=folder / "first")
    cmp1, diag1, _ = inv2.steps[0]
    assert len(cmp1.measurements) == len(cmp0.measurements) + len(diag0.next_measurements())
    assert 0.05 < cmp1.lof.p_value < 0.1 and cmp1.lof.chi2 > 5 * cmp0.lof.chi2
    assert (diag1.next_tests.candidates_seen == 0).all()
    assert inv2.history().dem_runs.iloc[-1] == len(json.loads((folder / "measured_next" / "keys.json").read_text()))
