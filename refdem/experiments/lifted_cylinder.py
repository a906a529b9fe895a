"""The lifted-cylinder test: the static angle of repose of a heap left by lifting a filled tube.

Defined exactly as issue 14 item 1 (a contract: simulated numbers are set against laboratory
measurements taken the same way; other observables may stand beside these, never instead).
z up, SI units, d the particle diameter (for a size distribution: the diameter of the sphere
of the mean particle volume, d = (6 V̄/π)^{1/3}, so that the fill formula below holds).

* **Base**: a flat steel disc of diameter :attr:`LiftedCylinder.DISC_DIAMETER` = 0.30 m at
  z = 0; particles that fall off it (centre more than one d below its face) are removed.
* **Cylinder**: steel, open at both ends, inner diameter Dc, height 1.5 Dc, its bottom edge at
  z = gap (``gap_fraction`` · d, at most 0.05 d: a wall touching the disc would put a particle
  in the corner against two walls' edges at once; any gap below the smallest radius keeps the
  fill in).
* **Fill**: N = round(0.6 (π/4 Dc² · Dc) / V̄), V̄ = π/6 d³ for one size (a fill height of Dc
  at packing 0.6), generated at N particles/s (all N over 1.0 s) in a vertical cylinder of
  radius 0.4 Dc on the axis, z from 1.5 Dc + d to 1.5 Dc + d + max(3d, 0.02 m), with velocity
  (0, 0, −0.5) m/s.
* **Settle**: until the rms translational speed √(2 E_kin / M) is below 0.01 √(g d), checked
  every 0.05 s, at most 2 s after generation ends (:attr:`SETTLE_FILL`: phase 0 ends at
  1.0 + 2.0 s at the latest; generation ends at 1.0 s unless the region was too crowded).
* **Lift**: the cylinder rises at ``lift_speed`` until its bottom edge is at 1.2 Dc + 2d, and is
  held there.  **Settle** again by the same rule, at most :attr:`SETTLE_HEAP` = 3 s.

Built as three run phases (:class:`refdem.simulation.Phase`): fill + settle, lift (its
duration the lift distance over the speed), settle; the rms-speed rule is
``StopRule(rms_speed=...)``, the same on every backend.

Observables over the particles **resting on the disc**: centre within the disc's radius plus
its own radius, above the disc's face, and wholly below the lifted cylinder's bottom edge
(z + r < 1.2 Dc + 2d) — grains still held in the lifted cylinder are not on the disc
(they are counted in ``stuck_in_cylinder``).  See :func:`measure_heap`:

=========================  =====  ======================================================
heap_height                 m      max(z + r)
spread_radius               m      radial distance below which 95 % of the centres lie
angle_height_deg            deg    atan(heap_height / spread_radius)
angle_fit_deg               deg    atan(−slope) of a line fit to the highest (z + r) per
                                   radial bin of width d, bins from 1.5 d to 0.9 spread_radius
fit_bins                    1      the number of bins in that fit
particles_on_disc           1      the heap's particles
mass_on_disc                kg     their mass
fit_rms                     m      rms residual of the line fit (beside the contract)
stuck_in_cylinder           1      particles above the disc not counted on it
cylinder_edge_height        m      the cylinder's bottom edge at the end (from the lift's time)
fill_settled, heap_settled  1      1 when that settle ended by the rms rule, 0 at its time limit
inserted, removed           1      generated; fallen off the disc
physical_time, wall_time    s
steps                       1
=========================  =====  ======================================================
"""
from __future__ import annotations

import functools
import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from refdem import paper
from refdem.contact.model import ContactModel
from refdem.distributions import SizeDistribution, as_distribution
from refdem.errors import InvalidParameterError
from refdem.experiments.base import Experiment
from refdem.kinematics import WallMotion
from refdem.materials import BLACK_SOIL, STAINLESS_STEEL, Material, PairProperties
from refdem.regions import CylinderRegion
from refdem.simulation import Insertion, Phase, Record, Removal, Simulation, StopRule
from refdem.walls import Cylinder, Disc

G = 9.81  # m/s², the gravity of every refdem Simulation (its default)


# --------------------------------------------------------------------------- the measurement
@dataclass
class HeapMeasurement:
    """What :func:`measure_heap` finds (SI; degrees where the name says so)."""

    heap_height: float
    spread_radius: float
    angle_height_deg: float
    angle_fit_deg: float
    fit_bins: int
    fit_intercept: float     # m, a of (z + r) = a + slope · ρ
    fit_rms: float           # m
    particles: int
    mass: float              # kg
    fit_r: np.ndarray        # m, the points fitted (radial distance, top height), for plots
    fit_z: np.ndarray


def spread_radius(rho: np.ndarray, fraction: float = 0.95) -> float:
    """The radial distance below which ``fraction`` of the centres lie: the smallest ρ_k of
    the sorted distances with at least ``fraction`` · n centres at ρ ≤ ρ_k (the empirical
    quantile, NumPy's ``inverted_cdf``; Hyndman & Fan 1996, definition 1)."""
    rho = np.asarray(rho, float)
    if rho.size == 0:
        return math.nan
    return float(np.quantile(rho, fraction, method="inverted_cdf"))


def heap_mask(x, radius, disc_radius: float, z_top: float = math.inf) -> np.ndarray:
    """Particles resting on the disc (at z = 0, on the axis): centre within ``disc_radius`` plus
    its own radius, above the disc's face, and wholly below ``z_top`` (m; the lifted
    cylinder's bottom edge: grains held in it are not on the disc)."""
    x = np.asarray(x, float).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(radius, float), (x.shape[0],))
    rho = np.hypot(x[:, 0], x[:, 1])
    return (rho <= disc_radius + radius) & (x[:, 2] > 0.0) & (x[:, 2] + radius < z_top)


def measure_heap(x, radius, d: float, mass=None, disc_radius: float = 0.15,
                 z_top: float = math.inf) -> HeapMeasurement:
    """The lifted-cylinder observables (module docstring) of the particles at ``x`` (m, (N, 3))
    with ``radius`` (m) on a disc at z = 0 centred on the z axis; ``d`` (m) is the bin width
    and sets the fitted band [1.5 d, 0.9 spread_radius].  Each bin [1.5 d + k d, 1.5 d + (k+1) d)
    that lies wholly inside the band and holds a particle gives one point: the highest
    particle's (radial distance of its centre, z + r).  Fewer than 2 such points: the fit
    angle is NaN."""
    if not (d > 0):
        raise InvalidParameterError(f"measure_heap: the bin width d must be > 0 m, got {d}")
    x = np.asarray(x, float).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(radius, float), (x.shape[0],))
    m = np.zeros(x.shape[0]) if mass is None else np.broadcast_to(np.asarray(mass, float), (x.shape[0],))
    keep = heap_mask(x, radius, disc_radius, z_top)
    x, radius, m = x[keep], radius[keep], m[keep]
    nan = math.nan
    if x.shape[0] == 0:
        return HeapMeasurement(nan, nan, nan, nan, 0, nan, nan, 0, 0.0, np.zeros(0), np.zeros(0))
    rho = np.hypot(x[:, 0], x[:, 1])
    top = x[:, 2] + radius
    H = float(top.max())
    R95 = spread_radius(rho)
    angle_h = math.degrees(math.atan2(H, R95))
    # radial bins of width d, whole bins inside [1.5 d, 0.9 R95]
    lo = 1.5 * d
    nbins = max(0, int(math.floor((0.9 * R95 - lo) / d + 1e-9)))
    k = np.floor((rho - lo) / d).astype(int)
    inside = (rho >= lo) & (k < nbins)
    fr, fz = [], []
    for b in np.unique(k[inside]):
        sel = np.flatnonzero(inside & (k == b))
        j = sel[np.argmax(top[sel])]
        fr.append(rho[j])
        fz.append(top[j])
    fr, fz = np.array(fr), np.array(fz)
    if fr.size >= 2:
        A = np.column_stack([np.ones(fr.size), fr])
        (a, slope), *_ = np.linalg.lstsq(A, fz, rcond=None)
        angle_fit = math.degrees(math.atan(-slope))
        rms = float(np.sqrt(np.mean((fz - (a + slope * fr)) ** 2)))
    else:
        a, angle_fit, rms = nan, nan, nan
    return HeapMeasurement(heap_height=H, spread_radius=R95, angle_height_deg=angle_h,
                           angle_fit_deg=angle_fit, fit_bins=int(fr.size), fit_intercept=float(a),
                           fit_rms=rms, particles=int(x.shape[0]), mass=float(m.sum()), fit_r=fr, fit_z=fz)


# --------------------------------------------------------------------------- the experiment
@dataclass(frozen=True)
class LiftedCylinder(Experiment):
    """Fill an open steel cylinder standing on a steel disc, lift it, measure the heap left.

    Parameters (SI): ``particle_diameter`` (m) or a :class:`~refdem.distributions.SizeDistribution`
    of radii; ``cylinder_diameter`` Dc (m, inner); ``lift_speed`` (m/s); and, as the funnel
    test (:class:`~refdem.experiments.FunnelRepose`): ``soil_soil`` and ``soil_wall`` pair
    properties (default: the paper's optimum, :mod:`refdem.paper`), ``model`` (default
    Hertz–Mindlin + CDT rolling in the reference's conventions on every backend; ``"native"``:
    in the running backend's), ``material``/``wall_material`` (paper Table 1), ``dt_fraction``
    of the Rayleigh time (paper: 0.22); ``gap_fraction`` (the cylinder's bottom edge above the
    disc, in d, ≤ 0.05); ``snapshot_every`` (steps; 0 = none) keeps frames for VTK output.
    The geometry and protocol are the module docstring's (fixed by the definition).
    """

    particle_diameter: float | SizeDistribution = 0.006
    cylinder_diameter: float = 0.08
    lift_speed: float = 0.05
    _: KW_ONLY
    soil_soil: PairProperties | None = None
    soil_wall: PairProperties | None = None
    model: ContactModel | str | None = None
    material: Material = BLACK_SOIL
    wall_material: Material = STAINLESS_STEEL
    dt_fraction: float = paper.DT_FRACTION
    gap_fraction: float = 0.02
    snapshot_every: int = 0

    #: the definition's constants (issue 14 item 1)
    DISC_DIAMETER = 0.30        # m
    HEIGHT_RATIO = 1.5          # cylinder height / Dc
    PACKING = 0.6               # fill packing fraction (fill height Dc)
    POUR_RADIUS_RATIO = 0.4     # pour region radius / Dc
    POUR_SPEED = 0.5            # m/s, downwards
    FILL_TIME = 1.0             # s, all N generated over it
    REST_SPEED_RATIO = 0.01     # at rest: rms speed < 0.01 √(g d)
    CHECK_INTERVAL = 0.05       # s
    SETTLE_FILL = 2.0           # s, at most, after generation ends
    SETTLE_HEAP = 3.0           # s, at most, after the lift
    MAX_GAP_FRACTION = 0.05

    MODEL_CHOICES = {"rolling": "cdt"}
    NOT_IN_KEY = ("snapshot_every",)
    UNITS = {
        "heap_height": "m", "spread_radius": "m", "angle_height_deg": "deg", "angle_fit_deg": "deg",
        "fit_bins": "1", "particles_on_disc": "1", "mass_on_disc": "kg", "fit_rms": "m",
        "stuck_in_cylinder": "1", "cylinder_edge_height": "m", "fill_settled": "1", "heap_settled": "1",
        "inserted": "1", "removed": "1", "physical_time": "s", "wall_time": "s", "steps": "1",
    }

    def __post_init__(self) -> None:
        set_ = functools.partial(object.__setattr__, self)
        pd = self.particle_diameter
        if isinstance(pd, (SizeDistribution, dict)):
            try:
                dist = as_distribution(pd)
            except InvalidParameterError as e:
                raise InvalidParameterError(f"LiftedCylinder particle_diameter: {e}") from None
            set_("particle_diameter", float(2 * dist.min_radius) if dist.is_monodisperse else dist)
        elif isinstance(pd, bool) or not isinstance(pd, (int, float)) or not (pd > 0 and math.isfinite(pd)):
            raise InvalidParameterError(
                f"LiftedCylinder particle_diameter must be a diameter > 0 m or a SizeDistribution of "
                f"radii, got {pd!r}")
        else:
            set_("particle_diameter", float(pd))
        for name in ("cylinder_diameter", "lift_speed", "dt_fraction", "gap_fraction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InvalidParameterError(f"LiftedCylinder {name} must be a finite number, got {v!r}")
            set_(name, float(v))
        if not self.cylinder_diameter > 0:
            raise InvalidParameterError(f"cylinder_diameter must be > 0 m, got {self.cylinder_diameter}")
        if not self.lift_speed > 0:
            raise InvalidParameterError(f"lift_speed must be > 0 m/s (upwards), got {self.lift_speed}")
        if not 0.0 <= self.gap_fraction <= self.MAX_GAP_FRACTION:
            raise InvalidParameterError(
                f"gap_fraction must lie in [0, {self.MAX_GAP_FRACTION}] (the gap under the cylinder, in "
                f"particle diameters), got {self.gap_fraction}")
        if not 0.0 < self.dt_fraction <= 1.0:
            raise InvalidParameterError(f"dt_fraction must lie in (0, 1], got {self.dt_fraction}")
        if 2.0 * self.distribution.max_radius >= 0.5 * self.cylinder_diameter:
            raise InvalidParameterError(
                f"particles of diameter up to {2 * self.distribution.max_radius:g} m do not fit a cylinder "
                f"of {self.cylinder_diameter:g} m: the largest must be below Dc/2")
        if self.fill_count() < 1:
            raise InvalidParameterError("the fill formula gives no particle: particles too large for the cylinder")
        set_("snapshot_every", int(self.snapshot_every))
        set_("soil_soil", self.soil_soil or paper.soil_soil_properties())
        set_("soil_wall", self.soil_wall or paper.soil_steel_properties())
        super().__post_init__()

    # ------------------------------------------------------------------ sizes and geometry
    @property
    def distribution(self) -> SizeDistribution:
        """The particles' radii (``Monodisperse`` for one diameter)."""
        return as_distribution(self.particle_diameter if isinstance(self.particle_diameter, SizeDistribution)
                               else 0.5 * self.particle_diameter)

    @property
    def d(self) -> float:
        """The particle diameter d, m; for a distribution that of the mean particle volume."""
        if not isinstance(self.particle_diameter, SizeDistribution):
            return self.particle_diameter
        return (6.0 * self.distribution.mean_volume() / math.pi) ** (1.0 / 3.0)

    @property
    def Dc(self) -> float:
        return self.cylinder_diameter

    @property
    def gap(self) -> float:
        """The cylinder's bottom edge above the disc before the lift, m."""
        return self.gap_fraction * self.d

    @property
    def cylinder_height(self) -> float:
        return self.HEIGHT_RATIO * self.Dc

    @property
    def lifted_edge_height(self) -> float:
        """Where the cylinder's bottom edge is held after the lift: 1.2 Dc + 2 d, m."""
        return 1.2 * self.Dc + 2.0 * self.d

    @property
    def lift_time(self) -> float:
        """Duration of the lift, s: the lift distance over ``lift_speed``."""
        return (self.lifted_edge_height - self.gap) / self.lift_speed

    def fill_count(self) -> int:
        """N = round(0.6 · (π/4 · Dc² · Dc) / V̄), V̄ the mean particle volume."""
        return int(round(self.PACKING * (math.pi / 4.0 * self.Dc**3) / self.distribution.mean_volume()))

    def pour_region(self) -> CylinderRegion:
        d = self.d
        z_lo = self.cylinder_height + d
        return CylinderRegion(center=(0.0, 0.0), radius=self.POUR_RADIUS_RATIO * self.Dc,
                              z_lo=z_lo, z_hi=z_lo + max(3.0 * d, 0.02))

    def rest_speed(self) -> float:
        """0.01 √(g d), m/s: the at-rest threshold of the rms translational speed."""
        return self.REST_SPEED_RATIO * math.sqrt(G * self.d)

    def _settle(self, max_time: float, dt: float) -> StopRule:
        return StopRule(max_time=max_time, at_rest=True, rms_speed=self.rest_speed(),
                        check_every=max(1, int(round(self.CHECK_INTERVAL / dt))), rest_checks=1)

    def simulation(self, model=None) -> Simulation:
        soil, steel = self.material, self.wall_material
        Rdisc = 0.5 * self.DISC_DIAMETER
        disc = Disc(steel, center=(0, 0, 0), radius=Rdisc, name="base")
        cylinder = Cylinder(steel, base=(0, 0, self.gap), radius=0.5 * self.Dc, height=self.cylinder_height,
                            name="cylinder")
        N = self.fill_count()
        dist = self.distribution
        insert = Insertion(region=self.pour_region(), radius=dist if not dist.is_monodisperse else dist.min_radius,
                           material=soil.name, rate=N / self.FILL_TIME, total=N,
                           velocity=(0.0, 0.0, -self.POUR_SPEED))
        # particles that leave the disc are removed once a diameter below its face
        top = self.lifted_edge_height + self.cylinder_height + 0.1
        keep = CylinderRegion(center=(0, 0), radius=Rdisc + 2.0 * self.d, z_lo=-self.d, z_hi=top)
        sim = Simulation(
            materials=[soil, steel],
            pairs={(soil.name, soil.name): self.soil_soil, (soil.name, steel.name): self.soil_wall},
            model=self.chosen_model(model), walls=[disc, cylinder], insertions=[insert],
            removals=[Removal(keep=keep, every=20)], dt_fraction=self.dt_fraction,
            record=Record(every=self.snapshot_every, fields=("x", "v", "radius")),
            description=f"lifted cylinder, Dc = {1e3 * self.Dc:g} mm, d = {1e3 * self.d:g} mm")
        dt = sim.dt
        sim.stop = self._settle(self.FILL_TIME + self.SETTLE_FILL, dt)
        T = self.lift_time
        sim.phases = [
            Phase(StopRule(max_time=T), {"cylinder": WallMotion((0.0, 0.0, self.lift_speed), stop=T)}, name="lift"),
            Phase(self._settle(self.SETTLE_HEAP, dt), name="settle"),
        ]
        return sim

    # ------------------------------------------------------------------ observables
    def measure(self, result) -> HeapMeasurement:
        f = result.final
        return measure_heap(f["x"], f["radius"], self.d, f.get("mass"), 0.5 * self.DISC_DIAMETER,
                            z_top=self.lifted_edge_height)

    def edge_height(self, result) -> float:
        """The cylinder's bottom edge at the end of the run, m: gap + V · (time since the lift
        began, at most the lift time)."""
        phases = result.info.get("phases", [])
        lift = next((p for p in phases if p["name"] == "lift"), None)
        if lift is None:
            return self.gap
        moved = min(max(result.time - lift["start_time"], 0.0), self.lift_time)
        return self.gap + self.lift_speed * moved

    def observables(self, result) -> dict:
        m = self.measure(result)
        x = result.final["x"]
        above = (x[:, 2] > 0.0) & ~heap_mask(x, result.final["radius"], 0.5 * self.DISC_DIAMETER,
                                             self.lifted_edge_height)
        reasons = {p["name"]: p["reason"] for p in result.info.get("phases", [])}
        return {
            "heap_height": m.heap_height, "spread_radius": m.spread_radius,
            "angle_height_deg": m.angle_height_deg, "angle_fit_deg": m.angle_fit_deg, "fit_bins": m.fit_bins,
            "particles_on_disc": m.particles, "mass_on_disc": m.mass, "fit_rms": m.fit_rms,
            "stuck_in_cylinder": int(above.sum()), "cylinder_edge_height": self.edge_height(result),
            "fill_settled": int(reasons.get("main") == "at_rest"),
            "heap_settled": int(reasons.get("settle") == "at_rest"),
            "inserted": int(result.inserted), "removed": int(result.removed),
            "physical_time": float(result.time), "wall_time": float(result.wall_time),
            "steps": int(result.steps),
        }
