"""Particle size distributions for insertion: one radius, a range, discrete classes, a sieve curve.

A :class:`SizeDistribution` describes the radii of the particles an
:class:`refdem.simulation.Insertion` creates.  Every distribution answers, in SI units (m):

* ``sample(rng, n)`` — ``n`` radii drawn independently, *number*-weighted (each inserted
  particle is one draw), by inverse transform sampling: ``r = F⁻¹(u)`` with ``u`` uniform on
  [0, 1) from ``rng.random(n)`` (Devroye 1986, *Non-Uniform Random Variate Generation*, §II.2),
  so one seed gives one sequence of radii on every machine;
* ``cdf(r)`` — the number-weighted cumulative distribution F(r) = P(radius ≤ r);
* ``mass_cdf(r)`` — the mass-weighted one, the fraction of the *mass* in particles of radius
  ≤ r (one material, so mass ∝ r³: M(r) = ∫₀ʳ s³ dF(s) / ∫₀^∞ s³ dF(s));
* ``min_radius``, ``max_radius`` — the support; the time step follows the smallest particle,
  the neighbour search reaches the largest;
* ``mean_volume()`` — the number-weighted mean particle volume E[4/3 π r³], m³ (particles per
  unit of solid volume = 1 / mean volume);
* ``classes(max_classes)`` — a discrete approximation (radii, number fractions) for backends
  that insert from classes (LIGGGHTS ``particledistribution/discrete``); exact for
  :class:`Monodisperse` and :class:`DiscreteSizes`;
* ``to_dict()`` / ``SizeDistribution.from_dict(d)`` — plain JSON with key ``"distribution"``
  (the class name) plus the arguments.

Number and mass fractions.  Sieving measures *mass*; a DEM insertion counts *particles*.  With
one density the number fraction of a class of radius r_k is n_k = (w_k / r_k³) / Σ_j (w_j / r_j³)
for mass fractions w_k (Allen 2003, *Powder Sampling and Particle Size Determination*, §1.9;
the particle mass is ρ 4/3 π r³ and the class mass is its count times that).

Fractions that do not sum to 1 (within 1e-9) are refused rather than normalised: a typo in one
fraction would otherwise change every class silently.  Divide by the sum yourself if you mean it.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from refdem.errors import InvalidParameterError

#: how far fractions may sum away from 1
FRACTION_TOLERANCE = 1e-9

_FOUR_THIRDS_PI = 4.0 / 3.0 * math.pi


def _positive_radius(value, what: str) -> float:
    try:
        r = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{what} must be a positive number of metres, got {value!r}") from None
    if not (r > 0 and math.isfinite(r)):
        raise InvalidParameterError(f"{what} must be a positive, finite radius in m, got {value!r}")
    return r


def _float_tuple(values, what: str) -> tuple:
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{what} must be a sequence of numbers, got {values!r}") from None
    if arr.size == 0:
        raise InvalidParameterError(f"{what} is empty; give at least one value")
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"{what} contains NaN or inf: {arr.tolist()}")
    return tuple(float(v) for v in arr)


class SizeDistribution(ABC):
    """Number-weighted distribution of particle radii (m).  See the module docstring."""

    # ------------------------------------------------------------------ what each one defines
    @property
    @abstractmethod
    def min_radius(self) -> float:
        """Smallest radius a sample can have, m."""

    @property
    @abstractmethod
    def max_radius(self) -> float:
        """Largest radius a sample can have, m."""

    @abstractmethod
    def cdf(self, r) -> np.ndarray:
        """Number-weighted CDF F(r) = P(radius ≤ r), for an array of radii r (m)."""

    @abstractmethod
    def mass_cdf(self, r) -> np.ndarray:
        """Mass fraction in particles of radius ≤ r (one density), for an array of radii (m)."""

    @abstractmethod
    def mean_cubed_radius(self) -> float:
        """E[r³] over the number distribution, m³."""

    @abstractmethod
    def _inverse_cdf(self, u: np.ndarray) -> np.ndarray:
        """F⁻¹(u) for u in [0, 1): the smallest r with F(r) > u (the generalised inverse)."""

    def _class_edges(self, max_classes: int) -> np.ndarray:
        """Radii bounding the classes of :meth:`classes` (continuous distributions)."""
        return np.linspace(self.min_radius, self.max_radius, max_classes + 1)

    # ------------------------------------------------------------------ shared
    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` radii (m), independent, number-weighted: r = F⁻¹(u), u = rng.random(n)."""
        n = int(n)
        if n < 0:
            raise InvalidParameterError(f"cannot sample {n} radii; n must be ≥ 0")
        return self._inverse_cdf(rng.random(n))

    def mean_volume(self) -> float:
        """Number-weighted mean particle volume 4/3 π E[r³], m³."""
        return _FOUR_THIRDS_PI * self.mean_cubed_radius()

    def classes(self, max_classes: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """A discrete approximation: (radii, number fractions), radii ascending, fractions sum to 1.

        A continuous distribution is cut into at most ``max_classes`` radius intervals
        [a, b]; each becomes one class with the interval's number fraction F(b) − F(a) and the
        radius whose cube is the interval's mean r³, r_c³ = E[r³] (M(b) − M(a)) / (F(b) − F(a)),
        so the classes hold exactly the number *and* the mass of the distribution.  Exact for
        :class:`Monodisperse` and :class:`DiscreteSizes` (which return all their classes).
        """
        max_classes = int(max_classes)
        if max_classes < 1:
            raise InvalidParameterError(f"max_classes must be ≥ 1, got {max_classes}")
        edges = self._class_edges(max_classes)
        F, M = self.cdf(edges), self.mass_cdf(edges)
        F[0], M[0] = 0.0, 0.0
        F[-1], M[-1] = 1.0, 1.0
        dF, dM = np.diff(F), np.diff(M)
        keep = dF > 0
        dF, dM = dF[keep], dM[keep]
        r = np.cbrt(self.mean_cubed_radius() * dM / dF)
        # rounding may put r_c a hair outside its interval; keep it in the support
        r = np.clip(r, self.min_radius, self.max_radius)
        return r, dF / dF.sum()

    def to_dict(self) -> dict:
        """Plain JSON: ``{"distribution": class name, **arguments}``."""
        from dataclasses import asdict

        d = {"distribution": type(self).__name__}
        for k, v in asdict(self).items():
            d[k] = list(v) if isinstance(v, tuple) else v
        return d

    @staticmethod
    def from_dict(d: dict) -> "SizeDistribution":
        """Rebuild a distribution from :meth:`to_dict` output (any registered class)."""
        if not isinstance(d, dict) or "distribution" not in d:
            raise InvalidParameterError(
                f"a size distribution dict needs a 'distribution' key naming one of "
                f"{sorted(DISTRIBUTIONS)}, got {d!r}")
        name = d["distribution"]
        if name not in DISTRIBUTIONS:
            raise InvalidParameterError(f"unknown size distribution {name!r}; known: {sorted(DISTRIBUTIONS)}")
        args = {k: v for k, v in d.items() if k != "distribution"}
        cls = DISTRIBUTIONS[name]
        try:
            return cls(**args)
        except TypeError as e:  # a missing or unknown argument
            import inspect

            raise InvalidParameterError(
                f"{name} takes {list(inspect.signature(cls).parameters)}, got {sorted(args)}: {e}") from None

    @property
    def is_monodisperse(self) -> bool:
        return self.min_radius == self.max_radius


# --------------------------------------------------------------------------- one radius
@dataclass(frozen=True)
class Monodisperse(SizeDistribution):
    """Every particle has the same ``radius`` (m)."""

    radius: float

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive_radius(self.radius, "Monodisperse radius"))

    @property
    def min_radius(self) -> float:
        return self.radius

    @property
    def max_radius(self) -> float:
        return self.radius

    def cdf(self, r) -> np.ndarray:
        return (np.asarray(r, float) >= self.radius).astype(float)

    def mass_cdf(self, r) -> np.ndarray:
        return self.cdf(r)

    def mean_cubed_radius(self) -> float:
        return self.radius**3

    def _inverse_cdf(self, u):
        return np.full(np.shape(u), self.radius)

    def sample(self, rng, n):
        # no draw: a single size consumes no random numbers (placement after it then sees the
        # same random stream as before size distributions existed)
        n = int(n)
        if n < 0:
            raise InvalidParameterError(f"cannot sample {n} radii; n must be ≥ 0")
        return np.full(n, self.radius)

    def classes(self, max_classes: int = 20):
        return np.array([self.radius]), np.array([1.0])


# --------------------------------------------------------------------------- uniform in radius
@dataclass(frozen=True)
class UniformRadius(SizeDistribution):
    """Radius uniform on [``r_min``, ``r_max``] (m), by number: F(r) = (r − r_min)/(r_max − r_min).

    Mass: M(r) = (r⁴ − r_min⁴)/(r_max⁴ − r_min⁴); E[r³] = (r_max⁴ − r_min⁴) / (4 (r_max − r_min)).
    """

    r_min: float
    r_max: float

    def __post_init__(self):
        a = _positive_radius(self.r_min, "UniformRadius r_min")
        b = _positive_radius(self.r_max, "UniformRadius r_max")
        if not b > a:
            raise InvalidParameterError(
                f"UniformRadius needs r_min < r_max, got r_min = {a} m, r_max = {b} m "
                f"(for one size use Monodisperse)")
        object.__setattr__(self, "r_min", a)
        object.__setattr__(self, "r_max", b)

    @property
    def min_radius(self) -> float:
        return self.r_min

    @property
    def max_radius(self) -> float:
        return self.r_max

    def cdf(self, r):
        return np.clip((np.asarray(r, float) - self.r_min) / (self.r_max - self.r_min), 0.0, 1.0)

    def mass_cdf(self, r):
        r = np.clip(np.asarray(r, float), self.r_min, self.r_max)
        return (r**4 - self.r_min**4) / (self.r_max**4 - self.r_min**4)

    def mean_cubed_radius(self) -> float:
        a, b = self.r_min, self.r_max
        return (b**4 - a**4) / (4.0 * (b - a))

    def _inverse_cdf(self, u):
        return self.r_min + (self.r_max - self.r_min) * np.asarray(u, float)


# --------------------------------------------------------------------------- discrete classes
@dataclass(frozen=True)
class DiscreteSizes(SizeDistribution):
    """Discrete classes: radii ``radii`` (m) with ``fractions`` by number or by mass.

    ``basis="number"``: ``fractions`` are the probabilities that a particle has each radius.
    ``basis="mass"``: they are mass fractions w_k; the number fractions are
    n_k = (w_k / r_k³) / Σ_j (w_j / r_j³) (one density).  Fractions must be ≥ 0 and sum to 1
    within 1e-9 (not normalised for you); radii positive and distinct, in any order.
    """

    radii: tuple
    fractions: tuple
    basis: str = "number"

    BASES = ("number", "mass")

    def __post_init__(self):
        r = _float_tuple(self.radii, "DiscreteSizes radii")
        f = _float_tuple(self.fractions, "DiscreteSizes fractions")
        if len(r) != len(f):
            raise InvalidParameterError(
                f"DiscreteSizes needs one fraction per radius; got {len(r)} radii and {len(f)} fractions")
        if any(v <= 0 for v in r):
            raise InvalidParameterError(f"DiscreteSizes radii must be positive (m), got {list(r)}")
        if len(set(r)) != len(r):
            raise InvalidParameterError(f"DiscreteSizes radii must be distinct, got {list(r)}")
        if any(v < 0 for v in f):
            raise InvalidParameterError(f"DiscreteSizes fractions must be ≥ 0, got {list(f)}")
        total = math.fsum(f)
        if abs(total - 1.0) > FRACTION_TOLERANCE:
            raise InvalidParameterError(
                f"DiscreteSizes fractions must sum to 1 (within {FRACTION_TOLERANCE:g}); they sum to "
                f"{total!r}. Divide them by their sum if they are relative amounts")
        if self.basis not in self.BASES:
            raise InvalidParameterError(f"DiscreteSizes basis must be one of {self.BASES}, got {self.basis!r}")
        object.__setattr__(self, "radii", r)
        object.__setattr__(self, "fractions", f)

    # classes sorted by radius; number and mass fractions of each
    def _sorted(self):
        order = np.argsort(self.radii)
        r = np.asarray(self.radii)[order]
        w = np.asarray(self.fractions)[order]
        if self.basis == "number":
            n = w / w.sum()
            m = n * r**3
            m = m / m.sum()
        else:
            m = w / w.sum()
            n = m / r**3
            n = n / n.sum()
        return r, n, m

    @property
    def number_fractions(self) -> np.ndarray:
        """Number fraction of each class, in the order of ``radii``."""
        r, n, _ = self._sorted()
        out = np.empty_like(n)
        out[np.argsort(self.radii)] = n
        return out

    @property
    def mass_fractions(self) -> np.ndarray:
        """Mass fraction of each class, in the order of ``radii``."""
        r, _, m = self._sorted()
        out = np.empty_like(m)
        out[np.argsort(self.radii)] = m
        return out

    @property
    def min_radius(self) -> float:
        r, n, _ = self._sorted()
        return float(r[n > 0][0])

    @property
    def max_radius(self) -> float:
        r, n, _ = self._sorted()
        return float(r[n > 0][-1])

    def cdf(self, r):
        radii, n, _ = self._sorted()
        cum = np.concatenate([[0.0], np.cumsum(n)])
        cum[-1] = 1.0
        return cum[np.searchsorted(radii, np.asarray(r, float), side="right")]

    def mass_cdf(self, r):
        radii, _, m = self._sorted()
        cum = np.concatenate([[0.0], np.cumsum(m)])
        cum[-1] = 1.0
        return cum[np.searchsorted(radii, np.asarray(r, float), side="right")]

    def mean_cubed_radius(self) -> float:
        r, n, _ = self._sorted()
        return float(np.dot(n, r**3))

    def _inverse_cdf(self, u):
        radii, n, _ = self._sorted()
        cum = np.cumsum(n)
        cum[-1] = 1.0
        # class k where cum[k-1] ≤ u < cum[k]; zero-fraction classes are never chosen
        return radii[np.searchsorted(cum, np.asarray(u, float), side="right")]

    def classes(self, max_classes: int = 20):
        """All classes with a non-zero number fraction (exact; ``max_classes`` is not applied)."""
        r, n, _ = self._sorted()
        keep = n > 0
        return r[keep].copy(), n[keep] / n[keep].sum()


# --------------------------------------------------------------------------- sieve curve
@dataclass(frozen=True)
class SieveCurve(SizeDistribution):
    """A measured sieve analysis: cumulative *mass* fraction ``passing`` each sieve of aperture
    ``sizes`` (m; an aperture is a particle *diameter*).

    ``sizes`` strictly ascending; ``passing`` non-decreasing in [0, 1], the first 0 (the first
    size is the smallest particle: put the pan's lower bound there) and the last 1 within 1e-9.

    Between two sieves d_k < d_{k+1} the mass fraction m_k = P_{k+1} − P_k is spread
    **uniformly in diameter** (the usual linear interpolation of a sieve curve).  With one
    density, mass ∝ d³, so the number density there is ∝ (m_k / Δd_k) d⁻³ and interval k holds
    the (unnormalised) number N_k = (m_k / Δd_k) (d_k⁻² − d_{k+1}⁻²) / 2.  Within interval k the
    number CDF grows as (m_k / Δd_k) (d_k⁻² − d⁻²) / 2, so its inverse — a fraction s ∈ [0, 1] of
    the interval's particles — is d = (d_k⁻² − s (d_k⁻² − d_{k+1}⁻²))^(−1/2): sampling is the
    exact inverse CDF of this number distribution.  Mean particle volume:
    E[π d³/6] = (π/6) Σ_k m_k / Σ_k N_k = (π/6) / Σ_k N_k.
    """

    sizes: tuple
    passing: tuple

    def __post_init__(self):
        d = _float_tuple(self.sizes, "SieveCurve sizes")
        p = _float_tuple(self.passing, "SieveCurve passing")
        if len(d) != len(p):
            raise InvalidParameterError(
                f"SieveCurve needs one passing fraction per sieve size; got {len(d)} sizes and {len(p)} fractions")
        if len(d) < 2:
            raise InvalidParameterError("SieveCurve needs at least two sieve sizes (smallest particle and largest)")
        if d[0] <= 0:
            raise InvalidParameterError(f"SieveCurve sizes must be positive diameters in m, got {list(d)}")
        if any(b <= a for a, b in zip(d, d[1:])):
            raise InvalidParameterError(f"SieveCurve sizes must be strictly ascending (m), got {list(d)}")
        if any(v < 0 or v > 1 + FRACTION_TOLERANCE for v in p):
            raise InvalidParameterError(f"SieveCurve passing fractions must lie in [0, 1], got {list(p)}")
        if any(b < a for a, b in zip(p, p[1:])):
            raise InvalidParameterError(
                f"SieveCurve passing must be non-decreasing (a cumulative fraction), got {list(p)}")
        if abs(p[0]) > FRACTION_TOLERANCE:
            raise InvalidParameterError(
                f"SieveCurve passing must start at 0 (got {p[0]}): the first size bounds the smallest "
                f"particle. Prepend the smallest particle diameter with passing 0")
        if abs(p[-1] - 1.0) > FRACTION_TOLERANCE:
            raise InvalidParameterError(
                f"SieveCurve passing must end at 1 (all the mass passes the largest sieve), got {p[-1]}")
        p = (0.0,) + p[1:-1] + (1.0,)
        object.__setattr__(self, "sizes", d)
        object.__setattr__(self, "passing", p)

    # per interval: lower and upper diameter, mass fraction, unnormalised number N_k
    def _intervals(self):
        d = np.asarray(self.sizes)
        m = np.diff(np.asarray(self.passing))
        lo, hi = d[:-1], d[1:]
        N = m / (hi - lo) * (lo**-2 - hi**-2) / 2.0
        return lo, hi, m, N

    @property
    def min_radius(self) -> float:
        lo, _, m, _ = self._intervals()
        return float(lo[m > 0][0]) / 2.0

    @property
    def max_radius(self) -> float:
        _, hi, m, _ = self._intervals()
        return float(hi[m > 0][-1]) / 2.0

    def cdf(self, r):
        lo, hi, m, N = self._intervals()
        d = np.clip(2.0 * np.asarray(r, float), lo[0], hi[-1])
        k = np.clip(np.searchsorted(hi, d, side="left"), 0, len(lo) - 1)
        below = np.concatenate([[0.0], np.cumsum(N)])[k]
        part = m[k] / (hi[k] - lo[k]) * (lo[k] ** -2 - d**-2) / 2.0
        return np.clip((below + part) / N.sum(), 0.0, 1.0)

    def mass_cdf(self, r):
        return np.interp(2.0 * np.asarray(r, float), self.sizes, self.passing)

    def mean_cubed_radius(self) -> float:
        _, _, _, N = self._intervals()
        # E[d³] = Σ m_k / Σ N_k = 1 / Σ N_k, and r³ = d³ / 8
        return 1.0 / (8.0 * float(N.sum()))

    def _inverse_cdf(self, u):
        lo, hi, m, N = self._intervals()
        u = np.asarray(u, float) * N.sum()
        cum = np.cumsum(N)
        # interval k with cum[k-1] ≤ u < cum[k]: never an empty (zero-mass) one, since there
        # cum[k] = cum[k-1]; u = total (not drawn by random()) falls in the last non-empty one
        last = int(np.flatnonzero(N > 0)[-1])
        k = np.minimum(np.searchsorted(cum, u, side="right"), last)
        s = np.clip((u - (cum[k] - N[k])) / N[k], 0.0, 1.0)
        d = (lo[k] ** -2 - s * (lo[k] ** -2 - hi[k] ** -2)) ** -0.5
        return 0.5 * d

    def _class_edges(self, max_classes: int) -> np.ndarray:
        lo, hi, m, _ = self._intervals()
        edges = np.asarray(self.sizes)[np.concatenate([[True], m > 0]) | np.concatenate([m > 0, [True]])] / 2.0
        if len(edges) - 1 <= max_classes:
            return edges  # one class per sieve interval
        # more intervals than classes: equal steps in log radius (a sieve series is geometric)
        return np.geomspace(self.min_radius, self.max_radius, max_classes + 1)


#: every distribution by class name (``SizeDistribution.from_dict`` looks here)
DISTRIBUTIONS: dict[str, type] = {c.__name__: c for c in (Monodisperse, UniformRadius, DiscreteSizes, SieveCurve)}


def register_distribution(cls: type) -> type:
    """Make a user's SizeDistribution subclass (a dataclass of its arguments) known to
    :meth:`SizeDistribution.from_dict`; usable as a class decorator."""
    if not (isinstance(cls, type) and issubclass(cls, SizeDistribution)):
        raise InvalidParameterError(f"register_distribution needs a SizeDistribution subclass, got {cls!r}")
    DISTRIBUTIONS[cls.__name__] = cls
    return cls


def as_distribution(value) -> SizeDistribution:
    """A :class:`SizeDistribution` from a distribution (returned as is) or one radius in m."""
    if isinstance(value, SizeDistribution):
        return value
    if isinstance(value, dict):
        return SizeDistribution.from_dict(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidParameterError(
            f"a particle size must be a radius in m or a refdem SizeDistribution "
            f"({', '.join(DISTRIBUTIONS)}), got {value!r}")
    return Monodisperse(value)
