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
    assert isinstance(be, Backend)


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
