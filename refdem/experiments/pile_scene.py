"""A pile poured onto a disc: the scene of the demonstration and of ``tests/test_pile.py``.

``n_particles`` black-soil spheres (paper Table 1, the pair properties of the paper's optimum,
:mod:`refdem.paper`) fall from a cylinder onto a steel disc and come to rest; a plain
:class:`~refdem.Simulation`, not an experiment (it measures nothing by itself).
"""
from __future__ import annotations

import math

import numpy as np

from refdem import paper
from refdem.contact.model import ContactModel
from refdem.materials import BLACK_SOIL, STAINLESS_STEEL
from refdem.regions import CylinderRegion
from refdem.simulation import Insertion, Removal, Simulation, StopRule


def pile_simulation(n_particles: int = 2000, radius: float = 0.003, disc_radius: float = 0.15,
                    model: ContactModel | None = None, max_time: float = 3.0,
                    rest_energy: float = 1e-10) -> Simulation:
    """``n_particles`` black-soil spheres poured onto a steel disc from a cylinder above it.

    Particles fall from 2–12 cm above the disc onto its centre; any that roll off its edge
    (z below the disc) are removed.  The run ends when the mean kinetic energy per particle stays below
    ``rest_energy`` (J) — for 3 mm soil spheres 1e-10 J is an rms speed of about 1 mm/s.
    """
    from refdem.walls import Disc

    soil, steel = BLACK_SOIL, STAINLESS_STEEL
    r_in = 0.025
    insert = Insertion(region=CylinderRegion(center=(0, 0), radius=r_in, z_lo=0.02, z_hi=0.12),
                       radius=radius, material=soil.name, rate=n_particles / 0.5, total=n_particles,
                       velocity=(0.0, 0.0, -1.0))
    keep = CylinderRegion(center=(0, 0), radius=3 * disc_radius, z_lo=-radius, z_hi=1.0)
    return Simulation(
        materials=[soil, steel],
        pairs={(soil.name, soil.name): paper.SOIL_SOIL, (soil.name, steel.name): paper.SOIL_STEEL},
        model=model or ContactModel(rolling="cdt"),
        walls=[Disc(steel, center=(0, 0, 0), radius=disc_radius, name="disc")],
        insertions=[insert], removals=[Removal(keep=keep, every=50)],
        dt_fraction=paper.DT_FRACTION,  # the paper's 22 % of the Rayleigh time (§2.4)
        stop=StopRule(max_time=max_time, at_rest=True, kinetic_energy_per_particle=rest_energy,
                      min_time=0.5, check_every=100, rest_checks=3),
        description=f"{n_particles} soil spheres R={radius} m poured onto a disc R={disc_radius} m")


def pile_profile(result, bins: int = 13):
    """Heights of the pile against distance from the axis (max z + R per radial bin)."""
    x = result.final["x"]
    r = np.hypot(x[:, 0], x[:, 1])
    top = x[:, 2] + result.final["radius"]
    edges = np.linspace(0, r.max() + 1e-12, bins + 1)
    k = np.clip(np.digitize(r, edges) - 1, 0, bins - 1)
    h = np.array([top[k == b].max() if np.any(k == b) else math.nan for b in range(bins)])
    return 0.5 * (edges[1:] + edges[:-1]), h
