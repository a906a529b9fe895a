"""The LIGGGHTS backend's own plumbing: presence in CI, the message when it is missing,
translation errors that name what does not map, and LIGGGHTS failures carrying the log."""
import os

import pytest

import refdem

liggghts = pytest.importorskip("refdem_liggghts")
from refdem_liggghts import backend as lb  # noqa: E402


@pytest.mark.skipif(not os.environ.get("CI"), reason="LIGGGHTS is required in CI only")
def test_ci_has_liggghts():
    assert "liggghts" in refdem.list_backends(), lb.LiggghtsBackend.available()[1]


def test_missing_binary_names_the_install_command(monkeypatch):
    monkeypatch.setattr(lb, "find_binary", lambda: None)
    ok, why = lb.LiggghtsBackend.available()
    assert not ok and "apt-get install -y liggghts" in why
    assert "liggghts" not in refdem.list_backends()


needs_binary = pytest.mark.skipif(lb.find_binary() is None, reason="LIGGGHTS not installed here")


def _impact_sim(model=None, **kw):
    from refdem.experiments import BinaryImpact

    imp = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0, target="wall",
                       model=model or refdem.ContactModel.liggghts(), **kw)
    sim = imp.simulation()
    sim.record.contacts = False
    return sim


@needs_binary
def test_what_does_not_map_is_named():
    sim = _impact_sim()
    sim.walls = [refdem.Cone(refdem.STAINLESS_STEEL, base=(0, 0, -1.0))]
    with pytest.raises(refdem.UnsupportedModelError, match="wall:RevolvedSegment"):
        refdem.get_backend("liggghts").run(sim)
    with pytest.raises(refdem.UnsupportedModelError, match="coulomb_force='elastic'"):
        refdem.get_backend("liggghts").run(_impact_sim(model=refdem.ContactModel()))
    with pytest.raises(refdem.UnsupportedModelError, match="e > 0.05"):
        refdem.get_backend("liggghts").run(_impact_sim(properties=refdem.PairProperties(restitution=0.03)))


@needs_binary
def test_liggghts_failure_carries_the_log(monkeypatch, tmp_path):
    real = lb.deck.input_deck
    monkeypatch.setattr(lb.deck, "input_deck", lambda *a: real(*a).replace("fix integr all nve/sphere",
                                                                           "fix integr all no_such_style"))
    be = lb.LiggghtsBackend(keep_dir=tmp_path)
    with pytest.raises(refdem.BackendError, match="no_such_style|Invalid fix style"):
        be.run(_impact_sim())
    assert (tmp_path / "in.refdem").exists()  # the run folder is kept on request
