"""Oblique impacts on a wall: Chung & Ooi (2011) tests 4 and 6 against rigid-body impulse
theory in gross sliding (refdem.analytic), within 1 % (the tangential restitution within
0.1 %); no energy gain at any angle.  These compare a deformable contact with rigid-body
theory, so the residual is physics (the lever arm R − δ/2, a finite contact time), not
round-off: measured worst over every passing case, numpy = numba / liggghts, test 4:
e_t 8.5e-6 / 6.1e-5, rebound spin 2.3e-3 / 2.1e-3, rebound angle 4.9e-3 / 4.4e-3 (40°);
test 6 (numpy, numba): spin 2.9e-3, β 3.6e-3, recoil 3.8e-3 (nylon 70°).  10× those is above
1 %, so the 1 % target is kept; it is 2.6× the worst passing case.

Known gaps, kept visible as strict xfails.  Just above the rigid-body sliding threshold the
rebound angle (test 4) and the slip ratio β and recoil angle (test 6) are small differences of
nearly equal terms, so small errors elsewhere are amplified:

* test 4 at 35° (tanθ 10 % above threshold): the contact torque acts at the lever arm R − δ/2
  (the centre of the overlap, as in LIGGGHTS; it keeps angular momentum exact), rigid-body
  theory at R.  The rebound spin is 0.2 % (≈ δ/2R) low and the rebound angle 1.5 % off.
  Checked: with the arm set to R this case passes.
* test 6 at 65° (2 % above threshold): the friction impulse carries a time-discretisation
  error that falls as the step shrinks: β is 4.5 % off at 1,000 steps per contact, 1.4 % at
  4,000 and 0.8 % at 16,000 (the rebound spin itself is within 0.25 % at 1,000).
"""
import csv
import functools
import math

import pytest

import refdem
from benchcases import material_from_row, rows
from refdem import analytic
from refdem.experiments import BinaryImpact

TEST4_ANGLES = list(range(5, 90, 5)) + [87, 89]  # grazing impacts are a known failure mode
TEST4 = rows("chung_ooi_2011/test4")[0]
TEST6 = {m: [r for r in rows("chung_ooi_2011/test6") if r["material"] == m]
         for m in ("aluminium_alloy", "nylon")}
NEAR_THRESHOLD = ("near-threshold amplification (module docstring); measured: test 4 at 35° rebound "
                  "angle 1.7 % off (numpy, numba), 1.5 % (liggghts); test 6 at 65° β and recoil "
                  "4.5 % off (aluminium), 5.3 % (nylon) on numpy and numba; asserted 1 %")
KNOWN_NEAR_THRESHOLD = {("test4", 35, "rebound_angle_deg"), ("test6", "aluminium_alloy", 65, "slip_ratio"),
                        ("test6", "nylon", 65, "slip_ratio"),
                        ("test6", "aluminium_alloy", 65, "tan_recoil"), ("test6", "nylon", 65, "tan_recoil")}


@functools.lru_cache(maxsize=None)
def _sweep4(backend):
    mat = material_from_row(TEST4)
    e, mu, v, R = TEST4["restitution"], TEST4["friction"], TEST4["speed_m_s"], TEST4["radius_m"]
    wall = refdem.Material("aluminium_alloy_wall", density=2700.0, youngs_modulus=7.0e10, poisson_ratio=0.33)
    props = refdem.PairProperties(restitution=e, friction=mu)
    model = type(refdem.get_backend(backend)).native_model()
    out = {}
    for ang in TEST4_ANGLES:
        out[ang] = (BinaryImpact(radius=R, material=mat, speed=v, angle_deg=ang, target="wall",
                                 wall_material=wall, properties=props, model=model).run(backend=backend),
                    analytic.oblique_impact_gross_sliding(e, mu, ang, v, R))
    return out


@functools.lru_cache(maxsize=None)
def _sweep6(backend, material):
    case = TEST6[material]
    mat = material_from_row(case[0])
    model = type(refdem.get_backend(backend)).native_model()
    out = {}
    for r in case:
        e, mu, v_n, R = r["restitution"], r["friction"], r["normal_speed_m_s"], r["radius_m"]
        omega0 = r["initial_spin_rad_s"]
        obs = BinaryImpact(radius=R, material=mat, normal_speed=v_n, tangential_speed=0.0,
                           target="wall", spin=(0.0, omega0, 0.0), model=model,
                           properties=refdem.PairProperties(restitution=e, friction=mu)).run(backend=backend)
        out[int(r["angle_deg"])] = (obs, r, analytic.rigid_sphere_wall_impact(e, mu, v_n, 0.0, omega0, R))
    return out


def test_test4_curve_written_and_no_energy_gain(backend, tmp_path):
    sweep = _sweep4(backend)
    out = tmp_path / f"chung_ooi_test4_{backend}.csv"
    fields = ("tangential_restitution", "rebound_angular_velocity", "rebound_angle_deg")
    with out.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["angle_deg", "sliding_rigid_theory", "normal_restitution", "kinetic_energy_ratio"]
                   + [c for f in fields for c in (f, f + "_theory")])
        for ang, (obs, ref) in sweep.items():
            w.writerow([ang, ref["sliding"], obs["restitution"], obs["kinetic_energy_ratio"]]
                       + [c for f in fields for c in (obs[f], ref[f])])
    assert len(out.read_text().splitlines()) == len(TEST4_ANGLES) + 1
    for ang, (obs, _) in sweep.items():
        assert obs["kinetic_energy_ratio"] <= 1.0 + 1e-9, ang
        # measured 7.2e-8 (numpy, numba, liggghts)
        assert obs["restitution"] == pytest.approx(TEST4["restitution"], abs=1e-6), ang


def _params_test4():
    out = []
    for ang in TEST4_ANGLES:
        if not analytic.oblique_impact_gross_sliding(0.98, 0.092, ang, 1.0, 1.0)["sliding"]:
            continue
        for k in ("tangential_restitution", "rebound_angular_velocity", "rebound_angle_deg"):
            marks = [pytest.mark.xfail(strict=True, reason=NEAR_THRESHOLD)] \
                if ("test4", ang, k) in KNOWN_NEAR_THRESHOLD else []
            out.append(pytest.param(ang, k, marks=marks, id=f"{ang}deg-{k}"))
    return out


@pytest.mark.parametrize("angle,key", _params_test4())
def test_test4_gross_sliding_within_1_percent(backend, angle, key):
    obs, ref = _sweep4(backend)[angle]
    # e_t: measured 8.5e-6 (numpy, numba), 6.1e-5 (liggghts); spin and angle: module docstring
    tol = 1e-3 if key == "tangential_restitution" else 0.01
    assert obs[key] == pytest.approx(ref[key], rel=tol)


def _params_test6():
    out = []
    for m, case in TEST6.items():
        for r in case:
            if not r["sliding"]:
                continue
            ang = int(r["angle_deg"])
            for k in ("rebound_angular_velocity", "slip_ratio", "tan_recoil"):
                marks = [pytest.mark.xfail(strict=True, reason=NEAR_THRESHOLD)] \
                    if ("test6", m, ang, k) in KNOWN_NEAR_THRESHOLD else []
                out.append(pytest.param(m, ang, k, marks=marks, id=f"{m}-{ang}deg-{k}"))
    return out


def _caps_with_total_normal_force(backend) -> bool:
    return type(refdem.get_backend(backend)).native_model()["tangential"].opts["coulomb_force"] == "total"


@pytest.mark.parametrize("material,angle,key", _params_test6())
def test_test6_gross_sliding_within_1_percent(backend, material, angle, key, request):
    if _caps_with_total_normal_force(backend):
        # LIGGGHTS caps friction with |F_n| including the dashpot, which adds friction while
        # the dashpot pulls at the end of the contact (e = 0.5 here); shown on its own in
        # test_coulomb_on_total_force_costs_spin and explained in the README
        # every test 6 case fails there: measured spin 2.4 % (85°) to 22 % (70°) low, β and
        # recoil 3.6 % (85°) to 59 % (70°) off, 300 % at 65°
        request.applymarker(pytest.mark.xfail(strict=True, reason=(
            "Coulomb cap on |F_n total| (LIGGGHTS convention): measured rebound spin 2.4–22 % "
            "low, slip ratio and recoil 3.6–59 % off (300 % at 65°); asserted 1 %")))
    obs, row, ref = _sweep6(backend, material)[angle]
    if key == "rebound_angular_velocity":
        assert obs[key] == pytest.approx(ref["omega"], rel=0.01)
    elif key == "slip_ratio":
        assert obs[key] == pytest.approx(row["beta"], rel=0.01)
    else:
        assert abs(math.tan(math.radians(obs["rebound_angle_deg"]))) == pytest.approx(row["tan_recoil"], rel=0.01)


@pytest.mark.parametrize("material", sorted(TEST6))
def test_test6_no_energy_gain(backend, material):
    for ang, (obs, _, _) in _sweep6(backend, material).items():
        assert obs["kinetic_energy_ratio"] <= 1.0 + 1e-9, ang


@pytest.mark.parametrize("model", ["elastic", "total"])
def test_coulomb_on_total_force_costs_spin(model):
    """The gap above, on the reference: the same test 6 impact (aluminium, 80°) with the cap
    on the elastic force matches rigid-body spin within 0.4 % (measured 3.6e-4); with the cap on
    |F_n total| (LIGGGHTS) the spin is more than 3 % low (measured 6.07 % low, as LIGGGHTS
    itself gives in the 80° case above)."""
    r = [r for r in TEST6["aluminium_alloy"] if int(r["angle_deg"]) == 80][0]
    m = refdem.ContactModel(tangential=("mindlin", {"coulomb_force": model}))
    obs = BinaryImpact(radius=r["radius_m"], material=material_from_row(r), normal_speed=r["normal_speed_m_s"],
                       tangential_speed=0.0, target="wall", spin=(0.0, r["initial_spin_rad_s"], 0.0), model=m,
                       properties=refdem.PairProperties(restitution=r["restitution"], friction=r["friction"])).run(backend="numpy")
    ref = analytic.rigid_sphere_wall_impact(r["restitution"], r["friction"], r["normal_speed_m_s"], 0.0,
                                            r["initial_spin_rad_s"], r["radius_m"])
    err = obs["rebound_angular_velocity"] / ref["omega"] - 1.0
    if model == "elastic":
        assert abs(err) < 0.004
    else:
        assert err < -0.03
