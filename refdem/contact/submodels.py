"""Contact sub-models: one class per choice, one slot per physical effect.

Slots (``SLOTS``, the order a user reads them): normal, damping, tangential, rolling,
cohesion.  They are *evaluated* in the order ``EVALUATION_ORDER``:

    normal → damping → cohesion → tangential → rolling

as LAMMPS ``pair granular`` (GranularModel::calculate_forces): the normal law and its
adhesion first, because the Coulomb limits of the tangential force and of the rolling torque
are set by the critical normal force F_ncrit they provide (LAMMPS GranSubModNormal::set_fncrit:
F_ncrit = F_ne for Hertz, |F_ne + 2 F_pulloff| for JKR and DMT).  Moving cohesion before
tangential changes no number of the laws that existed before: SJKR reads nothing that
tangential or rolling write, and they do not read F_cohesion.

Each sub-model declares
  * ``slot`` and ``name`` (the choice a user writes, e.g. ``rolling="epsd"``),
  * ``coefficients``: the pair coefficients it reads (filled in by :func:`register` with
    the names of ``own_coefficients``),
  * ``own_coefficients``: coefficients it owns, name → :class:`Coefficient` (unit, valid
    range, default); their values travel in ``PairProperties.extra``,
  * ``history``: per-contact state it keeps across steps, name → width,
  * ``requires``: choices it needs in other slots,
  * ``options``: its conventions, name → allowed values (the first is the default),
  * ``beyond_contact``: whether it keeps a contact after the surfaces separate (δ < 0; a
    JKR neck), with :meth:`SubModel.reach` the separation at which such a contact breaks
    (LAMMPS GranSubModNormal::beyond_contact, ::pulloff_distance).  A contact still forms
    only at δ > 0; once formed it lasts while δ > −reach, and keeps its history.

Every slot has a ``none`` choice.  The arithmetic lives in :mod:`refdem.contact.pointwise`
(and, for a law in its own module, there: :mod:`refdem.contact.jkr`), written once for one
contact or many; a sub-model only wires batch arrays to it, and the numba backend compiles
the same functions.

Outside geometric contact (δ ≤ 0, only possible with a ``beyond_contact`` sub-model) the
Hertz force and stiffness and the Mindlin stiffness are those of δ = 0, i.e. zero.

Conventions where LIGGGHTS-PUBLIC 3.8.0 and EDEM (and the paper) differ are options; the
defaults are LIGGGHTS's, because that backend is the reference's outside yardstick, except
where LIGGGHTS's choice breaks a closed-form result (the Coulomb cap, see
:class:`MindlinTangential`) or makes the torque depend on something that should not matter
(CDT's ``torsion`` and ``wall_omega``, see :class:`CDTRolling`).  ``ContactModel.liggghts()``
selects every LIGGGHTS convention.
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from refdem.contact import kernels as K
from refdem.contact import pointwise as P
from refdem.contact.batch import ContactBatch, ContactForces, stack_vectors
from refdem.contact.coefficients import Coefficient
from refdem.errors import InvalidParameterError, UnknownChoiceError

SLOTS = ("normal", "damping", "tangential", "rolling", "cohesion")
#: the order ContactModel.compute evaluates the slots in (see the module docstring)
EVALUATION_ORDER = ("normal", "damping", "cohesion", "tangential", "rolling")

#: slot -> name -> class
REGISTRY: dict[str, dict[str, type["SubModel"]]] = {s: {} for s in SLOTS}


def register(cls):
    """Add a sub-model class to :data:`REGISTRY` (use as a class decorator).

    Its own coefficients are appended to ``coefficients``; a name another sub-model already
    declares must mean the same thing (same unit and range), or registration fails."""
    own = dict(cls.__dict__.get("own_coefficients", {}))
    for name, decl in own.items():
        if decl.name != name:
            raise InvalidParameterError(f"{cls.__name__}: own_coefficients key {name!r} != {decl.name!r}")
        prev = own_coefficient_declarations().get(name)
        if prev is not None and prev != decl:
            raise InvalidParameterError(
                f"{cls.__name__} declares coefficient {name!r} differently from another sub-model "
                f"({decl} vs {prev}); give it another name")
    cls.coefficients = tuple(cls.coefficients) + tuple(n for n in own if n not in cls.coefficients)
    REGISTRY[cls.slot][cls.name] = cls
    return cls


def own_coefficient_declarations() -> dict[str, Coefficient]:
    """name -> Coefficient, over every registered sub-model's ``own_coefficients``."""
    out: dict[str, Coefficient] = {}
    for per_slot in REGISTRY.values():
        for cls in per_slot.values():
            out.update(cls.own_coefficients)
    return out


class SubModel:
    """Base class; subclasses set the class attributes and implement :meth:`compute`."""

    slot: ClassVar[str]
    name: ClassVar[str]
    coefficients: ClassVar[tuple[str, ...]] = ()
    own_coefficients: ClassVar[dict[str, Coefficient]] = {}
    history: ClassVar[dict[str, int]] = {}
    requires: ClassVar[dict[str, tuple[str, ...]]] = {}
    options: ClassVar[dict[str, tuple]] = {}
    beyond_contact: ClassVar[bool] = False

    def __init__(self, **opts) -> None:
        unknown = set(opts) - set(self.options)
        if unknown:
            raise UnknownChoiceError(
                f"{self.slot} model {self.name!r} has no option {sorted(unknown)}; "
                f"valid options: {sorted(self.options) or 'none'}")
        self.opts = {}
        for key, allowed in self.options.items():
            val = opts.get(key, allowed[0])
            if val not in allowed:
                raise UnknownChoiceError(
                    f"{self.slot} model {self.name!r}: option {key}={val!r} is not one of {list(allowed)}")
            self.opts[key] = val

    def compute(self, c: ContactBatch, f: ContactForces) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def reach(self, R_star, E_star, coef: dict):
        """Separation −δ (m, ≥ 0) beyond which a formed contact breaks, per contact, for a
        ``beyond_contact`` sub-model; None for the others (the contact ends at δ = 0).
        ``coef``: coefficient name -> array, as ``ContactBatch.coef``."""
        return None

    def describe(self) -> str:
        o = ", ".join(f"{k}={v!r}" for k, v in self.opts.items())
        return f"{self.name}({o})" if o else self.name

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.opts == other.opts

    def __hash__(self) -> int:
        return hash((type(self), tuple(sorted(self.opts.items()))))

    def __repr__(self) -> str:
        return f"<{self.slot} {self.describe()}>"


def _none(slot_name: str):
    cls = type(f"No{slot_name.capitalize()}", (SubModel,), {
        "slot": slot_name, "name": "none",
        "__doc__": f"No {slot_name} contribution.",
        "compute": lambda self, c, f: None,
    })
    return register(cls)


for _s in SLOTS:
    _none(_s)


# --------------------------------------------------------------------------- normal
@register
class HertzNormal(SubModel):
    """Hertz elastic normal force, paper Eqs. (2)–(4): F_n = 4/3 E* √R* δ^{3/2}."""

    slot, name = "normal", "hertz"

    def compute(self, c, f):
        F, S = P.hertz(c.E_star, c.R_star, c.delta)
        f.F_n_elastic = F
        f.S_n = S
        f.F_n = F.copy()


# --------------------------------------------------------------------------- damping
@register
class RestitutionDamping(SubModel):
    """Normal dashpot from the restitution coefficient, paper Eqs. (5)–(8).

    F_n^d = −2√(5/6) β √(S_n m*) v_n, β = ln e/√(ln²e + π²), S_n = 2E*√(R*δ).

    Option ``limit_force``:
      * ``False`` (LIGGGHTS default ``limitForce off``): the dashpot may make the total
        normal force attractive at the end of a collision.  This is what makes the achieved
        restitution equal the input e at every impact speed (Antypov & Elliott 2011).
      * ``True``: the total normal force is clipped to ≥ 0 (no attraction); the achieved
        restitution then exceeds e, most for small e (Schwager & Pöschel 2007).
    """

    slot, name = "damping", "restitution"
    coefficients = ("restitution",)
    requires = {"normal": ("hertz",)}
    options = {"limit_force": (False, True)}

    def compute(self, c, f):
        beta = c.beta  # Eq. (6) from the restitution (ContactBatch.beta)
        v_n = c.v_n  # v_rel · n, < 0 while approaching
        f.F_n = P.restitution_damping(f.F_n, beta, f.S_n, c.m_star, v_n, self.opts["limit_force"])


# --------------------------------------------------------------------------- tangential
@register
class MindlinTangential(SubModel):
    """Mindlin no-slip tangential spring with history, its dashpot and Coulomb's limit.

    Paper Eqs. (9)–(11): F_t = −S_t ξ − c_t v_t with S_t = 8G*√(R*δ) and
    c_t = −2√(5/6) β √(S_t m*); |F_t| ≤ μ_s |F_n|.

    ξ, the tangential displacement accumulated since the contact began, is the history
    (3 numbers per contact).  Each step it is projected into the current tangent plane and
    grown by v_t Δt (incremental, "no-slip" Mindlin: the current stiffness multiplies the
    whole ξ, as in LIGGGHTS and EDEM).

    Options (first = default):
      * ``coulomb_force``: ``"elastic"`` — the cap is μ F_n,elastic; ``"total"`` — μ |F_n|
        with F_n including the normal dashpot (LIGGGHTS).  The default is not LIGGGHTS's,
        for a reason worth knowing: the β dashpot's coefficient depends on δ only, so its
        impulse over a whole collision is −∫γ(δ) dδ along 0 → δmax → 0 = 0, and
        ∫F_n,elastic dt equals the whole normal impulse J_n.  Capping with the elastic force
        therefore gives a sliding impact exactly the friction impulse μ J_n of rigid-body
        theory (Chung & Ooi 2011 tests 4–6).  Capping with |F_n total| adds friction while
        the dashpot pulls at the end of the contact (|F_n| > 0 although F_n < 0): at e = 0.5
        the rebound spin of test 6 comes out up to 20 % below theory.
      * ``damping_when_sliding``: ``False`` — no tangential dashpot while sliding, the
        dashpot is added after the Coulomb test while sticking (LIGGGHTS); ``True`` — the
        dashpot is included in the force that the Coulomb test caps.
      * ``restore_length``: ``False`` — ξ is projected without restoring its length
        (LIGGGHTS); ``True`` — rescaled to its old length.
    """

    slot, name = "tangential", "mindlin"
    coefficients = ("friction", "restitution")
    history = {"shear": 3}
    requires = {"normal": ("hertz",)}
    options = {
        "coulomb_force": ("elastic", "total"),
        "damping_when_sliding": (False, True),
        "restore_length": (False, True),
    }

    def compute(self, c, f):
        n, v_rel = P.components(c.n), P.components(c.v_rel)
        S_t = P.mindlin_stiffness(c.G_star, c.R_star, c.delta) if f.contact_radius is None \
            else K.mindlin_stiffness_from_radius(c.G_star, f.contact_radius)  # an adhesion law's a
        beta = c.beta  # Eq. (6) from the restitution (ContactBatch.beta)
        hist = c.history["shear"]
        F_t, xi, sliding = P.mindlin(
            v_rel, n, c.v_n, P.components(hist), c.dt, S_t, beta, c.m_star, c.coef["friction"],
            f.critical_force(self.opts["coulomb_force"]), self.opts["damping_when_sliding"],
            self.opts["restore_length"])
        f.F_t = stack_vectors(F_t, c.size)
        f.sliding = np.asarray(sliding, bool)
        hist[:, 0], hist[:, 1], hist[:, 2] = xi


# --------------------------------------------------------------------------- rolling
@register
class CDTRolling(SubModel):
    """Constant directional torque (rolling model A), paper Eq. (12): T = −μ_r F_n R ω̂.

    Options — the paper/EDEM and LIGGGHTS differ on each (LIGGGHTS first):
      * ``omega``: ``"relative"`` — ω̂ of ω_i − ω_j with the torsional part removed, the
        torque on j equal and opposite (LIGGGHTS ``rolling_friction cdt``; conserves angular
        momentum); ``"own"`` — each particle's own ω̂_i (paper Eq. 12 and EDEM's
        "type A"; a wall contact is the same in both).
      * ``normal_force``: ``"elastic"`` — the elastic Hertz force k_n δ (LIGGGHTS);
        ``"total"`` — elastic plus dashpot.
      * ``lever``: ``"effective"`` — R* (LIGGGHTS); ``"particle"`` — R_i, the distance
        from the centre to the contact point (paper Eq. 12, EDEM).

    Two more, for ``omega="relative"`` only (the reference's choice first, LIGGGHTS's second;
    ``ContactModel.liggghts()`` selects LIGGGHTS's):
      * ``wall_omega``: ``"relative"`` — at a wall, ω_i − Ω â with Ω â the wall's spin
        (a grain carried round by a turning drum without rolling on it feels no torque);
        ``"particle"`` — ω_i alone (LIGGGHTS-PUBLIC 3.8.0, ``rolling_model_cdt.h``, wall
        branch: the torque follows ``sidata.wr``, which ``surface_model_default.h`` builds
        from the particle's spin only, so a turning mesh brakes the spin of a grain it
        carries).  At a wall at rest the two are the same.
      * ``torsion``: ``"spin"`` — the torsional part (along n) is removed from the relative
        spin before its direction is taken: the torque is the full μ_r F R, in the tangent
        plane, whatever the torsional spin; ``"torque"`` — the torque μ_r F R ω̂ is taken
        along the whole relative spin and its normal part removed afterwards (LIGGGHTS,
        ``torsionTorque off``), so it is μ_r F R |ω_t|/|ω|: a grain spinning about the
        contact normal as well as rolling is braked less (by sin θ, θ the angle between its
        relative spin and n).

    It never lets a rolling sphere come exactly to rest: the torque's direction follows ω,
    so near rest it flips every step (Ai et al. 2011).  EPSD fixes that.
    """

    slot, name = "rolling", "cdt"
    coefficients = ("rolling_friction",)
    requires = {"normal": ("hertz",)}
    options = {
        "omega": ("relative", "own"),
        "normal_force": ("elastic", "total"),
        "lever": ("effective", "particle"),
        "wall_omega": ("relative", "particle"),
        "torsion": ("spin", "torque"),
    }

    def compute(self, c, f):
        F = f.critical_force("elastic") if self.opts["normal_force"] == "elastic" \
            else np.maximum(f.critical_force("total"), 0.0)
        T_i, T_j = P.cdt(P.components(c.omega_i), P.components(c.omega_j), P.components(c.n), F,
                         c.coef["rolling_friction"], c.R_star, c.arm_i, c.arm_j, c.is_wall,
                         self.opts["omega"] == "relative", self.opts["lever"] == "effective",
                         self.opts["wall_omega"] == "particle", self.opts["torsion"] == "torque")
        f.T_i = f.T_i + stack_vectors(T_i, c.size)
        f.T_j = f.T_j + stack_vectors(T_j, c.size)  # rows of wall contacts are ignored (a wall takes no torque)


@register
class EPSDRolling(SubModel):
    """Elastic–plastic spring–dashpot rolling resistance (Ai et al. 2011, model C).

    A rolling spring k_r = 2.25 S_n μ_r² R*² stores torque as the contact rolls, capped at
    μ_r R* F_n (full mobilisation); a dashpot C_r = 2 η_r √(I_r k_r) damps it below the cap.
    I_r = [1/(I_i + m_i R_i²) + 1/(I_j + m_j R_j²)]⁻¹ (Ai et al.), = 1.4 m R² on a wall.
    History: the stored spring torque (3 numbers), kept in the tangent plane.
    The torque on j is equal and opposite (relative rolling, LIGGGHTS ``epsd``).

    Options (first = default; LIGGGHTS 3.8.0 uses the second of each):
      * ``stiffness``: ``"tangent"`` — k_n = S_n = dF_n/dδ = 2E*√(R*δ) in k_r;
        ``"secant"`` — k_n = F_n/δ = 4/3 E*√(R*δ) (LIGGGHTS's ``kn``), a stiffer-looking
        name for a spring 2/3 as stiff.
      * ``cap_force``: ``"elastic"`` — M_max = μ_r R* F_n,elastic; ``"total"`` — μ_r R* |F_n|
        with the normal dashpot included (LIGGGHTS).
    """

    slot, name = "rolling", "epsd"
    coefficients = ("rolling_friction", "rolling_damping")
    history = {"rolling_torque": 3}
    requires = {"normal": ("hertz",)}
    options = {"stiffness": ("tangent", "secant"), "cap_force": ("elastic", "total")}

    def compute(self, c, f):
        I_ri = c.I_i + c.m_i * c.R_i**2
        I_rj = c.I_j + c.m_j * c.R_j**2  # ∞ for a wall
        I_r = 1.0 / (1.0 / I_ri + 1.0 / I_rj)
        hist = c.history["rolling_torque"]
        T, M_new = P.epsd(P.components(c.omega_i), P.components(c.omega_j), P.components(c.n),
                          P.components(hist), f.S_n, c.coef["rolling_friction"], c.R_star, I_r,
                          c.coef["rolling_damping"], f.critical_force(self.opts["cap_force"]), c.dt,
                          self.opts["stiffness"] == "secant")
        hist[:, 0], hist[:, 1], hist[:, 2] = M_new
        T = stack_vectors(T, c.size)
        f.T_i = f.T_i + T
        f.T_j = f.T_j - T  # rows of wall contacts are ignored


# --------------------------------------------------------------------------- cohesion
@register
class SJKRCohesion(SubModel):
    """Simplified JKR cohesion: an attractive force k_c A in contact (LIGGGHTS ``sjkr``).

    A is the area of the circle where the undeformed spheres intersect (exact lens
    geometry); k_c is ``PairProperties.cohesion_energy_density`` (J/m³).
    """

    slot, name = "cohesion", "sjkr"
    coefficients = ("cohesion_energy_density",)

    def compute(self, c, f):
        f.F_cohesion = f.F_cohesion + P.sjkr(c.delta, c.dist, c.R_i, c.R_j, c.is_wall,
                                             c.coef["cohesion_energy_density"])


class ScalarCohesion(SubModel):
    """Base of a cohesion law written once as scalar kernels (:mod:`refdem.contact.scalar`
    rules), which the reference evaluates on arrays and the numba backend compiles
    (``refdem_numba.laws``).  A subclass sets, besides the usual declarations:

    * ``scalar_force(delta, dist, R_i, R_j, R_star, E_star, is_wall, F_el, *coefs, *opts)``
      → (F_cohesion, F_ncrit shift, a): the attraction (N, positive = attractive), what it
      adds to the repulsive normal force to give the critical normal force F_ncrit of the
      Coulomb limits (0 where it adds none), and the contact radius a (m) that the Mindlin
      stiffness 8 G* a uses (√(R*δ) for a law that keeps Hertz's circle);
    * ``scalar_reach(R_star, E_star, *coefs, *opts)`` → the separation −δ at which a formed
      contact breaks (m; 0 for a law that ends at δ = 0, then ``beyond_contact`` is False).

    ``coefs`` are the values of ``coefficients`` in their declared order (sub-model-owned
    ones, from ``PairProperties.extra``), ``opts`` each option's value as its index in the
    declared tuple (a float).  ``F_el`` is the normal sub-model's elastic force.
    """

    scalar_force: ClassVar = None
    scalar_reach: ClassVar = None

    def _args(self, coef) -> list:
        codes = [float(list(allowed).index(self.opts[k])) for k, allowed in self.options.items()]
        return [coef[name] for name in self.coefficients] + codes

    def compute(self, c, f):
        F_coh, shift, a = type(self).scalar_force(c.delta, c.dist, c.R_i, c.R_j, c.R_star, c.E_star,
                                                  c.is_wall, f.F_n_elastic, *self._args(c.coef))
        f.F_cohesion = f.F_cohesion + F_coh
        f.F_ncrit_shift = shift if f.F_ncrit_shift is None else f.F_ncrit_shift + shift
        f.contact_radius = a

    def reach(self, R_star, E_star, coef):
        return type(self).scalar_reach(R_star, E_star, *self._args(coef)) if self.beyond_contact else None


def build(slot: str, choice) -> SubModel:
    """Turn a user's choice (name, (name, options) or instance) into a sub-model instance."""
    if slot not in REGISTRY:
        raise UnknownChoiceError(f"unknown slot {slot!r}; slots are {list(SLOTS)}")
    if isinstance(choice, SubModel):
        if choice.slot != slot:
            raise UnknownChoiceError(f"{choice!r} belongs in slot {choice.slot!r}, not {slot!r}")
        return choice
    opts = {}
    if isinstance(choice, tuple):
        choice, opts = choice
    if choice is None:
        choice = "none"
    try:
        cls = REGISTRY[slot][choice]
    except KeyError:
        raise UnknownChoiceError(
            f"unknown {slot} model {choice!r}; valid choices: {sorted(REGISTRY[slot])}") from None
    return cls(**opts)
