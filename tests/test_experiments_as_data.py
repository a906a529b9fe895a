"""Experiments as data (issue 15 item 5) and physics that does not depend on what is
installed (item 6): to_dict/from_dict round trips, the content key, Observables as JSON,
the default contact model, and the "auto" choice."""
import dataclasses
import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import refdem
from refdem import serialize
from refdem.contact.model import ContactModel
from refdem.experiments import (EXPERIMENTS, BinaryImpact, Experiment, FunnelRepose, RollingSphere,
                                backend_identity, from_dict, register_experiment)
from refdem.observables import Observables

SOIL, STEEL = refdem.BLACK_SOIL, refdem.STAINLESS_STEEL
PROPS = refdem.PairProperties(restitution=0.5, friction=0.8, rolling_friction=0.1)


def _examples():
    return [
        BinaryImpact(0.005, SOIL, 1.0),
        BinaryImpact(radius=0.004, material=SOIL, normal_speed=0.5, tangential_speed=0.2, target="wall",
                     wall_material=STEEL, spin=[0.0, 3.0, 0.0], model=ContactModel.liggghts()),
        BinaryImpact(0.005, SOIL, 2.0, angle_deg=30.0, model="native",
                     properties=refdem.PairProperties(restitution=0.7, friction=0.3)),
        FunnelRepose(0.010),
        FunnelRepose(0.008, max_time=3.0, model=ContactModel.paper(), snapshot_every=100),
        RollingSphere(0.005, SOIL, STEEL, PROPS, speed=0.2, model=ContactModel(rolling="epsd")),
    ]


def _strict_json(d):
    """Through text and back, refusing NaN/Infinity (strict JSON)."""
    return json.loads(json.dumps(d, allow_nan=False))


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("exp", _examples(), ids=lambda e: type(e).__name__)
def test_to_dict_round_trips_through_strict_json(exp):
    d = _strict_json(exp.to_dict())
    assert d["experiment"] == type(exp).__name__
    back = from_dict(d)
    assert back == exp
    assert back.to_dict() == exp.to_dict()
    # and the frozen dataclass holds exactly its arguments: nothing else is written
    assert set(d) - {"experiment"} == {f.name for f in dataclasses.fields(exp)}
    with pytest.raises(dataclasses.FrozenInstanceError):
        exp.model = None


materials = st.builds(
    lambda name, rho, nu, E: refdem.Material(name, density=rho, poisson_ratio=nu, youngs_modulus=E),
    st.text("abcdefgh_", min_size=1, max_size=8), st.floats(100.0, 2e4), st.floats(-0.9, 0.49),
    st.floats(1e5, 1e12))
pairs = st.builds(refdem.PairProperties, restitution=st.floats(0.06, 1.0), friction=st.floats(0.0, 2.0),
                  rolling_friction=st.floats(0.0, 1.0), rolling_damping=st.floats(0.0, 1.0))
models = st.sampled_from([None, "native", ContactModel(), ContactModel.liggghts(rolling="cdt"),
                          ContactModel.paper(), ContactModel(rolling="epsd", limit_force=True)])


@settings(max_examples=60, deadline=None)
@given(radius=st.floats(1e-4, 0.1), material=materials, speed=st.floats(1e-3, 50.0),
       angle=st.floats(0.0, 80.0), target=st.sampled_from(["sphere", "wall"]),
       props=pairs, model=models, spin=st.lists(st.floats(-100, 100), min_size=3, max_size=3),
       steps=st.integers(50, 5000))
def test_binary_impact_round_trips(radius, material, speed, angle, target, props, model, spin, steps):
    exp = BinaryImpact(radius, material, speed, angle_deg=angle, target=target, properties=props,
                       model=model, spin=spin, steps_per_contact=steps)
    back = from_dict(_strict_json(exp.to_dict()))
    assert back == exp
    assert back.key("numpy", 3) == exp.key("numpy", 3)


@settings(max_examples=30, deadline=None)
@given(d=st.floats(0.002, 0.012), ss=pairs, sw=pairs, half=st.floats(10.0, 60.0),
       rate=st.one_of(st.none(), st.floats(1.0, 1e4)), model=models)
def test_funnel_round_trips(d, ss, sw, half, rate, model):
    exp = FunnelRepose(d, soil_soil=ss, soil_wall=sw, funnel_half_angle_deg=half, rate=rate, model=model)
    assert from_dict(_strict_json(exp.to_dict())) == exp


def test_arguments_left_to_their_defaults_are_filled_in_once():
    """None = "work it out": the dataclass holds the value the run uses, so two spellings
    of one run are one description."""
    ex = FunnelRepose(0.010)
    assert ex.rate == 40.0 and ex.overflow_window == pytest.approx(7.5)  # paper §2.4; 300 / 40 s
    assert ex.soil_soil == refdem.paper.SOIL_SOIL and ex.soil_wall == refdem.paper.SOIL_STEEL
    a = BinaryImpact(0.005, SOIL, 1.0)
    b = BinaryImpact(radius=0.005, material=SOIL, normal_speed=1.0, radius2=0.005, material2=SOIL)
    assert (a.v_n, a.v_t, a.radius2, a.material2) == (1.0, 0.0, 0.005, SOIL)
    assert a.key("numpy", 0) == b.key("numpy", 0)
    # an int typed where a float is meant is the same run as the float
    assert FunnelRepose(0.010, max_time=60).to_dict() == FunnelRepose(0.010, max_time=60.0).to_dict()


def test_from_dict_refuses_what_it_cannot_build():
    with pytest.raises(refdem.InvalidParameterError, match="registered"):
        from_dict({"experiment": "Teapot"})
    with pytest.raises(refdem.InvalidParameterError, match="no argument"):
        from_dict({**BinaryImpact(0.005, SOIL, 1.0).to_dict(), "colour": "red"})
    with pytest.raises(refdem.InvalidParameterError, match="'experiment'"):
        from_dict({"radius": 1.0})
    with pytest.raises(refdem.InvalidParameterError, match="model must be"):
        BinaryImpact(0.005, SOIL, 1.0, model="liggghts")


def test_users_register_their_own_experiment():
    @dataclasses.dataclass(frozen=True)
    class DropTest(BinaryImpact):
        height: float = 0.1

    assert "DropTest" not in EXPERIMENTS
    register_experiment(DropTest)
    try:
        exp = DropTest(0.005, SOIL, 1.0, height=0.2)
        assert from_dict(exp.to_dict()) == exp
        with pytest.raises(refdem.InvalidParameterError, match="already registered"):
            register_experiment(dataclasses.dataclass(frozen=True)(type("DropTest", (BinaryImpact,), {})))
    finally:
        EXPERIMENTS.pop("DropTest")

    class NotData(Experiment):
        pass

    with pytest.raises(refdem.InvalidParameterError, match="frozen"):
        register_experiment(NotData)


# --------------------------------------------------------------------------- the key
def _perturbed(value):
    """Another valid value of an argument, of the same kind."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 0.9 if value else 0.01
    if isinstance(value, tuple):
        return tuple(_perturbed(v) for v in value)
    if isinstance(value, refdem.Material):
        return dataclasses.replace(value, youngs_modulus=value.youngs_modulus * 0.5, shear_modulus=None) \
            if not value.is_rigid else refdem.Material.rigid(value.name, poisson_ratio=0.25)
    if isinstance(value, refdem.PairProperties):
        return value.with_(friction=value.friction + 0.1)
    if value is None:  # the model
        return ContactModel(rolling="epsd")
    if value == "sphere":
        return "wall"
    if value == "overflow":  # FunnelRepose.pour
        return ("mass", 1.0, 0.5)
    pytest.fail(f"no perturbation for {value!r}")


@pytest.mark.parametrize("exp", [BinaryImpact(0.005, SOIL, 1.0, angle_deg=20.0, spin=(0, 1.0, 0)),
                                 FunnelRepose(0.010),
                                 RollingSphere(0.005, SOIL, STEEL, PROPS)],
                         ids=lambda e: type(e).__name__)
def test_the_key_changes_with_every_argument_that_determines_the_run(exp):
    base = exp.key("numpy", 1)
    assert len(base) == 64 and int(base, 16) >= 0  # hex sha256
    checked = 0
    for name, value in exp.arguments().items():
        if name in exp.NOT_IN_KEY:
            continue
        # a mass pour sets the funnel's rate itself (from the mass rate): the old one is left out
        rate = {"rate": None} if name == "pour" else {}
        other = dataclasses.replace(exp, **{name: _perturbed(value)}, **rate)
        assert other.key("numpy", 1) != base, name
        checked += 1
    assert checked >= 8
    assert exp.key("numpy", 2) != base                       # the seed
    assert exp.key(refdem.get_backend("numpy"), 1) == base   # a backend instance names the same one


def test_the_key_ignores_what_does_not_change_the_observables():
    a, b = FunnelRepose(0.010), FunnelRepose(0.010, snapshot_every=500)   # frames for pictures only
    assert a.key("numpy", 0) == b.key("numpy", 0)
    c = BinaryImpact(0.005, SOIL, 1.0, angle_deg=30.0)
    d = BinaryImpact(0.005, SOIL, normal_speed=math.cos(math.radians(30.0)),
                     tangential_speed=math.sin(math.radians(30.0)))
    assert c.key("numpy", 0) == d.key("numpy", 0)  # two spellings of v_n, v_t


def test_as_keyed_rounds_the_arguments_as_the_key_does():
    """Experiment.as_keyed: the experiment a key names (floats to 10 digits); itself when
    nothing rounds, and the same key either way."""
    exact = FunnelRepose(0.010)
    assert exact.as_keyed() is exact
    off = FunnelRepose(0.010 * (1 + 3e-16), rate=40.0 + 1e-13)
    keyed = off.as_keyed()
    assert keyed is not off and keyed.particle_diameter == 0.010 and keyed.rate == 40.0
    assert keyed.key("numpy", 3) == off.key("numpy", 3) == exact.key("numpy", 3)
    assert keyed.as_keyed() is keyed
    # a mass pour's rate is derived from W and the particle mass: the rounded description
    # must keep the rounded rate (W / m of the rounded d rounds elsewhere in ~1 case in 4)
    for W in (0.3141592653589793, 0.2718281828459045, 0.1234567890123457, 0.5772156649015329):
        pour = FunnelRepose(0.008, pour=("mass", 0.05, W))
        keyed = pour.as_keyed()
        assert keyed.pour[2] == float(f"{W:.10g}") != W and keyed.rate == float(f"{pour.rate:.10g}"), W
        assert keyed.key("numpy", 0) == pour.key("numpy", 0) and keyed.as_keyed() is keyed, W


def test_two_spellings_of_one_key_give_the_keys_own_run():
    """A DEM run is chaotic in its inputs' last bits, and a key rounds them to 10 digits, so
    Experiment.run computes the key's own arguments (as_keyed).  Measured by hand before the
    fix (25 Dec 2026): this lifted cylinder (the tutorial model, d = 10 mm, Dc = 50 mm, seed
    1001) gave a heap angle of 25.9 deg at soil-soil mu_s = 1.045 and 30.9 deg at
    1.0450000000000002, one key.  Now both spellings give one result, to the bit."""
    pytest.importorskip("refdem_numba")
    from pathlib import Path

    from refdem.diagnosis import ModelSpec

    spec = ModelSpec.from_toml(Path(__file__).resolve().parents[1] / "docs" / "diagnosis" / "tutorial_model.toml")
    cond = {"particle_diameter": 0.010, "cylinder_diameter": 0.05}
    a = spec.with_values({"soil_soil.friction": 1.045}).experiment("LiftedCylinder", cond)
    b = spec.with_values({"soil_soil.friction": 1.0450000000000002}).experiment("LiftedCylinder", cond)
    assert a.to_dict() != b.to_dict() and a.key("numba", 1001) == b.key("numba", 1001)
    ra, rb = a.run("numba", seed=1001), b.run("numba", seed=1001)
    for name in ("angle_height_deg", "heap_height", "spread_radius", "particles_on_disc"):
        assert ra[name] == rb[name], (name, ra[name], rb[name])
    assert ra.info["experiment"] == rb.info["experiment"] == a.to_dict()


def test_the_key_holds_the_resolved_model_with_every_option():
    """None means ContactModel(**MODEL_CHOICES): the same key as giving it; one option
    changed (the Coulomb cap) is another key; "native" on the reference is the reference's."""
    exp = RollingSphere(0.005, SOIL, STEEL, PROPS)
    given_ = dataclasses.replace(exp, model=ContactModel(rolling="cdt"))
    capped = dataclasses.replace(exp, model=ContactModel(rolling="cdt", tangential=("mindlin", {"coulomb_force": "total"})))
    assert exp.key("numpy", 0) == given_.key("numpy", 0) == dataclasses.replace(exp, model="native").key("numpy", 0)
    assert capped.key("numpy", 0) != exp.key("numpy", 0)


def test_the_key_holds_the_backend_name_and_version(monkeypatch):
    from refdem.reference.engine import NumpyBackend

    exp = BinaryImpact(0.005, SOIL, 1.0)
    ident = backend_identity("numpy")
    assert ident["name"] == "numpy" and ident["package"] == "refdem" and ident["version"]
    base = exp.key("numpy", 0)

    class Renamed(NumpyBackend):
        name = "numpy_copy"

    assert exp.key(Renamed(), 0) != base

    class Rebuilt(NumpyBackend):
        @classmethod
        def program_version(cls):
            return "2.0"

    assert backend_identity(Rebuilt())["program"] == "2.0"
    assert exp.key(Rebuilt(), 0) != base
    if "liggghts" in refdem.list_backends():
        assert "LIGGGHTS" in backend_identity("liggghts")["program"]


# --------------------------------------------------------------------------- observables
def test_observables_round_trip_as_strict_json():
    obs = Observables({"a": 1.5, "b": float("nan"), "n": 3, "c": float("inf")},
                      {"a": "m", "b": "1", "n": "1", "c": "s"},
                      info={"backend": "numpy", "dt": 1e-6, "nested": {"x": [1.0, float("nan")]}},
                      result=object())
    d = _strict_json(obs.to_dict())
    assert set(d) == {"values", "units", "info"}
    back = Observables.from_dict(d)
    assert back == obs and back.result is None
    assert math.isnan(back["b"]) and back["c"] == math.inf and back["n"] == 3
    assert back != Observables({"a": 1.5, "b": 0.0, "n": 3, "c": 1.0}, obs.units, info=obs.info)


def test_a_run_reports_backend_model_and_key_and_serialises():
    exp = BinaryImpact(0.005, SOIL, 1.0, angle_deg=30.0,
                       properties=refdem.PairProperties(restitution=0.5, friction=0.3))
    obs = exp.run(backend="numpy", seed=4)
    info = obs.info
    assert info["backend"] == "numpy" and info["backend_version"] == backend_identity("numpy")
    assert serialize.from_jsonable(info["model"]) == ContactModel()
    assert info["key"] == exp.key("numpy", 4)
    # what ran: the arguments as the key rounds them (v_n = cos 30 deg has more than 10 digits)
    assert from_dict(info["experiment"]) == exp.as_keyed() != exp
    back = Observables.from_dict(_strict_json(obs.to_dict()))
    assert back == obs  # NaN slip ratio included


# --------------------------------------------------------------------------- item 6
def test_the_default_model_is_the_references_on_every_backend():
    for exp in _examples():
        if exp.model is not None:
            continue
        for b in refdem.list_backends():
            assert exp.model_for(b) == ContactModel(**exp.MODEL_CHOICES), (type(exp).__name__, b)


def test_native_is_asked_for_by_name():
    exp = BinaryImpact(0.005, SOIL, 1.0, model="native")
    for b in refdem.list_backends():
        assert exp.model_for(b) == type(refdem.get_backend(b)).native_model()


@pytest.mark.skipif("liggghts" not in refdem.list_backends(), reason="LIGGGHTS not installed")
def test_a_backend_that_cannot_run_the_default_is_refused_not_given_another_model():
    exp = BinaryImpact(0.005, SOIL, 1.0, angle_deg=30.0)
    with pytest.raises(refdem.UnsupportedModelError, match="coulomb_force"):
        exp.run(backend="liggghts")
    assert exp.problems("liggghts")
    native = dataclasses.replace(exp, model="native")
    assert native.problems("liggghts") == []
    assert native.model_for("liggghts") == ContactModel.liggghts()


def test_auto_without_the_fastest_backend_keeps_the_physics(monkeypatch):
    """The bug of issue 15 item 6: on a machine with LIGGGHTS and without numba, "auto" ran
    LIGGGHTS's conventions.  Now "auto" only picks a backend that runs the model as resolved,
    and the resolved model is the same whatever is installed."""
    from refdem.backend import _all_backend_classes

    exp = BinaryImpact(0.005, SOIL, 1.0, angle_deg=30.0,
                       properties=refdem.PairProperties(restitution=0.5, friction=0.3))
    models = {}
    for hidden in [None] + [n for n in refdem.list_backends() if n != "numpy"]:
        with monkeypatch.context() as m:
            if hidden is not None:
                m.setattr(_all_backend_classes()[hidden], "available", classmethod(lambda c: (False, "hidden")))
            be = exp.resolve_backend("auto")
            assert be.supports(exp.simulation_for(be)) == []
            models[hidden] = exp.model_for(be)
    assert all(mdl == ContactModel() for mdl in models.values()), models


# --------------------------------------------------------------------------- refdem.serialize
def test_descriptions_round_trip():
    from refdem.walls import Cone, Disc, Plane

    objs = [SOIL, refdem.Material.rigid("wall"), PROPS, ContactModel.liggghts(rolling="epsd"),
            Plane(material=STEEL, name="floor", point=(0, 0, 0.1), normal=(0, 1, 0)),
            Disc(STEEL, center=(0, 0, 0), radius=0.065), Cone(STEEL, radius_bottom=0.02, height=0.05),
            refdem.CylinderRegion(center=(0, 0), radius=0.1, z_lo=0.0, z_hi=0.2),
            refdem.Box(lo=(0, 0, 0), hi=(1, 1, 1)),
            refdem.PairTable({("a", "b"): PROPS, ("a", "a"): refdem.PairProperties()}),
            {"nested": [1, 2.5, float("-inf"), None, "x", (3, 4)]}]
    for obj in objs:
        j = _strict_json(serialize.to_jsonable(obj))
        back = serialize.from_jsonable(j)
        assert serialize.to_jsonable(back) == j, obj
        if isinstance(obj, (refdem.Material, refdem.PairProperties, ContactModel, refdem.PairTable)):
            assert back == obj
    # the soil was given by G: G comes back bit for bit, not through E
    assert serialize.from_jsonable(serialize.to_jsonable(SOIL)).shear_modulus == SOIL.shear_modulus
    with pytest.raises(refdem.InvalidParameterError, match="cannot write"):
        serialize.to_jsonable(object())
    with pytest.raises(refdem.InvalidParameterError, match="unknown type"):
        serialize.from_jsonable({"type": "Teapot"})


def test_objects_with_their_own_to_dict_keep_their_format():
    """A size distribution (or any class with to_dict/from_dict) is written in its own format,
    whole, even when that format has a "type" key or an infinite float of its own."""

    class Sizes:
        def __init__(self, bounds):
            self.bounds = tuple(bounds)

        def to_dict(self):
            return {"type": "uniform", "bounds": list(self.bounds)}

        @classmethod
        def from_dict(cls, d):
            assert d["type"] == "uniform"
            return cls(d["bounds"])

    serialize.register_type(Sizes)
    try:
        j = _strict_json(serialize.to_jsonable({"sizes": Sizes((0.001, math.inf))}))
        back = serialize.from_jsonable(j)["sizes"]
        assert isinstance(back, Sizes) and back.bounds == (0.001, math.inf)
    finally:
        serialize._TYPES.pop("Sizes")
    obs = Observables({"a": 1.0}, {"a": "m"}, info={"seed": 1})
    assert serialize.from_jsonable(_strict_json(serialize.to_jsonable(obs))) == obs


def test_canonical_json_is_one_text_per_value():
    a = serialize.canonical_json({"b": 0.1, "a": [1, 2.0], "c": {"z": 1, "y": True}})
    assert a == '{"a":[1,2.0],"b":0.1,"c":{"y":true,"z":1}}'
    assert serialize.canonical_json(serialize.to_jsonable(1 / 3)) == repr(1 / 3)
    with pytest.raises(ValueError):
        serialize.canonical_json(float("nan"))
