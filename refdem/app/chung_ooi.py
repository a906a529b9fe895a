"""Chung & Ooi (2011) tests 1–8 as runnable curves: ``refdem chung-ooi --tests 1-8``.

Each test is a sweep of :class:`~refdem.experiments.BinaryImpact` cases; per case the
simulated observables sit next to the closed form they are judged against (Hertz for tests
1–2, the input e for test 3, rigid-body impulse theory in gross sliding for tests 4–8,
:mod:`refdem.analytic`; NaN where rigid-body theory gives no closed form, i.e. below gross
sliding).  :func:`run_test` returns the rows, :func:`write_outputs` writes
``chung_ooi_test<N>.csv`` and a ``.png`` of the curve against the closed form.

The set-ups (materials, speeds, sweeps) come from ``validation_data/chung_ooi_2011``; tests 7
and 8, which the public implementations state differently, are defined here and derived in
``tests/test_chung_ooi_5_7_8.py``:

* test 7: two identical spheres at ±0.2 m/s (relative 0.4 m/s), both spinning with the
  *same* ω0 about +y (the public versions' opposite spins leave the contact point at rest:
  nothing happens).  tan θ = R ω0 / 0.2 m/s is the contact-point slip over the normal speed.
* test 8: sphere 1 (R1 = 0.1 m) at 0.2 m/s onto sphere 2 at rest, R2 = 5 R1 by default (one
  public version), same material, sphere 1 spinning with ω0 = 0.2 tan θ / R1.

All quantities SI; angles in degrees.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

from refdem import analytic
from refdem.errors import InvalidParameterError
from refdem.experiments import BinaryImpact
from refdem.materials import Material, PairProperties
from refdem.validation_data import load_table

#: tests 7 and 8 (benchmarks.md: Al alloy, copper, nylon as in tests 6/7)
ALUMINIUM = Material("aluminium_alloy", density=2700.0, youngs_modulus=7.0e10, poisson_ratio=0.33)
COPPER = Material("copper", density=8900.0, youngs_modulus=1.2e11, poisson_ratio=0.35)
NYLON = Material("nylon", density=1000.0, youngs_modulus=2.5e9, poisson_ratio=0.40)
ANGLES = tuple(range(5, 90, 5))           # incident angles of tests 4–8, degrees
TEST78_SPEED = 0.2                        # m/s, each sphere (7) / the moving sphere (8)
TEST78_RADIUS = 0.10                      # m
TEST78_PROPS = PairProperties(restitution=0.5, friction=0.4)
TEST8_RADIUS_RATIO = 5.0


def _rows(name):
    return [r for _, r in load_table(name).data.iterrows()]


def _material(row) -> Material:
    return Material(str(row["material"]), density=float(row["density_kg_m3"]),
                    youngs_modulus=float(row["youngs_modulus_Pa"]), poisson_ratio=float(row["poisson_ratio"]))


def _mass(mat: Material, R: float) -> float:
    return 4.0 / 3.0 * math.pi * R**3 * mat.density


# ---------------------------------------------------------------- the cases of each test
def case5(row, model=None, steps_per_contact=1000):
    """(experiment, closed form) of a test 5 row: v_n = 5 m/s, v_t = 5 tan θ, no spin."""
    R, e, mu = float(row["radius_m"]), float(row["restitution"]), float(row["friction"])
    v_n, v_t = float(row["normal_speed_m_s"]), float(row["tangential_speed_m_s"])
    ex = BinaryImpact(radius=R, material=_material(row), normal_speed=v_n, tangential_speed=v_t,
                      target="wall", properties=PairProperties(restitution=e, friction=mu), model=model,
                      steps_per_contact=steps_per_contact)
    ref = analytic.rigid_sphere_wall_impact(e, mu, v_n, v_t, 0.0, R)
    x = v_t / (mu * v_n)
    cf = {"x": x, "sliding": ref["sliding"],
          # normalised recoil V'_t/(μ V'_n), V'_t the contact point's (Kratos, benchmarks.md)
          "recoil": ref["slip_after"] / (mu * ref["v_n"]) if ref["sliding"] else math.nan,
          "spin": abs(R * ref["omega"] / (mu * v_n)) if ref["sliding"] else math.nan}
    return ex, cf


def observed5(ex, obs) -> dict:
    mu = ex.properties.friction
    return {"recoil": math.tan(math.radians(obs["rebound_angle_deg"])) / mu,
            "spin": abs(ex.radius * obs["rebound_angular_velocity"] / (mu * ex.v_n))}


def case7(material, angle_deg, model=None, steps_per_contact=1000):
    """Two identical spheres, ±0.2 m/s, both spinning ω0 about +y (same sense)."""
    R, p = TEST78_RADIUS, TEST78_PROPS
    omega0 = TEST78_SPEED * math.tan(math.radians(angle_deg)) / R
    v_n = 2.0 * TEST78_SPEED
    ex = BinaryImpact(radius=R, material=material, normal_speed=v_n, tangential_speed=0.0,
                      spin=(0.0, omega0, 0.0), spin2=(0.0, omega0, 0.0), properties=p, model=model,
                      steps_per_contact=steps_per_contact)
    m = _mass(material, R)
    ref = analytic.rigid_sphere_sphere_impact(p.restitution, p.friction, v_n, 0.0, omega0, omega0, R, R, m, m)
    return ex, _spin_closed_form(ref, omega0)


def case8(material, angle_deg, radius_ratio=TEST8_RADIUS_RATIO, model=None, steps_per_contact=1000):
    """Sphere 1 (R1, spinning) at 0.2 m/s onto sphere 2 (R2 = ratio · R1, same material) at rest."""
    R1, p = TEST78_RADIUS, TEST78_PROPS
    R2 = radius_ratio * R1
    omega0 = TEST78_SPEED * math.tan(math.radians(angle_deg)) / R1
    ex = BinaryImpact(radius=R1, material=material, normal_speed=TEST78_SPEED, tangential_speed=0.0,
                      radius2=R2, spin=(0.0, omega0, 0.0), properties=p, model=model,
                      steps_per_contact=steps_per_contact)
    ref = analytic.rigid_sphere_sphere_impact(p.restitution, p.friction, TEST78_SPEED, 0.0, omega0, 0.0,
                                              R1, R2, _mass(material, R1), _mass(material, R2))
    return ex, _spin_closed_form(ref, omega0)


def _spin_closed_form(ref, omega0) -> dict:
    s = ref["sliding"]
    nan = math.nan
    return {"omega0": omega0, "sliding": s, "omega1": ref["omega1"] if s else nan,
            "omega2": ref["omega2"] if s else nan,
            "beta": -ref["slip_after"] / ref["slip"] if s else nan,
            "tan_recoil": abs(ref["slip_after"]) / ref["v_n"] if s else nan}


def spin_observed(obs) -> dict:
    return {"omega1": obs["rebound_angular_velocity"], "omega2": obs["rebound_angular_velocity2"],
            "beta": obs["slip_ratio"], "tan_recoil": abs(math.tan(math.radians(obs["rebound_angle_deg"])))}


# ---------------------------------------------------------------- sweeps
def run_test(n: int, backend="numpy", model=None, steps_per_contact=1000) -> list[dict]:
    """Every case of test ``n`` simulated on ``backend``: a list of flat dicts (one per case),
    the observed value ``<q>`` beside its closed form ``<q>_theory``."""
    out = []
    if n in (1, 2):
        for row in _rows(f"chung_ooi_2011/test{n}"):
            R, mat = float(row["radius_m"]), _material(row)
            if n == 1:
                ex = BinaryImpact(R, mat, normal_speed=float(row["relative_speed_m_s"]), model=model,
                                  steps_per_contact=steps_per_contact)
            else:
                ex = BinaryImpact(R, mat, normal_speed=float(row["speed_m_s"]), target="wall", model=model,
                                  steps_per_contact=steps_per_contact)
            obs, cf = ex.run(backend=backend), ex.closed_form()
            out.append({"material": mat.name, **{k + s: (obs if s == "" else cf)[k]
                        for k in ("max_overlap", "max_normal_force", "contact_duration") for s in ("", "_theory")}})
    elif n == 3:
        for row in _rows("chung_ooi_2011/test3"):
            e = float(row["input_restitution"])
            if not e > 0:   # the β dashpot has no e = 0 (ln e diverges): left out
                continue
            ex = BinaryImpact(float(row["radius_m"]), _material(row), normal_speed=float(row["speed_m_s"]),
                              target="wall", properties=PairProperties(restitution=e, friction=0.0),
                              model=model, steps_per_contact=steps_per_contact)
            obs = ex.run(backend=backend)
            out.append({"material": row["material"], "input_restitution": e,
                        "restitution": obs["restitution"], "restitution_theory": float(row["expected_restitution"])})
    elif n == 4:
        for row in _rows("chung_ooi_2011/test4"):
            e, mu, v, R = (float(row[k]) for k in ("restitution", "friction", "speed_m_s", "radius_m"))
            wall = Material("aluminium_alloy_wall", density=2700.0, youngs_modulus=7.0e10, poisson_ratio=0.33)
            ang = float(row["angle_deg"])
            ex = BinaryImpact(radius=R, material=_material(row), speed=v, angle_deg=ang, target="wall",
                              wall_material=wall, properties=PairProperties(restitution=e, friction=mu),
                              model=model, steps_per_contact=steps_per_contact)
            obs, cf = ex.run(backend=backend), analytic.oblique_impact_gross_sliding(e, mu, ang, v, R)
            out.append({"material": row["material"], "angle_deg": ang, "sliding": cf["sliding"],
                        **{k + s: (obs if s == "" else cf)[k] for k in
                           ("tangential_restitution", "rebound_angular_velocity", "rebound_angle_deg")
                           for s in ("", "_theory")}})
            out[-1]["rebound_angular_velocity"] = abs(out[-1]["rebound_angular_velocity"])
    elif n == 5:
        for row in _rows("chung_ooi_2011/test5"):
            ex, cf = case5(row, model, steps_per_contact)
            ob = observed5(ex, ex.run(backend=backend))
            out.append({"material": row["material"], "angle_deg": float(row["angle_deg"]),
                        "normalised_incident_velocity": cf["x"], "sliding": cf["sliding"],
                        "normalised_recoil_velocity": ob["recoil"], "normalised_recoil_velocity_theory": cf["recoil"],
                        "normalised_rebound_spin": ob["spin"], "normalised_rebound_spin_theory": cf["spin"]})
    elif n == 6:
        for row in _rows("chung_ooi_2011/test6"):
            e, mu, v_n, R = (float(row[k]) for k in ("restitution", "friction", "normal_speed_m_s", "radius_m"))
            w0 = float(row["initial_spin_rad_s"])
            ex = BinaryImpact(radius=R, material=_material(row), normal_speed=v_n, tangential_speed=0.0,
                              target="wall", spin=(0.0, w0, 0.0), model=model, steps_per_contact=steps_per_contact,
                              properties=PairProperties(restitution=e, friction=mu))
            obs = ex.run(backend=backend)
            ref = analytic.rigid_sphere_wall_impact(e, mu, v_n, 0.0, w0, R)
            s = ref["sliding"]
            out.append({"material": row["material"], "angle_deg": float(row["angle_deg"]), "sliding": s,
                        "beta": obs["slip_ratio"], "beta_theory": float(row["beta"]) if s else math.nan,
                        "tan_recoil": abs(math.tan(math.radians(obs["rebound_angle_deg"]))),
                        "tan_recoil_theory": float(row["tan_recoil"]) if s else math.nan,
                        "omega1": obs["rebound_angular_velocity"], "omega1_theory": ref["omega"] if s else math.nan})
    elif n in (7, 8):
        mats = (ALUMINIUM, COPPER) if n == 7 else (ALUMINIUM, NYLON)
        case = case7 if n == 7 else case8
        for mat in mats:
            for ang in ANGLES:
                ex, cf = case(mat, ang, model=model, steps_per_contact=steps_per_contact)
                ob = spin_observed(ex.run(backend=backend))
                out.append({"material": mat.name, "angle_deg": float(ang), "initial_spin_rad_s": cf["omega0"],
                            "sliding": cf["sliding"],
                            **{k + s: (ob if s == "" else cf)[k] for k in ("omega1", "omega2", "beta", "tan_recoil")
                               for s in ("", "_theory")}})
    else:
        raise InvalidParameterError(f"Chung & Ooi tests are numbered 1-8, got {n}")
    return out


def radius_ratio_sweep(material, angle_deg, ratios, backend="numpy", model=None, steps_per_contact=1000):
    """Test 8 as R2/R1 grows (mass growing with R2³): sphere 1's rebound spin against the
    sphere–sphere closed form and against test 6's wall value, which it tends to."""
    out = []
    for k in ratios:
        ex, cf = case8(material, angle_deg, radius_ratio=k, model=model, steps_per_contact=steps_per_contact)
        obs = ex.run(backend=backend)
        wall = analytic.rigid_sphere_wall_impact(TEST78_PROPS.restitution, TEST78_PROPS.friction, TEST78_SPEED,
                                                 0.0, cf["omega0"], TEST78_RADIUS)
        out.append({"material": material.name, "radius_ratio": float(k), "angle_deg": float(angle_deg),
                    "omega1": obs["rebound_angular_velocity"], "omega1_theory": cf["omega1"],
                    "omega1_test6_wall": wall["omega"], "beta": obs["slip_ratio"], "beta_theory": cf["beta"]})
    return out


# ---------------------------------------------------------------- output
def parse_tests(text: str) -> list[int]:
    """"1-8", "5,7,8" or "4-6,8" -> sorted test numbers; refuses anything outside 1–8."""
    out = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        a, _, b = part.partition("-")
        try:
            lo, hi = int(a), int(b or a)
        except ValueError:
            raise InvalidParameterError(f"--tests takes numbers 1-8 and ranges like 1-8 or 5,7,8; got {text!r}")
        if not 1 <= lo <= hi <= 8:
            raise InvalidParameterError(f"Chung & Ooi tests are numbered 1-8, got {part!r}")
        out.update(range(lo, hi + 1))
    if not out:
        raise InvalidParameterError("--tests is empty; give e.g. 1-8")
    return sorted(out)


def write_csv(rows: list[dict], path: Path) -> None:
    with Path(path).open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


#: the x axis and the plotted quantities of each test's figure
_FIGURE = {1: ("material", ("max_overlap", "max_normal_force", "contact_duration")),
           2: ("material", ("max_overlap", "max_normal_force", "contact_duration")),
           3: ("input_restitution", ("restitution",)),
           4: ("angle_deg", ("tangential_restitution", "rebound_angular_velocity", "rebound_angle_deg")),
           5: ("normalised_incident_velocity", ("normalised_recoil_velocity", "normalised_rebound_spin")),
           6: ("angle_deg", ("beta", "tan_recoil", "omega1")),
           7: ("angle_deg", ("omega1", "beta", "tan_recoil")),
           8: ("angle_deg", ("omega1", "beta", "tan_recoil"))}


def plot(n: int, rows: list[dict], path: Path, backend: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xkey, keys = _FIGURE[n]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.6), squeeze=False)
    for ax, k in zip(axes[0], keys):
        for mat in dict.fromkeys(r["material"] for r in rows):
            sel = [r for r in rows if r["material"] == mat]
            if xkey == "material":
                xs = [0]
                ax.set_xticks([])
            else:
                xs = [r[xkey] for r in sel]
            line, = ax.plot(xs, [r[k] for r in sel], "o", ms=4, label=f"{mat} ({backend})")
            ax.plot(xs, [r[k + "_theory"] for r in sel], "-", color=line.get_color(), label=f"{mat} closed form")
        ax.set_xlabel(xkey)
        ax.set_ylabel(k)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"Chung & Ooi (2011) test {n}: simulated (points) vs closed form (lines)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(n: int, rows: list[dict], out_dir, backend: str) -> tuple[Path, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, png = out_dir / f"chung_ooi_test{n}.csv", out_dir / f"chung_ooi_test{n}.png"
    write_csv(rows, csv_path)
    plot(n, rows, png, backend)
    return csv_path, png


def main(tests="1-8", backend="numpy", out_dir="out/chung_ooi", model=None, steps_per_contact=1000) -> list[Path]:
    """Run the named tests, write their CSV and PNG; returns the paths written."""
    written = []
    for n in parse_tests(tests):
        rows = run_test(n, backend=backend, model=model, steps_per_contact=steps_per_contact)
        written.extend(write_outputs(n, rows, out_dir, backend))
        print(f"test {n}: {len(rows)} cases -> {written[-2]}")
    if 8 in parse_tests(tests):
        rows = radius_ratio_sweep(ALUMINIUM, 75, (1, 2, 5, 10, 100), backend=backend, model=model,
                                  steps_per_contact=steps_per_contact)
        p = Path(out_dir) / "chung_ooi_test8_radius_ratio.csv"
        write_csv(rows, p)
        written.append(p)
        print(f"test 8 R2/R1 sweep -> {p}")
    return written


# ---------------------------------------------------------------- closed-form tables
def closed_form_rows(n: int) -> list[dict]:
    """Rows of ``validation_data/chung_ooi_2011/test{7,8}.csv``: the set-ups chosen here with
    their rigid-body gross-sliding results (blank below gross sliding)."""
    if n not in (7, 8):
        raise InvalidParameterError(f"closed-form tables are written here for tests 7 and 8, got {n}")
    out = []
    for mat in ((ALUMINIUM, COPPER) if n == 7 else (ALUMINIUM, NYLON)):
        for ang in ANGLES:
            ex, cf = (case7(mat, ang) if n == 7 else case8(mat, ang))
            s = cf["sliding"]
            fmt = (lambda v: f"{v:.6g}" if s else "")
            out.append({"material": mat.name, "youngs_modulus_Pa": f"{mat.youngs_modulus:.3g}",
                        "poisson_ratio": f"{mat.poisson_ratio:.2f}", "density_kg_m3": f"{mat.density:g}",
                        "radius_m": f"{ex.radius:g}", "radius2_m": f"{ex.radius2:g}",
                        "speed_m_s": f"{TEST78_SPEED:g}", "angle_deg": ang,
                        "initial_spin_rad_s": f"{cf['omega0']:.6g}",
                        "initial_spin2_rad_s": f"{ex.spin2[1]:.6g}",
                        "restitution": TEST78_PROPS.restitution, "friction": TEST78_PROPS.friction,
                        "sliding": str(s).lower(), "rebound_spin_rad_s": fmt(cf["omega1"]),
                        "rebound_spin2_rad_s": fmt(cf["omega2"]), "beta": fmt(cf["beta"]),
                        "tan_recoil": fmt(cf["tan_recoil"]),
                        "value_source": f"closed form of Chung & Ooi 2011 test {n} (rigid-body gross sliding, "
                                        "set-up of refdem.app.chung_ooi), evaluated by refdem.analytic"})
    return out
