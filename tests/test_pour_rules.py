"""Insertion, removal and the stop rules on every backend: the bookkeeping a pour needs.

Each backend applies the rules shared in :mod:`refdem.simulation` (``Insertion``,
``OverflowMonitor``, ``Removal``, ``StopRule``); these tests check what must hold whatever
the solver: counts add up, the pile comes to rest, generation stops once the heap overflows,
and nothing is left outside the region particles are kept in.
"""
import math

import numpy as np
import pytest

import refdem
from conftest import require
from refdem.regions import Box, CylinderRegion
from refdem.simulation import Insertion, Removal

R = 0.004  # m
SOIL, STEEL = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
PROPS = refdem.PairProperties(restitution=0.3, friction=0.6, rolling_friction=0.2)


def _rest_energy():
    m = 4.0 / 3.0 * math.pi * R**3 * SOIL.density
    return 0.5 * m * (0.01 * math.sqrt(9.81 * 2 * R)) ** 2


def _sim(model, walls, insertion, removals=(), max_time=3.0):
    return refdem.Simulation(
        materials=[SOIL, STEEL], pairs={(SOIL.name, SOIL.name): PROPS, (SOIL.name, STEEL.name): PROPS},
        model=model, walls=walls, insertions=[insertion], removals=list(removals), dt_fraction=0.22,
        stop=refdem.StopRule(max_time=max_time, at_rest=True, kinetic_energy_per_particle=_rest_energy(),
                             min_time=0.2, check_every=200, rest_checks=3),
        skin=0.3 * R)


def test_a_boxed_pour_inserts_all_and_comes_to_rest(backend, model_for):
    half = 0.03
    walls = [w for w in refdem.box_walls(STEEL, (-half, -half, 0.0), (half, half, 0.3)) if w.name != "box_hi2"]
    ins = Insertion(region=Box((-half, -half, 0.05), (half, half, 0.09)), radius=R, material=SOIL.name,
                    rate=400.0, total=40, velocity=(0.0, 0.0, -0.5))
    sim = _sim(model_for(rolling="cdt"), walls, ins)
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=3)
    assert res.inserted == 40 and res.removed == 0
    assert res.final["x"].shape[0] == 40
    assert res.stop_reason == "at_rest", res.stop_reason
    v2 = np.sum(res.final["v"] ** 2, axis=1)
    ke = 0.5 * float(np.sum(res.final["mass"] * v2)) / 40
    assert ke < _rest_energy()
    assert np.all(np.abs(res.final["x"][:, :2]) < half) and np.all(res.final["x"][:, 2] > 0)


def test_a_small_sump_overflows_and_stops_generation(backend, model_for):
    disc = refdem.Disc(STEEL, center=(0, 0, 0), radius=0.012, name="sump")
    ins = Insertion(region=CylinderRegion((0, 0), 0.008, 0.05, 0.07), radius=R, material=SOIL.name,
                    rate=200.0, velocity=(0.0, 0.0, -0.3), stop_on_overflow=True, overflow_window=0.3,
                    overflow_fraction=0.8, overflow_min_inserted=20)
    keep = CylinderRegion((0, 0), 0.05, -0.01, 0.2)
    sim = _sim(model_for(rolling="cdt"), [disc], ins, removals=[Removal(keep=keep, every=20)], max_time=4.0)
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=5)
    t_stop = res.info["insertion_finished_at"][0]
    # stopped by the overflow, before the run ended (t_stop < 4.0 = max_time could not fail)
    assert t_stop is not None and t_stop < res.time, "generation never stopped"
    assert res.inserted >= 20 and res.removed > 0
    assert res.inserted == res.removed + res.final["x"].shape[0]
    assert np.all(keep.contains(res.final["x"]))
    # generation stopped at the overflow: roughly rate × time, not the whole run's worth
    assert res.inserted <= 200.0 * t_stop + 2
    assert res.stop_reason == "at_rest", res.stop_reason
