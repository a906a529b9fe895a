"""Closed-form stand-ins for the three bulk tests, for testing the diagnosis loop in seconds.

They follow the experiment contract (frozen dataclasses taking ``particle_diameter`` — a
diameter or a SizeDistribution —, ``soil_soil``, ``soil_wall`` and ``model`` like the real
tests) but compute their angles from a formula with seed noise instead of running DEM.  The
formulas copy the *structure* the issues describe, which is what the diagnosis must find:

* funnel: cohesion shifts the angle by the same amount at every size and sump (issue 14's
  LIGGGHTS lesson), so a recalibrated μ_r absorbs it; μ_s's effect grows with the size;
* lifted cylinder: cohesion matters more in a narrow cylinder with small grains (low stress,
  faces held: ∝ (0.05/Dc)(0.01/d)); the wall's sliding friction acts through the cylinder wall
  (∝ 0.05/Dc); polydispersity raises the static angles uniformly (a recalibration absorbs it
  there) and the drum's angle more at high speed;
* drum: rolling friction weighs more than sliding friction; the EPSD rolling law lowers the
  dynamic angle more at high speed.

The noise: ``noise`` degrees per seed, half of it common to every parameter value (the part
common random numbers cancel) and half drawn from a hash of all arguments (DEM trajectories
diverge when anything changes).  Registered only when this module is imported (``import refdem.diagnosis.standins``): they are
the diagnosis's test bench and teaching aid, never a substitute for the DEM tests.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import KW_ONLY, dataclass

import numpy as np

from refdem.distributions import SizeDistribution
from refdem.experiments import EXPERIMENTS, Experiment, register_experiment
from refdem.materials import PairProperties
from refdem.observables import Observables
from refdem.serialize import key_rounded, to_jsonable


def _pair(p, default):
    return default if p is None else p


def _size(d):
    """(mean diameter, relative radius spread) of a diameter or a UniformRadius."""
    from refdem.distributions import SizeDistribution, UniformRadius

    if isinstance(d, UniformRadius):
        r = 0.5 * (d.r_min + d.r_max)
        return 2 * r, (d.r_max - d.r_min) / (2 * r)
    if isinstance(d, SizeDistribution):
        return 2 * (3 * d.mean_volume() / (4 * np.pi)) ** (1 / 3), 0.0
    return float(d), 0.0


def _rng(exp, seed, common: bool):
    """The common part depends on the seed and the test's conditions only (so that it cancels
    in a difference between two models at the same seed, as common random numbers do, and is
    independent between conditions, as separate DEM runs are); the other part on every
    argument (a DEM trajectory diverges when anything changes).  Floats are hashed as run keys
    hash them, to 10 significant digits, so that a calibration whose steps differ in the last
    bits between CPUs (refdem/serialize.py, ``content_key``) draws the same noise on both.
    (The formulas themselves take the arguments as given, unlike a DEM experiment's run, which
    computes :meth:`Experiment.as_keyed`: a smooth formula moves by round-off, ~1e-10 of its
    value, where a chaotic trajectory moves by its whole seed spread.)"""
    d = exp.to_dict()
    if common:
        d = {k: v for k, v in d.items() if k not in ("soil_soil", "soil_wall", "model")}
        if not isinstance(exp.particle_diameter, (int, float)):
            d["particle_diameter"] = _size(exp.particle_diameter)[0]
    h = hashlib.sha256(json.dumps(key_rounded(to_jsonable(d)), sort_keys=True, default=str).encode()).digest()
    return np.random.default_rng([seed, int.from_bytes(h[:4], "little"), 7 if common else 11])


def _noise(exp, seed):
    a = _rng(exp, seed, True).standard_normal()
    b = _rng(exp, seed, False).standard_normal()
    return exp.noise * (a + b) / np.sqrt(2.0)


def _choices(model):
    if model is None or isinstance(model, str):
        return {"rolling": "cdt", "cohesion": "none"}
    return {slot: sm.name for slot, sm in model.submodels.items()}


def _inputs(exp):
    """What every stand-in's formula reads: the two pairs, the mean diameter and spread, the
    model's choices and the SJKR energy density (0 unless the cohesion slot is sjkr)."""
    ss, sw = _pair(exp.soil_soil, SOIL), _pair(exp.soil_wall, STEEL)
    d, spread = _size(exp.particle_diameter)
    ch = _choices(exp.model)
    k = ss.cohesion_energy_density if ch.get("cohesion") == "sjkr" else 0.0
    return ss, sw, d, spread, ch, k


SOIL = PairProperties(restitution=0.6, friction=1.045, rolling_friction=0.464)
STEEL = PairProperties(restitution=0.38, friction=0.8, rolling_friction=0.215)


class _Formula:
    """A stand-in's run is its formula at the arguments as given (``run_as_given``), not at
    the key's rounding as a DEM experiment's (``Experiment.run``): the formula is smooth, so
    a last-bit difference moves it by round-off, and the noise is already drawn from the
    rounded arguments (:func:`_rng`)."""

    #: a closed-form stand-in, not a DEM test (the command line's ``--noise-tol auto`` reads it)
    CLOSED_FORM = True

    def run(self, backend="numpy", seed=0, progress=None):
        return self.run_as_given(backend, seed, progress)


@dataclass(frozen=True)
class StandinFunnel(_Formula, Experiment):
    particle_diameter: float | SizeDistribution = 0.010
    _: KW_ONLY
    disc_diameter: float = 0.130
    soil_soil: PairProperties | None = None
    soil_wall: PairProperties | None = None
    model: object = None
    noise: float = 0.6
    UNITS = {"angle_height_deg": "deg", "angle_fit_deg": "deg"}
    MODEL_CHOICES = {"rolling": "cdt"}

    def run_as_given(self, backend="numpy", seed=0, progress=None):
        ss, sw, d, spread, ch, k = _inputs(self)
        a = (12 + 10 * ss.friction * (d / 0.01) + 22 * ss.rolling_friction
             + 6 * sw.rolling_friction * (0.13 / self.disc_diameter)
             + 2.5 * k / 1e4 + 4 * spread - (1.5 if ch.get("rolling") == "epsd" else 0.0))
        a += _noise(self, seed)
        return Observables({"angle_height_deg": a, "angle_fit_deg": a - 3.0}, self.UNITS,
                           info={"backend": "standin", "seed": seed})


@dataclass(frozen=True)
class StandinCylinder(_Formula, Experiment):
    particle_diameter: float | SizeDistribution = 0.010
    cylinder_diameter: float = 0.08
    _: KW_ONLY
    soil_soil: PairProperties | None = None
    soil_wall: PairProperties | None = None
    model: object = None
    noise: float = 0.8
    UNITS = {"angle_height_deg": "deg", "angle_fit_deg": "deg"}
    MODEL_CHOICES = {"rolling": "cdt"}

    def run_as_given(self, backend="numpy", seed=0, progress=None):
        ss, sw, d, spread, ch, k = _inputs(self)
        dc = self.cylinder_diameter
        a = (6 + 8 * ss.friction + 28 * ss.rolling_friction + 10 * sw.friction * (0.05 / dc)
             + 3 * (k / 1e4) * (0.05 / dc) * (0.01 / d) + 9 * spread
             - (1.0 if ch.get("rolling") == "epsd" else 0.0))
        a += _noise(self, seed)
        return Observables({"angle_height_deg": a, "angle_fit_deg": a - 2.0}, self.UNITS,
                           info={"backend": "standin", "seed": seed})


@dataclass(frozen=True)
class StandinDrum(_Formula, Experiment):
    particle_diameter: float | SizeDistribution = 0.010
    rpm: float = 20.0
    _: KW_ONLY
    soil_soil: PairProperties | None = None
    soil_wall: PairProperties | None = None
    model: object = None
    noise: float = 0.8
    UNITS = {"dynamic_angle_deg": "deg"}
    MODEL_CHOICES = {"rolling": "cdt"}

    def run_as_given(self, backend="numpy", seed=0, progress=None):
        ss, sw, d, spread, ch, k = _inputs(self)
        a = (28 + 4 * ss.friction + 14 * ss.rolling_friction + 0.15 * self.rpm
             + 3 * sw.rolling_friction + 1.0 * k / 1e4 + 4 * spread * (self.rpm / 10)
             - (0.12 * self.rpm if ch.get("rolling") == "epsd" else 0.0))
        a += _noise(self, seed)
        return Observables({"dynamic_angle_deg": a}, self.UNITS,
                           info={"backend": "standin", "seed": seed})


for _cls in (StandinFunnel, StandinCylinder, StandinDrum):
    if _cls.__name__ not in EXPERIMENTS:
        register_experiment(_cls)
