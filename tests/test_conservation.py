"""Conservation laws: energy of an elastic frictionless gas, momentum without walls."""
import numpy as np
import pytest

import refdem
from conftest import require

GLASS = refdem.Material("glass", density=2800.0, youngs_modulus=4.8e10, poisson_ratio=0.20)


def _gas(n, box, radius, rng, speed):
    """n non-overlapping spheres at random in a cube of side ``box``, random velocities."""
    pts = []
    for _ in range(200 * n):  # bounded: random placement jams near 38 % packing
        if len(pts) == n:
            break
        p = rng.uniform(radius * 1.01, box - radius * 1.01, 3)
        if all(np.linalg.norm(p - q) > 2.02 * radius for q in pts):
            pts.append(p)
    assert len(pts) == n, "box too small for random placement"
    v = rng.normal(size=(n, 3)) * speed
    return np.array(pts), v - v.mean(axis=0)


def test_elastic_gas_in_a_box_conserves_energy(backend):
    """>= 200 frictionless e = 1 spheres in a closed box: kinetic + Hertz elastic energy is
    constant within 1e-4 (relative) over 10^4 steps of velocity Verlet."""
    rng = np.random.default_rng(7)
    R, box = 1e-3, 0.02
    x, v = _gas(220, box, R, rng, speed=1.0)
    sim = refdem.Simulation(
        materials=[GLASS], pairs={("glass", "glass"): refdem.PairProperties(restitution=1.0, friction=0.0)},
        model=refdem.ContactModel(tangential="none", damping="none"),
        particles=refdem.Particles(x=x, radius=R, material="glass", v=v),
        walls=refdem.box_walls(GLASS, (0, 0, 0), (box, box, box)), gravity=(0, 0, 0),
        dt_fraction=0.1, record=refdem.Record(energy_every=100))
    sim.stop = refdem.StopRule(max_time=10_000.5 * sim.dt)
    require(backend, sim)
    res = refdem.get_backend(backend).run(sim, seed=0)
    assert res.steps == 10_000
    e = res.energy
    total = e["kinetic_translational"] + e["kinetic_rotational"] + e["elastic"]
    drift = np.max(np.abs(total - total[0])) / total[0]
    print(f"\nrelative energy excursion over 10^4 steps: {drift:.2e}")
    assert drift < 1e-4  # measured 7.05e-6 (numpy, numba; liggghts lacks damping "none")
    assert e["elastic"].max() > 0  # there were collisions to test


def test_free_cluster_conserves_momentum(backend, model_for):
    """Without walls or gravity, with friction, damping and rolling resistance acting, total
    linear and angular momentum (orbital + spin) are conserved to round-off: every contact
    force and torque acts equal and opposite, about the contact point."""
    rng = np.random.default_rng(3)
    R, box = 1e-3, 0.016
    x, v = _gas(200, box, R, rng, speed=0.5)
    w = rng.normal(size=(200, 3)) * 50.0
    sim = refdem.Simulation(
        materials=[GLASS],
        pairs={("glass", "glass"): refdem.PairProperties(restitution=0.7, friction=0.5, rolling_friction=0.1)},
        model=model_for(rolling="cdt"),
        particles=refdem.Particles(x=x, radius=R, material="glass", v=v, omega=w),
        gravity=(0, 0, 0), dt_fraction=0.2)
    sim.stop = refdem.StopRule(max_time=2000.5 * sim.dt)
    res = refdem.get_backend(backend).run(sim, seed=0)
    m = 4 / 3 * np.pi * R**3 * GLASS.density
    I = 0.4 * m * R**2

    def momenta(x, v, w):
        return m * v.sum(axis=0), (m * np.cross(x, v)).sum(axis=0) + I * w.sum(axis=0)

    p0, L0 = momenta(x, v, w)
    p1, L1 = momenta(res.final["x"], res.final["v"], res.final["omega"])
    p_scale = m * np.abs(v).sum()
    L_scale = m * np.abs(np.cross(x, v)).sum() + I * np.abs(w).sum()
    # round-off of 2000 steps of 200 particles: measured 2.4e-17 (numpy, numba), 1.2e-17
    # (liggghts) of p_scale; 2.0e-15 (numpy, numba), 2.1e-15 (liggghts) of L_scale
    assert np.max(np.abs(p1 - p0)) < 3e-16 * p_scale
    assert np.max(np.abs(L1 - L0)) < 3e-14 * L_scale
    # and the test is not vacuous: contacts did change the velocities
    assert np.max(np.abs(res.final["v"] - v)) > 1e-3
