"""The rotating drum: the dynamic angle of repose of a bed rolling in a turning drum
(issue 14 item 2; the calibration kits' "drum" test).

Geometry and protocol, exactly as issue 14 defines them (z up, gravity −z, SI):

* **drum** — a steel :func:`~refdem.walls.Cylinder` of inner diameter 0.20 m and axial
  length 0.04 m, its axis along y through the origin (y from −0.02 to +0.02 m), closed by two
  flat steel end walls (:func:`~refdem.walls.Disc`, normal +y, radius 0.10 m) at y = ±0.02 m
  that turn with it: all three walls get the same :class:`~refdem.kinematics.WallMotion`,
  angular velocity Ω = 2π·rpm/60 about +y (right-hand rule).  (Beside this definition, not
  instead of it: ``end_walls="still"`` and ``soil_end_wall``/``end_wall_material`` give end
  plates that stand still or are of another material; the discs weigh much — at 6 mm,
  20 rpm steel discs raise the angle by 8° over frictionless ones, docs/rotating_drum/
  end_walls.md);
* **fill** — N = round(0.3·0.6·(π/4·0.20²·0.04)/(π/6·d³)) particles (30 % of the drum at
  packing 0.6; for a size distribution the number-mean particle volume replaces π/6·d³),
  at rest, at random non-overlapping positions in the lower half of the drum
  (:func:`fill_positions`);
* **settle** 0.5 s with the drum still (run phase 0, "main");
* **warm-up**: rotate one revolution (phase "warm-up"; it switches the three motions on);
* **measure**: one more revolution (phase "measure"), a sample every 0.05 s
  (:data:`SAMPLE_INTERVAL`).  Each sample (:func:`measure_bed`): of the particles with
  |y| < 0.02 − d, in the x–z plane, bin x over the central 60 % of the bed's horizontal extent
  at that moment in bins of width d, take the highest (z + r) per bin, fit a line; the sample's
  angle is atan(|slope|).

**Which way the bed leans.** For rpm > 0 the drum turns about +y by the right-hand rule, so
its bottom moves towards −x (Ω ŷ × (−R ẑ) = −ΩR x̂) and its −x side rises: the bed is carried
up the −x wall and its free surface falls towards +x — the slope dz/dx of the fitted line is
negative (``mean_slope`` < 0), the grains avalanche towards +x.  rpm < 0 mirrors this.

The fill is generated *here*, from the run's seed (``numpy.random.default_rng((seed,
FILL_STREAM))``), not by an :class:`~refdem.simulation.Insertion`: a fill of 36 % solid in the
lower half is above what random sequential placement (the insertions' method,
:mod:`refdem.placement`) can reach before it jams (≈ 38 % in an unbounded box, less against
walls), and LIGGGHTS' own insertion would draw another fill than the step engines'.  Given
particles are the same on every backend (LIGGGHTS reads them with ``read_data``), so the
seed alone determines the fill everywhere; the driver's own generator is not used (there is
no insertion).

**Size distributions.** ``particle_diameter`` may be a
:class:`~refdem.distributions.SizeDistribution` of radii (or its ``to_dict()`` form); the
radii are drawn from the run's fill stream (:meth:`RotatingDrum.fill`, number-weighted), so
the same seed gives the same fill on every backend.  Which diameter each derived quantity uses:

* ``d`` = the diameter of the mean-volume sphere, (6 V̄/π)^{1/3} (V̄ the number-mean particle
  volume), where the definition says d: the fill count (N uses V̄ itself, so the fill is 30 %
  of the drum at packing 0.6 whatever the spread), the bin width and the |y| < 0.02 − d band
  of the measurement (bins one mean particle wide, as the lifted cylinder's);
* the largest diameter where particles must *fit*: the fill lattice's spacing and wall margins
  (:func:`fill_positions`: no overlaps by construction) and the check that particles are below
  0.02 m across (a larger one would leave no measured slice and could jam the 0.04 m drum);
* the smallest radius for the time step (``dt_fraction`` × the Rayleigh time of the smallest
  particle: the fastest contact) and the Verlet skin (left to the backend:
  :meth:`refdem.Simulation.verlet_skin`'s 0.3 × the smallest radius, or a backend's own
  multiple; it changes how often lists are rebuilt, never the numbers).

The time step is lowered (by less than one part in 0.05 s/dt) so that 0.05 s is a whole
number of steps: every sample is then a recorded frame at exactly k·0.05 s.

Observables (SI; degrees where the name says so):

=========================  =====  ======================================================
dynamic_angle_deg           deg    mean over the samples of atan(|slope|)   (issue 14)
dynamic_angle_std_deg       deg    their standard deviation (ddof = 1)       (issue 14)
n_samples                   1      samples with a fit (≥ 2 non-empty bins)   (issue 14)
mean_slope                  1      mean signed dz/dx of the fitted lines (< 0: leans as
                                   described above)
mean_bins                   1      mean number of non-empty bins per fit
particles                   1      N
lost                        1      particles outside the drum at the end (should be 0)
physical_time               s
steps                       1
wall_time                   s
=========================  =====  ======================================================
"""
from __future__ import annotations

import copy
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
from refdem.simulation import Particles, Phase, Record, Simulation, StopRule
from refdem.walls import Cylinder, Disc

#: the drum of issue 14, m
DRUM_DIAMETER = 0.20
DRUM_LENGTH = 0.04
#: fill: 30 % of the drum's volume at packing 0.6
FILL_FRACTION = 0.3
FILL_PACKING = 0.6
#: s, the drum stands still while the fill settles
SETTLE_TIME = 0.5
#: s, time between samples of the measured revolution
SAMPLE_INTERVAL = 0.05
#: share of the bed's horizontal extent that is binned (the central part)
CENTRAL_SHARE = 0.6
#: second word of the fill's random stream, so it is not the driver's stream of the same seed
FILL_STREAM = 0x6472756D  # "drum"


@dataclass(frozen=True)
class BedSample:
    """One measurement of the bed's free surface (:func:`measure_bed`)."""

    slope: float           # dz/dx of the fitted line (nan: fewer than two bins)
    intercept: float       # m, z of the line at x = 0
    bin_x: np.ndarray      # m, centres of the non-empty bins
    bin_top: np.ndarray    # m, highest z + r in each
    x_lo: float            # m, the binned interval (the central 60 % of the extent)
    x_hi: float

    @property
    def angle_deg(self) -> float:
        return math.degrees(math.atan(abs(self.slope)))


def measure_bed(x, radius, d: float, half_length: float = 0.5 * DRUM_LENGTH) -> BedSample:
    """Issue 14's drum measurement on one state: of the particles with |y| < half_length − d,
    in the x–z plane, bin x over the central 60 % of the bed's horizontal extent (the range of
    those particles' centres' x) in bins of width ``d`` (from the interval's left end; a last
    part-bin shorter than d is left out), take the highest z + r per bin, and fit a straight
    line z = a + b x to (bin centre, highest top) by least squares."""
    x = np.asarray(x, float).reshape(-1, 3)
    radius = np.broadcast_to(np.asarray(radius, float), (x.shape[0],))
    keep = np.abs(x[:, 1]) < half_length - d
    px, top = x[keep, 0], x[keep, 2] + radius[keep]
    nan = BedSample(math.nan, math.nan, np.zeros(0), np.zeros(0), math.nan, math.nan)
    if px.size < 2:
        return nan
    lo, hi = px.min(), px.max()
    width = hi - lo
    x_lo, x_hi = lo + 0.5 * (1 - CENTRAL_SHARE) * width, hi - 0.5 * (1 - CENTRAL_SHARE) * width
    n_bins = int(math.floor((x_hi - x_lo) / d + 1e-9))
    if n_bins < 2:
        return BedSample(math.nan, math.nan, np.zeros(0), np.zeros(0), x_lo, x_hi)
    k = np.floor((px - x_lo) / d).astype(np.int64)
    inside = (k >= 0) & (k < n_bins)
    best = np.full(n_bins, -np.inf)
    np.maximum.at(best, k[inside], top[inside])
    filled = np.isfinite(best)
    centres = x_lo + (np.arange(n_bins) + 0.5) * d
    bx, bt = centres[filled], best[filled]
    if bx.size < 2:
        return BedSample(math.nan, math.nan, bx, bt, x_lo, x_hi)
    slope, intercept = np.polyfit(bx, bt, 1)
    return BedSample(float(slope), float(intercept), bx, bt, float(x_lo), float(x_hi))


def fill_positions(rng: np.random.Generator, radii, drum_radius: float = 0.5 * DRUM_DIAMETER,
                   half_length: float = 0.5 * DRUM_LENGTH) -> np.ndarray:
    """Random non-overlapping positions (N, 3) for spheres of ``radii`` in the lower half of
    the drum (axis y).

    A simple cubic lattice of spacing s = 1.05 × the largest diameter fills the drum (every
    site at least r_max + the jitter from each wall); N sites are drawn at random, without
    replacement, from the sites with z ≤ 0 — or, when the lower half holds fewer than N (a
    coarse fill), from the lowest layers that hold N — and each position is jittered by up to
    ±(s − 2 r_max)/2 in every coordinate.  Two sites differ by at least s in one coordinate, so
    two jittered centres are at least 2 r_max apart: no overlaps by construction.  (Rejection
    sampling cannot reach this solid fraction: see the module docstring.)  The particles get
    their radii in the order given, so the site a particle lands on does not depend on its size.

    When even the whole drum's cubic lattice has fewer than N sites — a wide size spread,
    whose largest grain sets the spacing for all (measured: 1,444 sites for the 1,724 grains
    of d = 6 mm at a radius spread of 0.4) — the sites come from a hexagonal close-packed
    lattice instead (:func:`_close_packed_sites`: nearest neighbours s apart, √2 times
    denser), filled from the lowest layers, the
    jitter cut to (s − 2 r_max)/(2√3) so that no two centres come closer than 2 r_max in any
    direction.  The bed then starts higher in the drum and settles in the settling phase.
    A fill that fits the cubic lattice is unchanged (its runs stay what they were)."""
    radii = np.asarray(radii, float)
    n = radii.shape[0]
    r_max = float(radii.max())
    s = 2.1 * r_max
    jitter = 0.5 * (s - 2 * r_max)
    sites = _cubic_sites(s, r_max, jitter, drum_radius, half_length)
    if sites.shape[0] < n:
        # a tighter 1 % gap: in the drum's 0.04 m length one more layer fits at d = 8 mm
        s = 2.02 * r_max
        jitter = (s - 2 * r_max) / (2 * math.sqrt(3.0))
        sites = _close_packed_sites(s, r_max, jitter, drum_radius, half_length)
        if sites.shape[0] < n:
            raise InvalidParameterError(
                f"the drum has room for {sites.shape[0]} particles of radius {r_max:g} m even on a "
                f"close-packed fill lattice, fewer than the {n} asked for")
    levels = np.unique(sites[:, 2])
    z_cut = 0.0
    if np.count_nonzero(sites[:, 2] <= 0.0) < n:  # coarse: the lowest layers that hold n
        counts = np.cumsum([np.count_nonzero(sites[:, 2] == z) for z in levels])
        z_cut = levels[np.searchsorted(counts, n)]
    pool = sites[sites[:, 2] <= z_cut + 1e-12]
    chosen = pool[rng.choice(pool.shape[0], size=n, replace=False)]
    return chosen + rng.uniform(-jitter, jitter, size=(n, 3)) * (1 - 1e-9)


def _inside(sites, r_max, jitter, drum_radius, half_length):
    """The sites whose jittered sphere stays inside the drum (radially and at both ends)."""
    rho_room = drum_radius - r_max - math.sqrt(2.0) * jitter
    y_room = half_length - r_max - jitter
    keep = (np.hypot(sites[:, 0], sites[:, 2]) <= rho_room) & (np.abs(sites[:, 1]) <= y_room + 1e-12)
    return sites[keep]


def _cubic_sites(s, r_max, jitter, drum_radius, half_length):
    """The simple cubic fill lattice of spacing ``s`` (no layer on z = 0)."""
    y_room = half_length - r_max - jitter
    rho_room = drum_radius - r_max - math.sqrt(2.0) * jitter
    n_y = int(math.floor(2 * y_room / s + 1e-9)) + 1
    ys = (np.arange(n_y) - 0.5 * (n_y - 1)) * s
    k = int(math.floor(rho_room / s))
    xs = np.arange(-k, k + 1) * s
    zs = (np.arange(-k, k + 1) + 0.5) * s  # no layer on z = 0: "lower half" is z < 0 strictly
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    sites = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    return sites[np.hypot(sites[:, 0], sites[:, 2]) <= rho_room]


def _close_packed_sites(s, r_max, jitter, drum_radius, half_length):
    """Hexagonal close-packed sites with nearest neighbours ``s`` apart: triangular layers of
    spacing s in the drum's cross-section (x, z), stacked along the axis y every s·√(2/3),
    every other layer shifted by (s/2, s/(2√3)) into the hollows of the one below (each site
    then has its neighbours in the next layer exactly s away).  √2 times the simple cubic
    lattice's density, and more layers in the drum's 0.04 m length."""
    h = s * math.sqrt(2.0 / 3.0)
    y_room = half_length - r_max - jitter
    n_y = int(math.floor(2 * y_room / h + 1e-9)) + 1
    ys = (np.arange(n_y) - 0.5 * (n_y - 1)) * h
    row = s * math.sqrt(3.0) / 2
    k = int(math.ceil(drum_radius / s)) + 2
    q = int(math.ceil(drum_radius / row)) + 2
    I, J = np.meshgrid(np.arange(-k, k + 1), np.arange(-q, q + 1), indexing="ij")
    x2 = (I + 0.5 * (J % 2)).ravel() * s           # triangular lattice in (x, z)
    z2 = J.ravel() * row
    layers = []
    for m, y in enumerate(ys):
        dx, dz = (0.5 * s, s / (2 * math.sqrt(3.0))) if m % 2 else (0.0, 0.0)
        layers.append(np.stack([x2 + dx, np.full_like(x2, y), z2 + dz], axis=1))
    return _inside(np.concatenate(layers), r_max, jitter, drum_radius, half_length)


@dataclass(frozen=True)
class RotatingDrum(Experiment):
    """Turn a drum part-filled with spheres; measure the bed's dynamic angle of repose.

    Parameters (SI): ``particle_diameter`` (m) or a
    :class:`~refdem.distributions.SizeDistribution` of radii; ``rpm`` (revolutions per minute,
    ≠ 0; the sign is the sense of rotation about +y, right-hand rule — see the module docstring
    for which way the bed leans); ``soil_soil`` and ``soil_wall`` pair properties (default: the
    paper's optimum, :mod:`refdem.paper`), ``model`` (default Hertz–Mindlin + CDT rolling in the
    reference's conventions on every backend; ``"native"``: the running backend's),
    ``material``/``wall_material`` (paper Table 1), ``dt_fraction`` of the Rayleigh time
    (paper: 0.22).  The protocol and the measurement are fixed (module docstring).

    The end discs, beside issue 14's drum (whose discs are the shell's steel and turn with it,
    the defaults): ``end_walls="still"`` holds them at rest while the shell turns (a drum with
    fixed end plates); ``soil_end_wall`` gives the soil–end-disc pair its own properties
    (``None``: those of ``soil_wall``), e.g. a glass or Perspex window, with
    ``end_wall_material`` its elastic constants (``None``: ``wall_material``'s).  At
    d = 12 mm the drum is 3.3 grains long and the discs' friction is a large share of the
    angle (docs/rotating_drum/end_walls.md: 50.4° with the steel discs turning, 47.9° with
    frictionless ones, 39.9° with steel discs at rest, numba, 30 rpm).
    """

    particle_diameter: float | SizeDistribution = 0.006
    rpm: float = 20.0
    _: KW_ONLY
    soil_soil: PairProperties | None = None
    soil_wall: PairProperties | None = None
    model: ContactModel | str | None = None
    material: Material = BLACK_SOIL
    wall_material: Material = STAINLESS_STEEL
    dt_fraction: float = paper.DT_FRACTION
    end_walls: str = "turning"
    soil_end_wall: PairProperties | None = None
    end_wall_material: Material | None = None

    MODEL_CHOICES = {"rolling": "cdt"}
    #: the end discs' options came after drum runs were stored: at their defaults (issue 14's
    #: drum) they stay out of the key
    KEY_OMIT_DEFAULTS = ("end_walls", "soil_end_wall", "end_wall_material")
    END_WALLS = ("turning", "still")
    UNITS = {
        "dynamic_angle_deg": "deg", "dynamic_angle_std_deg": "deg", "n_samples": "1",
        "mean_slope": "1", "mean_bins": "1", "particles": "1", "lost": "1",
        "physical_time": "s", "steps": "1", "wall_time": "s",
    }

    def __post_init__(self) -> None:
        set_ = functools.partial(object.__setattr__, self)
        pd = self.particle_diameter
        if isinstance(pd, (SizeDistribution, dict)):
            try:
                dist = as_distribution(pd)
            except InvalidParameterError as e:
                raise InvalidParameterError(f"RotatingDrum particle_diameter: {e}") from None
            set_("particle_diameter", 2.0 * dist.min_radius if dist.is_monodisperse else dist)
        else:
            try:
                set_("particle_diameter", float(pd))
            except (TypeError, ValueError):
                raise InvalidParameterError(
                    f"RotatingDrum: particle_diameter must be a diameter in m or a SizeDistribution, "
                    f"got {pd!r}") from None
            if not (0 < self.particle_diameter < 0.02 and math.isfinite(self.particle_diameter)):
                raise InvalidParameterError(
                    f"RotatingDrum: particle_diameter must lie in (0, 0.02) m (the measured slice is "
                    f"|y| < 0.02 − d), got {self.particle_diameter}")
        if not (0 < self.d < 0.02 and 2 * self.distribution.max_radius < 0.02):
            raise InvalidParameterError(
                "RotatingDrum: particles must be below 0.02 m across (the measured slice is |y| < 0.02 − d)")
        try:
            rpm = float(self.rpm)
        except (TypeError, ValueError):
            raise InvalidParameterError(f"RotatingDrum: rpm must be a number, got {self.rpm!r}") from None
        if not (math.isfinite(rpm) and rpm != 0.0):
            raise InvalidParameterError(f"RotatingDrum: rpm must be finite and non-zero, got {self.rpm}")
        set_("rpm", rpm)
        set_("dt_fraction", float(self.dt_fraction))
        if not (0 < self.dt_fraction < 1):
            raise InvalidParameterError(f"RotatingDrum: dt_fraction must lie in (0, 1), got {self.dt_fraction}")
        set_("soil_soil", self.soil_soil or paper.soil_soil_properties())
        set_("soil_wall", self.soil_wall or paper.soil_steel_properties())
        if self.end_walls not in self.END_WALLS:
            raise InvalidParameterError(
                f"RotatingDrum: end_walls must be one of {list(self.END_WALLS)}, got {self.end_walls!r}")
        if self.soil_end_wall is not None and not isinstance(self.soil_end_wall, PairProperties):
            raise InvalidParameterError(
                f"RotatingDrum: soil_end_wall must be PairProperties or None, got {self.soil_end_wall!r}")
        if self.end_wall_material is not None:
            if not isinstance(self.end_wall_material, Material):
                raise InvalidParameterError(
                    f"RotatingDrum: end_wall_material must be a Material or None, got {self.end_wall_material!r}")
            if self.soil_end_wall is None:
                raise InvalidParameterError(
                    "RotatingDrum: end_wall_material needs soil_end_wall, the soil's pair properties with it")
            if self.end_wall_material.name in (self.material.name, self.wall_material.name):
                raise InvalidParameterError(
                    f"RotatingDrum: end_wall_material needs a name of its own, not {self.end_wall_material.name!r}")
        super().__post_init__()

    # ------------------------------------------------------------------ sizes and counts
    @property
    def distribution(self) -> SizeDistribution:
        """The particles' radii (``Monodisperse`` for one diameter)."""
        return as_distribution(self.particle_diameter / 2 if isinstance(self.particle_diameter, float)
                               else self.particle_diameter)

    @property
    def d(self) -> float:
        """The particle diameter, m; for a distribution the mean-volume sphere's, (6 V̄/π)^{1/3}."""
        if isinstance(self.particle_diameter, float):
            return self.particle_diameter
        return (6.0 * self.distribution.mean_volume() / math.pi) ** (1.0 / 3.0)

    def fill_count(self) -> int:
        """N = round(0.3 · 0.6 · (π/4 · 0.20² · 0.04) / V̄), V̄ = π/6 d³ or the mean volume."""
        v_drum = math.pi / 4 * DRUM_DIAMETER**2 * DRUM_LENGTH
        v_mean = (math.pi / 6 * self.d**3 if isinstance(self.particle_diameter, float)
                  else self.distribution.mean_volume())
        return int(round(FILL_FRACTION * FILL_PACKING * v_drum / v_mean))

    @property
    def omega(self) -> float:
        """The drum's angular velocity about +y, rad/s."""
        return 2.0 * math.pi * self.rpm / 60.0

    @property
    def revolution_time(self) -> float:
        return 60.0 / abs(self.rpm)

    # ------------------------------------------------------------------ the description
    @property
    def end_material(self) -> Material:
        """The end discs' material: ``wall_material``, or with ``soil_end_wall`` a material of
        their own (``end_wall_material``, or the wall's elastic constants as "<wall>_end"),
        so that the soil–end-disc pair has its own entry in the pair table."""
        if self.soil_end_wall is None:
            return self.wall_material
        if self.end_wall_material is not None:
            return self.end_wall_material
        ends = copy.copy(self.wall_material)      # every constant kept (a rigid wall's too)
        object.__setattr__(ends, "name", self.wall_material.name + "_end")
        return ends

    def walls(self, motion: WallMotion | None = None) -> list:
        """The drum and its two end discs, all with ``motion`` (one rigid body)."""
        steel, ends, R, L = self.wall_material, self.end_material, 0.5 * DRUM_DIAMETER, DRUM_LENGTH
        return [Cylinder(steel, base=(0.0, -0.5 * L, 0.0), axis=(0, 1, 0), radius=R, height=L,
                         name="drum", motion=motion),
                Disc(ends, center=(0.0, -0.5 * L, 0.0), normal=(0, 1, 0), radius=R, name="end_back",
                     motion=motion),
                Disc(ends, center=(0.0, 0.5 * L, 0.0), normal=(0, 1, 0), radius=R, name="end_front",
                     motion=motion)]

    def spin(self) -> WallMotion:
        """The motion the warm-up phase switches on (the shell, and the end discs unless
        ``end_walls="still"``)."""
        return WallMotion(angular_velocity=self.omega)

    def turning_walls(self) -> list[str]:
        """Names of the walls the warm-up phase sets turning."""
        return [w.name for w in self.walls() if self.end_walls == "turning" or not w.name.startswith("end_")]

    def fill(self, seed: int = 0) -> Particles:
        """The initial particles of the run with ``seed`` (see the module docstring)."""
        rng = np.random.default_rng((int(seed), FILL_STREAM))
        radii = self.distribution.sample(rng, self.fill_count())
        x = fill_positions(rng, radii)
        return Particles(x=x, radius=radii, material=self.material.name)

    def time_step(self) -> tuple[float, int]:
        """(dt, steps per sample): dt_fraction × the smallest Rayleigh time, lowered so that
        0.05 s is a whole number of steps."""
        from refdem.timestep import rayleigh_time

        dt0 = self.dt_fraction * rayleigh_time(self.distribution.min_radius, self.material)
        per = int(math.ceil(SAMPLE_INTERVAL / dt0 - 1e-9))
        return SAMPLE_INTERVAL / per, per

    def simulation(self, model=None, seed: int = 0) -> Simulation:
        soil, steel = self.material, self.wall_material
        dt, per_sample = self.time_step()
        spin = self.spin()
        motions = {name: spin for name in self.turning_walls()}
        T = self.revolution_time
        materials = [soil, steel]
        pairs = {(soil.name, soil.name): self.soil_soil, (soil.name, steel.name): self.soil_wall}
        if self.soil_end_wall is not None:
            materials.append(self.end_material)
            pairs[(soil.name, self.end_material.name)] = self.soil_end_wall
        return Simulation(
            materials=materials, pairs=pairs,
            model=self.chosen_model(model), particles=self.fill(seed), walls=self.walls(), dt=dt,
            stop=StopRule(max_time=SETTLE_TIME),
            phases=[Phase(StopRule(max_time=T), motions, name="warm-up"),
                    Phase(StopRule(max_time=T), name="measure")],
            record=Record(every=per_sample, fields=("x", "v", "radius")),
            description=f"rotating drum, d = {1e3 * self.d:g} mm, {self.rpm:g} rpm")

    def simulation_for(self, backend, seed: int = 0):
        from refdem.backend import get_backend

        be = get_backend(backend)
        sim = self.simulation(model=self.model_for(be), seed=seed)
        if "record:contacts" not in be.capabilities().features:
            sim.record.contacts = False
        return sim

    def seeded_simulation_for(self, backend, seed: int):
        """The fill is drawn from ``seed`` before the run (see :meth:`fill`)."""
        return self.simulation_for(backend, seed)

    def run_info(self, result) -> dict:
        """The phase log (settle, warm-up, measure: when each began and ended)."""
        return {"phases": result.info.get("phases")}

    # ------------------------------------------------------------------ observables
    def sample_frames(self, result) -> list:
        """The frames of the measured revolution: start < t ≤ end of the "measure" phase."""
        phases = {p["name"]: p for p in result.info.get("phases", [])}
        if "measure" in phases:
            t0, t1 = phases["measure"]["start_time"], phases["measure"]["end_time"]
        else:  # a result without its phase log: the protocol's own times
            t0 = SETTLE_TIME + self.revolution_time
            t1 = t0 + self.revolution_time
        eps = 0.25 * result.dt
        return [f for f in result.frames if t0 + eps < f["t"] <= t1 + eps]

    def samples(self, result) -> tuple[np.ndarray, list[BedSample]]:
        """(times, measurements) of every sample of the measured revolution."""
        frames = self.sample_frames(result)
        return (np.array([f["t"] for f in frames]),
                [measure_bed(f["x"], f["radius"], self.d) for f in frames])

    def observables(self, result) -> dict:
        _, samples = self.samples(result)
        slopes = np.array([s.slope for s in samples])
        ok = np.isfinite(slopes)
        angles = np.degrees(np.arctan(np.abs(slopes[ok])))
        x = result.final["x"]
        R, L = 0.5 * DRUM_DIAMETER, 0.5 * DRUM_LENGTH
        lost = int(np.count_nonzero((np.hypot(x[:, 0], x[:, 2]) > R) | (np.abs(x[:, 1]) > L)))
        n = int(ok.sum())
        return {
            "dynamic_angle_deg": float(angles.mean()) if n else math.nan,
            "dynamic_angle_std_deg": float(angles.std(ddof=1)) if n > 1 else math.nan,
            "n_samples": n,
            "mean_slope": float(slopes[ok].mean()) if n else math.nan,
            "mean_bins": float(np.mean([s.bin_x.size for s, g in zip(samples, ok) if g])) if n else 0.0,
            "particles": int(x.shape[0]), "lost": lost,
            "physical_time": float(result.time), "steps": int(result.steps),
            "wall_time": float(result.wall_time),
        }


__all__ = ["RotatingDrum", "measure_bed", "fill_positions", "BedSample", "DRUM_DIAMETER",
           "DRUM_LENGTH", "SETTLE_TIME", "SAMPLE_INTERVAL"]
