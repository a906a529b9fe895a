"""The statistics of the diagnosis: is the calibrated model missing something, and what?

Pure NumPy/SciPy (pandas for the tables); nothing here knows about DEM.  The DEM side
(``refdem.diagnosis.predict``, ``effects``) hands over plain arrays.

The setting
-----------
``n`` measured points ``y_i`` (a funnel angle at one particle size, a drum angle at one
speed, ...), each the mean of ``n_i`` replicates with sample standard deviation ``std_i``.
The model's prediction at point ``i`` is the mean ``mu_i(theta)`` over ``m`` seeds, with
seed-to-seed standard deviation ``tau_i``.  The uncertainty of the difference between the
two means is

    sigma_i = sqrt(std_i**2 / n_i + tau_i**2 / m)                                   (1)

(the variance of a difference of independent means).  ``theta`` are the ``p`` free base
parameters, already calibrated to ``theta_hat``.  ``J_base`` (n, p) is d mu / d theta at
``theta_hat`` and ``r = y - mu(theta_hat)`` the residual.

A *candidate effect* ``e`` (cohesion, polydispersity, ...) has ``k_e`` parameters ``eta``
and a *null value* ``eta_0`` at which it vanishes (the baseline model).  Its sensitivities
``S_e = d mu / d eta`` (n, k_e) at ``eta_0`` are its *fingerprint*: how every measured point
would move if the effect were switched on a little.

Everything is done in *whitened* coordinates, each row divided by ``sigma_i``:
``r_w = r / sigma``, ``J_w``, ``S_w``.  Under the model ``r_w`` is then a vector of
independent standard normals (to first order), so sums of squares are chi-square.

The three questions and the tests that answer them
--------------------------------------------------
1. *Does the model fit?*  The lack-of-fit test: ``chi2 = |r_w|^2`` against chi-square
   with ``n - p`` degrees of freedom (``lack_of_fit``).
2. *Which effect would explain the misfit?*  For each effect the score, or Lagrange-
   multiplier, test of ``eta = eta_0`` (Rao 1948, Proc. Camb. Phil. Soc. 44:50-57;
   Breusch & Pagan 1980, Rev. Econ. Stud. 47:239-253; Greene, *Econometric Analysis*,
   7th ed., sec. 14.6.3 "The Lagrange multiplier test").  Its
   virtue here: it needs the model only *at the null* — the calibrated baseline and its
   sensitivities — not a refit with every candidate effect switched on.  Fitting the
   effect would also let the base parameters move, so the effect's fingerprint is first
   projected off what the base parameters can already do:

       M = I - Q Q'       Q: an orthonormal basis of span(J_w) (QR)               (2)
       A = M S_w          the *projected fingerprint*                              (3)
       u = A' r_w         the score (gradient of -chi2/2 in eta at the null)      (4)
       LM = u' (A'A)^-1 u                                                          (5)

   (``M r_w`` is used for ``r_w``: the same at a converged calibration, where r_w is
   orthogonal to J_w, and the right thing when the calibration stopped a little short —
   the part of the residual the base parameters could still remove is not the effect's.)

   By Frisch-Waugh-Lovell (Greene sec. 3.3), (5) equals the drop in chi2 when the effect
   is fitted together with a refit of the base parameters in the linearised model, and
   under the null it is chi-square with ``k_e`` degrees of freedom.  The linearised
   joint fit also gives the *one-step* (Gauss-Newton) estimate

       eta_1 = eta_0 + (A'A)^-1 u,     cov(eta_1) = (A'A)^-1                        (6)

3. *Can the measurements tell?*  The *absorbed fraction* ``1 - |M s_w|^2 / |s_w|^2``
   is the share of a fingerprint that a change of the base parameters can mimic; an
   effect with absorbed fraction near 1 is invisible in these measurements whatever its
   size.  Two effects whose projected fingerprints are (nearly) parallel cannot be told
   apart by these measurements (``similarity_matrix``); ``separating_point`` says which
   further test and condition would.

One-sided effects
-----------------
Cohesion cannot be negative: its parameter is on the boundary of the parameter space
at the null, and only one direction is physical.  The score test then becomes one-sided:
the statistic is ``LM`` restricted to the physical cone,

       T = |r_w|^2_A - min_{eta in cone} |M r_w - A (eta - eta_0)|^2             (7)

(with ``|.|^2_A`` the part of ``|M r_w|^2`` inside span(A)), which for one parameter is
``LM`` when the score has the physical sign and 0 otherwise.  Its null distribution is
not chi-square but *chi-bar-square*, a mixture ``sum_i w_i chi2_i`` (Self & Liang 1987,
J. Am. Stat. Assoc. 82:605-610; Silvapulle & Sen 2005, *Constrained Statistical
Inference*, Wiley, ch. 3 and 4): for one parameter ``0.5 chi2_0 + 0.5 chi2_1``, so

       p = 0.5 P(chi2_1 > T)  for T > 0,    p = 1 for T = 0.                       (8)

For several parameters the weights ``w_i`` are the probabilities that the constrained
estimate lies on an ``i``-dimensional face of the cone; they have a closed form for two
constrained parameters (Kudo 1963, Biometrika 50:403-418; Silvapulle & Sen 2005 ch. 3) and are
computed here by a seeded Monte Carlo for more.

Multiplicity
------------
Several effects are tested against the same data; the smallest of several p-values is
small by chance more often than one.  ``p_adjusted`` is Holm's (1979, Scand. J. Stat.
6:65-70) step-down adjustment, which controls the family-wise error rate for any
dependence between the tests.  ``adjust="minp"`` gives Westfall & Young's (1993) min-p
adjustment by a parametric bootstrap instead, which knows how correlated the tests are
(two effects with the same fingerprint are one test, not two).

When sigma is itself estimated
------------------------------
Eq. (1) is estimated from a few replicates and a few seeds; with 2-4 degrees of freedom
per point the chi-square reference distributions are far too optimistic (a correct model
fails the lack-of-fit test a third of the time).  :class:`NoiseModel` says how sigma was
estimated, and the tests then take their p-values from a parametric bootstrap of the
whole chain instead (see its docstring for the measured rates).

When nothing is missing
-----------------------
A passing lack-of-fit test is only as informative as its power: ``detectable_shift``
gives, for each point, the smallest shift of its mean that the test would have revealed
with a given power (a shift the base parameters can absorb can reveal nothing: inf), and
``detectable_effect`` the same in each effect's own units: the smallest value of each of
its parameters, alone, that its score test would have flagged (inf where its fingerprint
is absorbed).  A fit that passes says "nothing missing" only down to those sizes.

What the caller must get right: independent noise in S and r
-------------------------------------------------------------
The tests condition on the sensitivities: they are exact when the noise in ``S`` is
independent of the noise in ``r``.  A finite difference S = (mu(eta_0 + h) - mu(eta_0)) / h
that reuses the *same* baseline runs whose mean is in ``r = y - mu(eta_0)`` is not: the
baseline's seed noise delta_0 enters both, and the score picks up a bias

    E[u] = sum_i (1 - rho_i) tau_i^2 / (m h sigma_i^2)   (> 0, the same sign for every effect)

with rho_i the correlation of the two sides' seed noise (common random numbers help only as
far as rho is near 1, and a chaotic DEM run decorrelates fast).  Measured on a linear
model (13 points, 2 base parameters, model noise half of sigma^2, rho = 0, a step moving
the means by up to one sigma, 4000 draws): a one-sided test at alpha = 0.05 then raises a
false alarm 46 % of the time, and 4.8 % with the baseline side from independent seeds.
Take the sensitivities' baseline side from
seeds not used for the residual (common random numbers between the two sides of the
difference, shared by all effects), or a central difference where the null is interior.

Decisions (where the brief left a choice)
-----------------------------------------
* ``dof < 1`` (as many free parameters as points): ``lack_of_fit`` returns p = nan with a
  note rather than raising — the paper's own data set (one funnel angle, three free
  coefficients) is such a case, and "these measurements cannot test the model" is an
  answer; every verdict is then "cannot tell with these measurements".
* k > 1: ``absorbed_fraction`` is that of the effect's *least* absorbed direction (the
  direction the measurements see best), so "cannot tell" means that no combination of its
  parameters is visible; per-column values are in ``EffectScore.absorbed_by_column``.
  Similarity is the largest canonical correlation (the cosine of the smallest principal
  angle) between the projected column spaces.
* The one-step estimate of a sign-constrained effect is the constrained (cone) fit, so a
  one-parameter effect whose score has the unphysical sign stays at its null value.
* The verdict rules are in :func:`verdicts`.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import linalg, optimize, stats

from refdem.errors import InvalidParameterError

__all__ = [
    "LackOfFit",
    "EffectScore",
    "Candidates",
    "Separation",
    "DiagnosisTable",
    "VERDICTS",
    "LIKELY_MISSING",
    "NOT_INDICATED",
    "CANNOT_TELL",
    "lack_of_fit",
    "NoiseModel",
    "score_tests",
    "score_statistics",
    "holm",
    "FitComparison",
    "compare_fits",
    "chi_bar_square_sf",
    "similarity_matrix",
    "verdicts",
    "detectable_shift",
    "detectable_effect",
    "separating_point",
    "diagnosis_table",
    "diagnose",
]

LIKELY_MISSING = "likely missing"
NOT_INDICATED = "not indicated"
CANNOT_TELL = "cannot tell with these measurements"
VERDICTS = (LIKELY_MISSING, NOT_INDICATED, CANNOT_TELL)

# A projected column whose norm is below this fraction of the unprojected one is taken as
# lying in span(J_w): QR projection of a vector exactly in the span leaves ~1e-15 of it, so
# 1e-9 separates "absorbed up to rounding" from any fingerprint a measurement could see
# (an absorbed fraction of 1 - 1e-18 is not detectable by any real data set).
_RANK_RTOL = 1e-9


# --------------------------------------------------------------------------- helpers
def _vector(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise InvalidParameterError(f"{name} must be a 1-D array (one value per point); got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidParameterError(f"{name} must be finite; got {a}")
    return a


def _sigma(sigma, n: int) -> np.ndarray:
    s = np.asarray(sigma, dtype=float)
    if s.shape != (n,):
        raise InvalidParameterError(f"sigma must have shape ({n},) like the residual; got {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise InvalidParameterError(
            "sigma must be finite and > 0 at every point (sigma = sqrt(std^2/n + tau^2/m)); "
            f"got {s}. A point with one replicate (std = nan) and m = 1 seed has no noise "
            "estimate: give it replicates, more seeds, or a known measurement std.")
    return s


def _matrix(x, n: int, name: str) -> np.ndarray:
    if x is None:
        return np.zeros((n, 0))
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != n:
        raise InvalidParameterError(f"{name} must have shape ({n}, k) (one row per point); got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidParameterError(f"{name} must be finite; got non-finite entries")
    return a


def _orthonormal_basis(a: np.ndarray) -> np.ndarray:
    """An orthonormal basis (n, rank) of span(a), rank decided by column-pivoted QR.

    Pivoted QR (Golub & Van Loan, *Matrix Computations*, 4th ed., sec. 5.4) reveals the
    rank: |R_jj| falls off a cliff at the rank.  Two base parameters with the same effect
    on every point (a rank-deficient J) then count once, as they should."""
    n, p = a.shape
    if p == 0 or not np.any(a):
        return np.zeros((n, 0))
    # scale columns to unit norm so that the rank test does not depend on parameter units
    norms = np.linalg.norm(a, axis=0)
    keep = norms > 0
    a = a[:, keep] / norms[keep]
    q, r, _ = linalg.qr(a, mode="economic", pivoting=True)
    d = np.abs(np.diag(r))
    rank = int(np.sum(d > _RANK_RTOL * max(d[0], 1e-300) * max(a.shape)))
    return q[:, :rank]


def _project_off(q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x = x - Q Q' x, applied twice ("twice is enough": Giraud et al. 2005,
    Numer. Math. 101:87) so that a vector nearly inside span(Q) loses it to rounding."""
    if q.shape[1] == 0:
        return np.array(x, dtype=float, copy=True)
    y = x - q @ (q.T @ x)
    return y - q @ (q.T @ y)


# --------------------------------------------------------------------------- lack of fit
@dataclass(frozen=True)
class LackOfFit:
    """The lack-of-fit (goodness-of-fit) test of the calibrated model.

    ``chi2 = sum z_i^2`` with ``z_i = r_i / sigma_i``; under the model (and to first order
    in the calibration) chi-square with ``dof = n - n_free`` degrees of freedom: each
    calibrated parameter absorbs one.  ``p_value = P(chi2_dof >= chi2)``.

    When ``dof < 1`` (as many free parameters as points or more — the paper's one funnel
    angle and three free friction coefficients) the data cannot test the model at all:
    ``p_value`` is nan, ``testable`` is False and ``note`` says why.  This is returned,
    not raised, because "the measurements cannot tell" is a legitimate answer of the
    diagnosis (the verdicts then all say so), not a mistake of the caller."""

    chi2: float
    dof: int
    p_value: float
    rms_z: float
    z: np.ndarray
    n_points: int
    n_free: int
    note: str = ""
    #: the smallest p-value the method can give: 1/(1 + N) for a bootstrap of N draws (no draw
    #: as large as the observed χ²: the true p is below it, by how much the draws cannot say),
    #: 0 for the χ² distribution
    p_floor: float = 0.0

    @property
    def testable(self) -> bool:
        return self.dof >= 1

    def p_text(self) -> str:
        """The p-value as a report should print it: "< 5e-05" at a bootstrap's floor."""
        return f"< {self.p_floor:.2g}" if p_at_floor(self.p_value, self.p_floor) else f"{self.p_value:.3g}"

    def passed(self, alpha: float = 0.05) -> bool:
        """True when the test does not reject the model at level ``alpha`` (and can be done)."""
        return self.testable and self.p_value >= alpha

    def summary(self) -> str:
        if not self.testable:
            return f"chi2 = {self.chi2:.3g} on {self.n_points} points, {self.n_free} free parameters: {self.note}"
        return (f"chi2 = {self.chi2:.3g}, dof = {self.dof}, p {p_phrase(self.p_text())}, "
                f"RMS z = {self.rms_z:.3g}")


@dataclass(frozen=True)
class NoiseModel:
    """sigma_i^2 (eq. (1)) as a sum of independently *estimated* variance components.

    variances  (c, n): component j of sigma_i^2, e.g. std_i^2/n_i and tau_i^2/m
    dofs       (c, n): its degrees of freedom (n_i - 1, m - 1; inf: known exactly)

    Why it matters: with 3 replicates and 3 seeds each sigma_i is estimated from 2 + 2
    degrees of freedom and is itself uncertain by a factor ~2; a chi-square test that takes
    it as known rejects a correct model about a third of the time (measured: 33 % at
    alpha = 0.05, 13 points, 2 free parameters), and the score tests ~3 times too often.
    Given a NoiseModel, :func:`lack_of_fit` and :func:`score_tests` take their p-values from a
    parametric bootstrap of the whole chain (noise, estimated sigma, weighted refit, test)
    instead.  The bootstrap plugs in the estimated variances as the truth (Efron &
    Tibshirani 1993, *An Introduction to the Bootstrap*, ch. 6), which makes it somewhat
    conservative when the dofs are this small (measured false-alarm rates 1-3 % at a
    nominal 5 %); pooling variances over points (one tau per experiment, a lab's known
    repeatability) gives more dofs and sharper tests."""

    variances: np.ndarray
    dofs: np.ndarray

    def __post_init__(self):
        v = np.atleast_2d(np.asarray(self.variances, dtype=float))
        d = np.atleast_2d(np.asarray(self.dofs, dtype=float))
        if v.shape != d.shape:
            raise InvalidParameterError(f"variances and dofs must have the same shape (components, points); "
                                        f"got {v.shape} and {d.shape}")
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise InvalidParameterError(f"variances must be finite and >= 0; got {v}")
        if np.any(np.isnan(d)) or np.any(d <= 0):
            raise InvalidParameterError(f"dofs must be > 0 (inf: known exactly); got {d}")
        object.__setattr__(self, "variances", v)
        object.__setattr__(self, "dofs", d)

    @classmethod
    def from_replicates(cls, std, n, tau, m: int) -> "NoiseModel":
        """Eq. (1)'s two components: std_i^2/n_i on n_i - 1 dof (a point with one replicate and
        std nan counts 0, as ``Measurements.variance_of_mean`` does) and tau_i^2/m on m - 1."""
        std, n, tau = (np.asarray(x, dtype=float).reshape(-1) for x in (std, n, tau))
        if int(m) != m or m < 1:
            raise InvalidParameterError(f"m (seeds) must be a whole number >= 1; got {m}")
        vm = np.where((n == 1) & np.isnan(std), 0.0, std ** 2 / n)
        dm = np.where(n > 1, n - 1, np.inf)
        vt = tau ** 2 / m
        dt = np.full_like(vt, m - 1 if m > 1 else np.inf)
        return cls(np.vstack([vm, vt]), np.vstack([dm, dt]))

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(self.variances.sum(axis=0))

    @property
    def effective_dof(self) -> np.ndarray:
        """Satterthwaite's (1946, Biometrics Bull. 2:110) effective dof of each sigma_i^2:
        (sum_j v_j)^2 / sum_j v_j^2/d_j; inf when known.  For reading, not used in the tests."""
        with np.errstate(divide="ignore", invalid="ignore"):
            den = np.sum(np.where(np.isinf(self.dofs), 0.0, self.variances ** 2 / self.dofs), axis=0)
            return np.where(den > 0, self.variances.sum(axis=0) ** 2 / np.where(den > 0, den, 1), np.inf)

    @property
    def n_points(self) -> int:
        return self.variances.shape[1]

    def draw_sigma(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` draws (size, n) of the estimated sigma when the variances are the truth."""
        tot = np.zeros((size, self.n_points))
        for v, d in zip(self.variances, self.dofs):
            finite = np.isfinite(d)
            ratio = np.ones((size, self.n_points))
            if finite.any():
                ratio[:, finite] = rng.chisquare(d[finite], (size, int(finite.sum()))) / d[finite]
            tot += v * ratio
        return np.sqrt(tot)

    def check(self, sigma: np.ndarray) -> None:
        if self.n_points != sigma.size or not np.allclose(self.sigma, sigma, rtol=1e-6, atol=0):
            raise InvalidParameterError(
                "noise.sigma must equal sigma (the same eq. (1)); build both from the same "
                "std, n, tau and m, e.g. sigma = NoiseModel.from_replicates(...).sigma")


def _weighted_base(noise: NoiseModel, jb: np.ndarray, rng, n_sim: int):
    """The null chain a data set goes through, ``n_sim`` times: noise at the plug-in sigma,
    an estimated sigma*, the calibration's weighted refit of the base parameters.  Returns
    the whitening weights w (N, n), the orthonormal basis Q (N, n, p) of each draw's
    whitened J and the whitened residuals (N, n) after the refit."""
    s = noise.sigma
    n = s.size
    w = 1.0 / noise.draw_sigma(rng, n_sim)
    ew = rng.standard_normal((n_sim, n)) * s * w
    qw = _weighted_bases(jb, w)
    return w, qw, _off_bases(qw, ew)


def _weighted_bases(jb: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N, n, p): an orthonormal basis of J whitened by each draw's weights w (N, n) — the
    directions each draw's weighted refit of the base parameters takes up."""
    qj = _orthonormal_basis(jb)                    # same span as J, full column rank
    if qj.shape[1] == 0:
        return np.zeros((*w.shape, 0))
    qw, _ = np.linalg.qr(qj[None, :, :] * w[:, :, None])           # batched reduced QR
    return qw


def _onto_bases(qw: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x (N, n) with each draw's row projected onto its basis qw[N] (what the refit takes up)."""
    return np.einsum("Nip,Np->Ni", qw, np.einsum("Nip,Ni->Np", qw, x))


def _off_bases(qw: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x (N, n) with each draw's row projected off its basis qw[N] (the refit's residual)."""
    return x if qw.shape[2] == 0 else x - _onto_bases(qw, x)


def _simulated_lof_p(chi2, noise, jb, seed, n_sim):
    """P(chi2* >= chi2) under the null chain of :func:`_weighted_base`, as (1 + count)/(1 + N)."""
    _, _, rw = _weighted_base(noise, jb, np.random.default_rng(seed), n_sim)
    chi2_sim = np.sum(rw * rw, axis=1)
    return float((1 + np.sum(chi2_sim >= chi2 * (1 - 1e-12))) / (1 + n_sim))


def lack_of_fit(residual, sigma, n_free: int, *, noise: NoiseModel | None = None, J_base=None,
                seed: int = 20061987, n_sim: int = 20000) -> LackOfFit:
    """The chi-square lack-of-fit test of residuals ``residual`` (measured - predicted,
    (n,)) with uncertainties ``sigma`` (n,, eq. (1) of the module docstring) after
    calibrating ``n_free`` parameters.  See :class:`LackOfFit` for ``dof < 1``.

    ``noise``: how sigma was estimated (:class:`NoiseModel`); the p-value is then that of a
    parametric bootstrap (``n_sim`` draws, fixed ``seed``) instead of chi2_dof, and needs
    ``J_base`` (n, n_free) for the refit when n_free > 0.  Without it sigma is taken as
    known, which is right only for many replicates and seeds."""
    r = _vector(residual, "residual")
    s = _sigma(sigma, r.size)
    if int(n_free) != n_free or n_free < 0:
        raise InvalidParameterError(f"n_free must be a whole number >= 0 (the calibrated parameters); got {n_free}")
    n_free = int(n_free)
    if r.size == 0:
        raise InvalidParameterError("lack_of_fit needs at least one measured point; got none")
    if noise is not None:
        noise.check(s)
    z = r / s
    chi2 = float(z @ z)
    dof = r.size - n_free
    rms = float(np.sqrt(np.mean(z * z)))
    if dof < 1:
        note = (f"no degrees of freedom left ({r.size} points, {n_free} free parameters): the "
                "calibration can fit these measurements exactly, so they cannot test the model; "
                "add measurements or fix parameters")
        return LackOfFit(chi2, dof, float("nan"), rms, z, r.size, n_free, note)
    if noise is None or np.all(np.isinf(noise.dofs) | (noise.variances == 0)):
        return LackOfFit(chi2, dof, float(stats.chi2.sf(chi2, dof)), rms, z, r.size, n_free)
    jb = _matrix(J_base, r.size, "J_base")
    if jb.shape[1] == 0 and n_free > 0:
        raise InvalidParameterError(
            "lack_of_fit with a NoiseModel simulates the calibration's refit: give J_base "
            f"({r.size}, {n_free}), the sensitivities of the means to the free parameters")
    p = _simulated_lof_p(chi2, noise, jb, seed, n_sim)
    nu = noise.effective_dof
    note = (f"p-value by a parametric bootstrap ({n_sim} draws) for sigma estimated with "
            f"{np.min(nu):.3g} to {np.max(nu):.3g} effective degrees of freedom")
    return LackOfFit(chi2, dof, p, rms, z, r.size, n_free, note, p_floor=1.0 / (1 + n_sim))


def p_at_floor(p: float, floor: float) -> bool:
    """True when a bootstrap p-value is its floor 1/(1 + N) (no draw as large): a bound."""
    return floor > 0 and p <= floor * (1 + 1e-9)


def p_phrase(p_text: str) -> str:
    """"= 0.038" or "< 5e-05": a p-value after its sign."""
    return p_text if p_text.startswith("<") else f"= {p_text}"


def _fresh_chain(noise: NoiseModel, jb: np.ndarray, fresh_variance: np.ndarray, model_row: int,
                 rng, n_sim: int) -> np.ndarray:
    """``n_sim`` draws of the fresh-seed statistic under the null: the laboratory's noise e_L,
    the calibration seeds' e_C and the fresh seeds' e_F drawn apart (plug-in variances), an
    estimated sigma*, the weighted refit on e_L - e_C, and chi2_F* = |w*(e_L - e_F - J dθ*)|²."""
    s2 = noise.variances.sum(axis=0)
    v_model = noise.variances[model_row]
    n = s2.size
    w = 1.0 / noise.draw_sigma(rng, n_sim)
    e_lab = rng.standard_normal((n_sim, n)) * np.sqrt(np.clip(s2 - v_model, 0.0, None))
    e_cal = rng.standard_normal((n_sim, n)) * np.sqrt(v_model)
    e_fresh = rng.standard_normal((n_sim, n)) * np.sqrt(fresh_variance)
    # the fresh residual w(e_L − e_F − J dθ*), J dθ* the refit of what the calibration fitted,
    # w(e_L − e_C): its projection onto the basis
    r_fresh = (e_lab - e_fresh) * w - _onto_bases(_weighted_bases(jb, w), (e_lab - e_cal) * w)
    return np.sum(r_fresh * r_fresh, axis=1)


def expected_fresh_chi2(sigma, lab_variance, model_variance, fresh_variance, J_base=None) -> float:
    """E[chi2_F] to first order when sigma is the truth: with S_L, S_M, S_F the laboratory's,
    the calibration seeds' and the fresh seeds' variances over sigma² and P the hat matrix of
    the whitened J, the fresh residual (I - P)e_L + P e_C - e_F has
    E|.|² = tr((I - P)S_L) + tr(P S_M) + tr(S_F)."""
    s = _sigma(sigma, np.size(sigma))
    a, b, f = (np.asarray(v, float) / s ** 2 for v in (lab_variance, model_variance, fresh_variance))
    if J_base is None or np.size(J_base) == 0:
        return float(a.sum() + f.sum())
    q = _orthonormal_basis(_matrix(J_base, s.size, "J_base") / s[:, None])
    h = np.sum(q * q, axis=1)                              # the hat matrix's diagonal
    return float(np.sum((1 - h) * a) + np.sum(h * b) + f.sum())


def fresh_lack_of_fit(residual, sigma, n_free: int, *, noise: NoiseModel, fresh_variance,
                      J_base=None, model_row: int = -1, seed: int = 20061987,
                      n_sim: int = 20000) -> LackOfFit:
    """The lack-of-fit test judged with the model at **fresh seeds**: ``residual`` is the
    measurement minus the model's mean at the calibrated point over seeds the calibration did
    not run (y - mu_F(theta_hat)), ``sigma`` the comparison's (eq. (1) at the calibration's
    seeds), ``fresh_variance`` (n,) the variance of the fresh mean (tau²/m_F).

    Why: a calibration on a chaotic flow chooses among trial points each of which carries its
    own seed noise, and the point it keeps is the one whose noise happened to match the data,
    so the calibrated chi2 sits below its chi-square.  The fresh mean carries none of that
    selection: measured on the DEM negative control (docs/diagnosis/study.md, "Judged at fresh
    seeds", 40 draws) the calibrated chi2 is 3-4 standard errors below the measured noise's
    expectation and chi2_F is not.  The price is power (the model's seed noise enters twice,
    through the calibration and the fresh mean): a misfit of noncentrality 20 was rejected in
    9 of 20 DEM draws here against 17-18 by :func:`lack_of_fit`, which therefore stays the
    loop's judge.  Its null distribution is not chi2_{n-p}: the fresh residual is
    (I - P)e_L + P e_C - e_F to first order (e_L the laboratory's noise, e_C the calibration
    seeds', e_F the fresh seeds', P the calibration's hat matrix), whose expectation
    :func:`expected_fresh_chi2` gives (n when the laboratory's and the model's shares are equal).
    The p-value comes from a parametric bootstrap of that chain with sigma re-estimated as in
    :func:`lack_of_fit` (``noise``'s row ``model_row`` is the model's component tau²/m).
    ``dof`` is reported as n - n_free for reading; the p-value does not use it."""
    r = _vector(residual, "residual")
    s = _sigma(sigma, r.size)
    if int(n_free) != n_free or n_free < 0:
        raise InvalidParameterError(f"n_free must be a whole number >= 0 (the calibrated parameters); got {n_free}")
    noise.check(s)
    fv = _vector(fresh_variance, "fresh_variance")
    if fv.size != r.size or np.any(fv < 0):
        raise InvalidParameterError(f"fresh_variance must be ({r.size},) and >= 0; got {fv}")
    if noise.variances.shape[0] < 2:
        raise InvalidParameterError("fresh_lack_of_fit needs the noise split into the laboratory's "
                                    "and the model's components (NoiseModel.from_replicates)")
    jb = (_matrix(J_base, r.size, "J_base") if n_free else np.zeros((r.size, 0)))
    if jb.shape[1] == 0 and n_free > 0:
        raise InvalidParameterError(f"fresh_lack_of_fit needs J_base ({r.size}, {n_free}) for the refit")
    z = r / s
    chi2 = float(z @ z)
    rms = float(np.sqrt(np.mean(z * z)))
    dof = r.size - int(n_free)
    if dof < 1:
        # with P = I the fresh residual is e_C - e_F: it would test the model's seed noise
        # against itself, not the model
        return LackOfFit(chi2, dof, float("nan"), rms, z, r.size, int(n_free),
                         f"no degrees of freedom left ({r.size} points, {n_free} free parameters): "
                         "these measurements cannot test the model, at any seeds")
    sim = _fresh_chain(noise, jb, fv, model_row, np.random.default_rng(seed), n_sim)
    p = float((1 + np.sum(sim >= chi2 * (1 - 1e-12))) / (1 + n_sim))
    v_model = noise.variances[model_row]
    expected = expected_fresh_chi2(s, np.clip(s ** 2 - v_model, 0.0, None), v_model, fv, jb)
    note = (f"the model at fresh seeds: chi2's expectation under the null {expected:.3g} "
            f"(not {dof}); p-value by a parametric bootstrap ({n_sim} draws)")
    return LackOfFit(chi2, dof, p, rms, z, r.size, int(n_free), note, p_floor=1.0 / (1 + n_sim))


# --------------------------------------------------------------------------- score tests
@dataclass
class EffectScore:
    """The score test of one candidate effect (fields in the contract's order first).

    effect             the effect's name
    statistic          the LM statistic (5), or its one-sided form (7)
    dof                k_e, the effect's number of parameters (the rank seen, when smaller, is
                       ``rank``)
    p_value            P(statistic this large | effect absent): chi2_k, or chi-bar-square
    p_adjusted         Holm-adjusted across the effects tested together
    explained_share    statistic / chi2 of the lack of fit: the share of the misfit the effect
                       removes when fitted (with the base parameters refitted), to first order
    absorbed_fraction  1 - |M s_w|^2/|s_w|^2 of the *least absorbed direction* of the effect's
                       column space (for k = 1 the formula itself; for k > 1 the smallest over
                       all combinations of its columns, i.e. one minus the largest
                       |M v|^2/|v|^2, v in span(S_w); per column in ``absorbed_by_column``)
    estimate           {parameter: one-step estimate (6)} in parameter units, clipped to the
                       physical cone when a sign constraint forbids the unconstrained step
    fingerprint        S_w (n, k): the whitened sensitivities (per unit of each parameter)
    projected          A = M S_w (n, k): what the base parameters cannot mimic
    """

    effect: str
    statistic: float
    dof: int
    p_value: float
    p_adjusted: float
    explained_share: float
    absorbed_fraction: float
    estimate: dict
    fingerprint: np.ndarray
    projected: np.ndarray
    parameters: tuple = ()
    null: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shift: np.ndarray = field(default_factory=lambda: np.zeros(0))
    shift_std: np.ndarray = field(default_factory=lambda: np.zeros(0))
    absorbed_by_column: np.ndarray = field(default_factory=lambda: np.zeros(0))
    signs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    rank: int = 0
    note: str = ""
    #: the smallest p the bootstrap can give, 1/(1 + n_sim) (0: a closed-form distribution).
    #: At it, no draw was as large as the statistic: p and p_adjusted are upper bounds
    p_floor: float = 0.0

    @property
    def one_sided(self) -> bool:
        return bool(np.any(self.signs != 0))

    @property
    def at_floor(self) -> bool:
        """True when the bootstrap saw no draw as large: the p-values are bounds."""
        return p_at_floor(self.p_value, self.p_floor)

    def p_text(self) -> str:
        return f"< {self.p_floor:.2g}" if self.at_floor else f"{self.p_value:.3g}"

    def p_adjusted_text(self) -> str:
        # the adjustment only grows with the p-values, so at the floor it is a bound too
        return f"< {self.p_adjusted:.2g}" if self.at_floor else f"{self.p_adjusted:.3g}"

    def estimate_text(self) -> str:
        return "; ".join(f"{k}={v:.4g}" for k, v in self.estimate.items())


def chi_bar_square_sf(t, weights: Sequence[float], offset: int = 0):
    """P(T >= t) for T ~ sum_i weights[i] chi2_{i + offset} (chi2_0 = a point mass at 0).

    Silvapulle & Sen (2005) ch. 3.  t <= 0 gives 1.  ``t`` may be an array."""
    t = np.asarray(t, dtype=float)
    p = np.zeros_like(t)
    for i, w in enumerate(weights):
        d = i + offset
        if w == 0 or d == 0:
            continue
        p = p + w * stats.chi2.sf(t, d)
    p = np.where(t > 0, np.minimum(1.0, p), 1.0)
    return float(p) if p.ndim == 0 else p


def _cone_fit(a: np.ndarray, b: np.ndarray, signs: np.ndarray):
    """min over eta in the cone {signs_j * eta_j >= 0} of |b - a eta|^2, for every column of b.

    ``a`` (r, k), ``b`` (r, N).  Exact by enumeration of the cone's faces: the minimum of a
    convex quadratic over a polyhedral cone is the unconstrained minimum on the linear span
    of one face that is feasible there (Silvapulle & Sen 2005 ch. 3), so the smallest
    residual among feasible face solutions is the answer.  2^q faces for q constrained
    parameters (q <= 10 accepted; effects have one or two).  Returns (eta (k, N), rss (N,),
    dim (N,)) with dim the rank of the columns not held at the boundary (the face's dimension)."""
    k = a.shape[1]
    con = np.flatnonzero(signs != 0)
    if con.size > 10:
        raise InvalidParameterError(f"at most 10 sign-constrained parameters per effect; got {con.size}")
    n_draw = b.shape[1]
    best_rss = np.full(n_draw, np.inf)
    best_eta = np.zeros((k, n_draw))
    best_dim = np.zeros(n_draw, dtype=int)
    for n_active in range(con.size + 1):
        for active in itertools.combinations(con, n_active):
            free = np.array([j for j in range(k) if j not in active], dtype=int)
            eta = np.zeros((k, n_draw))
            if free.size:
                sub = a[:, free]
                coef = np.linalg.pinv(sub) @ b
                eta[free] = coef
                dim = np.linalg.matrix_rank(sub) if np.any(sub) else 0
            else:
                dim = 0
            rss = np.sum((b - a @ eta) ** 2, axis=0)
            feasible = np.all(signs[:, None] * eta >= -1e-12 * (1 + np.abs(eta)), axis=0)
            # strictly better (beyond rounding) than the best feasible face found so far
            better = feasible & (np.isinf(best_rss) | (rss < best_rss - 1e-12 * (1 + rss)))
            best_rss = np.where(better, rss, best_rss)
            best_eta[:, better] = eta[:, better]
            best_dim = np.where(better, dim, best_dim)
    # clip rounding-level sign violations onto the boundary
    viol = signs[:, None] * best_eta < 0
    best_eta[viol] = 0.0
    return best_eta, best_rss, best_dim


def _orthant_weights_2(cov: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """Closed-form chi-bar-square weights for two sign-constrained parameters with estimate
    covariance ``cov`` (Kudo 1963; Silvapulle & Sen 2005 ch. 3): with rho the
    correlation of the signed estimates, w2 = 1/4 + asin(rho)/(2 pi) (probability that a
    bivariate normal lands in the orthant), w1 = 1/2, w0 = 1/2 - w2."""
    rho = signs[0] * signs[1] * cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])
    rho = max(-1.0, min(1.0, rho))
    w2 = 0.25 + math.asin(rho) / (2 * math.pi)
    return np.array([0.5 - w2, 0.5, w2])


def _chi_bar_weights(a_r: np.ndarray, signs: np.ndarray, rng_seed: int, n_draws: int):
    """Weights of the chi-bar-square null distribution of (7) for the effect's projected
    fingerprint ``a_r`` (r, k) in an orthonormal basis of its span.

    Under the null the part of M r_w in span(A) is z ~ N(0, I_r); the weight w_i is the
    probability that the constrained fit lies on an i-dimensional face.  Closed form for
    full rank with q <= 2 constrained parameters; otherwise a seeded Monte Carlo (the same
    seed gives the same p-value, so a report is reproducible; the weights' standard error
    is below 0.5/sqrt(n_draws))."""
    r, k = a_r.shape
    con = np.flatnonzero(signs != 0)
    full_rank = r == k and np.linalg.matrix_rank(a_r) == k
    if full_rank and con.size <= 2:
        cov = np.linalg.inv(a_r.T @ a_r)
        n_free = k - con.size
        if con.size == 1:
            w = np.array([0.5, 0.5])
        else:
            cc = cov[np.ix_(con, con)]   # the marginal covariance of the constrained estimates
            w = _orthant_weights_2(cc, signs[con])
        return w, n_free
    rng = np.random.default_rng(rng_seed)
    z = rng.standard_normal((r, n_draws))
    _, _, dim = _cone_fit(a_r, z, signs)
    w = np.bincount(dim, minlength=r + 1) / n_draws
    return w, 0


class _EffectGeometry:
    """What the score test of one effect needs that does not depend on the residual:
    its projected fingerprint, an orthonormal basis of its span, the absorbed fractions,
    the estimate's covariance and (one-sided) the chi-bar-square weights.  Built once,
    evaluated on one residual (``score_tests``) or on thousands (``score_statistics``, for
    the null distribution and the min-p adjustment)."""

    def __init__(self, name, q, sw, sg, pnames, seed, n_draws):
        self.name, self.sw, self.signs, self.pnames = name, sw, sg, pnames
        k = sw.shape[1]
        a = _project_off(q, sw)                                   # eq. (3)
        col2 = np.sum(sw * sw, axis=0)
        pcol2 = np.sum(a * a, axis=0)
        self.notes = []
        self.absorbed_cols = np.clip(
            np.where(col2 > 0, 1.0 - pcol2 / np.where(col2 > 0, col2, 1.0), 1.0), 0.0, 1.0)
        if np.any(col2 == 0):
            self.notes.append("zero sensitivity of " + ", ".join(
                pnames[j] for j in np.flatnonzero(col2 == 0)) + ": it moves no measured point")
        # the visible part: columns not absorbed up to rounding (see _RANK_RTOL)
        self.visible = pcol2 > (_RANK_RTOL ** 2) * np.maximum(col2, 1e-300)
        a_vis = np.where(self.visible[None, :], a, 0.0)
        # what is left of the fingerprint, rounding noise of absorbed columns set to 0 (their
        # "direction" would otherwise be noise, and so would their similarity to others)
        self.projected = a_vis
        self.qa = _orthonormal_basis(a_vis)
        self.rank = self.qa.shape[1]
        # absorbed fraction of the least absorbed direction: 1 - max |M v|^2/|v|^2 over v in
        # span(S_w) = 1 - (largest singular value of M Q_s)^2 with Q_s a basis of span(S_w)
        qs = _orthonormal_basis(sw)
        if self.rank == 0 or qs.shape[1] == 0:
            self.absorbed = 1.0
            if np.any(col2 > 0):
                self.notes.append("fully absorbed: the base parameters can mimic its whole fingerprint")
        else:
            sv = np.linalg.svd(_project_off(q, qs), compute_uv=False)
            self.absorbed = float(np.clip(1.0 - sv[0] ** 2, 0.0, 1.0))
        if self.rank and self.rank < k:
            self.notes.append(f"only {self.rank} of its {k} directions are visible after the projection")
        self.a_r = self.qa.T @ a_vis                              # (rank, k)
        self.pinv = np.linalg.pinv(self.a_r) if self.rank else np.zeros((k, 0))
        if self.rank:
            cov = np.linalg.pinv(a_vis.T @ a_vis)                  # eq. (6)
            self.shift_std = np.where(self.visible, np.sqrt(np.clip(np.diag(cov), 0, None)), np.inf)
        else:
            self.shift_std = np.full(k, np.inf)
        self.constrained = bool(np.any(sg != 0))
        if self.constrained and self.rank:
            if k == 1:
                self.weights, self.offset = np.array([0.5, 0.5]), 0    # eq. (8)
            else:
                self.weights, self.offset = _chi_bar_weights(self.a_r, sg, seed, n_draws)

    def evaluate(self, mr: np.ndarray):
        """Statistic (N,), p-value (N,) and shift (k, N) for projected whitened residuals
        ``mr`` (n, N)."""
        n_draw = mr.shape[1]
        k = self.sw.shape[1]
        if self.rank == 0:
            return np.zeros(n_draw), np.ones(n_draw), np.zeros((k, n_draw))
        b = self.qa.T @ mr                 # the residual's part in span(A), orthonormal coords
        bb = np.sum(b * b, axis=0)
        if not self.constrained:
            shift = self.pinv @ b
            stat = bb                      # = u'(A'A)^-1 u, eq. (5), in this basis
            return stat, stats.chi2.sf(stat, self.rank), shift
        if k == 1:
            shift = self.pinv @ b
            ok = self.signs[0] * shift[0] > 0
            stat = np.where(ok, bb, 0.0)
            shift = np.where(ok[None, :], shift, 0.0)
        else:
            shift, rss, _ = _cone_fit(self.a_r, b, self.signs)
            stat = np.maximum(0.0, bb - rss)                       # eq. (7)
        p = chi_bar_square_sf(stat, self.weights, self.offset)
        return stat, np.atleast_1d(p), shift


def _prepare(residuals, sigma, J_base, sensitivities, signs, parameters, seed, n_draws):
    """Validate the inputs and build the geometry of every effect; returns the whitened
    residuals (n, N), their projection, the geometries."""
    r = np.asarray(residuals, dtype=float)
    if r.ndim not in (1, 2) or not np.all(np.isfinite(r)):
        raise InvalidParameterError(f"residual must be a finite (n,) array (or (N, n) draws); got shape {r.shape}")
    r2 = r[None, :] if r.ndim == 1 else r
    n = r2.shape[1]
    s = _sigma(sigma, n)
    if not isinstance(sensitivities, Mapping) or not sensitivities:
        raise InvalidParameterError("sensitivities must be a non-empty dict {effect name: (n, k) array}")
    signs = dict(signs or {})
    unknown = set(signs) - set(sensitivities)
    if unknown:
        raise InvalidParameterError(f"signs given for effects without sensitivities: {sorted(unknown)}; "
                                    f"valid: {sorted(sensitivities)}")
    jw = _matrix(J_base, n, "J_base") / s[:, None]
    q = _orthonormal_basis(jw)
    rw = (r2 / s[None, :]).T                                      # (n, N)
    mr = _project_off(q, rw)
    geoms = []
    for name, sens in sensitivities.items():
        sw = _matrix(sens, n, f"sensitivities[{name!r}]") / s[:, None]
        k = sw.shape[1]
        if k == 0:
            raise InvalidParameterError(f"sensitivities[{name!r}] has no columns; an effect needs >= 1 parameter")
        sg = np.asarray(signs.get(name, np.zeros(k)), dtype=float).reshape(-1)
        if sg.size == 1 and k > 1:
            sg = np.repeat(sg, k)
        if sg.shape != (k,) or not np.all(np.isin(sg, (-1, 0, 1))):
            raise InvalidParameterError(f"signs[{name!r}] must be {k} values of +1, -1 or 0; got {sg}")
        sg = sg.astype(int)
        pnames = tuple(parameters[name]) if parameters and name in parameters else tuple(
            f"{name}[{j}]" for j in range(k))
        if len(pnames) != k:
            raise InvalidParameterError(f"parameters[{name!r}] must name {k} parameters; got {pnames}")
        geoms.append(_EffectGeometry(name, q, sw, sg, pnames, seed, n_draws))
    return s, q, rw, mr, geoms


def score_statistics(residuals, sigma, J_base, sensitivities: Mapping[str, np.ndarray],
                     signs: Mapping[str, Sequence[int]] | None = None, *, seed: int = 20061987,
                     n_draws: int = 20000) -> dict:
    """The statistics and (unadjusted) p-values of :func:`score_tests` for many residual
    vectors at once: ``residuals`` (N, n), one row per draw.  For simulation studies (the
    null distribution, power, false-alarm rates); returns {effect: (statistic (N,),
    p_value (N,))}."""
    _, _, _, mr, geoms = _prepare(residuals, sigma, J_base, sensitivities, signs, None, seed, n_draws)
    out = {}
    for g in geoms:
        stat, p, _ = g.evaluate(mr)
        out[g.name] = (stat, p)
    return out


def _min_p_adjusted(q, geoms, p_obs, seed, n_boot):
    """Single-step min-p adjusted p-values (Westfall & Young 1993, *Resampling-Based
    Multiple Testing*, Wiley, ch. 2) by a parametric bootstrap: under the joint null
    the whitened residual is M eps with eps ~ N(0, I), so drawing eps gives the joint null
    distribution of every effect's p-value at once, with the correlation between the tests
    that Holm ignores.  p_adj(e) = P(min_f p*_f <= p_e), estimated as (1 + count) / (1 + B)."""
    rng = np.random.default_rng(seed + 1)
    n = geoms[0].sw.shape[0]
    eps = rng.standard_normal((n, n_boot))
    mr = _project_off(q, eps)
    pmin = np.ones(n_boot)
    for g in geoms:
        _, p, _ = g.evaluate(mr)
        pmin = np.minimum(pmin, p)
    pmin.sort()
    count = np.searchsorted(pmin, np.asarray(p_obs) * (1 + 1e-12), side="right")
    return np.minimum(1.0, (1.0 + count) / (1.0 + n_boot))


def _cone_max(g: np.ndarray, u: np.ndarray, signs: np.ndarray) -> np.ndarray:
    """max over eta in the cone {signs_j eta_j >= 0} of 2 eta'u - eta'G eta, for stacks
    G (N, k, k) = A'A and u (N, k) = A'r: the statistic (7) written with the score u (the drop
    in |r - A eta|^2 from eta = 0 to the best physical eta).  Unconstrained: u'G^+u, eq. (5).
    Faces enumerated as in :func:`_cone_fit`; each draw its own G (weights differ per draw)."""
    n_draw, k = u.shape
    con = np.flatnonzero(signs != 0)
    best = np.zeros(n_draw)               # the face with every constrained parameter at 0 ...
    for n_active in range(con.size + 1):
        for active in itertools.combinations(con, n_active):
            free = np.array([j for j in range(k) if j not in active], dtype=int)
            if free.size == 0:
                continue                  # ... is eta = 0 when all are constrained: value 0
            gi = np.linalg.pinv(g[:, free][:, :, free])
            eta = np.einsum("Nij,Nj->Ni", gi, u[:, free])
            val = np.einsum("Ni,Ni->N", u[:, free], eta)
            sg = signs[free]
            feasible = np.all(sg[None, :] * eta >= -1e-12 * (1 + np.abs(eta)), axis=1)
            best = np.where(feasible, np.maximum(best, val), best)
    return np.maximum(best, 0.0)


def _bootstrap_statistics(noise, jb, geoms, s, seed, n_sim):
    """Every effect's statistic on ``n_sim`` draws of the null chain (see
    :func:`_weighted_base`): (E, N).  The fingerprints are whitened with each draw's own
    estimated sigma, as the real data's were."""
    w, qw, rw = _weighted_base(noise, jb, np.random.default_rng(seed + 2), n_sim)
    out = []
    for g in geoms:
        sens = g.sw * s[:, None]                                   # back to measurement units
        sw = sens[None, :, :] * w[:, :, None]                      # (N, n, k)
        if qw.shape[2]:
            a = sw - np.einsum("Nip,Npk->Nik", qw, np.einsum("Nip,Nik->Npk", qw, sw))
        else:
            a = sw
        a = a * g.visible[None, None, :]
        u = np.einsum("Nik,Ni->Nk", a, rw)
        gram = np.einsum("Nik,Nil->Nkl", a, a)
        out.append(_cone_max(gram, u, g.signs))
    return np.array(out)


def _min_p_from_bootstrap(boot: np.ndarray, p_obs) -> np.ndarray:
    """Min-p adjustment (Westfall & Young 1993) from bootstrap statistics (E, N): each draw's
    p-value per effect is its statistic's upper-tail rank among the draws of that effect."""
    e, n = boot.shape
    # p*_{e,d} = #(T*_e >= T*_{e,d}) / N, by sorting each row
    pstar = np.empty_like(boot)
    for i in range(e):
        srt = np.sort(boot[i])
        pstar[i] = (n - np.searchsorted(srt, boot[i], side="left")) / n
    pmin = np.sort(pstar.min(axis=0))
    count = np.searchsorted(pmin, np.asarray(p_obs) * (1 + 1e-12), side="right")
    return np.minimum(1.0, (1.0 + count) / (1.0 + n))


def score_tests(residual, sigma, J_base, sensitivities: Mapping[str, np.ndarray],
                signs: Mapping[str, Sequence[int]] | None = None, *, adjust: str = "holm",
                parameters: Mapping[str, Sequence[str]] | None = None,
                nulls: Mapping[str, Sequence[float]] | None = None,
                chi2_total: float | None = None, seed: int = 20061987,
                n_draws: int = 20000, noise: NoiseModel | None = None,
                n_sim: int = 4000) -> list[EffectScore]:
    """Score (Lagrange-multiplier) tests of every candidate effect; see the module docstring.

    residual       (n,) measured - predicted at the calibrated baseline
    sigma          (n,) eq. (1)
    J_base         (n, p) d mean / d free base parameter at the calibrated values; None or
                   (n, 0) when nothing is free (then nothing is projected off)
    sensitivities  {effect: (n, k_e)} d mean / d effect parameter at its null value, in the
                   parameter's units (a 1-D array is one parameter)
    signs          {effect: (k_e,) of +1 / -1 / 0}: +1 only values >= null are physical, -1
                   only <=, 0 either way; missing effects are two-sided
    adjust         "holm" (Holm 1979; the default: valid for any dependence, no simulation),
                   "minp" (Westfall & Young's min-p by a parametric bootstrap of n_draws: less
                   conservative when effects are correlated, resolution 1/n_draws), or "none"
                   (p_adjusted = p_value)
    parameters     {effect: parameter names} for ``estimate``; default "<effect>[j]"
    nulls          {effect: null values}; default 0, i.e. ``estimate`` is then the shift
    chi2_total     the lack of fit's chi2 for ``explained_share`` (default |r_w|^2)
    seed, n_draws  for the Monte Carlo chi-bar weights of >2 constrained parameters and the
                   min-p bootstrap: fixed, so the same inputs give the same report
    noise, n_sim   how sigma was estimated (:class:`NoiseModel`): the p-values (and the
                   min-p adjustment) then come from ``n_sim`` draws of a parametric bootstrap of
                   the whole chain (noise, estimated sigma, weighted refit, statistic): resolution
                   1/n_sim.  None: sigma known, the closed-form distributions

    Returns one :class:`EffectScore` per effect, in the order given (sort by ``statistic``
    for a ranking).  Degenerate inputs give defined numbers and a ``note``: an effect that
    moves no point, or only along what the base parameters can absorb, has statistic 0,
    p 1, absorbed fraction 1 and its estimate at the null."""
    r = _vector(residual, "residual")
    if adjust not in ("holm", "minp", "none"):
        raise InvalidParameterError(f"adjust must be 'holm', 'minp' or 'none'; got {adjust!r}")
    s, q, rw, mr, geoms = _prepare(r, sigma, J_base, sensitivities, signs, parameters, seed, n_draws)
    if noise is not None:
        noise.check(s)
    chi2 = float(rw[:, 0] @ rw[:, 0]) if chi2_total is None else float(chi2_total)
    out: list[EffectScore] = []
    for g in geoms:
        k = g.sw.shape[1]
        null = (np.asarray(nulls[g.name], dtype=float).reshape(-1)
                if nulls and g.name in nulls else np.zeros(k))
        if null.shape != (k,):
            raise InvalidParameterError(f"nulls[{g.name!r}] must have {k} values; got {null}")
        stat, p, shift = g.evaluate(mr)
        stat, p, shift = float(stat[0]), float(p[0]), shift[:, 0]
        notes = list(g.notes)
        if g.constrained and g.rank and stat == 0:
            notes.append("score has the unphysical sign: statistic 0, estimate at the null")
        if chi2 <= 0:
            notes.append("chi2 of the lack of fit is 0: explained share set to 0")
        out.append(EffectScore(
            effect=g.name, statistic=stat, dof=k, p_value=p, p_adjusted=p,
            explained_share=float(stat / chi2) if chi2 > 0 else 0.0,
            absorbed_fraction=g.absorbed,
            estimate={pn: float(v) for pn, v in zip(g.pnames, null + shift)},
            fingerprint=g.sw, projected=g.projected, parameters=g.pnames, null=null,
            shift=shift, shift_std=g.shift_std, absorbed_by_column=g.absorbed_cols,
            signs=g.signs, rank=g.rank, note="; ".join(notes)))
    boot = None
    if noise is not None and not np.all(np.isinf(noise.dofs) | (noise.variances == 0)):
        jb = _matrix(J_base, r.size, "J_base")
        boot = _bootstrap_statistics(noise, jb, geoms, s, seed, n_sim)       # (E, N)
        for e, tb in zip(out, boot):
            if e.rank:     # an invisible effect keeps p = 1
                e.p_value = float((1 + np.sum(tb >= e.statistic * (1 - 1e-12))) / (1 + n_sim))
                e.p_adjusted = e.p_value
                e.p_floor = 1.0 / (1 + n_sim)
    p_obs = [e.p_value for e in out]
    if adjust == "holm":
        adj = holm(p_obs)
    elif adjust == "minp" and boot is not None:
        adj = _min_p_from_bootstrap(boot, p_obs)
    elif adjust == "minp":
        adj = _min_p_adjusted(q, geoms, p_obs, seed, n_draws)
    else:
        adj = p_obs
    for e, pa in zip(out, adj):
        e.p_adjusted = float(pa)
    return out


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's (1979) step-down adjusted p-values, in the input order.

    Sort the K p-values, p_(1) <= ... <= p_(K); the adjusted value of the i-th smallest is
    max_{j <= i} min(1, (K - j + 1) p_(j)).  Rejecting where the adjusted p < alpha is
    Holm's sequentially rejective procedure, which keeps the probability of any false
    rejection <= alpha whatever the dependence between the tests."""
    p = np.asarray(p_values, dtype=float)
    if p.ndim != 1 or np.any(~np.isfinite(p)) or np.any((p < 0) | (p > 1)):
        raise InvalidParameterError(f"p-values must be a 1-D array of numbers in [0, 1]; got {p}")
    k = p.size
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (k - np.arange(k)) * p[order])
    adj_sorted = np.maximum.accumulate(scaled)
    out = np.empty(k)
    out[order] = adj_sorted
    return out


# --------------------------------------------------------------------------- refits
@dataclass(frozen=True)
class FitComparison:
    """The model before and after a refit with an effect added (the investigate loop's step).

    delta_chi2   chi2 before - chi2 after (> 0: the refit fits better)
    added        free parameters the effect added (0 for a discrete alternative)
    p_value      nested (added > 0): the likelihood-ratio test P(chi2_added >= delta_chi2)
                 (Wilks 1938; for a sign-constrained parameter at its null, half of it:
                 chi-bar-square, Self & Liang 1987); nan for a discrete swap (not nested)
    rms_drop     1 - RMS z after / RMS z before (issue 11 item 7 asks >= 0.5)
    note         how to read it
    """

    delta_chi2: float
    added: int
    p_value: float
    rms_drop: float
    note: str


def compare_fits(before: LackOfFit, after: LackOfFit, added: int | None = None, *,
                 one_sided: bool = False) -> FitComparison:
    """Compare the lack of fit before and after a refit on the same measurements.

    ``added`` defaults to after.n_free - before.n_free.  For a nested refit the drop in
    chi2 is the likelihood-ratio statistic, which to first order equals the score statistic
    of the effect (the score test predicts it; the refit measures it).  A discrete
    alternative (EPSD for CDT, added = 0) is not nested: there is no p-value, and with the
    same number of free parameters the lower chi2 is the better model (Akaike's criterion
    differs by exactly delta_chi2)."""
    if before.n_points != after.n_points:
        raise InvalidParameterError(f"compare fits on the same points; got {before.n_points} and {after.n_points}")
    added = after.n_free - before.n_free if added is None else int(added)
    if added < 0:
        raise InvalidParameterError(f"added must be >= 0 (parameters the effect frees); got {added}")
    d = before.chi2 - after.chi2
    rms_drop = 1.0 - after.rms_z / before.rms_z if before.rms_z > 0 else 0.0
    if added == 0:
        note = ("not nested (a discrete alternative): no p-value; "
                + ("the alternative fits better" if d > 0 else "the alternative fits no better")
                + f" by delta chi2 = {d:.3g} with the same number of free parameters")
        return FitComparison(d, 0, float("nan"), rms_drop, note)
    p = float(stats.chi2.sf(max(d, 0.0), added)) if d > 0 else 1.0
    if one_sided and added == 1 and d > 0:
        p *= 0.5
    note = f"likelihood-ratio test of the {added} added parameter(s): p = {p:.3g}"
    return FitComparison(d, added, p, rms_drop, note)


# --------------------------------------------------------------------------- similarity
def _largest_canonical_correlation(a: np.ndarray, b: np.ndarray) -> float:
    """cos of the smallest principal angle between span(a) and span(b) (Bjorck & Golub 1973,
    Math. Comp. 27:579): the largest singular value of Qa' Qb.  For single columns it is
    |cos| of the angle between them.  0 when either span is empty."""
    qa, qb = _orthonormal_basis(a), _orthonormal_basis(b)
    if qa.shape[1] == 0 or qb.shape[1] == 0:
        return 0.0
    sv = np.linalg.svd(qa.T @ qb, compute_uv=False)
    return float(min(1.0, sv[0]))


def similarity_matrix(scores: Sequence[EffectScore]) -> pd.DataFrame:
    """|cos| between the effects' projected fingerprints (k > 1: the largest canonical
    correlation between the projected column spaces).  1: the measurements see the two
    effects identically (after the base parameters took what they can), so they cannot
    tell them apart; 0: orthogonal.  A fully absorbed effect (no projected fingerprint) has
    similarity 0 with everything (and 1 with itself on the diagonal)."""
    names = [e.effect for e in scores]
    m = np.eye(len(scores))
    for i, j in itertools.combinations(range(len(scores)), 2):
        c = _largest_canonical_correlation(scores[i].projected, scores[j].projected)
        m[i, j] = m[j, i] = c
    return pd.DataFrame(m, index=names, columns=names)


def order_z(statistic_a: float, statistic_b: float, similarity: float) -> float:
    """How many standard errors of the measurement noise put effect a's evidence ahead of b's.

    For a one-parameter effect the score statistic (5) is S = (uᵀr)², u the unit vector of
    its whitened projected fingerprint and r the whitened residual, whose noise has unit
    variance in every direction.  Two effects' evidence then differ by |uᵀr| − |vᵀr|, and
    the noise part of uᵀr − vᵀr (v signed to point the way u does) has variance
    |u − v|² = 2(1 − |cos(u, v)|).  So

        z = (√S_a − √S_b) / √(2 (1 − |cos|)),

    cos the effects' similarity (:func:`similarity_matrix`).  z < 2: another draw of the
    same laboratory's noise could well have ranked b first — the order is not a finding.
    Fingerprints alike (|cos| → 1) make the difference exact, not noisy, but such twins are
    "cannot tell" by :func:`verdicts` already.  For k > 1 parameters, √S is the length of
    r's projection on the effect's column space and cos the largest canonical correlation:
    the same formula, as an approximation."""
    d = np.sqrt(max(float(statistic_a), 0.0)) - np.sqrt(max(float(statistic_b), 0.0))
    var = 2.0 * (1.0 - min(abs(float(similarity)), 1.0))
    if var <= 0.0:
        return float(np.copysign(np.inf, d)) if d else 0.0
    return float(d / np.sqrt(var))


# --------------------------------------------------------------------------- verdicts
def verdicts(scores: Sequence[EffectScore], similarity: pd.DataFrame | None, lof: LackOfFit, *,
             alpha: float = 0.05, absorbed_max: float = 0.9, similar_max: float = 0.95) -> list[str]:
    """One of :data:`VERDICTS` per effect, by these rules in this order:

    1. The lack-of-fit test cannot be done (dof < 1): every effect "cannot tell with these
       measurements" — they do not constrain the model beyond the calibration.
    2. The lack-of-fit test passes (p >= alpha): the report says "nothing missing" (with
       :func:`detectable_shift` for what that is worth); an effect whose fingerprint the base
       parameters absorb (absorbed_fraction >= absorbed_max) is "cannot tell" — the data
       could not have shown it, present or not — and every other effect "not indicated".
    3. Otherwise, per effect e:
       a. absorbed_fraction >= absorbed_max: "cannot tell" (the base parameters can mimic it);
       b. e is *significant* (p_adjusted < alpha) or *plausible* (its own p_value < alpha),
          and another effect f is similar (similarity >= similar_max) and plausible, with at
          least one of the two significant: "cannot tell" (the data would be explained as
          well by either);
       c. e significant: "likely missing";
       d. otherwise "not indicated".
    A sign-forbidden effect has p = 1, so it is never plausible: an effect whose fingerprint
    matches but whose sign the data contradict does not make its twin ambiguous."""
    if not 0 < alpha < 1:
        raise InvalidParameterError(f"alpha must be in (0, 1); got {alpha}")
    if not lof.testable:
        return [CANNOT_TELL] * len(scores)
    if lof.passed(alpha):
        return [CANNOT_TELL if e.absorbed_fraction >= absorbed_max else NOT_INDICATED
                for e in scores]
    if similarity is None:
        similarity = similarity_matrix(scores)
    names = [e.effect for e in scores]
    missing = [nm for nm in names if nm not in similarity.index or nm not in similarity.columns]
    if missing:
        raise InvalidParameterError(f"similarity lacks the effects {missing}; build it with "
                                    "similarity_matrix(scores)")
    sim = similarity.loc[names, names].to_numpy()
    sig = np.array([e.p_adjusted < alpha for e in scores])
    plaus = np.array([e.p_value < alpha for e in scores])
    out = []
    for i, e in enumerate(scores):
        if e.absorbed_fraction >= absorbed_max:
            out.append(CANNOT_TELL)
            continue
        twin = any(j != i and sim[i, j] >= similar_max and plaus[j] and (sig[i] or sig[j])
                   for j in range(len(scores)))
        if (sig[i] or plaus[i]) and twin:
            out.append(CANNOT_TELL)
        elif sig[i]:
            out.append(LIKELY_MISSING)
        else:
            out.append(NOT_INDICATED)
    return out


# --------------------------------------------------------------------------- detectable shift
def _noncentrality_for_power(dof: int, alpha: float, power: float) -> float:
    """lambda with P(chi2'_dof(lambda) > chi2_dof quantile 1-alpha) = power (noncentral
    chi-square: Johnson, Kotz & Balakrishnan, *Continuous Univariate Distributions* vol. 2,
    ch. 29)."""
    c = stats.chi2.isf(alpha, dof)
    f = lambda lam: stats.ncx2.sf(c, dof, lam) - power if lam > 0 else alpha - power
    hi = 1.0
    while f(hi) < 0:
        hi *= 2
    return float(optimize.brentq(f, 0.0, hi, xtol=1e-12, rtol=1e-12))


def detectable_shift(sigma, J_base, alpha: float = 0.05, power: float = 0.8,
                     n_free: int | None = None) -> np.ndarray:
    """The smallest shift of each point's mean that the lack-of-fit test would have revealed.

    A shift delta of point i alone (the model wrong there by delta) moves the whitened
    residual by delta/sigma_i e_i; the calibration then absorbs its part in span(J_w), so the
    chi2 gains the noncentrality lambda = (delta/sigma_i)^2 (1 - h_ii), with h_ii the
    leverage of point i (the diagonal of the projector onto span(J_w); Cook & Weisberg 1982,
    *Residuals and Influence in Regression*, ch. 2).  The test (chi2 > its 1-alpha
    quantile on dof = n - n_free) rejects with probability ``power`` when lambda reaches
    lambda*(dof, alpha, power), so

        delta_i = sigma_i sqrt(lambda* / (1 - h_ii))                                   (9)

    in the units of the measurement; inf where h_ii = 1 (the base parameters absorb a
    shift of that point entirely) and everywhere when dof < 1.  ``n_free`` defaults to the
    number of columns of J_base (as :func:`lack_of_fit` is called)."""
    n = np.asarray(sigma).size
    s = _sigma(sigma, n)
    if not (0 < alpha < 1 and alpha < power < 1):
        raise InvalidParameterError(f"need 0 < alpha < power < 1; got alpha={alpha}, power={power}")
    j = _matrix(J_base, n, "J_base")
    n_free = j.shape[1] if n_free is None else int(n_free)
    dof = n - n_free
    if dof < 1:
        return np.full(n, np.inf)
    q = _orthonormal_basis(j / s[:, None])
    h = np.sum(q * q, axis=1)
    lam = _noncentrality_for_power(dof, alpha, power)
    free = 1.0 - h
    with np.errstate(divide="ignore"):
        out = np.where(free > _RANK_RTOL, s * np.sqrt(lam / np.maximum(free, 1e-300)), np.inf)
    return out


def detectable_effect(sigma, J_base, sensitivities: Mapping[str, np.ndarray],
                      signs: Mapping[str, Sequence[int]] | None = None, *, alpha: float = 0.05,
                      power: float = 0.8, n_tests: int | None = None, n_draws: int = 4000,
                      seed: int = 20061987) -> dict:
    """The smallest size of each effect that its score test would have revealed.

    :func:`detectable_shift` answers "how large a misfit of one point would these
    measurements have seen"; this answers the question a user asks of a passing fit: *how
    large could each effect be and still go unseen?*  For parameter j of an effect, moved
    alone by t from its null value in its physical direction (either way when two-sided),
    the measured means move by t s_j; the calibration absorbs the part in span(J_w), so the
    projected whitened residual is t a_j + M e (a_j = M s_j/σ, M the projector off the base
    parameters' columns, e the whitened noise).  The effect is flagged when its test's
    p-value is below alpha / ``n_tests`` — the least Holm's procedure over the ``n_tests``
    effects tested together asks of the strongest one (Holm 1979) — and the returned size
    is the smallest t at which that happens with probability ``power``.

    The power comes from ``n_draws`` draws of e ~ N(0, I) with a fixed ``seed`` (the same
    draws at every t, so the bisection on t sees a monotone curve), through the very test
    :func:`score_tests` applies (χ², or χ̄² for sign-constrained parameters).  For a
    one-parameter one-sided effect it is the closed form
    (z_{1−alpha/K} + z_power) / |a_j| (Cohen 1988, *Statistical Power Analysis*, ch. 12;
    checked in tests/test_diagnosis_statistics.py).  sigma is taken as known, so the sizes
    are the least a test could do: with sigma estimated from few replicates and seeds the
    real test needs more.  They are linear in the effect: a fingerprint measured over one
    finite-difference step says nothing certain far beyond it (the caller shows the step).

    Returns {effect: (k,) sizes in parameter units, > 0; inf where a parameter's fingerprint
    is absorbed by the base parameters (to rounding) or zero}."""
    if not (0 < alpha < 1 and alpha < power < 1):
        raise InvalidParameterError(f"need 0 < alpha < power < 1; got alpha={alpha}, power={power}")
    n = np.asarray(sigma).size
    _, q, _, _, geoms = _prepare(np.zeros(n), sigma, J_base, sensitivities, signs, None, seed, 20000)
    level = alpha / (len(geoms) if n_tests is None else int(n_tests))
    noise = _project_off(q, np.random.default_rng(seed).standard_normal((n, int(n_draws))))
    z_need = stats.norm.isf(level) + stats.norm.ppf(power)
    out = {}
    for g in geoms:
        k = g.sw.shape[1]
        sizes = np.full(k, np.inf)
        for j in range(k):
            a = g.projected[:, j]
            norm_a = float(np.linalg.norm(a))
            if g.rank == 0 or not g.visible[j] or norm_a == 0:
                continue
            direction = g.signs[j] if g.signs[j] != 0 else 1

            def hits(t, a=a, direction=direction):
                _, p, _ = g.evaluate(noise + (direction * t) * a[:, None])
                return float(np.mean(p < level))

            lo, hi = 0.0, z_need / norm_a        # the one-parameter, one-sided closed form
            while hits(hi) < power:
                lo, hi = hi, 2.0 * hi
                if hi > 1e6 * z_need / norm_a:   # cannot happen for a visible column
                    hi = np.inf
                    break
            if np.isfinite(hi):
                for _ in range(40):              # bisection to 1e-12 of the bracket
                    mid = 0.5 * (lo + hi)
                    lo, hi = (lo, mid) if hits(mid) >= power else (mid, hi)
            sizes[j] = hi
        out[g.name] = sizes
    return out


# --------------------------------------------------------------------------- separating point
@dataclass(frozen=True)
class Candidates:
    """Points where the model can be evaluated: the measured ones and those that could be.

    labels         (c,) what each point is, e.g. "LiftedCylinder d=6 mm Dc=80 mm: angle_fit_deg"
    sigma          (c,) the uncertainty a measurement there would have (eq. (1): the expected
                   std of the measured mean and the model's seed noise); for measured points
                   their actual sigma
    J_base         (c, p) d mean / d free base parameter at each point
    sensitivities  {effect: (c, k)} d mean / d effect parameter at its null value
    measured       (c,) bool: True for the points already measured (the base parameters are
                   fitted on these), False for the candidates to choose from
    """

    labels: tuple
    sigma: np.ndarray
    J_base: np.ndarray
    sensitivities: Mapping[str, np.ndarray]
    measured: np.ndarray

    def __post_init__(self):
        c = len(self.labels)
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "sigma", _sigma(self.sigma, c))
        object.__setattr__(self, "J_base", _matrix(self.J_base, c, "J_base"))
        object.__setattr__(self, "sensitivities", {
            k: _matrix(v, c, f"sensitivities[{k!r}]") for k, v in self.sensitivities.items()})
        m = np.asarray(self.measured, dtype=bool)
        if m.shape != (c,):
            raise InvalidParameterError(f"measured must be ({c},) booleans; got shape {m.shape}")
        object.__setattr__(self, "measured", m)


@dataclass(frozen=True)
class Separation:
    """Which candidate separates effect ``a`` from ``b`` (or from the base parameters) best.

    table: one row per unmeasured candidate, best first: label, separation (|d|, the
    difference in units of the candidate's sigma), difference (signed, measurement units),
    sigma.  ``best`` is the first label; ``order`` the candidates' indices (into the
    :class:`Candidates`' rows) in the table's order."""

    effect_a: str
    effect_b: str | None
    best: str
    best_index: int
    table: pd.DataFrame
    mimic: dict
    order: np.ndarray | None = None


def separating_point(name_a: str, name_b: str | None, candidates: Candidates, *,
                     amplitude: Sequence[float] | None = None) -> Separation:
    """The unmeasured candidate where effect ``a`` and its best imitation differ most,
    relative to the noise.

    The imitation is what the measured points cannot tell from effect ``a``: the
    combination of the base parameters (and, when ``name_b`` is given, of effect ``b``)
    that best reproduces ``a``'s whitened fingerprint on the measured points, by least
    squares — the changes a calibration with ``b`` would make if ``a`` were the truth:

        (theta, beta) = argmin |S_a,w - J_w theta - S_b,w beta|^2   over measured rows  (10)

    At a candidate c the two explanations then predict means that differ by

        d_c = (S_a(c) - J(c) theta - S_b(c) beta) . amplitude                          (11)

    and the candidate with the largest |d_c| / sigma_c separates best (a measurement there
    would differ by that many standard deviations between the two explanations).
    ``amplitude`` (k_a,) is the size of effect a's parameter shift (e.g. the one-step
    estimate's shift); default 1 per unit of a one-parameter effect, and for k_a > 1 the
    largest |d_c| over unit-norm amplitudes (the row norm)."""
    sens = candidates.sensitivities
    for nm in (name_a, name_b):
        if nm is not None and nm not in sens:
            raise InvalidParameterError(f"no sensitivities for effect {nm!r}; valid: {sorted(sens)}")
    if name_b == name_a:
        raise InvalidParameterError("name_b must differ from name_a (or be None: against the base parameters)")
    meas = candidates.measured
    if not np.any(~meas):
        raise InvalidParameterError("separating_point needs at least one unmeasured candidate (measured=False)")
    s = candidates.sigma
    sa = sens[name_a]
    mimic_cols = [candidates.J_base] + ([sens[name_b]] if name_b is not None else [])
    x = np.hstack(mimic_cols)
    w = 1.0 / s[meas]
    if meas.any() and x.shape[1]:
        coef = np.linalg.lstsq(x[meas] * w[:, None], sa[meas] * w[:, None], rcond=None)[0]
    else:
        coef = np.zeros((x.shape[1], sa.shape[1]))
    diff = sa - x @ coef                      # (c, k_a), eq. (11) per unit of each parameter
    if amplitude is not None:
        amp = np.asarray(amplitude, dtype=float).reshape(-1)
        if amp.shape != (sa.shape[1],):
            raise InvalidParameterError(f"amplitude must have {sa.shape[1]} values; got {amp}")
        d = diff @ amp
        sep = np.abs(d) / s
    elif sa.shape[1] == 1:
        d = diff[:, 0]
        sep = np.abs(d) / s
    else:
        d = np.linalg.norm(diff, axis=1)
        sep = d / s
    idx = np.flatnonzero(~meas)
    order = idx[np.argsort(-sep[idx], kind="stable")]
    table = pd.DataFrame({
        "label": [candidates.labels[i] for i in order],
        "separation": sep[order],
        "difference": d[order],
        "sigma": s[order],
    })
    p = candidates.J_base.shape[1]
    mimic = {"base": coef[:p]}
    if name_b is not None:
        mimic[name_b] = coef[p:]
    return Separation(name_a, name_b, candidates.labels[order[0]], int(order[0]), table, mimic,
                      order=np.asarray(order, int))


# --------------------------------------------------------------------------- the table
COLUMNS = ("effect", "statistic", "p_value", "p_adjusted", "explained_share",
           "absorbed_fraction", "estimate", "verdict")


def _meaning(e: EffectScore, verdict: str, alpha: float, twins: list[str],
             absorbed_max: float = 0.9) -> str:
    """One line saying what the row means, in words (statsmodels' diagnostic-table style:
    the null hypothesis, the outcome, the reading)."""
    h0 = f"H0: {e.effect} absent"
    test = f"{'one-sided ' if e.one_sided else ''}score test, {e.dof} dof"
    if verdict == CANNOT_TELL:
        if e.absorbed_fraction >= absorbed_max or e.rank == 0:
            why = (f"the base parameters can mimic {100 * e.absorbed_fraction:.0f} % of its fingerprint")
        elif twins:
            why = "the measurements see it like " + ", ".join(twins)
        else:
            why = "the measurements cannot test the model (no degrees of freedom)"
        return f"{h0} ({test}): cannot tell — {why}"
    if verdict == LIKELY_MISSING:
        return (f"{h0} ({test}): rejected (p_adj {p_phrase(e.p_adjusted_text())} < {alpha}); fitting it would "
                f"remove {100 * e.explained_share:.0f} % of chi2; one-step estimate {e.estimate_text()}")
    if e.one_sided and e.statistic == 0:
        return f"{h0} ({test}): not rejected — the data ask for the unphysical sign"
    return f"{h0} ({test}): not rejected (p_adj {p_phrase(e.p_adjusted_text())})"


@dataclass
class DiagnosisTable:
    """The diagnosis in one object: the lack of fit, the score tests, the similarities and
    the verdicts; ``frame()`` is the table of the report (``diagnosis.csv`` without the
    integrator's ``step`` column), ``str()`` a text version with the meaning of each row."""

    lack_of_fit: LackOfFit
    scores: list
    similarity: pd.DataFrame
    verdicts: list
    alpha: float = 0.05
    similar_max: float = 0.95
    detectable: np.ndarray | None = None
    absorbed_max: float = 0.9
    power: float = 0.8

    def twins(self, effect: str) -> list[str]:
        """The other effects whose projected fingerprints are indistinguishable from
        ``effect``'s (similarity >= similar_max), most similar first."""
        row = self.similarity.loc[effect].drop(effect)
        row = row[row >= self.similar_max].sort_values(ascending=False, kind="stable")
        return list(row.index)

    def ambiguous_pairs(self) -> list[tuple[str, str | None]]:
        """(effect, other) for every "cannot tell" effect: ``other`` its most similar plausible
        twin, or None when what it cannot be told from is the base parameters (absorbed) or
        the model is untestable.  Feed each pair to :func:`separating_point`."""
        plaus = {e.effect for e in self.scores if e.p_value < self.alpha}
        out = []
        for e, v in zip(self.scores, self.verdicts):
            if v != CANNOT_TELL:
                continue
            twin = [f for f in self.twins(e.effect) if f in plaus]
            absorbed = e.absorbed_fraction >= self.absorbed_max
            out.append((e.effect, None if absorbed or not twin else twin[0]))
        return out

    def frame(self, meaning: bool = True, step: int | None = None) -> pd.DataFrame:
        """The table, strongest statistic first: the columns of ``diagnosis.csv`` (``step``
        first when given) and, with ``meaning``, a last column saying what each row means."""
        rows = []
        plaus = {e.effect for e in self.scores if e.p_value < self.alpha}
        for e, v in zip(self.scores, self.verdicts):
            twins = [f for f in self.twins(e.effect) if f in plaus]
            row = {"effect": e.effect, "statistic": e.statistic, "p_value": e.p_value,
                   "p_adjusted": e.p_adjusted, "explained_share": e.explained_share,
                   "absorbed_fraction": e.absorbed_fraction, "estimate": e.estimate_text(),
                   "verdict": v}
            if meaning:
                row["meaning"] = _meaning(e, v, self.alpha, twins, self.absorbed_max)
            rows.append(row)
        cols = list(COLUMNS) + (["meaning"] if meaning else [])
        df = pd.DataFrame(rows, columns=cols)
        df = df.sort_values("statistic", ascending=False, kind="stable").reset_index(drop=True)
        if step is not None:
            df.insert(0, "step", step)
        return df

    def markdown(self, labels: Sequence[str] | None = None) -> str:
        """The diagnosis as a Markdown section for ``report.md``: the headline, the lack of fit,
        the table with each row's meaning, the similarity matrix, and (when nothing is
        missing) the detectable shift of every point (``labels``: the points' names)."""
        lof = self.lack_of_fit
        out = [f"**{self.headline()}**", "",
               f"Lack of fit: {lof.summary()}." + (f" {lof.note}." if lof.note and lof.testable else ""), ""]
        df = self.frame()
        out.append("| effect | statistic | p | p (adjusted) | share of chi2 | absorbed | estimate | verdict |")
        out.append("|---|---:|---:|---:|---:|---:|---|---|")
        scores = {e.effect: e for e in self.scores}
        for _, r in df.iterrows():
            e = scores[r.effect]
            out.append(f"| {r.effect} | {r.statistic:.3g} | {e.p_text()} | {e.p_adjusted_text()} | "
                       f"{100 * r.explained_share:.0f} % | {100 * r.absorbed_fraction:.0f} % | "
                       f"{r.estimate} | {r.verdict} |")
        out += [""] + [f"* **{r.effect}**: {r.meaning}" for _, r in df.iterrows()]
        notes = [f"* {e.effect}: {e.note}" for e in self.scores if e.note]
        if notes:
            out += ["", "Notes:"] + notes
        names = list(self.similarity.index)
        out += ["", "Similarity of the projected fingerprints (1: these measurements cannot tell "
                "the two apart):", "", "| | " + " | ".join(names) + " |",
                "|---|" + "---:|" * len(names)]
        for a in names:
            out.append(f"| {a} | " + " | ".join(f"{self.similarity.loc[a, b]:.2f}" for b in names) + " |")
        if self.detectable is not None:
            labels = list(labels) if labels is not None else [f"point {i}" for i in range(len(self.detectable))]
            out += ["", "The smallest shift of each point's mean that the lack-of-fit test would "
                    f"have revealed (alpha {self.alpha}, power {self.power}; inf: the base parameters absorb it):", "",
                    "| point | detectable shift |", "|---|---:|"]
            out += [f"| {lab} | {d:.3g} |" for lab, d in zip(labels, self.detectable)]
        return "\n".join(out) + "\n"

    def headline(self) -> str:
        """One sentence: what the diagnosis concludes."""
        lof = self.lack_of_fit
        if not lof.testable:
            return "cannot tell: " + lof.note
        if lof.passed(self.alpha):
            blind = [e.effect for e, v in zip(self.scores, self.verdicts) if v == CANNOT_TELL]
            tail = (f"; these measurements could not have shown {', '.join(blind)}"
                    if blind else "")
            return (f"nothing missing: the model fits the measurements ({lof.summary()}){tail}")
        ranked = sorted(zip(self.scores, self.verdicts), key=lambda t: -t[0].statistic)
        missing = [e.effect for e, v in ranked if v == LIKELY_MISSING]
        # "cannot tell" comes in two kinds worth naming apart: effects the data would take
        # (p < alpha) but cannot single out, and effects the data cannot see at all
        unclear = [e.effect for e, v in ranked if v == CANNOT_TELL and e.p_value < self.alpha]
        hidden = [e.effect for e, v in ranked if v == CANNOT_TELL and e.p_value >= self.alpha]
        tail = f"; invisible to these measurements: {', '.join(hidden)}" if hidden else ""
        if ranked and ranked[0][1] == LIKELY_MISSING:
            return f"likely missing: {', '.join(missing)}{tail} ({lof.summary()})"
        if unclear:
            text = ("the model does not fit, and these measurements cannot tell whether "
                    f"{' or '.join(unclear)} is missing")
            if missing:
                text += f"; likely missing as well: {', '.join(missing)}"
            return f"{text}{tail} ({lof.summary()})"
        if missing:
            return f"likely missing: {', '.join(missing)}{tail} ({lof.summary()})"
        return ("the model does not fit, but none of the candidate effects explains it: "
                f"something else is missing{tail} ({lof.summary()})")

    def __str__(self) -> str:
        lines = [self.headline(), ""]
        df = self.frame()
        w = max([len("effect")] + [len(x) for x in df["effect"]])
        lines.append(f"{'effect':<{w}}  {'stat':>8}  {'p':>8}  {'p_adj':>8}  {'share':>6}  {'absorb':>6}  verdict")
        lines.append("-" * (w + 60))
        scores = {e.effect: e for e in self.scores}
        for _, row in df.iterrows():
            e = scores[row.effect]
            lines.append(f"{row.effect:<{w}}  {row.statistic:8.3g}  {e.p_text():>8}  "
                         f"{e.p_adjusted_text():>8}  {row.explained_share:6.2f}  "
                         f"{row.absorbed_fraction:6.2f}  {row.verdict}")
            lines.append(f"{'':<{w}}  {row.meaning}")
        return "\n".join(lines)


def diagnosis_table(lof: LackOfFit, scores: Sequence[EffectScore], similarity: pd.DataFrame | None = None,
                    verdict_list: Sequence[str] | None = None, *, alpha: float = 0.05,
                    absorbed_max: float = 0.9, similar_max: float = 0.95,
                    detectable: np.ndarray | None = None) -> DiagnosisTable:
    """Assemble a :class:`DiagnosisTable`; missing pieces are computed with the defaults."""
    scores = list(scores)
    if similarity is None:
        similarity = similarity_matrix(scores)
    if verdict_list is None:
        verdict_list = verdicts(scores, similarity, lof, alpha=alpha,
                                absorbed_max=absorbed_max, similar_max=similar_max)
    return DiagnosisTable(lof, scores, similarity, list(verdict_list), alpha, similar_max, detectable,
                          absorbed_max)


def diagnose(residual, sigma, J_base, sensitivities, signs=None, *, n_free: int | None = None,
             alpha: float = 0.05, absorbed_max: float = 0.9, similar_max: float = 0.95,
             power: float = 0.8, noise: NoiseModel | None = None, **score_kw) -> DiagnosisTable:
    """All of the above in one call: lack of fit, score tests, similarities, verdicts, and
    (when the lack-of-fit test passes) the detectable shifts.  ``n_free`` defaults to the
    number of columns of J_base; ``noise`` (:class:`NoiseModel`) goes to both tests (the
    detectable shifts take sigma as known).  Other keywords go to :func:`score_tests`."""
    r = _vector(residual, "residual")
    jb = _matrix(J_base, r.size, "J_base")
    n_free = jb.shape[1] if n_free is None else n_free
    lof = lack_of_fit(r, sigma, n_free, noise=noise, J_base=jb)
    scores = score_tests(r, sigma, jb, sensitivities, signs, chi2_total=lof.chi2, noise=noise,
                         **score_kw)
    sim = similarity_matrix(scores)
    v = verdicts(scores, sim, lof, alpha=alpha, absorbed_max=absorbed_max, similar_max=similar_max)
    det = detectable_shift(sigma, jb, alpha, power, n_free=n_free) if lof.passed(alpha) else None
    return DiagnosisTable(lof, scores, sim, v, alpha, similar_max, det, absorbed_max, power)
