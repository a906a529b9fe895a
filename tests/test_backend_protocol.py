"""The backend protocol: entry-point registration, listing, capability errors."""
import sys
import types
from importlib.metadata import entry_points

import pytest

import refdem
from refdem.backend import Backend, BackendBase, Capabilities, register_plugin
from refdem.experiments import BinaryImpact


def test_reference_registered_through_its_entry_point():
    eps = {ep.name: ep.value for ep in entry_points(group="refdem")}
    assert eps.get("numpy") == "refdem.reference.plugin"
    assert "numpy" in refdem.list_backends()


def test_list_backends_with_detail():
    info = {i.name: i for i in refdem.list_backends(detail=True)}
    caps = info["numpy"].capabilities
    assert {"hertz", "none"} <= caps.submodels["normal"]
    assert {"cdt", "epsd", "none"} <= caps.submodels["rolling"]


def test_every_backend_satisfies_the_protocol(backend):
    be = refdem.get_backend(backend)
    assert isinstance(be, Backend)  # the methods exist; what they return is checked below
    assert be.name == backend
    ok, why = type(be).available()
    assert ok is True and isinstance(why, str)  # list_backends lists only usable backends
    caps = type(be).capabilities()
    assert isinstance(caps, Capabilities)
    # a backend can at least run its own conventions, sub-model by sub-model
    for slot, sub in type(be).native_model().submodels.items():
        assert sub.name in caps.submodels[slot], (backend, slot, sub.name)


def test_unknown_backend_named():
    with pytest.raises(refdem.BackendNotFoundError, match="no backend 'nosuch'"):
        refdem.get_backend("nosuch")


class _NoRolling(BackendBase):
    """A toy third-party backend that knows Hertz–Mindlin but no rolling resistance."""

    name = "toy_norolling"

    @classmethod
    def capabilities(cls):
        return Capabilities(submodels={"normal": {"hertz"}, "damping": {"restitution"},
                                       "tangential": {"mindlin"}, "rolling": {"none"},
                                       "cohesion": {"none"}},
                            features=frozenset({"wall:Plane"}))

    def _run(self, sim, *, seed, progress):  # pragma: no cover - never reached
        raise AssertionError("capability check should have stopped this run")


def test_third_party_plugin_and_missing_submodel_named():
    plugin = types.ModuleType("toy_refdem_plugin")
    plugin.refdem_register_backends = refdem.hookimpl(lambda: [_NoRolling])
    sys.modules[plugin.__name__] = plugin
    register_plugin(plugin)
    assert "toy_norolling" in refdem.list_backends()
    imp = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0,
                       model=refdem.ContactModel(rolling="epsd"))
    with pytest.raises(refdem.UnsupportedModelError, match="rolling model 'epsd'"):
        imp.run(backend="toy_norolling")
    # a class can be passed directly too
    with pytest.raises(refdem.UnsupportedModelError, match="toy_norolling"):
        imp.run(backend=_NoRolling)


def test_observables_carry_units_and_backend(backend, model_for):
    obs = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0,
                       properties=refdem.PairProperties(restitution=1.0, friction=0.0),
                       model=model_for()).run(backend=backend)
    assert obs.units["contact_duration"] == "s"
    assert obs.units["max_normal_force"] == "N"
    assert obs.info["backend"] == backend
    with pytest.raises(KeyError, match="available"):
        obs["no_such_observable"]


def test_auto_picks_the_fastest_backend_that_supports_the_experiment():
    """"auto" ranks the usable backends by typical_speed and takes the first that can run
    the description; the observables say which one ran."""
    from refdem.backend import _all_backend_classes, choose_backend
    from refdem.experiments import BinaryImpact

    usable = [c for c in _all_backend_classes().values() if c.available()[0]]
    fastest = max(usable, key=lambda c: c.typical_speed)
    assert choose_backend().name == fastest.name == refdem.get_backend("auto").name
    # the reference's own conventions (Coulomb cap on the elastic force): LIGGGHTS cannot
    imp = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0, angle_deg=30.0,
                       model=refdem.ContactModel())
    chosen = imp.resolve_backend("auto")
    assert chosen.supports(imp.simulation_for(chosen)) == []
    for c in usable:
        if c.typical_speed > chosen.typical_speed:
            assert c().supports(imp.simulation_for(c())), c.name
    obs = imp.run()
    assert obs.info["backend"] == chosen.name


def test_no_backend_for_a_model_nobody_supports_names_each_reason():
    from refdem.backend import choose_backend

    soil = refdem.BLACK_SOIL
    sim = refdem.Simulation(materials=[soil], pairs={(soil.name, soil.name): refdem.PairProperties()},
                            particles=refdem.Particles(x=[[0, 0, 0]], radius=0.005, material=soil.name),
                            stop=refdem.StopRule(max_time=1e-3))
    sim.features = lambda: {"wall:Teapot"}  # a wall no backend knows
    with pytest.raises(refdem.UnsupportedModelError, match="numpy: lacks feature 'wall:Teapot'"):
        choose_backend(sim)
