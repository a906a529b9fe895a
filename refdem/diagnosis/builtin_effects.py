"""The built-in effects (issue 11 item 4), registered through refdem's own ``refdem.effects``
entry point (``builtin = "refdem.diagnosis.builtin_effects:effects"``), as a plugin's would be.

Each parameter's null value, bounds, sign and finite-difference step carry their reason.  The
scale used for the cohesive ones is the *granular Bond number* Bo = (cohesive force at a
contact) / (particle weight), estimated for the paper's black soil (ρ = 2000 kg/m³, G = 1 MPa,
ν = 0.46, Table 1: E* = 1.85 MPa soil–soil) at a contact that carries one particle's weight
(Hertz overlap δ = (3W / 4E*√R*)^{2/3}; at d = 6 mm, W = 2.2 mN, δ = 8.1 µm, SJKR lens area
A = π(Rδ − δ²/4) = 7.7e-8 m²).  These estimates chose the steps; the steps were then measured
on one condition, a lifted cylinder d = 8 mm, Dc = 80 mm, numba, seeds 1–3 (docs/diagnosis_steps/:
baseline angle_height_deg 27.43 ± 1.36°, so the standard error of a 3-seed difference is
≈ 1.0°).  Each comment below quotes the change of angle_height_deg it measured ("Δθ_h").
One condition with three seeds says whether a step is of the right order, no more.
"""
from __future__ import annotations

from refdem.diagnosis.effects import Effect, EffectParameter

# ---------------------------------------------------------------------------- cohesion (SJKR)
# k_c (J/m³), LIGGGHTS ``cohesion sjkr``: F = k_c A.  Null 0 (no attraction), sign +1 (k_c < 0
# would repel).  Step 1e4 J/m³: Bo = k_c A / W ≈ 0.35 at d = 6 mm (0.29 at 10 mm, 0.40 at 4 mm;
# Bo ∝ d^{-1/3}, A ∝ R δ ∝ d^{8/3}), two-thirds of the change the fingerprint table of issue 14
# item 5 uses (0 → 1.5e4 J/m³, Bo ≈ 0.5).  Measured Δθ_h: +1.9° at 1e4, +3.3° at 2e4, +3.2° at
# 4e4 — about linear to 2e4, saturated by 4e4: the step rises ~2 standard errors above the noise
# inside the linear range.  Bounds up to 5e4 (Bo ≈ 1.7), past the saturation.
_SJKR_STEP = 1.0e4
COHESION = Effect(
    name="cohesion",
    physics=("Moist or clayey soil grains attract each other (liquid bridges, van der Waals "
             "forces): SJKR adds a force k_c·A over each contact's area A, holding steeper heaps."),
    parameters=(
        EffectParameter("soil_soil.cohesion_energy_density", 0.0, (0.0, 5.0e4), sign=+1, step=_SJKR_STEP),
        EffectParameter("soil_wall.cohesion_energy_density", 0.0, (0.0, 5.0e4), sign=+1, step=_SJKR_STEP),
    ),
    choice=("cohesion", "sjkr"),
)

# ---------------------------------------------------------------------------- cohesion (JKR)
# w (J/m²), JKR (refdem.contact.jkr): pull-off force 3/2 π w R*.  Null 0 (Hertz), sign +1.
# Step 0.05 J/m²: Bo = 1.5 π w R* / W ≈ 0.16 at d = 6 mm, the size of the SJKR step's; Bo ∝
# 1/d², 0.36 at 4 mm, 0.06 at 10 mm — this size dependence, unlike SJKR's d^{-1/3}, is what
# can tell the two forms apart across particle sizes.  Bounds up to 0.5 J/m² (Bo ≈ 1.6 at 6 mm).
# Measured Δθ_h (d = 8 mm, Bo ≈ 0.09 at the step): +2.5° at 0.05, +2.4° at 0.1, +2.7° at 0.2 —
# the response is concave, nearly all of it reached by 0.05, so the step is already at the end
# of the linear range: a one-step estimate of w from it is a lower bound.
COHESION_JKR = Effect(
    name="cohesion_jkr",
    physics=("Surface energy w pulls contacting grains together (JKR): a pull-off force 3/2·π·w·R* "
             "and a neck that holds after the surfaces part, strongest, relative to weight, for "
             "small grains (∝ 1/d²)."),
    parameters=(EffectParameter("soil_soil.work_of_adhesion", 0.0, (0.0, 0.5), sign=+1, step=0.05),),
    choice=("cohesion", "jkr"),
)

# ---------------------------------------------------------------------------- polydispersity
# s: radius uniform in r(1 ± s).  Null 0 (one size), sign +1 (s and −s are the same
# distribution).  Because of that symmetry an observable is an even function of s near 0: its
# derivative at s = 0 vanishes and a small step measures nothing; the finite difference is a
# secant, and its step is the size of spread worth detecting.  Measured Δθ_h: +0.1° at s = 0.2
# (the fingerprint table's ±20 %, issue 14 item 5: below the ≈ 1.0° noise), +1.3° at 0.4 (about
# the quadratic ×4): step 0.4.  Bounds up to 0.5: UniformRadius needs s < 1, and the time step
# follows the smallest radius r(1 − s) (0.5: half the monodisperse step, twice the cost).
POLYDISPERSITY = Effect(
    name="polydispersity",
    physics=("Real soil is not one size: small grains fill the voids between large ones and "
             "change how the packing locks and flows (radius uniform in r(1 ± s))."),
    parameters=(EffectParameter("size.relative_spread", 0.0, (0.0, 0.5), sign=+1, step=0.4),),
)

# ---------------------------------------------------------------------------- sieve curve
# w: the spec's measured sieve curve (ModelSpec.sieve, apertures relative to each condition's
# particle_diameter) with its spread scaled by w about the nominal size.  Null 0 (one size),
# sign +1.  As for the uniform spread an observable is about even in the spread near 0, so the
# derivative there vanishes and the finite difference is a secant: its step is 1, the curve as
# measured — "does the measured spread of sizes move the points the way the residuals ask?".
# Bounds up to 1.5 (a refit may find the effective spread wider than sieved, e.g. from
# clumps; the spec refuses a w that would make the smallest aperture ≤ 0).  Not measured on the
# DEM yet: its cost is that of the curve's smallest grains (time step ∝ r_min).
def _needs_sieve(spec):
    if spec.sieve is None:
        return ("the model has no measured sieve curve ([size] sieve = { relative_sizes, "
                "passing } in MODEL.toml)")
    return None


POLYDISPERSITY_SIEVE = Effect(
    name="polydispersity_sieve",
    physics=("The soil's measured grading: grains sized as the sieve analysis says, not one "
             "size, so that fines fill the voids and the packing locks and flows as the real "
             "soil's (the measured curve, its spread scaled by w about the nominal size)."),
    parameters=(EffectParameter("size.sieve_scale", 0.0, (0.0, 1.5), sign=+1, step=1.0),),
    requires=_needs_sieve,
    family="polydispersity",
)

# ---------------------------------------------------------------------------- wall friction
# The soil–steel frictions, changed from the baseline's values (null None = current), either
# way (sign 0).  μ_s step 0.2: the half-range of the paper's Plackett–Burman screening of it
# (Table 2, factor E: 0.4–0.8), where it had little effect (Table 4: ≤ 12.3 % of the variance), so a smaller step
# would drown in seed noise; bounds 0.2–1.2 widen that range so a refit is not stopped at the
# paper's fixed 0.8 (its upper end).  μ_r step 0.08: Table 5's climb step for factor F; bounds
# 0–0.5, from none to beyond Table 5's top level 0.37.  soil_wall.rolling_friction is already
# free in the default spec: the diagnosis's projection then leaves only μ_s's new direction.
# Measured Δθ_h: +1.0° for μ_s 0.8 → 1.0 (one standard error only: a larger step may be
# needed where the wall matters less), +1.9° for μ_r 0.215 → 0.295.
WALL_FRICTION = Effect(
    name="wall_friction",
    physics=("Friction against the steel (sliding μ_s and rolling μ_r) sets how the bottom layer "
             "grips the disc and the walls, and with it where a heap's foot stops."),
    parameters=(
        EffectParameter("soil_wall.friction", None, (0.2, 1.2), sign=0, step=0.2),
        EffectParameter("soil_wall.rolling_friction", None, (0.0, 0.5), sign=0, step=0.08),
    ),
)

# ---------------------------------------------------------------------------- rolling law
# Discrete: EPSD (Ai et al. 2011, the reference's "epsd") in place of CDT, with the same μ_r and
# the spec's rolling_damping (default 0.3, PairProperties'); judged by refitting, not by a step.
# Measured Δθ_h: +3.6° (CDT → EPSD at the same μ_r), before any refit.
ROLLING_LAW = Effect(
    name="rolling_law",
    physics=("Rolling resistance as an elastic–plastic spring (EPSD: a torque that builds with the "
             "relative rotation up to μ_r·R*·F_n, with viscous damping) instead of CDT's constant "
             "torque against the rolling direction; static heaps then rest without torque reversals."),
    choice=("rolling", "epsd"),
)

# ---------------------------------------------------------------------------- restitution
# Soil–soil e, changed from the baseline's value (null None), either way.  Step 0.2: the width
# of the paper's screening range of it (Table 2, factor A: 0.2–0.4), where it had no
# significant effect (Table 4: ≤ 2.9 % of the variance), so smaller steps would drown in seed
# noise; from the baseline 0.6 the step reaches 0.8.  Bounds 0.2–0.9: from the screening's low
# end to nearly elastic.  Measured Δθ_h: −1.6° for e 0.6 → 0.8 (less energy lost per impact).
RESTITUTION = Effect(
    name="restitution",
    physics=("The energy each impact dissipates (rebound speed e × approach speed) sets how far "
             "poured grains bounce and roll before they come to rest on the heap."),
    parameters=(EffectParameter("soil_soil.restitution", None, (0.2, 0.9), sign=0, step=0.2),),
)

BUILTIN_EFFECTS = (COHESION, COHESION_JKR, POLYDISPERSITY, POLYDISPERSITY_SIEVE, WALL_FRICTION,
                   ROLLING_LAW, RESTITUTION)


def effects() -> list[Effect]:
    """The entry point's callable: the built-in effects."""
    return list(BUILTIN_EFFECTS)


__all__ = ["BUILTIN_EFFECTS", "effects", "COHESION", "COHESION_JKR", "POLYDISPERSITY", "POLYDISPERSITY_SIEVE",
           "WALL_FRICTION", "ROLLING_LAW", "RESTITUTION"]
