"""Effects (issue 11 item 4): the built-ins, their null values (baseline runs shared through
the content keys), bounds, signs and steps, the refit spec, and plugins from entry points."""
import importlib.metadata
import sys
import types

import pytest

import refdem
from refdem.diagnosis import effects as E
from refdem.diagnosis.effects import EFFECTS, Effect, EffectParameter, get_effect, register_effect
from refdem.diagnosis.model_spec import PARAMETER_NAMES, ModelSpec, ModelSpecError

BUILTIN = ["cohesion", "cohesion_jkr", "polydispersity", "wall_friction", "rolling_law", "restitution"]
#: needs a measured sieve curve in the spec (tested below)
SIEVE_EFFECT = "polydispersity_sieve"
CHEAP = {
    "FunnelRepose": {"particle_diameter": 0.012},
    "LiftedCylinder": {"particle_diameter": 0.012, "cylinder_diameter": 0.05, "lift_speed": 0.2},
    "RotatingDrum": {"particle_diameter": 0.016, "rpm": 30.0},
}


@pytest.fixture
def registry():
    """Restore EFFECTS after a test that registers effects."""
    saved = dict(EFFECTS)
    yield EFFECTS
    EFFECTS.clear()
    EFFECTS.update(saved)


def test_the_builtins_are_registered():
    assert set(BUILTIN) <= set(EFFECTS)
    for name in BUILTIN:
        e = get_effect(name)
        assert e.name == name and e.physics.endswith(".") and e.physics.count(". ") == 0   # one sentence
        for p in e.parameters:
            assert p.name in PARAMETER_NAMES and p.step > 0
    assert get_effect("cohesion").choice == ("cohesion", "sjkr")
    assert get_effect("cohesion_jkr").choice == ("cohesion", "jkr")
    assert get_effect("rolling_law").discrete and get_effect("rolling_law").choice == ("rolling", "epsd")
    assert [p.sign for p in get_effect("cohesion").parameters] == [1, 1]
    assert get_effect("polydispersity").parameters[0].null == 0.0
    assert all(p.null is None for p in get_effect("wall_friction").parameters)
    assert [p.name for p in get_effect("wall_friction").parameters] == ["soil_wall.friction", "soil_wall.rolling_friction"]
    assert get_effect("restitution").parameters[0].name == "soil_soil.restitution"


def test_unknown_effect_lists_the_registered_ones():
    with pytest.raises(E.UnknownEffectError, match="registered: .*cohesion"):
        get_effect("humidity")


@pytest.mark.parametrize("name", [n for n in BUILTIN if n != "rolling_law"])
def test_null_values_give_the_baselines_runs(name):
    """apply(spec, None): every experiment has the baseline's content key (runs shared)."""
    base = ModelSpec.default()
    on = get_effect(name).apply(base, None)
    for exp, cond in CHEAP.items():
        assert on.experiment(exp, cond).key("numpy", 7) == base.experiment(exp, cond).key("numpy", 7), exp


@pytest.mark.parametrize("name", [n for n in BUILTIN if n != "rolling_law"])
def test_a_step_from_null_changes_the_run_and_stays_in_bounds(name):
    base = ModelSpec.default()
    eff = get_effect(name)
    b = base.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).key("numpy", 7)
    for p in eff.parameters:
        values, h = eff.step_values(base, p.name)
        assert abs(h) == p.step and p.sign * h >= 0
        assert p.bounds[0] <= values[p.name] <= p.bounds[1]
        stepped = eff.apply(base, values)
        assert stepped.values()[p.name] == pytest.approx(eff.null_values(base)[p.name] + h)
        assert stepped.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).key("numpy", 7) != b


def test_the_switched_on_effects_reach_the_contact_model():
    base = ModelSpec.default()
    coh = get_effect("cohesion").apply(base, {"soil_soil.cohesion_energy_density": 1e4})
    exp = coh.experiment("LiftedCylinder", CHEAP["LiftedCylinder"])
    assert exp.model.choices["cohesion"] == "sjkr" and exp.soil_soil.cohesion_energy_density == 1e4
    assert exp.soil_wall.cohesion_energy_density == 0.0       # not given: at its null value
    jkr = get_effect("cohesion_jkr").apply(base, {"soil_soil.work_of_adhesion": 0.05})
    assert jkr.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).model.choices["cohesion"] == "jkr"
    poly = get_effect("polydispersity").apply(base, {"size.relative_spread": 0.2})
    assert poly.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).particle_diameter.r_max == pytest.approx(0.0072)
    epsd = get_effect("rolling_law").apply(base)
    assert epsd.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).model.choices["rolling"] == "epsd"


def test_unphysical_side_and_unknown_parameter_are_refused():
    base = ModelSpec.default()
    with pytest.raises(E.EffectError, match="unphysical side"):
        get_effect("cohesion").apply(base, {"soil_soil.cohesion_energy_density": -1.0})
    with pytest.raises(E.EffectError, match="has no parameter"):
        get_effect("cohesion").apply(base, {"soil_soil.friction": 0.5})


def test_null_is_the_current_value_for_changes_of_a_base_parameter():
    spec = ModelSpec.default().with_values({"soil_wall.friction": 0.5})
    eff = get_effect("wall_friction")
    assert eff.null_values(spec) == {"soil_wall.friction": 0.5, "soil_wall.rolling_friction": 0.215}
    assert eff.apply(spec) == spec
    values, h = eff.step_values(spec, "soil_wall.friction")
    assert values["soil_wall.friction"] == pytest.approx(0.7) and h == 0.2
    high = ModelSpec.default().with_values({"soil_wall.friction": 1.1})
    assert eff.step_values(high, "soil_wall.friction")[1] == -0.2   # +step would leave the bounds


def test_add_to_frees_the_effect_within_its_bounds():
    base = ModelSpec.default()
    coh = get_effect("cohesion").add_to(base)
    assert coh.choice("cohesion") == "sjkr"
    assert coh.free_names() == base.free_names()[:2] + ["soil_soil.cohesion_energy_density"] + \
        base.free_names()[2:] + ["soil_wall.cohesion_energy_density"]
    assert coh.parameter("soil_soil.cohesion_energy_density").bounds == (0.0, 5e4)
    assert coh.values()["soil_soil.cohesion_energy_density"] == 0.0
    # started at its null value, the refit's first runs are the baseline's
    assert coh.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).key("numpy", 3) == \
        base.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).key("numpy", 3)
    wall = get_effect("wall_friction").add_to(base)
    # soil_wall.rolling_friction was free already: it keeps the spec's bounds
    assert wall.parameter("soil_wall.rolling_friction").bounds == (0.05, 0.37)
    assert wall.parameter("soil_wall.friction").bounds == (0.2, 1.2)
    assert get_effect("rolling_law").add_to(base) == base.with_choice("rolling", "epsd")


def test_bad_effects_are_refused(registry):
    with pytest.raises(E.EffectError, match="step"):
        EffectParameter("soil_soil.friction", None, (0.1, 1.0), 0)
    with pytest.raises(E.EffectError, match="outside the bounds"):
        EffectParameter("soil_soil.friction", 2.0, (0.1, 1.0), 0, 0.1)
    with pytest.raises(refdem.errors.InvalidParameterError, match="valid"):
        EffectParameter("soil_soil.mu", 0.0, (0.0, 1.0), 1, 0.1)
    with pytest.raises(E.EffectError, match="changes nothing"):
        Effect("nothing", "Nothing happens.")
    with pytest.raises(E.EffectError, match="choice"):
        Effect("hooke", "Linear springs.", choice=("normal", "hooke"))
    other = Effect("cohesion", "Something else.", choice=("rolling", "none"))
    with pytest.raises(E.EffectError, match="already registered"):
        register_effect(other)
    assert register_effect(get_effect("cohesion")) is get_effect("cohesion")   # the same again: fine


# --------------------------------------------------------------------------- plugins
HUMIDITY = Effect("humidity", "Water films between grains add a capillary pull.",
                  (EffectParameter("soil_soil.cohesion_energy_density", 0.0, (0.0, 1e4), 1, 2e3),),
                  choice=("cohesion", "sjkr"))
DRUM_WALL = Effect("drum_wall", "A rougher drum wall.",
                   (EffectParameter("soil_wall.friction", None, (0.2, 1.2), 0, 0.2),))
SPIN = Effect("spin_law", "No rolling resistance at all.", choice=("rolling", "none"))


def _fake_entry_points(monkeypatch, eps):
    real = importlib.metadata.entry_points

    def entry_points(**kw):
        if kw.get("group") == E.ENTRY_POINT_GROUP:
            return list(eps)
        return real(**kw)

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)


def test_plugins_register_through_the_entry_point_group(monkeypatch, registry):
    hook_module = types.ModuleType("fake_refdem_effect_hooks")
    hook_module.refdem_register_effects = refdem.hookimpl(lambda: [SPIN])
    value_module = types.ModuleType("fake_refdem_effect_values")
    value_module.HUMIDITY = HUMIDITY
    value_module.more = lambda: [DRUM_WALL]
    monkeypatch.setitem(sys.modules, hook_module.__name__, hook_module)
    monkeypatch.setitem(sys.modules, value_module.__name__, value_module)
    EP = importlib.metadata.EntryPoint
    _fake_entry_points(monkeypatch, [
        EP("humidity", "fake_refdem_effect_values:HUMIDITY", E.ENTRY_POINT_GROUP),     # an Effect
        EP("more", "fake_refdem_effect_values:more", E.ENTRY_POINT_GROUP),             # a callable
        EP("hooks", "fake_refdem_effect_hooks", E.ENTRY_POINT_GROUP),                  # a pluggy hook module
    ])
    names = E.load_entry_points()
    assert {"humidity", "drum_wall", "spin_law"} <= set(names)
    assert set(BUILTIN) <= set(names)        # the built-ins came in by the same route
    assert get_effect("humidity") is HUMIDITY and get_effect("spin_law") is SPIN
    on = get_effect("humidity").apply(ModelSpec.default(), {"soil_soil.cohesion_energy_density": 2e3})
    assert on.experiment("LiftedCylinder", CHEAP["LiftedCylinder"]).model.choices["cohesion"] == "sjkr"


def test_a_broken_plugin_warns_and_the_others_load(monkeypatch, registry):
    EP = importlib.metadata.EntryPoint
    _fake_entry_points(monkeypatch, [EP("broken", "no_such_module_for_refdem:X", E.ENTRY_POINT_GROUP)])
    EFFECTS.clear()
    with pytest.warns(RuntimeWarning, match="'broken'.*not loaded"):
        names = E.load_entry_points()
    assert set(BUILTIN) <= set(names)


@pytest.mark.parametrize("name", BUILTIN)
def test_each_switched_on_effect_is_runnable_by_the_reference_and_numba(name):
    """Every built-in, switched on by its step (a discrete one: its choice), builds a lifted
    cylinder that the reference and numba backends can run as given (no run: their checks)."""
    base = ModelSpec.default()
    eff = get_effect(name)
    spec = eff.apply(base, {p.name: eff.step_values(base, p.name)[0][p.name] for p in eff.parameters})
    exp = spec.experiment("LiftedCylinder", CHEAP["LiftedCylinder"])
    for backend in ("numpy", "numba"):
        if backend in refdem.list_backends():
            assert exp.problems(backend) == [], backend


def test_the_builtin_entry_point_as_installed(monkeypatch, registry):
    """Installed, refdem's own entry point (pyproject.toml) brings the built-ins; the
    source-tree fallback then adds nothing twice."""
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    value = project["entry-points"][E.ENTRY_POINT_GROUP]["builtin"]
    _fake_entry_points(monkeypatch, [importlib.metadata.EntryPoint("builtin", value, E.ENTRY_POINT_GROUP)])
    EFFECTS.clear()
    names = E.load_entry_points()
    assert sorted(names) == sorted(BUILTIN + [SIEVE_EFFECT])


def test_a_real_installed_plugin_that_imports_effect_first(tmp_path):
    """An installed distribution (a .dist-info with entry_points.txt on sys.path) whose module
    imports Effect from refdem at its top, imported before the registry is used: it loads,
    through importlib.metadata as pip would have installed it (fresh interpreter)."""
    import os
    import subprocess
    from pathlib import Path

    (tmp_path / "fake_effect_dist.py").write_text(
        "from refdem.diagnosis.effects import Effect, EffectParameter\n"
        "HUMIDITY = Effect('humidity', 'Water films add a capillary pull.',\n"
        "    (EffectParameter('soil_soil.cohesion_energy_density', 0.0, (0.0, 1e4), 1, 2e3),),\n"
        "    choice=('cohesion', 'sjkr'))\n")
    info = tmp_path / "fake_effect_dist-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-effect-dist\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[refdem.effects]\nhumidity = fake_effect_dist:HUMIDITY\n")
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(root), str(root / "doe"),
                                                        os.environ.get("PYTHONPATH", "")])}
    code = ("import warnings; warnings.simplefilter('error')\n"
            "import fake_effect_dist\n"
            "from refdem.diagnosis.effects import EFFECTS, get_effect\n"
            "assert get_effect('humidity') is fake_effect_dist.HUMIDITY\n"
            "print(sorted(EFFECTS))\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "'humidity'" in out.stdout and "'cohesion'" in out.stdout


def test_effects_describe_themselves_as_json():
    import json

    d = json.loads(json.dumps(get_effect("cohesion").to_dict()))
    assert d["choice"] == ["cohesion", "sjkr"] and d["changes"].startswith("model.cohesion → sjkr")
    assert d["parameters"][0] == {"name": "soil_soil.cohesion_energy_density", "null": 0.0,
                                  "bounds": [0.0, 5e4], "sign": 1, "step": 1e4}
    assert get_effect("wall_friction").to_dict()["parameters"][0]["null"] is None


# --------------------------------------------------------------------- sieve-curve grading
SIEVE = ([0.6, 0.8, 1.0, 1.2, 1.4], [0.0, 0.15, 0.5, 0.85, 1.0])   # apertures / d, mass passing


def test_sieve_curve_polydispersity_builds_the_measured_grading():
    from refdem.distributions import SieveCurve

    base = ModelSpec.default().with_sieve(*SIEVE)
    eff = get_effect("polydispersity_sieve")
    assert eff.not_applicable(base) is None
    # null: one size, the baseline's runs
    cond = CHEAP["LiftedCylinder"]
    assert eff.apply(base, None).experiment("LiftedCylinder", cond).key("numpy", 7) == \
        ModelSpec.default().experiment("LiftedCylinder", cond).key("numpy", 7)
    # the step is the curve as measured: apertures d·x, the measured passing fractions
    values, h = eff.step_values(base, "size.sieve_scale")
    assert h == 1.0
    exp = eff.apply(base, values).experiment("LiftedCylinder", cond)
    d = cond["particle_diameter"]
    assert isinstance(exp.particle_diameter, SieveCurve)
    assert exp.particle_diameter.sizes == pytest.approx([d * x for x in SIEVE[0]], rel=1e-12)
    assert exp.particle_diameter.passing == pytest.approx(SIEVE[1])
    # half the spread: apertures d·(1 + (x − 1)/2)
    half = eff.apply(base, {"size.sieve_scale": 0.5}).experiment("LiftedCylinder", cond)
    assert half.particle_diameter.sizes == pytest.approx([d * (1 + 0.5 * (x - 1)) for x in SIEVE[0]])


def test_sieve_curve_effect_is_skipped_without_a_curve_and_says_why():
    from refdem.diagnosis.diagnose import probes_for

    base = ModelSpec.default()
    eff = get_effect("polydispersity_sieve")
    assert "no measured sieve curve" in eff.not_applicable(base)
    assert "polydispersity_sieve" not in {p.effect.name for p in probes_for(base, list(EFFECTS.values()))}
    assert "polydispersity_sieve" in {p.effect.name for p in probes_for(base.with_sieve(*SIEVE), [eff])}
    with pytest.raises(ModelSpecError, match="no sieve curve"):
        base.with_values({"size.sieve_scale": 1.0}).experiment("LiftedCylinder", CHEAP["LiftedCylinder"])


def test_sieve_curve_in_model_toml_and_its_errors(tmp_path):
    spec = ModelSpec.default().with_sieve(*SIEVE).freed("size.sieve_scale", (0.0, 1.5), value=1.0)
    again = ModelSpec.from_toml(spec.to_toml(tmp_path / "m.toml"))
    assert again == spec and again.sieve == (tuple(SIEVE[0]), tuple(SIEVE[1]))
    with pytest.raises(ModelSpecError, match="ascending"):
        ModelSpec.default().with_sieve([1.0, 0.8, 1.2], [0.0, 0.5, 1.0])
    with pytest.raises(ModelSpecError, match="one size distribution at a time"):
        spec.with_values({"size.relative_spread": 0.2}).experiment("LiftedCylinder", CHEAP["LiftedCylinder"])
    with pytest.raises(ModelSpecError, match="must stay below 2.5"):
        spec.with_values({"size.sieve_scale": 3.0}).experiment("LiftedCylinder", CHEAP["LiftedCylinder"])
    bad = tmp_path / "bad.toml"
    bad.write_text('[size]\nsieve = { sizes = [0.5, 1.0], passing = [0.0, 1.0] }\n')
    with pytest.raises(ModelSpecError, match="relative_sizes"):
        ModelSpec.from_toml(bad)
