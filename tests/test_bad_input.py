"""Bad input fails early with a named exception whose message says what to change."""
import numpy as np
import pytest

import refdem
from conftest import require
from refdem.experiments import BinaryImpact

SOIL = refdem.BLACK_SOIL
PROPS = refdem.PairProperties(restitution=0.6, friction=0.5)


def _two(x2, **kw):
    return refdem.Simulation(materials=[SOIL], pairs={(SOIL.name, SOIL.name): PROPS},
                             particles=refdem.Particles(x=[[0, 0, 0], x2], radius=0.005, material=SOIL.name),
                             gravity=(0, 0, 0), **kw)


@pytest.mark.parametrize("nu", [0.5, 0.6, -1.0])
def test_poisson_ratio_out_of_range(nu):
    with pytest.raises(refdem.InvalidParameterError, match="poisson_ratio must lie in"):
        refdem.Material("m", density=1000.0, shear_modulus=1e6, poisson_ratio=nu)


@pytest.mark.parametrize("e", [0.0, -0.1, 1.2, float("nan")])
def test_restitution_out_of_range(e):
    with pytest.raises(refdem.InvalidParameterError, match=r"restitution must lie in \(0, 1\]"):
        refdem.PairProperties(restitution=e)


@pytest.mark.parametrize("kw", [dict(youngs_modulus=0.0), dict(youngs_modulus=-1e9), dict(shear_modulus=-5.0)])
def test_nonpositive_modulus(kw):
    with pytest.raises(refdem.InvalidParameterError, match="must be a positive finite number"):
        refdem.Material("m", density=1000.0, poisson_ratio=0.3, **kw)


def test_both_moduli_given():
    with pytest.raises(refdem.InvalidParameterError, match="exactly one of"):
        refdem.Material("m", density=1000.0, poisson_ratio=0.3, youngs_modulus=1e9, shear_modulus=1e8)


def test_negative_friction():
    with pytest.raises(refdem.InvalidParameterError, match="friction must be"):
        refdem.PairProperties(friction=-0.1)


def test_time_step_above_stability_limit():
    T_R = refdem.rayleigh_time(0.005, SOIL)
    with pytest.raises(refdem.TimeStepTooLargeError, match="Rayleigh time"):
        _two([0, 0, 0.02], dt=1.5 * T_R)


def test_time_step_warning_above_fraction():
    T_R = refdem.rayleigh_time(0.005, SOIL)
    with pytest.warns(refdem.TimeStepWarning):
        _two([0, 0, 0.02], dt=0.6 * T_R)


def test_particles_overlapping_at_start(backend):
    sim = _two([0, 0, 0.008])  # 2 mm overlap of two 5 mm spheres
    with pytest.raises(refdem.OverlapError, match="overlap at start"):
        refdem.get_backend(backend).run(sim)


def test_particle_inside_wall_at_start(backend):
    sim = _two([0, 0, 0.03], walls=[refdem.Plane(material=SOIL, point=(0, 0, 0.002))])
    with pytest.raises(refdem.WallPenetrationError, match="inside wall"):
        refdem.get_backend(backend).run(sim)


def test_nan_in_state_caught_within_the_step(backend):
    """A NaN that appears during the run (here injected by a callback after step 5) is
    caught in the very next step, naming the particle."""
    calls = []

    def corrupt(state):
        calls.append(1)
        if len(calls) == 5:
            state.v[1, 2] = np.nan
        return False

    sim = _two([0, 0, 0.02])
    sim.stop = refdem.StopRule(max_time=100 * sim.dt, when=corrupt)
    require(backend, sim)
    with pytest.raises(refdem.NonFiniteStateError, match="step 6") as info:
        refdem.get_backend(backend).run(sim)
    assert "id 1" in str(info.value)


def test_unknown_submodel_lists_valid_choices():
    with pytest.raises(refdem.UnknownChoiceError, match=r"valid choices: \['cdt', 'epsd', 'none'\]"):
        refdem.ContactModel(rolling="type_c")


def test_unknown_option_value():
    with pytest.raises(refdem.UnknownChoiceError, match="is not one of"):
        refdem.ContactModel(rolling=("cdt", {"omega": "absolute"}))


def test_missing_pair_properties_named():
    steel = refdem.STAINLESS_STEEL
    with pytest.raises(refdem.InvalidParameterError, match="black_soil.*stainless_steel"):
        refdem.Simulation(materials=[SOIL, steel], pairs={(SOIL.name, SOIL.name): PROPS},
                          particles=refdem.Particles(x=[[0, 0, 0.01]], radius=0.005, material=SOIL.name),
                          walls=[refdem.Plane(material=steel)])


def test_impact_needs_positive_speed():
    with pytest.raises(refdem.InvalidParameterError, match="speed"):
        BinaryImpact(radius=0.005, material=SOIL, speed=0.0)
