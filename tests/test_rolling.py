"""Rolling resistance on a plane (Ai et al. 2011): model A (CDT) against rigid-body
mechanics, EPSD coming to rest, and CDT's residual creep measured."""
import pytest

import refdem
from refdem import analytic
from refdem.experiments.rolling import RollingSphere

PROPS = refdem.PairProperties(restitution=0.5, friction=0.8, rolling_friction=0.1)
V0 = 0.2


def _run(backend, rolling, **kw):
    model = type(refdem.get_backend(backend)).native_model(rolling=rolling)
    return RollingSphere(0.005, refdem.BLACK_SOIL, refdem.STAINLESS_STEEL, PROPS, speed=V0,
                         model=model, **kw).run(backend=backend)


def test_cdt_deceleration_and_stop(backend, record_property):
    obs = _run(backend, "cdt")
    ref = analytic.rolling_with_constant_torque(PROPS.rolling_friction, V0)
    # measured on numpy, numba and liggghts alike: deceleration 4.1e-4, stop time 6.8e-4,
    # stop distance 9.5e-4 relative (the stop is detected on the recorded frames)
    assert obs["deceleration"] == pytest.approx(ref["deceleration"], rel=5e-3)
    assert obs["stop_time"] == pytest.approx(ref["stop_time"], rel=7e-3)
    assert obs["stop_distance"] == pytest.approx(ref["stop_distance"], rel=1e-2)
    # CDT never settles exactly: the torque follows ω̂ and flips every step near rest.
    # The residual creep is measured and reported (not asserted to be zero).
    record_property("cdt_residual_speed_m_s", obs["residual_speed"])
    record_property("cdt_residual_spin_rad_s", obs["residual_spin"])
    print(f"\nCDT residual creep after stopping: speed {obs['residual_speed']:.3g} m/s, "
          f"spin {obs['residual_spin']:.3g} rad/s")
    assert obs["residual_speed"] < 3e-4 * V0  # measured 2.86e-5 V0 (numpy, numba, liggghts)


def test_epsd_comes_to_rest(backend):
    t_stop = analytic.rolling_with_constant_torque(PROPS.rolling_friction, V0)["stop_time"]
    obs = _run(backend, "epsd", run_time=2.8 * t_stop, rest_window=0.25 * t_stop)
    cdt = _run(backend, "cdt", run_time=2.8 * t_stop, rest_window=0.25 * t_stop)
    # fully mobilised EPSD rolls like CDT: same deceleration
    # measured 4.1e-4 (numpy, numba, liggghts)
    assert obs["deceleration"] == pytest.approx(analytic.rolling_with_constant_torque(0.1, V0)["deceleration"], rel=5e-3)
    # then its spring–dashpot brings the sphere to rest, unlike CDT's flipping torque:
    # measured 1.7e-12 m/s (numpy, numba), 7.8e-11 m/s (liggghts); against CDT's creep
    # 3.0e-7 (numpy, numba), 1.4e-5 (liggghts) of it
    assert obs["residual_speed"] < 1e-9
    assert obs["residual_speed"] < 2e-4 * cdt["residual_speed"]
