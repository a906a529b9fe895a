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

**The pour** (``pour``, issue 14 item 6) is one of two laboratory procedures:

* ``pour="overflow"`` (the default, the paper's): generation stops when the sump overflows
  (below);
* ``pour=("mass", M, W)``: a fixed mass M (kg) is poured at the mass rate W (kg/s), as many
  laboratories weigh out a sample.  In particles, as LIGGGHTS's own ``fix insert/rate/region``
  converts the two (``mass`` and ``massrate``; LIGGGHTS-PUBLIC 3.8.0
  src/fix_insert_rate_region.cpp: n = int(M / m̄), ṅ = W / m̄): N = ⌊M / m̄⌋ particles at
  W / m̄ particles/s, m̄ the number-mean particle mass (for one size its mass), so the poured
  mass is M to within one particle (for a size distribution in expectation; the radii drawn
  make it vary by a relative ≈ std(m) / (√N m̄)).  ``rate`` is then W / m̄ and the overflow
  rule is not used; the pile settles by the same at-rest rule.

Overflow: generation stops when, over the last ``overflow_window`` seconds (default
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

**Size distributions.** ``particle_diameter`` may be a
:class:`~refdem.distributions.SizeDistribution` of radii (or its ``to_dict()`` form).  Each
quantity that follows from the size then uses the diameter that makes it right:

* the mean-volume diameter d = (6 V̄/π)^{1/3} (V̄ the number-mean particle volume; what
  :attr:`FunnelRepose.d` is) wherever particles are *counted* or a *speed scale* is set:
  the mean particle mass m̄ = ρ V̄ (mass pour, Beverloo's rate in particles), the at-rest
  threshold ½ m̄ (0.01 √(g d))² per particle (a mass-weighted rms speed below 0.01 √(g d)),
  the overflow rule's minimum count (:meth:`FunnelRepose.min_particles`), Beverloo's
  D − 1.5 d (Beverloo's law was fitted on near-uniform seeds; for a mixture a mean size
  stands in for d — an approximation, and only the default rate's cap depends on it), the default
  rate (below), and the pile measurement's bins (one d wide, as the lifted cylinder and the
  drum bin by the same d; for one size 2 × the median radius, the measurement's own default);
* the largest diameter where a particle must *fit*: the outlet (a particle as wide as the
  outlet would plug it), the generation region (inside the funnel's rim by 1.5 d_max, 3 d_max
  tall, so the largest particle finds room) and the removal depth (a centre one d_max below
  the disc's face is off the disc whatever its size);
* the smallest radius for the time step (the Rayleigh time of the smallest particle,
  :meth:`refdem.Simulation.rayleigh_time`) and the Verlet skin (left to the backend:
  :meth:`refdem.Simulation.verlet_skin`'s 0.3 × the smallest radius, or a backend's own
  multiple of it; the skin changes how often lists are rebuilt, never the numbers):
  the stiffest, fastest contact and the finest gap decide those.

The default rate for a distribution is the paper's rate for the paper size nearest d (within
10 %: neighbouring paper sizes differ by at least 20 % of the larger, so at most one is that
near; a spread about a paper size keeps that size's pour) at equal *mass* flow,
R_paper · (π/6 d_paper³) / V̄ particles/s, else the 10 mm rule's mass flow
40/s · π/6 (10 mm)³ / V̄; then capped at half of Beverloo's rate as for one size.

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

from refdem import paper
from refdem.contact.model import ContactModel
from refdem.distributions import SizeDistribution, as_distribution
from refdem.errors import InvalidParameterError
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
    """Pour spheres through a funnel onto a disc; measure the pile's angle.

    Parameters (SI): ``particle_diameter`` (0.75–10 mm in the paper) or a
    :class:`~refdem.distributions.SizeDistribution` of radii (module docstring: which
    diameter each derived quantity uses), ``pour`` (``"overflow"`` or ``("mass", M_kg,
    rate_kg_per_s)``: module docstring), ``soil_soil`` and
    ``soil_wall`` pair properties (default: the paper's optimum, :mod:`refdem.paper`),
    ``model`` (default Hertz–Mindlin + CDT rolling in the reference's conventions on every
    backend; ``"native"``: in the running backend's), ``material``/``wall_material`` (paper
    Table 1), geometry as in the module docstring, ``rate`` (particles/s; default the paper's
    rate for that size, or 40/s × (10 mm/d)³ otherwise, at most half of Beverloo's discharge
    rate; with a mass pour it follows from the mass rate and may be left out), ``max_time``
    (s), ``dt_fraction`` of the Rayleigh time (paper: 0.22),
    ``overflow_window`` (s) and ``overflow_fraction`` of the stop-on-overflow rule (not used
    by a mass pour: ``overflow_window`` is then held as None),
    ``snapshot_every`` (steps; 0 = none) to keep frames for VTK output.
    """

    particle_diameter: float | SizeDistribution = 0.010
    _: KW_ONLY
    pour: str | tuple = "overflow"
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
    KEY_OMIT_DEFAULTS = ("pour",)      # runs stored before ``pour`` existed are overflow pours
    UNITS = {
        "angle_height_deg": "deg", "angle_fit_deg": "deg", "pile_height": "m", "fit_rms": "m",
        "particles_on_disc": "1", "mass_on_disc": "kg", "inserted": "1", "removed": "1",
        "physical_time": "s", "insertion_time": "s", "steps": "1", "wall_time": "s",
    }

    def __post_init__(self) -> None:
        set_ = functools.partial(object.__setattr__, self)
        set_("particle_diameter", _size_argument(self.particle_diameter))
        if not (self.d_max < self.outlet_diameter):
            raise InvalidParameterError(
                f"particle_diameter must be > 0 and below the outlet diameter {self.outlet_diameter} m"
                + (f" (the largest particle of the distribution is {self.d_max:g} m)" if self.polydisperse else ""))
        if not (0 < self.funnel_half_angle_deg < 90):
            raise InvalidParameterError("funnel_half_angle_deg must lie in (0, 90)")
        if self.upper_diameter <= self.outlet_diameter:
            raise InvalidParameterError("upper_diameter must exceed outlet_diameter")
        for name in ("disc_diameter", "outlet_diameter", "drop_height",
                     "upper_diameter", "funnel_half_angle_deg", "max_time", "dt_fraction",
                     "overflow_fraction"):
            set_(name, float(getattr(self, name)))
        set_("snapshot_every", int(self.snapshot_every))
        set_("pour", _pour_argument(self.pour))
        # paper §3.1: the non-significant parameters at their chosen values; μ's at the optimum
        set_("soil_soil", self.soil_soil or paper.soil_soil_properties())
        set_("soil_wall", self.soil_wall or paper.soil_steel_properties())
        if self.pour != "overflow":
            _, M, W = self.pour
            implied = W / self.particle_mass
            if self.rate is not None and not math.isclose(float(self.rate), implied, rel_tol=1e-9):
                raise InvalidParameterError(
                    f"FunnelRepose: with pour={self.pour!r} the rate is the mass rate over the mean particle "
                    f"mass, {implied:.6g} particles/s; leave rate out (got rate={self.rate!r})")
            # a rate given with the pour and consistent with it is kept as given: a description
            # whose floats were rounded to the key's digits (Experiment.as_keyed) must keep its
            # key, and W over the mass of a rounded diameter rounds elsewhere in ~1 case in 4
            set_("rate", implied if self.rate is None else float(self.rate))
            if self.pour_count() < 1:
                raise InvalidParameterError(
                    f"FunnelRepose: pour mass {M:g} kg is less than one particle ({self.particle_mass:.3g} kg)")
            if M / W >= self.max_time:
                raise InvalidParameterError(
                    f"FunnelRepose: pouring {M:g} kg at {W:g} kg/s takes {M / W:g} s, not less than "
                    f"max_time = {self.max_time:g} s; raise max_time or the rate")
        elif self.rate is None:
            set_("rate", min(self.paper_rate(), 0.5 * self.discharge_rate()))
        set_("rate", float(self.rate))
        if not (self.rate > 0 and math.isfinite(self.rate)):
            raise InvalidParameterError(f"FunnelRepose: rate must be > 0 particles/s, got {self.rate}")
        if self.pour != "overflow":
            # not used by a mass pour: held as None so that one mass pour is one run (one key)
            set_("overflow_window", None)
        elif self.overflow_window is None:
            set_("overflow_window", max(300.0 / self.rate, 1.0))
        if self.overflow_window is not None:
            set_("overflow_window", float(self.overflow_window))
        super().__post_init__()

    # ------------------------------------------------------------------ sizes
    @property
    def polydisperse(self) -> bool:
        """True when ``particle_diameter`` is a distribution of more than one size."""
        return isinstance(self.particle_diameter, SizeDistribution)

    @property
    def distribution(self) -> SizeDistribution:
        """The particles' radii (``Monodisperse`` for one diameter)."""
        return as_distribution(self.particle_diameter if self.polydisperse else 0.5 * self.particle_diameter)

    @property
    def d_max(self) -> float:
        """The largest particle diameter, m (what must fit: module docstring)."""
        return 2.0 * self.distribution.max_radius if self.polydisperse else self.particle_diameter

    @property
    def d_min(self) -> float:
        """The smallest particle diameter, m (time step and skin: module docstring)."""
        return 2.0 * self.distribution.min_radius if self.polydisperse else self.particle_diameter

    @property
    def d(self) -> float:
        """The particle diameter, m; for a distribution that of the mean-volume sphere,
        (6 V̄/π)^{1/3} (what counts and speed scales use: module docstring)."""
        if not self.polydisperse:
            return self.particle_diameter
        return (6.0 * self.distribution.mean_volume() / math.pi) ** (1.0 / 3.0)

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
        """The (number-mean) particle mass m̄ = ρ V̄, kg."""
        if self.polydisperse:
            return self.distribution.mean_volume() * self.material.density
        return math.pi / 6.0 * self.d**3 * self.material.density

    def paper_rate(self) -> float:
        """The paper's generation rate for this size, particles/s (§2.4), before the Beverloo
        cap; a size the paper did not use: 40/s × (10 mm/d)³, the 10 mm rate's mass flow.  A
        distribution: the rate of the paper size within 10 % of d at equal mass flow, else
        the 10 mm rule's mass flow (module docstring)."""
        if not self.polydisperse:
            key = round(self.d * 1e3, 2)
            return PAPER_RATES.get(key, 40.0 * (0.010 / self.d) ** 3)
        v_mean = self.distribution.mean_volume()
        size_mm = min(PAPER_RATES, key=lambda s: abs(s - 1e3 * self.d))
        if abs(size_mm - 1e3 * self.d) <= 0.10 * size_mm:
            return PAPER_RATES[size_mm] * (math.pi / 6.0 * (1e-3 * size_mm) ** 3) / v_mean
        return 40.0 * (math.pi / 6.0 * 0.010**3) / v_mean

    def pour_count(self) -> int | None:
        """Particles a mass pour generates, N = ⌊M / m̄⌋ (LIGGGHTS's conversion; module
        docstring); None for the overflow rule.  (The 1e-9 keeps a mass given as exactly N
        particle masses from losing one particle to round-off.)"""
        if self.pour == "overflow":
            return None
        return int(math.floor(self.pour[1] / self.particle_mass + 1e-9))

    @property
    def pour_time(self) -> float | None:
        """Seconds a mass pour takes, M / W; None for the overflow rule."""
        return None if self.pour == "overflow" else self.pour[1] / self.pour[2]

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
        # one size: R, d_max and d_min are all that size, so the description is as it always was
        R, dmax = 0.5 * self.d, self.d_max
        soil, steel = self.material, self.wall_material
        z_out = self.drop_height
        z_top = z_out + self.funnel_height
        funnel = Cone(steel, base=(0, 0, z_out), radius_bottom=0.5 * self.outlet_diameter,
                      radius_top=0.5 * self.upper_diameter, height=self.funnel_height, name="funnel")
        disc = Disc(steel, center=(0, 0, 0), radius=0.5 * self.disc_diameter, name="sump")
        # generated just above the funnel's mouth, inside its rim
        # (the largest particle must fit: module docstring)
        region = CylinderRegion(center=(0, 0), radius=0.5 * self.upper_diameter - 1.5 * dmax,
                                z_lo=z_top + 0.5 * dmax, z_hi=z_top + 3.5 * dmax)
        radius = self.distribution if self.polydisperse else R
        if self.pour == "overflow":
            stop = dict(stop_on_overflow=True, overflow_window=self.overflow_window,
                        overflow_fraction=self.overflow_fraction, overflow_min_inserted=self.min_particles())
        else:  # a fixed mass: N particles, then generation ends (every backend: Insertion.total)
            stop = dict(total=self.pour_count())
        insert = Insertion(region=region, radius=radius, material=soil.name, rate=self.rate,
                           velocity=(0.0, 0.0, -0.5), **stop)
        # particles that leave the disc's edge are removed once below its face
        keep = CylinderRegion(center=(0, 0), radius=0.5 * self.upper_diameter + 0.05,
                              z_lo=-dmax, z_hi=z_top + 0.5)
        return Simulation(
            materials=[soil, steel],
            pairs={(soil.name, soil.name): self.soil_soil, (soil.name, steel.name): self.soil_wall},
            model=self.chosen_model(model), walls=[disc, funnel], insertions=[insert],
            removals=[Removal(keep=keep, every=20)], dt_fraction=self.dt_fraction,
            stop=StopRule(max_time=self.max_time, at_rest=True,
                          kinetic_energy_per_particle=self.rest_energy(), min_time=0.5,
                          check_every=200, rest_checks=3),
            record=Record(every=self.snapshot_every, fields=("x", "v", "radius")),
            description=f"funnel angle of repose, d = {1e3 * self.d:g} mm"
            + ("" if self.pour == "overflow" else f", {self.pour[1]:g} kg at {self.pour[2]:g} kg/s"))

    # ------------------------------------------------------------------ observables
    def measure(self, result):
        x, radius = result.final["x"], result.final["radius"]
        # bins one d wide (a distribution: the mean-volume d; one size: None, the measurement's
        # own 2 × median radius, which is d exactly)
        return measure_pile(x, radius, 0.5 * self.disc_diameter, z_max=self.drop_height,
                            d=self.d if self.polydisperse else None)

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


def _size_argument(value):
    """``particle_diameter`` as held: a float diameter (m), or a SizeDistribution of more than
    one size (a dict is its ``to_dict()`` form; one size becomes its diameter)."""
    if isinstance(value, (SizeDistribution, dict)):
        try:
            dist = as_distribution(value)
        except InvalidParameterError as e:
            raise InvalidParameterError(f"FunnelRepose particle_diameter: {e}") from None
        return float(2.0 * dist.min_radius) if dist.is_monodisperse else dist
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0 and math.isfinite(value)):
        raise InvalidParameterError(
            f"FunnelRepose particle_diameter must be a diameter > 0 m or a SizeDistribution of radii "
            f"(refdem.distributions), got {value!r}")
    return float(value)


def _pour_argument(value):
    """``pour`` as held: ``"overflow"`` or ``("mass", M, W)`` with floats M > 0 kg, W > 0 kg/s
    (a list, e.g. from JSON, becomes the tuple)."""
    valid = 'pour must be "overflow" or ("mass", M_kg, rate_kg_per_s) with M > 0 and the rate > 0'
    if isinstance(value, str):
        if value == "overflow":
            return value
        raise InvalidParameterError(f"FunnelRepose: {valid}; got {value!r}")
    if not isinstance(value, (tuple, list)) or len(value) != 3 or value[0] != "mass":
        raise InvalidParameterError(f"FunnelRepose: {valid}; got {value!r}")
    nums = []
    for what, v in (("M", value[1]), ("rate", value[2])):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise InvalidParameterError(f"FunnelRepose: {valid}; got {what} = {v!r}")
        nums.append(float(v))
    return ("mass", nums[0], nums[1])
