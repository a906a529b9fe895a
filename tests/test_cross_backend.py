"""Cross-validation: every other backend against the reference, in that backend's own
conventions (the reference can take any of them), within 0.5 %."""
import math

import pytest

import refdem
from benchcases import material_from_row, rows
from refdem.experiments import BinaryImpact, RollingSphere

OTHERS = [b for b in refdem.list_backends() if b != "numpy"]
KEYS = ("contact_duration", "max_overlap", "max_normal_force", "restitution",
        "tangential_restitution", "rebound_angular_velocity")


def _cases():
    al = material_from_row(rows("chung_ooi_2011/test6")[0])
    soil = refdem.BLACK_SOIL
    props = refdem.PairProperties(restitution=0.5, friction=0.4)
    return {
        "soil pair oblique": dict(radius=0.005, material=soil, speed=1.0, angle_deg=30.0, properties=props),
        "unequal pair": dict(radius=0.004, material=soil, radius2=0.007, speed=0.7, angle_deg=55.0,
                             properties=refdem.PairProperties(restitution=0.3, friction=0.2)),
        "test 6 spin, 80°": dict(radius=0.1, material=al, normal_speed=0.2, tangential_speed=0.0,
                                target="wall", spin=(0.0, 0.2 * math.tan(math.radians(80)) / 0.1, 0.0),
                                properties=props),
        "test 4 grazing 85°": dict(radius=0.0025, material=material_from_row(rows("chung_ooi_2011/test4")[0]),
                                   speed=3.9, angle_deg=85.0, target="wall",
                                   properties=refdem.PairProperties(restitution=0.98, friction=0.092)),
    }


@pytest.mark.parametrize("other", OTHERS)
@pytest.mark.parametrize("case", list(_cases()))
@pytest.mark.parametrize("limit_force", [False, True])
def test_binary_impact_matches_reference(other, case, limit_force):
    model = type(refdem.get_backend(other)).native_model(limit_force=limit_force)
    imp = BinaryImpact(model=model, **_cases()[case])
    ref = imp.run(backend="numpy")
    got = imp.run(backend=other)
    for k in KEYS:
        if math.isnan(ref[k]):
            assert math.isnan(got[k]), k
            continue
        assert got[k] == pytest.approx(ref[k], rel=5e-3, abs=1e-9), k


@pytest.mark.parametrize("other", OTHERS)
@pytest.mark.parametrize("rolling", ["cdt", "epsd"])
def test_rolling_matches_reference(other, rolling):
    model = type(refdem.get_backend(other)).native_model(rolling=rolling)
    ex = RollingSphere(0.005, refdem.BLACK_SOIL, refdem.STAINLESS_STEEL,
                       refdem.PairProperties(restitution=0.5, friction=0.8, rolling_friction=0.1),
                       speed=0.2, model=model)
    ref, got = ex.run(backend="numpy"), ex.run(backend=other)
    for k in ("deceleration", "stop_time", "stop_distance"):
        assert got[k] == pytest.approx(ref[k], rel=5e-3), k
