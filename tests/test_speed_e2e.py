"""The run driver's time split (SimulationResult.info["time_split_s"]) and ``refdem speed-e2e``.

No assertion on speed: the checks are that the split's parts are disjoint pieces of the run
(they add up to no more than the run's wall time, and with "other" to nearly all of it), that
the particle-step count is exact where it is known in closed form, and that the command writes
every column of its table.
"""
import json

import pytest

import refdem
from refdem.app import speed_e2e
from refdem.app.cli import main as cli
from refdem.driver import FORCE_LOOP, TIME_SPLIT_KEYS
from refdem.simulation import Particles, StopRule

#: a tiny stand-in for a whole experiment: the lifted cylinder at d = 10 mm in a 50 mm
#: cylinder (about 20 particles), every phase cut to 0.1 s of simulated time
TINY = dict(experiment="lifted-cylinder", particle_diameter=0.010, cylinder_diameter=0.05, max_time=0.1)


def _tiny_result(backend):
    ex, _ = speed_e2e.make_experiment(TINY["experiment"], TINY["particle_diameter"], TINY["cylinder_diameter"])
    be = refdem.get_backend(backend)
    if hasattr(be, "set_workers"):
        be.set_workers(1)
    return be.run(speed_e2e._simulation(ex, be, 1, TINY["max_time"]), seed=1)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_time_split_covers_the_run(backend):
    if backend not in refdem.list_backends():
        pytest.skip(f"{backend} not installed")
    if backend == "numba":
        _tiny_result(backend)   # the first numba run of a process compiles (outside the driver)
    res = _tiny_result(backend)
    split = res.info["time_split_s"]
    assert tuple(split) == TIME_SPLIT_KEYS
    assert all(v >= 0.0 for v in split.values())
    # the scene inserts, removes and checks for rest: each part of the loop took some time
    assert all(split[k] > 0.0 for k in FORCE_LOOP + ("insert", "remove", "stop_checks"))
    total = sum(split.values())
    # disjoint intervals inside the run: never more than its wall time; what is left out is
    # the engine's construction (measured: numpy 0.05–0.6 % of its 0.9–1.0 s run, numba
    # 0.6–1.7 % of its 0.06–0.09 s run, warm, on a loaded 2-core machine)
    assert total <= res.wall_time
    assert total == pytest.approx(res.wall_time, rel=0.1)
    assert res.info["time_outside_split_s"] == pytest.approx(res.wall_time - total, abs=1e-12)


def test_particle_steps_of_a_fixed_count_is_count_times_steps():
    """With no insertion or removal the particles summed over the steps are N × steps."""
    props = refdem.PairProperties(restitution=0.3, friction=0.5, rolling_friction=0.2)
    soil, steel = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
    x = [[0.0, 0.0, 0.02], [0.03, 0.0, 0.02], [0.0, 0.03, 0.02]]
    sim = refdem.Simulation(
        materials=[soil, steel], pairs={(soil.name, steel.name): props, (soil.name, soil.name): props},
        model=refdem.ContactModel(), particles=Particles(x=x, radius=0.004, material=soil.name),
        walls=[refdem.Plane(material=steel, name="floor")], stop=StopRule(max_time=0.01))
    res = refdem.get_backend("numpy").run(sim, seed=0)
    assert res.steps > 0
    assert res.info["particle_steps"] == 3 * res.steps


def test_cli_writes_the_table_as_json(tmp_path, capsys):
    if "numba" not in refdem.list_backends():
        pytest.skip("numba not installed")
    out = tmp_path / "e2e.json"
    argv = ["speed-e2e", "--experiment", TINY["experiment"], "--particle-diameter", str(TINY["particle_diameter"]),
            "--cylinder-diameter", str(TINY["cylinder_diameter"]), "--max-time", "0.05",
            "--backends", "numba,numpy", "--versus", "numpy", "--quiet", "--json", str(out)]
    assert cli(argv) == 0
    data = json.loads(out.read_text())
    assert data["command"] == "refdem " + " ".join(argv)
    assert data["machine"]["cpus"] >= 1
    rows = data["rows"]
    assert [r["backend"] for r in rows] == ["numba", "numpy"]
    for r in rows:
        for key, _, _ in speed_e2e.COLUMNS:
            assert r[key] is not None, key
        assert 0.0 <= r["outside"] <= 1.0
        assert r["wall_s"] >= r["run_s"] > 0.0
        assert r["particles"] > 0 and r["particle_steps"] > r["steps"]
    numba, numpy = rows
    assert numpy["vs"] == 1.0
    assert numba["vs"] == pytest.approx(numpy["wall_s"] / numba["wall_s"], rel=1e-12)
    # both engines ran the same scene from the same seed: the same steps and particles
    assert numba["steps"] == numpy["steps"] and numba["particles"] == numpy["particles"]
    printed = capsys.readouterr().out
    assert "10^6 particle-steps/s" in printed and "outside force loop" in printed


def test_unknown_experiment_is_refused():
    with pytest.raises(refdem.InvalidParameterError, match="valid: funnel, lifted-cylinder, drum"):
        speed_e2e.make_experiment("hopper", 0.006)


def test_liggghts_timing_is_read_from_its_log():
    """The timing lines of LIGGGHTS 3.8's log (the format Finish::end prints), summed over runs."""
    from refdem_liggghts.backend import parse_timing

    run = ("Loop time of {loop} on 1 procs for 308 steps with 9 atoms, finish time Tue Dec 15 2026\n\n\n"
           "Pair  time (%) = {pair} (0.17)\nNeigh time (%) = 0.25 (3.7)\nComm  time (%) = 0.125 (0.1)\n"
           "Outpt time (%) = 0.0625 (0.1)\nOther time (%) = 1.5 (95.9)\n\nNlocal:    9 ave 9 max 9 min\n")
    got = parse_timing(run.format(loop=2.5, pair=0.5) + run.format(loop=1.0, pair=0.25))
    assert got == {"loop": 3.5, "pair": 0.75, "neigh": 0.5, "comm": 0.25, "output": 0.125, "other": 3.0}


def test_liggghts_split_and_its_own_timing():
    """A piece engine: refdem's split (inside LIGGGHTS, the driver, files, the rest) covers the
    run, and LIGGGHTS's breakdown adds up to its loop time, which lies inside the engine's time."""
    from refdem_liggghts import backend as lb

    if lb.find_binary() is None:
        pytest.skip("LIGGGHTS not installed here")
    from refdem.experiments import BinaryImpact

    sim = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0, target="wall",
                       model=refdem.ContactModel.liggghts()).simulation()
    sim.record.contacts = False
    res = refdem.get_backend("liggghts").run(sim, seed=0)
    split, own = res.info["time_split_s"], res.info["liggghts_timing_s"]
    assert set(split) == {"engine", "driver", "files", "other"}
    assert all(v >= 0.0 for v in split.values())
    # "other" is the backend's remainder, so only the time outside its _run is left out
    # (measured 0.01–0.02 %); the check is that no part is counted twice
    assert sum(split.values()) <= res.wall_time
    assert sum(split.values()) == pytest.approx(res.wall_time, rel=0.01)
    assert 0.0 < own["loop"] <= split["engine"]
    # the five parts are LIGGGHTS's own split of its loop time (printed to 6 digits)
    parts = own["pair"] + own["neigh"] + own["comm"] + own["output"] + own["other"]
    assert parts == pytest.approx(own["loop"], rel=1e-3)
    assert res.info["particle_steps"] == 1 * res.steps   # one sphere, no insertion


def test_bench_reports_the_fastest_of_its_repeats(tmp_path):
    """``refdem bench --repeats N`` times one settled bed N times and reports the fastest; every
    repeat's time is kept in the JSON.  Checked on a 256-sphere bed on the NumPy reference: the
    record's wall time is the least of its repeats, its particle-step rate is n × steps over that
    time (steps exact: the stop rule's max_steps), and a bad count is refused by name."""
    from refdem.app.bench import run_bed

    out = tmp_path / "b.json"
    assert cli(["bench", "--backends", "numpy", "--particles", "256", "--steps", "5",
                "--repeats", "3", "--json", str(out)]) == 0
    (rec,) = json.loads(out.read_text())
    assert rec["repeats"] == 3 and len(rec["repeat_wall_s"]) == 3
    assert rec["wall_s"] == min(rec["repeat_wall_s"])
    assert rec["steps"] == 5
    assert rec["particle_steps_per_s"] == pytest.approx(256 * 5 / rec["wall_s"], rel=1e-12)
    with pytest.raises(ValueError, match="repeats must be >= 1"):
        run_bed("numpy", 256, steps=5, settle_steps=0, repeats=0)
    with pytest.raises(SystemExit):                       # refused by the parser, by name
        cli(["bench", "--backends", "numpy", "--repeats", "0"])


def test_bench_picks_by_loop_time_only_when_every_repeat_tells_one():
    """An external program's repeats are ranked by its own loop time (what the bench
    compares), the others by wall time; a mixture is ranked by wall time, not one repeat's
    loop time against another's wall time."""
    from refdem.app.bench import fastest

    liggghts = [(9.0, 2.0, "a"), (8.0, 2.5, "b"), (9.5, 1.5, "c")]
    assert fastest(liggghts)[2] == "c"                     # the least loop time, not wall
    assert fastest([(3.0, None, "a"), (2.0, None, "b")])[2] == "b"
    assert fastest([(3.0, 0.5, "a"), (2.0, None, "b")])[2] == "b"
