"""Time-step helpers.

The Rayleigh time is the time a Rayleigh surface wave takes to cross a particle; explicit
DEM integrators stay accurate when Δt is a fraction of it (Li, Xu & Thornton 2005, Powder
Technol. 160:219; the paper uses 22 %, LIGGGHTS checks the same expression):

    T_R = π R √(ρ/G) / (0.1631 ν + 0.8766)

For a single impact the Hertz contact duration (:func:`refdem.analytic.hertz_impact`) tells
how finely a step resolves the collision.
"""
from __future__ import annotations

from refdem import analytic
from refdem.materials import Material


class TimeStepWarning(RuntimeWarning):
    """The time step is a large fraction of the Rayleigh time."""


def rayleigh_time(radius: float, material: Material) -> float:
    """Rayleigh time T_R of a sphere of ``radius`` (m) of ``material``, s."""
    return analytic.rayleigh_time(radius, material.density, material.shear_modulus,
                                  material.poisson_ratio)
