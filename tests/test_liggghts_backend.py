"""The LIGGGHTS backend's own plumbing: presence in CI, the message when it is missing,
translation errors that name what does not map, and LIGGGHTS failures carrying the log."""
import math
import os

import numpy as np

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
    steel = sim.walls[0].material
    sim.walls = [refdem.Plane(steel, point=(0, 0, -1.0), normal=(0, 0.1, 1), name="tilted")]
    with pytest.raises(refdem.UnsupportedModelError, match="'tilted' not axis-aligned"):
        refdem.get_backend("liggghts").run(sim)
    sim = _impact_sim()
    sim.stop.when = lambda state: False
    with pytest.raises(refdem.UnsupportedModelError, match="stop:callable"):
        refdem.get_backend("liggghts").run(sim)
    with pytest.raises(refdem.UnsupportedModelError, match="coulomb_force='elastic'"):
        refdem.get_backend("liggghts").run(_impact_sim(model=refdem.ContactModel()))
    with pytest.raises(refdem.UnsupportedModelError, match="e > 0.05"):
        refdem.get_backend("liggghts").run(_impact_sim(properties=refdem.PairProperties(restitution=0.03)))


@needs_binary
def test_liggghts_failure_carries_the_log(monkeypatch, tmp_path):
    real = lb.deck.setup_commands
    monkeypatch.setattr(lb.deck, "setup_commands", lambda *a: [
        "fix integr all no_such_style" if c == "fix integr all nve/sphere" else c for c in real(*a)])
    be = lb.LiggghtsBackend(keep_dir=tmp_path)
    with pytest.raises(refdem.BackendError, match="no_such_style|Invalid fix style"):
        be.run(_impact_sim())
    assert (tmp_path / "in.refdem").exists()  # the run folder is kept on request


@needs_binary
def test_the_kept_transcript_replays_the_run(tmp_path):
    """Every command sent to LIGGGHTS is written to in.refdem: replaying it gives the same
    final state, so a kept run folder is a complete, self-contained LIGGGHTS case."""
    import subprocess

    import numpy as np

    be = lb.LiggghtsBackend(keep_dir=tmp_path / "run")
    res = be.run(_impact_sim())
    first = (tmp_path / "run" / "dump.final").read_text()
    subprocess.run([lb.find_binary(), "-in", "in.refdem", "-echo", "none", "-log", "none"],
                   cwd=tmp_path / "run", capture_output=True, check=True, timeout=120)
    again = lb.parse_dump(tmp_path / "run" / "dump.final")[-1]
    assert (tmp_path / "run" / "dump.final").read_text() == first
    np.testing.assert_array_equal(again["x"], res.final["x"])


def test_meshes_are_fine_enough_and_merged_into_one_surface():
    from refdem_liggghts import mesh

    cone = refdem.Cone(refdem.STAINLESS_STEEL, base=(0, 0, 0.1), radius_bottom=0.025, radius_top=0.075,
                       height=0.0866)
    disc = refdem.Disc(refdem.STAINLESS_STEEL, radius=0.065)
    r = 0.005
    n = mesh.facets_for(cone, r)
    tris = mesh.revolved_triangles(cone, n)
    assert n == 720 or 2 * math.pi * 0.025 / n <= mesh.SECTOR_WIDTH * r + 1e-12  # narrow sectors
    assert 0.075 * (1 - math.cos(math.pi / n)) <= 0.01 * r      # sagitta ≤ 1 % of R
    # every vertex lies on the true cone
    v = tris.reshape(-1, 3)
    rho, z = np.hypot(v[:, 0], v[:, 1]), v[:, 2] - 0.1
    np.testing.assert_allclose(rho, 0.025 + z * 0.05 / 0.0866, atol=1e-12)
    # the curvature merges neighbouring sectors, and stays below every triangle's angles
    curv = mesh.curvature_deg(cone, n, tris)
    assert curv > math.degrees(math.cos(math.atan(0.05 / 0.0866)) * 2 * math.pi / n)
    # the disc: flat, so LIGGGHTS's default curvature, and its fan covers the whole disc
    nd = mesh.facets_for(disc, r)
    td = mesh.revolved_triangles(disc, nd)
    assert mesh.curvature_deg(disc, nd, td) == pytest.approx(mesh.DEFAULT_CURVATURE_DEG)
    area = 0.5 * np.linalg.norm(np.cross(td[:, 1] - td[:, 0], td[:, 2] - td[:, 0]), axis=1).sum()
    # a regular nd-gon inscribed in the rim: area π r² sin(2π/nd)/(2π/nd), 1e-3 below the
    # circle's; the fan's area matches the polygon's to round-off (measured 1.3e-16)
    polygon = math.pi * 0.065**2 * math.sin(2 * math.pi / nd) / (2 * math.pi / nd)
    assert area == pytest.approx(polygon, rel=2e-15)


@needs_binary
@pytest.mark.parametrize("target", ["sphere", "wall"])
def test_two_mpi_ranks_match_the_reference(target):
    """Under ``mpirun -np 2`` the box is split between two processes, so the colliding pair
    (or the sphere and the floor) meet across the ranks' boundary through ghost atoms; the
    impact must still match the reference in LIGGGHTS's conventions: measured 4.5e-16 (sphere)
    and 4.6e-5 (wall; as on one rank, see test_cross_backend), asserted 5e-4."""
    from refdem.experiments import BinaryImpact

    imp = BinaryImpact(radius=0.005, material=refdem.BLACK_SOIL, speed=1.0, angle_deg=40.0, target=target,
                       properties=refdem.PairProperties(restitution=0.5, friction=0.4),
                       model=refdem.ContactModel.liggghts())
    ref = imp.run(backend="numpy")
    got = imp.run(backend=lb.LiggghtsBackend(mpi_ranks=2))
    assert got.result.info["mpi_ranks"] == 2
    for k in ("contact_duration", "max_normal_force", "restitution", "tangential_restitution",
              "rebound_angular_velocity"):
        assert got[k] == pytest.approx(ref[k], rel=5e-4), k


@needs_binary
def test_a_pour_under_two_mpi_ranks():
    """Insertion, removal and the at-rest stop driven through mpirun."""
    import test_pour_rules as tp

    disc = refdem.Disc(refdem.STAINLESS_STEEL, center=(0, 0, 0), radius=0.012, name="sump")
    ins = refdem.Insertion(region=refdem.CylinderRegion((0, 0), 0.008, 0.05, 0.07), radius=tp.R,
                           material=tp.SOIL.name, rate=200.0, velocity=(0.0, 0.0, -0.3), total=30)
    keep = refdem.CylinderRegion((0, 0), 0.05, -0.01, 0.2)
    sim = tp._sim(refdem.ContactModel.liggghts(rolling="cdt"), [disc], ins,
                  removals=[refdem.Removal(keep=keep, every=20)])
    res = lb.LiggghtsBackend(mpi_ranks=2).run(sim, seed=2)
    assert res.inserted == 30 and res.inserted == res.removed + res.final["x"].shape[0]
    assert res.stop_reason == "at_rest"
