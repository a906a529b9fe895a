"""The sub-model contract: coefficients owned by sub-models (PairProperties.extra, checked
against their declarations), the critical normal force of the Coulomb limits, contacts kept
beyond δ = 0, and backends refusing what they lack by name."""
import numpy as np
import pytest

import refdem
from refdem.contact import submodels as S
from refdem.contact.batch import ContactForces
from refdem.contact.coefficients import Coefficient
from refdem.contact.model import ContactModel
from refdem.simulation import Particles, Simulation, StopRule


def test_extra_coefficients_are_validated_against_the_declarations():
    p = refdem.PairProperties(extra={"work_of_adhesion": 0.05})
    assert p.coefficient("work_of_adhesion") == 0.05
    assert p.coefficient("friction") == p.friction
    with pytest.raises(refdem.InvalidParameterError, match="unknown coefficient 'surface_enrgy'.*work_of_adhesion"):
        refdem.PairProperties(extra={"surface_enrgy": 0.05})
    with pytest.raises(refdem.InvalidParameterError, match=r"work_of_adhesion \(J/m².*\(0, inf\)"):
        refdem.PairProperties(extra={"work_of_adhesion": 0.0})
    with pytest.raises(refdem.InvalidParameterError, match="is a field"):
        refdem.PairProperties(extra={"friction": 0.3})


def test_the_original_fields_work_as_before_and_with_routes_extra():
    p = refdem.PairProperties(restitution=0.4, friction=0.3, rolling_friction=0.1, rolling_damping=0.2,
                              cohesion_energy_density=1e3)
    assert (p.restitution, p.friction, p.rolling_friction, p.rolling_damping, p.cohesion_energy_density) == \
        (0.4, 0.3, 0.1, 0.2, 1e3)
    assert p.extra == {}
    q = p.with_(friction=0.6, work_of_adhesion=0.1)
    assert q.friction == 0.6 and q.extra == {"work_of_adhesion": 0.1} and p.extra == {}
    assert q == refdem.PairProperties(restitution=0.4, friction=0.6, rolling_friction=0.1, rolling_damping=0.2,
                                      cohesion_energy_density=1e3, extra={"work_of_adhesion": 0.1})
    assert hash(q) == hash(q.with_())  # still usable as a dict key


def test_a_model_missing_a_required_coefficient_refuses_to_run_naming_it():
    soft = refdem.Material("soft", density=1000.0, youngs_modulus=1e7, poisson_ratio=0.3)
    sim = Simulation(materials=[soft], pairs={("soft", "soft"): refdem.PairProperties()},
                     model=ContactModel(cohesion="jkr"),
                     particles=Particles(x=np.zeros((1, 3)), radius=1e-3, material="soft"),
                     stop=StopRule(max_time=1.0, max_steps=2))
    with pytest.raises(refdem.InvalidParameterError, match=r"no 'work_of_adhesion' \(J/m².*extra="):
        refdem.get_backend("numpy").run(sim)


def test_a_new_law_declares_its_own_coefficient_without_touching_pair_properties(monkeypatch):
    """A sub-model registered from outside the package brings a coefficient with a default;
    PairProperties accepts it in ``extra`` and the model lists it among its coefficients."""
    monkeypatch.setitem(S.REGISTRY, "cohesion", dict(S.REGISTRY["cohesion"]))

    @S.register
    class Toy(S.SubModel):
        slot, name = "cohesion", "toy"
        own_coefficients = {"toy_strength": Coefficient("toy_strength", "N", "a constant pull", default=1e-3)}

        def compute(self, c, f):
            f.F_cohesion = f.F_cohesion + c.coef["toy_strength"]

    assert ContactModel(cohesion="toy").coefficients[-1] == "toy_strength"
    assert refdem.PairProperties().coefficient("toy_strength") == 1e-3           # its default
    assert refdem.PairProperties(extra={"toy_strength": 2.0}).extra == {"toy_strength": 2.0}
    with pytest.raises(refdem.InvalidParameterError):
        S.register(type("Clash", (S.SubModel,), {
            "slot": "cohesion", "name": "clash",
            "own_coefficients": {"toy_strength": Coefficient("toy_strength", "Pa", "another meaning")}}))


def test_without_an_adhesion_law_the_critical_force_is_the_normal_force_itself():
    """F_ncrit of Hertz (with or without SJKR) is F_n,elastic or F_n, the same arrays: the
    Coulomb caps of every existing option give exactly today's numbers (the 702-case test in
    test_numba_backend checks the values)."""
    f = ContactForces(3)
    f.F_n_elastic, f.F_n = np.array([1.0, 2.0, 3.0]), np.array([0.5, 2.5, -1.0])
    assert f.critical_force("elastic") is f.F_n_elastic and f.critical_force("total") is f.F_n
    f.F_ncrit_shift = np.array([1.0, 1.0, 1.0])
    np.testing.assert_array_equal(f.critical_force("total"), [1.5, 3.5, 0.0])


def test_the_laws_declare_whether_they_act_beyond_contact():
    assert not ContactModel(cohesion="sjkr").beyond_contact
    assert ContactModel(cohesion="sjkr").reach(np.ones(1), np.ones(1), {}) is None
    assert ContactModel(cohesion="jkr").beyond_contact
    assert S.EVALUATION_ORDER.index("cohesion") < S.EVALUATION_ORDER.index("tangential")


def test_liggghts_refuses_jkr_by_name():
    """LIGGGHTS-PUBLIC 3.8.0 has no JKR (its ``cohesion sjkr`` is not JKR): its capability
    table names the model instead of running something else."""
    pytest.importorskip("refdem_liggghts")
    from refdem_liggghts.backend import LiggghtsBackend

    soft = refdem.Material("soft", density=1000.0, youngs_modulus=1e7, poisson_ratio=0.3)
    sim = Simulation(materials=[soft], pairs={("soft", "soft"): refdem.PairProperties(extra={"work_of_adhesion": 0.1})},
                     model=ContactModel.liggghts(cohesion="jkr"),
                     particles=Particles(x=np.zeros((1, 3)), radius=1e-3, material="soft"))
    problems = LiggghtsBackend.capabilities().problems(sim)
    assert any("cohesion model 'jkr'" in p for p in problems), problems
