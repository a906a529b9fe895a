"""The β dashpot of Eqs. (5)–(8): achieved restitution (Chung & Ooi 2011 test 3)."""
import numpy as np
import pytest

import refdem
from benchcases import material_from_row, rows
from refdem import analytic
from refdem.experiments import BinaryImpact

# from the smallest e the model allows (e → 0 is excluded: ln e diverges) up to 1
SWEEP = [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
MATERIALS = {r["material"]: r for r in rows("chung_ooi_2011/test3")}


def _impact(backend, mat_row, e, limit_force, speed=3.9):
    model = type(refdem.get_backend(backend)).native_model(limit_force=limit_force)
    return BinaryImpact(radius=mat_row["radius_m"], material=material_from_row(mat_row), speed=speed,
                        target="wall", properties=refdem.PairProperties(restitution=e, friction=0.0),
                        model=model)


def _runnable(backend, imp) -> bool:
    return not imp.problems(backend)


@pytest.mark.parametrize("material", sorted(MATERIALS))
def test_achieved_equals_input_with_attraction(backend, material):
    row = MATERIALS[material]
    # a backend may not take the smallest e (LIGGGHTS rejects e <= 0.05): those are left out
    cases = [(e, _impact(backend, row, e, False)) for e in SWEEP]
    cases = [(e, imp) for e, imp in cases if _runnable(backend, imp)]
    assert len(cases) >= len(SWEEP) - 2
    achieved = [imp.run(backend=backend)["restitution"] for _, imp in cases]
    np.testing.assert_allclose(achieved, [e for e, _ in cases], atol=1e-3)


def test_limit_force_against_independent_solution(backend):
    """Clipped force (no attraction): compared with a high-resolution ODE solution of the same
    law (refdem.analytic, scipy DOP853, rtol 1e-10), which itself matches the published
    table (validation_data/analytic/restitution_clipped)."""
    row = MATERIALS["alumina"]
    for e in [0.06, 0.1, 0.3, 0.5, 0.7, 0.9]:
        achieved = _impact(backend, row, e, True).run(backend=backend)["restitution"]
        reference = analytic.damped_hertz_restitution(e, limit_force=True)
        assert achieved == pytest.approx(reference, abs=1e-3), e
        assert achieved > e  # clipping always raises the restitution


def test_limit_force_against_published_table(backend):
    from refdem.validation_data import load_table

    table = load_table("analytic/restitution_clipped").data
    row = MATERIALS["cast_iron"]
    for _, r in table.iterrows():
        achieved = _impact(backend, row, float(r["input_restitution"]), True).run(backend=backend)["restitution"]
        # 1e-3 as in the sweep, plus half the last digit the table prints for that value
        decimals = len(repr(float(r["achieved_restitution"])).split(".")[1])
        tol = 1e-3 + 0.5 * 10.0**-decimals
        assert achieved == pytest.approx(float(r["achieved_restitution"]), abs=tol), r["input_restitution"]


@pytest.mark.parametrize("e", [0.2, 0.6, 0.9])
def test_restitution_independent_of_speed(backend, e):
    """Two decades of impact speed give the same e (an exact property of this law)."""
    row = MATERIALS["alumina"]
    values = [_impact(backend, row, e, False, speed=v).run(backend=backend)["restitution"]
              for v in (0.039, 0.39, 3.9)]
    assert max(values) - min(values) < 1e-3
    np.testing.assert_allclose(values, e, atol=1e-3)
