"""Two bodies collide once: sphere on sphere, or sphere on a flat wall.

The frame: the normal is z.  Sphere 1 approaches from above (+z) with relative normal speed
``v_n`` and relative tangential speed ``v_t`` along +x; the target is a second sphere below
it or the plane z = 0.  Spin is a vector in rad/s; about +y is the rolling sense for motion
along +x on the wall.  In a sphere–sphere impact the centre of mass is at rest.

Observables (SI):

=========================  =====  ===========================================================
contact_duration            s      time with overlap δ > 0 (crossings interpolated linearly)
max_overlap                 m      largest δ
max_normal_force            N      largest contact force along the normal
restitution                 –      −(relative normal velocity after)/(before), at the centres,
                                   each along the line of centres at touch / at separation
tangential_restitution      –      (relative tangential centre velocity after)/(before), NaN if v_t = 0
rebound_angular_velocity    rad/s  sphere 1's spin about +y after the impact
rebound_angular_velocity2   rad/s  sphere 2's spin about +y after the impact (NaN on a wall)
rebound_angle_deg           deg    angle from the normal of the contact point's rebound
                                   velocity, atan((v_t' − (R₁ω₁' + R₂ω₂')_y)/v_n') (Chung & Ooi 2011)
kinetic_energy_ratio        –      kinetic energy (with rotation) after / before
sliding_fraction            –      fraction of the contact's steps at the Coulomb limit
                                   (gross sliding throughout: ≥ 1 − 2/steps_per_contact)
slip_ratio                  –      −u_t'/u_t, the contact-point tangential velocity after over
                                   before (Chung & Ooi's β, test 6); NaN if u_t = 0
=========================  =====  ===========================================================
"""
from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass

import numpy as np

from refdem import analytic
from refdem.contact.model import ContactModel
from refdem.errors import InvalidParameterError
from refdem.experiments.base import Experiment
from refdem.materials import Material, PairProperties, PairTable
from refdem.simulation import Particles, Record, Simulation, StopRule
from refdem.walls import Plane


@dataclass(frozen=True)
class BinaryImpact(Experiment):
    """A single collision, resolved with ``steps_per_contact`` time steps per elastic contact time.

    Parameters
    ----------
    radius, material : sphere 1 (m, Material).
    speed : float
        Relative speed |v| (m/s); with ``angle_deg`` (from the normal) it splits into
        v_n = |v| cos θ and v_t = |v| sin θ.  Or give ``normal_speed``/``tangential_speed``
        (then ``speed`` and ``angle_deg`` are not used).
    target : "sphere" or "wall".
    radius2, material2 : sphere 2 (default: the same as sphere 1).
    wall_material : the wall's Material (default rigid: E = ∞).
    properties : PairProperties of the contact (default elastic, frictionless).
    spin, spin2 : initial angular velocity vectors of sphere 1 and 2, rad/s.
    model : ContactModel, None (Hertz + restitution dashpot + Mindlin, no rolling, in the
        reference's conventions on every backend) or ``"native"`` (the running backend's).
    steps_per_contact : time steps per elastic Hertz contact time.

    ``normal_speed``, ``tangential_speed``, ``radius2``, ``material2``, ``wall_material`` and
    ``properties`` are filled in from the others when not given.
    """

    radius: float
    material: Material
    speed: float | None = None
    _: KW_ONLY
    angle_deg: float = 0.0
    normal_speed: float | None = None
    tangential_speed: float | None = None
    target: str = "sphere"
    radius2: float | None = None
    material2: Material | None = None
    wall_material: Material | None = None
    properties: PairProperties | None = None
    spin: tuple = (0.0, 0.0, 0.0)
    spin2: tuple = (0.0, 0.0, 0.0)
    model: ContactModel | str | None = None
    steps_per_contact: int = 1000

    MODEL_CHOICES = {}
    UNITS = {
        "contact_duration": "s", "max_overlap": "m", "max_normal_force": "N", "restitution": "1",
        "tangential_restitution": "1", "rebound_angular_velocity": "rad/s",
        "rebound_angular_velocity2": "rad/s",
        "rebound_angle_deg": "deg", "kinetic_energy_ratio": "1", "slip_ratio": "1",
        "sliding_fraction": "1",
    }

    def __post_init__(self) -> None:
        if self.target not in ("sphere", "wall"):
            raise InvalidParameterError(f"target must be 'sphere' or 'wall', got {self.target!r}")
        normal_speed, tangential_speed = self.normal_speed, self.tangential_speed
        if normal_speed is None:
            if self.speed is None or not self.speed > 0:
                raise InvalidParameterError("give speed > 0 (m/s) or normal_speed > 0")
            th = math.radians(self.angle_deg)
            normal_speed, tangential_speed = self.speed * math.cos(th), self.speed * math.sin(th)
        if not normal_speed > 0:
            raise InvalidParameterError(f"the normal approach speed must be > 0 m/s, got {normal_speed}")
        spin = tuple(float(c) for c in np.asarray(self.spin, float).reshape(3))
        spin2 = tuple(float(c) for c in np.asarray(self.spin2, float).reshape(3))
        filled = dict(normal_speed=float(normal_speed), tangential_speed=float(tangential_speed or 0.0),
                      radius=float(self.radius),
                      radius2=float(self.radius2 if self.radius2 is not None else self.radius),
                      material2=self.material2 or self.material,
                      wall_material=self.wall_material or Material.rigid("rigid_wall"),
                      properties=self.properties or PairProperties(restitution=1.0, friction=0.0),
                      spin=spin, spin2=spin2, steps_per_contact=int(self.steps_per_contact))
        for k, v in filled.items():
            object.__setattr__(self, k, v)
        super().__post_init__()

    #: once v_n and v_t are filled in, |v| and the angle were only a way of typing them
    NOT_IN_KEY = ("speed", "angle_deg")

    @property
    def v_n(self) -> float:
        """Relative normal approach speed, m/s."""
        return self.normal_speed

    @property
    def v_t(self) -> float:
        """Relative tangential speed along +x, m/s."""
        return self.tangential_speed

    # ---------------------------------------------------------------- set-up
    def _masses(self):
        m1 = 4.0 / 3.0 * math.pi * self.radius**3 * self.material.density
        m2 = 4.0 / 3.0 * math.pi * self.radius2**3 * self.material2.density
        return m1, m2

    def closed_form(self) -> dict:
        """The elastic Hertz closed form for this impact (Johnson 1985; refdem.analytic)."""
        m1, m2 = self._masses()
        E1, nu1 = self.material.youngs_modulus, self.material.poisson_ratio
        if self.target == "wall":
            other = self.wall_material
            E_star = analytic.effective_modulus(E1, nu1, None if other.is_rigid else other.youngs_modulus,
                                                None if other.is_rigid else other.poisson_ratio)
            R_star, m_star = self.radius, m1
        else:
            E_star = analytic.effective_modulus(E1, nu1, self.material2.youngs_modulus,
                                                self.material2.poisson_ratio)
            R_star = analytic.effective_radius(self.radius, self.radius2)
            m_star = analytic.effective_mass(m1, m2)
        return analytic.hertz_impact(E_star, R_star, m_star, self.v_n)

    def simulation(self, model=None) -> Simulation:
        cf = self.closed_form()
        tc, dmax = cf["contact_duration"], cf["max_overlap"]
        dt = tc / self.steps_per_contact
        gap = 0.02 * dmax
        # long enough for approach, a contact up to a few elastic durations (heavy damping
        # lengthens it), and separation
        t_end = gap / self.v_n + 5.0 * tc
        v_rel = np.array([self.v_t, 0.0, -self.v_n])
        mats = [self.material]
        if self.target == "wall":
            x = np.array([[0.0, 0.0, self.radius + gap]])
            particles = Particles(x=x, radius=self.radius, material=self.material.name,
                                  v=v_rel[None, :], omega=np.array([self.spin]))
            walls = [Plane(material=self.wall_material, name="wall", point=(0, 0, 0), normal=(0, 0, 1))]
            mats.append(self.wall_material)
            pairs = {(self.material.name, self.wall_material.name): self.properties,
                     (self.material.name, self.material.name): self.properties}
        else:
            m1, m2 = self._masses()
            x = np.array([[0.0, 0.0, self.radius + self.radius2 + gap], [0.0, 0.0, 0.0]])
            v = np.array([v_rel * m2 / (m1 + m2), -v_rel * m1 / (m1 + m2)])
            if self.material2.name != self.material.name:
                mats.append(self.material2)
            particles = Particles(x=x, radius=[self.radius, self.radius2],
                                  material=[self.material.name, self.material2.name], v=v,
                                  omega=np.array([self.spin, self.spin2]))
            walls = []
            pairs = {(a.name, b.name): self.properties for a in mats for b in mats}
        return Simulation(
            materials=mats, pairs=PairTable(pairs), model=self.chosen_model(model),
            particles=particles,
            walls=walls, gravity=(0.0, 0.0, 0.0), dt=dt,
            stop=StopRule(max_time=t_end), record=Record(every=1, fields=("x", "v", "omega", "force"), contacts=True),
            skin=0.5 * gap + dmax, description="BinaryImpact")

    # ---------------------------------------------------------------- observables
    def observables(self, result) -> dict:
        x = result.stacked("x")
        v = result.stacked("v")
        w = result.stacked("omega")
        f = result.stacked("force")
        t = result.times
        R1 = self.radius
        if self.target == "wall":
            n = np.tile([0.0, 0.0, 1.0], (len(t), 1))
            delta = R1 - x[:, 0, 2]
            v_rel = v[:, 0]
            spin_sum = R1 * w[:, 0]
        else:
            d = x[:, 0] - x[:, 1]
            dist = np.linalg.norm(d, axis=1)
            n = d / dist[:, None]
            delta = R1 + self.radius2 - dist
            v_rel = v[:, 0] - v[:, 1]
            spin_sum = R1 * w[:, 0] + self.radius2 * w[:, 1]
        inside = np.flatnonzero(delta > 0)
        if inside.size == 0:
            raise RuntimeError("BinaryImpact: the bodies never touched")
        k0, k1 = inside[0], inside[-1]
        if k1 == len(t) - 1:
            raise RuntimeError("BinaryImpact: still in contact at the end of the run; "
                               "this contact law holds the bodies together (cohesion?)")

        def crossing(a, b):  # time where δ crosses 0 between samples a and b
            return t[a] + (t[b] - t[a]) * (0.0 - delta[a]) / (delta[b] - delta[a])

        duration = crossing(k1, k1 + 1) - crossing(k0 - 1, k0)
        F_n = np.einsum("ij,ij->i", f[:, 0], n)
        # "Before" and "after" are read at the last sample before the bodies touch and the
        # first after they part, each along the line of centres *at that moment*.  Between
        # two spheres that line turns while they touch (by v_t·t_c/(R1+R2)) and, after they
        # part, goes on turning towards the relative velocity; read at the end of the run it
        # would mix tangential speed into the normal one (restitution → |v|/v_n = 1/cos θ
        # far from the contact: 1.08/1.20/1.50 at 30/45/60° for e = 1, μ = 0, as measured
        # before this was fixed).  With a frictionless elastic contact the central force
        # keeps the relative energy and angular momentum |r × v|, and |r| = R1 + R2 at touch
        # and at separation, so this definition gives restitution = 1 exactly.
        # On a wall n = +z throughout and nothing changes.
        kb, ka = k0 - 1, k1 + 1

        def split(k):  # (normal, tangential, contact-point slip) of the relative motion at k
            nk = n[k]
            tk = np.array([nk[2], 0.0, -nk[0]])        # in-plane tangent, +x when n = +z
            tk /= np.linalg.norm(tk)
            # contact-point relative velocity: v_rel − (R1ω1 + R2ω2) × n (sphere 1's contact
            # point is at −R1 n from its centre, sphere 2's at +R2 n)
            slip = v_rel[k] - np.cross(spin_sum[k], nk)
            return float(v_rel[k] @ nk), float(v_rel[k] @ tk), float(slip @ tk)

        vn0, vt0, u_t0 = split(kb)
        vn1, vt1, u_t = split(ka)
        sliding = [bool(fr["contacts"]["sliding"].all()) for fr in result.frames
                   if "contacts" in fr and fr["contacts"]["sliding"].size]
        m1, m2 = self._masses()
        I1, I2 = 0.4 * m1 * R1**2, 0.4 * m2 * self.radius2**2

        def kinetic(k):
            e = 0.5 * m1 * v[k, 0] @ v[k, 0] + 0.5 * I1 * w[k, 0] @ w[k, 0]
            if self.target == "sphere":
                e += 0.5 * m2 * v[k, 1] @ v[k, 1] + 0.5 * I2 * w[k, 1] @ w[k, 1]
            return float(e)

        return {
            "contact_duration": float(duration),
            "max_overlap": float(delta.max()),
            "max_normal_force": float(F_n.max()),
            "restitution": -vn1 / vn0,
            "tangential_restitution": vt1 / vt0 if vt0 != 0 else float("nan"),
            "rebound_angular_velocity": float(w[-1, 0, 1]),
            "rebound_angular_velocity2": float(w[-1, 1, 1]) if self.target == "sphere" else float("nan"),
            "rebound_angle_deg": math.degrees(math.atan2(u_t, vn1)),
            "kinetic_energy_ratio": kinetic(-1) / kinetic(0),
            "slip_ratio": -u_t / u_t0 if u_t0 != 0 else float("nan"),
            "sliding_fraction": float(np.mean(sliding)) if sliding else float("nan"),
        }
