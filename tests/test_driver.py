"""The run driver (refdem.driver): phases, their stop rules and their times, on every backend."""
import math

import numpy as np
import pytest

import refdem
from refdem.simulation import Particles, Phase, StopRule
from tests.conftest import require

SOIL, STEEL = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
R = 0.004


def _drop(model, stop, phases=(), z0=0.02):
    """One sphere dropped onto a plane: free fall, impact, then rest (with friction and
    rolling resistance it settles)."""
    props = refdem.PairProperties(restitution=0.3, friction=0.5, rolling_friction=0.2)
    return refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, STEEL.name): props, (SOIL.name, SOIL.name): props},
        model=model, particles=Particles(x=[[0.0, 0.0, z0]], radius=R, material=SOIL.name),
        walls=[refdem.Plane(material=STEEL, name="floor")], stop=stop, phases=list(phases))


def test_phases_run_in_order_with_their_own_durations(backend, model_for):
    """Phase 0 ends at its max_time, phase 1 runs its own max_time from there: the total time is
    the sum (to one step), and each phase's record says how it ended."""
    sim = _drop(model_for(rolling="cdt"), StopRule(max_time=0.02),
                [Phase(StopRule(max_time=0.03), name="second")])
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=0)
    phases = res.info["phases"]
    assert [p["name"] for p in phases] == ["main", "second"]
    assert [p["reason"] for p in phases] == ["max_time", "max_time"]
    assert phases[0]["end_time"] == pytest.approx(0.02, abs=sim.dt)
    assert phases[1]["start_time"] == phases[0]["end_time"]
    assert res.time == pytest.approx(0.05, abs=2 * sim.dt)
    assert res.steps == sum(p["steps"] for p in phases)


def test_a_phase_after_rest_starts_where_the_first_ended(backend, model_for):
    """Phase 0 stops when the sphere rests on the floor; phase 1 (max_steps) continues from that
    state, so the sphere stays on the floor: its height is R minus the static Hertz overlap."""
    stop = StopRule(max_time=2.0, at_rest=True, kinetic_energy_per_particle=1e-12, check_every=50)
    sim = _drop(model_for(rolling="cdt"), stop, [Phase(StopRule(max_time=1.0, max_steps=100), name="hold")])
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=0)
    first, second = res.info["phases"]
    assert first["reason"] == "at_rest" and first["end_time"] < 2.0
    assert second["reason"] == "max_steps" and second["steps"] == 100
    z = res.final["x"][0, 2]
    # static Hertz overlap under the sphere's weight: δ = (3 m g / (4 E* √R))^{2/3}
    m = 4 / 3 * math.pi * R**3 * SOIL.density
    E_star = 1.0 / ((1 - SOIL.poisson_ratio**2) / SOIL.E + (1 - STEEL.poisson_ratio**2) / STEEL.E)
    delta = (3 * m * 9.81 / (4 * E_star * math.sqrt(R))) ** (2 / 3)
    assert z == pytest.approx(R - delta, abs=0.05 * delta)


def test_a_phase_moving_an_unknown_wall_is_refused():
    with pytest.raises(refdem.InvalidParameterError, match="walls are named"):
        _drop(refdem.ContactModel(), StopRule(max_time=0.01),
              [Phase(StopRule(max_time=0.01), motions={"lid": object()})])


def test_phase_needs_a_stop_rule():
    with pytest.raises(refdem.InvalidParameterError, match="StopRule"):
        Phase(stop=1.0)


def test_same_seed_same_insertions_on_the_reference():
    """The driver owns the random generator: the same seed gives the same particles."""
    from refdem.regions import Box

    def sim():
        s = _drop(refdem.ContactModel(), StopRule(max_time=0.05))
        s.insertions = [refdem.Insertion(region=Box((-0.02, -0.02, 0.01), (0.02, 0.02, 0.03)), radius=R,
                                         material=SOIL.name, rate=2000.0)]
        return s

    a = refdem.get_backend("numpy").run(sim(), seed=3).final["x"]
    b = refdem.get_backend("numpy").run(sim(), seed=3).final["x"]
    c = refdem.get_backend("numpy").run(sim(), seed=4).final["x"]
    assert a.shape[0] > 10
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_a_phase_switches_a_wall_motion_on_and_the_wall_keeps_where_it_went(backend, model_for):
    """"Lift once at rest": phase 0 lets the sphere settle on the floor; phase 1 moves the floor
    up at V for T (times relative to the phase start) and then holds it; phase 2 settles again.
    The sphere ends V·T higher than it rested — the floor kept its displacement when its motion
    stopped, and the next phase's wall is where the last one left it."""
    from refdem.kinematics import WallMotion

    V, T = 0.05, 0.1
    rest = StopRule(max_time=2.0, at_rest=True, kinetic_energy_per_particle=1e-12, check_every=50)
    first = _drop(model_for(rolling="cdt"), rest)
    require(backend, first)
    z_rest = refdem.get_backend(backend).run(first, seed=0).final["x"][0, 2]
    sim = _drop(model_for(rolling="cdt"), rest,
                [Phase(StopRule(max_time=0.15), {"floor": WallMotion(velocity=(0, 0, V), start=0.0, stop=T)},
                       name="lift"),
                 Phase(rest, name="settle")])
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=0)
    assert [p["reason"] for p in res.info["phases"]] == ["at_rest", "max_time", "at_rest"]
    # measured 5.9e-9 relative on the reference; LIGGGHTS moves meshes by whole steps and starts
    # and stops the motion at piece edges, so its lift may be off by one step, V·dt
    tol = 6e-8 + (sim.dt / T if backend == "liggghts" else 0.0)
    assert res.final["x"][0, 2] - z_rest == pytest.approx(V * T, rel=tol)
