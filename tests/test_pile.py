"""A pile of >= 2,000 spheres poured onto a disc comes to rest, and is reproducible."""
import numpy as np
import pytest

import refdem
from conftest import require
from refdem.experiments.pile_scene import pile_simulation

N = 2000
REST = 1e-10  # J per particle, translational: an rms speed of ~1 mm/s for 3 mm soil spheres


@pytest.fixture(scope="module")
def piles():
    out = {}

    def run(backend, seed):
        if (backend, seed) not in out:
            sim = pile_simulation(N, rest_energy=REST)
            require(backend, sim)
            sim.record = refdem.Record(energy_every=200)
            out[(backend, seed)] = refdem.get_backend(backend).run(sim, seed=seed)
        return out[(backend, seed)]

    return run


def test_pile_comes_to_rest(backend, piles):
    res = piles(backend, 1)
    assert res.inserted == N
    assert res.stop_reason == "at_rest", f"not at rest after {res.time:.2f} s"
    final = res.final
    kt = 0.5 * np.sum(final["mass"] * np.sum(final["v"] ** 2, axis=1)) / len(final["mass"])
    assert kt < REST
    assert np.all(np.isfinite(final["x"])) and np.all(np.isfinite(final["v"]))
    # nothing went through the disc: every particle rests on or above it
    assert np.all(final["x"][:, 2] > 0.5 * final["radius"])
    assert len(final["x"]) >= 0.98 * N  # a few may roll off the edge
    # a pile, not a monolayer: the top is several diameters high
    assert final["x"][:, 2].max() > 5 * 2 * final["radius"].max()


def test_same_seed_same_numbers(backend, piles):
    a = piles(backend, 1)
    sim = pile_simulation(N, rest_energy=REST)
    sim.record = refdem.Record(energy_every=200)
    b = refdem.get_backend(backend).run(sim, seed=1)
    assert a.steps == b.steps
    np.testing.assert_array_equal(a.final["ids"], b.final["ids"])
    np.testing.assert_array_equal(a.final["x"], b.final["x"])
    np.testing.assert_array_equal(a.final["v"], b.final["v"])


def test_other_seed_other_pile(backend, piles):
    """The seed really drives the insertion (else the test above would prove nothing)."""
    sim = pile_simulation(200, rest_energy=REST, max_time=0.2)
    require(backend, sim)
    r1 = refdem.get_backend(backend).run(sim, seed=1)
    r2 = refdem.get_backend(backend).run(pile_simulation(200, rest_energy=REST, max_time=0.2), seed=2)
    assert not np.array_equal(r1.final["x"][:50], r2.final["x"][:50])
