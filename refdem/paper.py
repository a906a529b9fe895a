"""The paper's values, defined once.

The paper: "Optimal Discrete Element Parameters for Black Soil Based on Multi-Objective
Total Evaluation Normalized-Response Surface Method" (journal article; the text copy the
project holds is shared/paper/000_12c4859ff08eed04.txt, which gives neither authors nor DOI).
Every number here carries the section or table it is read from; everything else in refdem
that needs one of them imports it from here.  The intrinsic material constants (Table 1) are
:data:`refdem.materials.BLACK_SOIL` and :data:`refdem.materials.STAINLESS_STEEL`, re-exported.
"""
from __future__ import annotations

from refdem.materials import BLACK_SOIL, STAINLESS_STEEL, PairProperties

# §3.1 (after the Plackett–Burman screening): the parameters without significant effect are
# fixed at values taken from the paper's refs. 25–26
SOIL_SOIL_RESTITUTION = 0.6
SOIL_STEEL_RESTITUTION = 0.38
SOIL_STEEL_STATIC_FRICTION = 0.8

# §3.3.3 and §4 conclusion (2): the optimum of the response-surface calibration
SOIL_SOIL_STATIC_FRICTION = 1.045    # factor B
SOIL_SOIL_ROLLING_FRICTION = 0.464   # factor C
SOIL_STEEL_ROLLING_FRICTION = 0.215  # factor F

#: §3.3.3: the target angle of repose of the optimisation (physical test), degrees
TARGET_ANGLE_DEG = 36.95

#: §2.4: particle generation rates of the funnel test, particles/s, by diameter in mm
GENERATION_RATES = {0.75: 50_000.0, 2.0: 10_000.0, 4.0: 10_000.0, 6.0: 5_000.0, 8.0: 1_000.0, 10.0: 40.0}

#: §2.1(3), §2.4: the funnel test's geometry, m (sump diameter, funnel outlet, drop height)
DISC_DIAMETER = 0.130
OUTLET_DIAMETER = 0.050
DROP_HEIGHT = 0.100

#: §2.4: the time step as a fraction of the Rayleigh time
DT_FRACTION = 0.22


def soil_soil_properties(friction: float = SOIL_SOIL_STATIC_FRICTION,
                         rolling_friction: float = SOIL_SOIL_ROLLING_FRICTION) -> PairProperties:
    """Black soil–black soil: restitution of §3.1, frictions at the §3.3.3 optimum unless given."""
    return PairProperties(restitution=SOIL_SOIL_RESTITUTION, friction=friction,
                          rolling_friction=rolling_friction)


def soil_steel_properties(rolling_friction: float = SOIL_STEEL_ROLLING_FRICTION) -> PairProperties:
    """Black soil–stainless steel: restitution and sliding friction of §3.1, rolling friction at
    the §3.3.3 optimum unless given."""
    return PairProperties(restitution=SOIL_STEEL_RESTITUTION, friction=SOIL_STEEL_STATIC_FRICTION,
                          rolling_friction=rolling_friction)


#: the optimum pair properties (§3.1 + §3.3.3)
SOIL_SOIL = soil_soil_properties()
SOIL_STEEL = soil_steel_properties()

__all__ = ["BLACK_SOIL", "STAINLESS_STEEL", "SOIL_SOIL", "SOIL_STEEL", "soil_soil_properties",
           "soil_steel_properties", "GENERATION_RATES", "TARGET_ANGLE_DEG", "DT_FRACTION",
           "DISC_DIAMETER", "OUTLET_DIAMETER", "DROP_HEIGHT", "SOIL_SOIL_RESTITUTION",
           "SOIL_STEEL_RESTITUTION", "SOIL_STEEL_STATIC_FRICTION", "SOIL_SOIL_STATIC_FRICTION",
           "SOIL_SOIL_ROLLING_FRICTION", "SOIL_STEEL_ROLLING_FRICTION"]
