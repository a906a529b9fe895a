"""The funnel angle-of-repose test of the paper (§2.1(3), §2.4, Fig. 4).

Geometry, with z up and the sump's top face at z = 0:

* sump: a steel disc of diameter ``disc_diameter`` (paper: 130 mm); the pile sits on it
  and the excess rolls off its edge, where particles are removed;
* funnel: a steel truncated cone whose outlet (inner diameter ``outlet_diameter``, paper:
  50 mm) is ``drop_height`` above the sump (paper: 100 mm).  The paper gives neither the
  funnel's upper diameter nor its cone angle: they are parameters here, defaulting to
  ``upper_diameter`` = 150 mm and a wall at ``funnel_half_angle_deg`` = 30° from the
  vertical (a 60° funnel, the usual laboratory shape), which make the cone 86.6 mm tall;
* particles are generated in a cylinder above the funnel at ``rate`` particles per second,
  falling in at 0.5 m/s.  The default is the paper's rate for the size (§2.4: 0.75 mm
  50,000/s, 2 mm and 4 mm 10,000/s, 6 mm 5,000/s, 8 mm 1,000/s, 10 mm 40/s), but at most
  half of what the outlet can discharge (Beverloo et al. 1961, W = 0.58 ρ_b √g (D − 1.5 d)^{5/2},
  bulk density ρ_b = 0.6 ρ): faster, the funnel fills and the pour becomes a discharge of a
  full funnel, a different test (and, with thousands of particles held in the funnel, a far
  slower simulation).  At 4–8 mm this lowers the paper's rate (6 mm: 5,000/s → 1,640/s),
  at 10 mm it does not.

Generation stops when the sump overflows: over the last ``overflow_window`` seconds (default
the time to generate 300 particles, at least 1 s) at least ``overflow_fraction`` (default
80 %) as many particles fell off the disc as were generated.  The early phase can look the same over a
short window: at 10 mm, particles landing on the bare steel disc bounce and roll off (up to
80 % of them over 100 particles) while the first layer forms; while the pile then grows,
more stay; a long window averages over both.  So the test is made only once enough particles have been generated
to cover the disc with one layer and fill a 40° cone on it (packing 0.6), more than any
pile of the paper holds:
:meth:`FunnelRepose.min_particles`.  The run ends when the pile is at rest: the mean translational kinetic
energy per particle stays below ½ m (0.01 √(g d))² — an rms speed under 1 % of the
free-fall velocity scale √(g d) — for three checks in a row, or at ``max_time``.

Observables (SI; degrees where the name says so):

=========================  =====  ======================================================
angle_height_deg            deg    paper Eq. 1, θ = arctan(2H/D), D = disc diameter
angle_fit_deg               deg    line fit of the free surface over all azimuths
                                   (see :mod:`refdem.experiments.pile_measure`)
pile_height                 m      H: highest particle top above the disc
fit_rms                     m      rms residual of the surface fit
particles_on_disc           1      particles resting on the disc at the end
mass_on_disc                kg
inserted, removed           1      generated; fallen off the disc
physical_time               s      simulated time at the end
insertion_time              s      when generation stopped
steps                       1
wall_time                   s
=========================  =====  ======================================================
"""
from __future__ import annotations

import functools
import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from refdem import paper
from refdem.contact.model import ContactModel
from refdem.experiments.base import Experiment
from refdem.experiments.pile_measure import measure_pile, on_disc
from refdem.materials import BLACK_SOIL, STAINLESS_STEEL, Material, PairProperties
from refdem.regions import CylinderRegion
from refdem.simulation import Insertion, Record, Removal, Simulation, StopRule
from refdem.walls import Cone, Disc

#: particle generation rates of the paper's §2.4, particles/s, by diameter in mm
PAPER_RATES = paper.GENERATION_RATES


@dataclass(frozen=True)
class FunnelRepose(Experiment):
    """Pour monodisperse spheres through a funnel onto a disc; measure the pile's angle.

    Parameters (SI): ``particle_diameter`` (0.75–10 mm in the paper), ``soil_soil`` and
    ``soil_wall`` pair properties (default: the paper's optimum, :mod:`refdem.paper`),
    ``model`` (default Hertz–Mindlin + CDT rolling in the reference's conventions on every
    backend; ``"native"``: in the running backend's), ``material``/``wall_material`` (paper
    Table 1), geometry as in the module docstring, ``rate`` (particles/s; default the paper's
    rate for that size, or 40/s × (10 mm/d)³ otherwise, at most half of Beverloo's discharge
    rate), ``max_time`` (s), ``dt_fraction`` of the Rayleigh time (paper: 0.22),
    ``overflow_window`` (s) and ``overflow_fraction`` of the stop-on-overflow rule,
    ``snapshot_every`` (steps; 0 = none) to keep frames for VTK output.
    """

    particle_diameter: float = 0.010
    _: KW_ONLY
    soil_soil: PairProperties | None = None
    soil_wall: PairProperties | None = None
    model: ContactModel | str | None = None
    material: Material = BLACK_SOIL
    wall_material: Material = STAINLESS_STEEL
    disc_diameter: float = paper.DISC_DIAMETER
    outlet_diameter: float = paper.OUTLET_DIAMETER
    drop_height: float = paper.DROP_HEIGHT
    upper_diameter: float = 0.150
    funnel_half_angle_deg: float = 30.0
    rate: float | None = None
    max_time: float = 60.0
    dt_fraction: float = paper.DT_FRACTION
    overflow_window: float | None = None
    overflow_fraction: float = 0.8
    snapshot_every: int = 0

    MODEL_CHOICES = {"rolling": "cdt"}
    NOT_IN_KEY = ("snapshot_every",)  # frames for pictures; the observables use the final state
    UNITS = {
        "angle_height_deg": "deg", "angle_fit_deg": "deg", "pile_height": "m", "fit_rms": "m",
        "particles_on_disc": "1", "mass_on_disc": "kg", "inserted": "1", "removed": "1",
        "physical_time": "s", "insertion_time": "s", "steps": "1", "wall_time": "s",
    }

    def __post_init__(self) -> None:
        from refdem.errors import InvalidParameterError

        if not (0 < self.particle_diameter < self.outlet_diameter):
            raise InvalidParameterError(
                f"particle_diameter must be > 0 and below the outlet diameter {self.outlet_diameter} m")
        if not (0 < self.funnel_half_angle_deg < 90):
            raise InvalidParameterError("funnel_half_angle_deg must lie in (0, 90)")
        if self.upper_diameter <= self.outlet_diameter:
            raise InvalidParameterError("upper_diameter must exceed outlet_diameter")
        set_ = functools.partial(object.__setattr__, self)
        for name in ("particle_diameter", "disc_diameter", "outlet_diameter", "drop_height",
                     "upper_diameter", "funnel_half_angle_deg", "max_time", "dt_fraction",
                     "overflow_fraction"):
            set_(name, float(getattr(self, name)))
        set_("snapshot_every", int(self.snapshot_every))
        # paper §3.1: the non-significant parameters at their chosen values; μ's at the optimum
        set_("soil_soil", self.soil_soil or paper.soil_soil_properties())
        set_("soil_wall", self.soil_wall or paper.soil_steel_properties())
        if self.rate is None:
            key = round(self.d * 1e3, 2)
            set_("rate", min(PAPER_RATES.get(key, 40.0 * (0.010 / self.d) ** 3), 0.5 * self.discharge_rate()))
        set_("rate", float(self.rate))
        if self.overflow_window is None:
            set_("overflow_window", max(300.0 / self.rate, 1.0))
        set_("overflow_window", float(self.overflow_window))
        super().__post_init__()

    @property
    def d(self) -> float:
        """Particle diameter, m."""
        return self.particle_diameter

    @property
    def half_angle(self) -> float:
        """The funnel wall's angle from the vertical, rad."""
        return math.radians(self.funnel_half_angle_deg)

    # ------------------------------------------------------------------ geometry
    @property
    def funnel_height(self) -> float:
        return 0.5 * (self.upper_diameter - self.outlet_diameter) / math.tan(self.half_angle)

    @property
    def particle_mass(self) -> float:
        return math.pi / 6.0 * self.d**3 * self.material.density

    def discharge_rate(self) -> float:
        """Beverloo's discharge rate of the funnel's outlet, particles/s (see module docstring)."""
        rho_b = 0.6 * self.material.density
        W = 0.58 * rho_b * math.sqrt(9.81) * max(self.outlet_diameter - 1.5 * self.d, 0.0) ** 2.5
        return W / self.particle_mass

    def min_particles(self) -> int:
        """One layer over the disc plus a 40° cone at packing 0.6 (see module docstring)."""
        Rd, r = 0.5 * self.disc_diameter, 0.5 * self.d
        layer = 0.9 * (Rd / r) ** 2
        cone = math.pi * Rd**2 * Rd * math.tan(math.radians(40.0)) / 3.0 * 0.6 / (math.pi / 6 * self.d**3)
        return int(layer + cone)

    def rest_energy(self) -> float:
        """½ m (0.01 √(g d))², J: the at-rest threshold per particle."""
        return 0.5 * self.particle_mass * (0.01 * math.sqrt(9.81 * self.d)) ** 2

    def simulation(self, model=None) -> Simulation:
        R = 0.5 * self.d
        soil, steel = self.material, self.wall_material
        z_out = self.drop_height
        z_top = z_out + self.funnel_height
        funnel = Cone(steel, base=(0, 0, z_out), radius_bottom=0.5 * self.outlet_diameter,
                      radius_top=0.5 * self.upper_diameter, height=self.funnel_height, name="funnel")
        disc = Disc(steel, center=(0, 0, 0), radius=0.5 * self.disc_diameter, name="sump")
        # generated just above the funnel's mouth, inside its rim
        region = CylinderRegion(center=(0, 0), radius=0.5 * self.upper_diameter - 1.5 * self.d,
                                z_lo=z_top + 0.5 * self.d, z_hi=z_top + 3.5 * self.d)
        insert = Insertion(region=region, radius=R, material=soil.name, rate=self.rate,
                           velocity=(0.0, 0.0, -0.5), stop_on_overflow=True,
                           overflow_window=self.overflow_window, overflow_fraction=self.overflow_fraction,
                           overflow_min_inserted=self.min_particles())
        # particles that leave the disc's edge are removed once below its face
        keep = CylinderRegion(center=(0, 0), radius=0.5 * self.upper_diameter + 0.05,
                              z_lo=-self.d, z_hi=z_top + 0.5)
        return Simulation(
            materials=[soil, steel],
            pairs={(soil.name, soil.name): self.soil_soil, (soil.name, steel.name): self.soil_wall},
            model=self.chosen_model(model), walls=[disc, funnel], insertions=[insert],
            removals=[Removal(keep=keep, every=20)], dt_fraction=self.dt_fraction,
            stop=StopRule(max_time=self.max_time, at_rest=True,
                          kinetic_energy_per_particle=self.rest_energy(), min_time=0.5,
                          check_every=200, rest_checks=3),
            record=Record(every=self.snapshot_every, fields=("x", "v", "radius")),
            skin=0.3 * R, description=f"funnel angle of repose, d = {1e3 * self.d:g} mm")

    # ------------------------------------------------------------------ observables
    def measure(self, result):
        x, radius = result.final["x"], result.final["radius"]
        return measure_pile(x, radius, 0.5 * self.disc_diameter, z_max=self.drop_height)

    def observables(self, result) -> dict:
        x, radius = result.final["x"], result.final["radius"]
        keep = on_disc(x, radius, 0.5 * self.disc_diameter, z_max=self.drop_height)
        m = self.measure(result)
        t_ins = result.info.get("insertion_finished_at", [None])[0]
        return {
            "angle_height_deg": m.angle_height_deg, "angle_fit_deg": m.angle_fit_deg,
            "pile_height": m.height, "fit_rms": m.fit_rms,
            "particles_on_disc": int(keep.sum()), "mass_on_disc": float(result.final["mass"][keep].sum()),
            "inserted": int(result.inserted), "removed": int(result.removed),
            "physical_time": float(result.time),
            "insertion_time": float("nan") if t_ins is None else float(t_ins),
            "steps": int(result.steps), "wall_time": float(result.wall_time),
        }
