"""A sphere rolling on a horizontal plane slows down under rolling resistance.

The sphere starts resting on the plane at its static Hertz overlap (so it does not bounce),
rolling without slip along +x at ``speed`` (ω = v/R about +y).  With a constant
directional torque (rolling model A) rigid-body mechanics gives a constant deceleration
(5/7) μ_r g until it stops after t = 7v₀/(5 μ_r g) over s = 7v₀²/(10 μ_r g)
(Ai et al. 2011; :func:`refdem.analytic.rolling_with_constant_torque`).

Observables (SI):

==================  ======  ========================================================
deceleration         m/s²    −slope of a line fit of v_x(t) between 10 % and 90 % of the stop time
stop_time            s       first time v_x ≤ 0 (interpolated)
stop_distance        m       distance rolled until then
residual_speed       m/s     rms centre speed over the last ``rest_window`` s of the run
residual_spin        rad/s   rms |ω| over the same window
final_kinetic_energy J       at the end of the run
==================  ======  ========================================================
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from refdem.contact.model import ContactModel
from refdem.experiments.base import Experiment
from refdem.materials import Material, PairProperties, PairTable
from refdem.simulation import Particles, Record, Simulation, StopRule
from refdem.walls import Plane


@dataclass(frozen=True)
class RollingSphere(Experiment):
    """Parameters: ``radius`` (m), ``material``, ``wall_material``, ``properties`` (pair),
    ``speed`` (initial rolling speed, m/s), ``model`` (ContactModel with a rolling law; None:
    CDT in the reference's conventions; ``"native"``: in the running backend's), ``g``
    (m/s²), ``run_time`` (s; default 1.5 × the model-A stop time), ``rest_window`` (s;
    default a quarter of that stop time), ``dt_fraction`` of the Rayleigh time,
    ``record_every`` (steps between the recorded samples the fits use)."""

    radius: float
    material: Material
    wall_material: Material
    properties: PairProperties
    speed: float = 0.1
    model: ContactModel | str | None = None
    g: float = 9.81
    run_time: float | None = None
    rest_window: float | None = None
    dt_fraction: float = 0.1
    record_every: int = 1

    MODEL_CHOICES = {"rolling": "cdt"}
    UNITS = {"deceleration": "m/s^2", "stop_time": "s", "stop_distance": "m",
             "residual_speed": "m/s", "residual_spin": "rad/s", "final_kinetic_energy": "J"}

    def __post_init__(self) -> None:
        set_ = functools.partial(object.__setattr__, self)
        for name in ("radius", "speed", "g", "dt_fraction"):
            set_(name, float(getattr(self, name)))
        set_("record_every", int(self.record_every))
        mu_r = self.properties.rolling_friction
        t_stop = 7.0 * self.speed / (5.0 * mu_r * self.g) if mu_r > 0 else 1.0
        set_("run_time", float(self.run_time if self.run_time is not None else 1.5 * t_stop))
        set_("rest_window", float(self.rest_window if self.rest_window is not None else 0.25 * t_stop))
        super().__post_init__()

    def static_overlap(self) -> float:
        """Overlap at which Hertz balances the weight: m g = 4/3 E* √R δ^{3/2} (Eq. 2)."""
        m = 4.0 / 3.0 * math.pi * self.radius**3 * self.material.density
        E1, nu1 = self.material.youngs_modulus, self.material.poisson_ratio
        w = self.wall_material
        comp = (1 - nu1**2) / E1 + (0.0 if w.is_rigid else (1 - w.poisson_ratio**2) / w.youngs_modulus)
        return (3.0 * m * self.g * comp / (4.0 * math.sqrt(self.radius))) ** (2.0 / 3.0)

    def simulation(self, model=None) -> Simulation:
        R = self.radius
        x = np.array([[0.0, 0.0, R - self.static_overlap()]])
        particles = Particles(x=x, radius=R, material=self.material.name,
                              v=[[self.speed, 0.0, 0.0]], omega=[[0.0, self.speed / R, 0.0]])
        wall = Plane(material=self.wall_material, name="floor", point=(0, 0, 0), normal=(0, 0, 1))
        pairs = PairTable({(self.material.name, self.wall_material.name): self.properties,
                           (self.material.name, self.material.name): self.properties})
        return Simulation(materials=[self.material, self.wall_material], pairs=pairs,
                          model=self.chosen_model(model),
                          particles=particles, walls=[wall], gravity=(0, 0, -self.g),
                          dt_fraction=self.dt_fraction, stop=StopRule(max_time=self.run_time),
                          record=Record(every=self.record_every, fields=("x", "v", "omega")),
                          description="RollingSphere")

    def observables(self, result) -> dict:
        t = result.times
        x = result.stacked("x")[:, 0]
        v = result.stacked("v")[:, 0]
        w = result.stacked("omega")[:, 0]
        vx = v[:, 0]
        stopped = np.flatnonzero(vx <= 0.0)
        if stopped.size:
            k = stopped[0]
            t_stop = t[k - 1] + (t[k] - t[k - 1]) * vx[k - 1] / (vx[k - 1] - vx[k])
            frac = (t_stop - t[k - 1]) / (t[k] - t[k - 1])
            x_stop = x[k - 1, 0] + frac * (x[k, 0] - x[k - 1, 0])
        else:
            t_stop, x_stop = math.nan, math.nan
        window = (t >= 0.1 * t_stop) & (t <= 0.9 * t_stop) if stopped.size else t >= 0
        slope = np.polyfit(t[window], vx[window], 1)[0]
        tail = t >= t[-1] - self.rest_window
        m = 4.0 / 3.0 * math.pi * self.radius**3 * self.material.density
        I = 0.4 * m * self.radius**2
        return {
            "deceleration": float(-slope),
            "stop_time": float(t_stop),
            "stop_distance": float(x_stop - x[0, 0]),
            "residual_speed": float(np.sqrt(np.mean(np.sum(v[tail] ** 2, axis=1)))),
            "residual_spin": float(np.sqrt(np.mean(np.sum(w[tail] ** 2, axis=1)))),
            "final_kinetic_energy": float(0.5 * m * v[-1] @ v[-1] + 0.5 * I * w[-1] @ w[-1]),
        }
