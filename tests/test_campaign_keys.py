"""Run keys through the campaign layer: the key changes with every argument that determines a
result and with nothing else (issue 10 items 1, 8; property-based with hypothesis)."""
from __future__ import annotations

import hypothesis.strategies as st
from hypothesis import given, settings

import campaign_standin  # noqa: F401 - registers Parabola
from refdem.campaign import Spec
from refdem.serialize import key_rounded

GLASS = {"type": "Material", "name": "glass", "density": 2500.0, "poisson_ratio": 0.25,
         "youngs_modulus": 1e7}

# every argument that determines a BinaryImpact result, with values it accepts
ARGS = {
    "radius": st.floats(1e-4, 1e-2, allow_nan=False),
    "speed": st.floats(0.01, 5.0, allow_nan=False),
    "angle_deg": st.floats(0.0, 80.0, allow_nan=False),
    "target": st.sampled_from(["sphere", "wall"]),
    "steps_per_contact": st.integers(20, 2000),
    "properties.friction": st.floats(0.0, 1.0, allow_nan=False),
    "properties.restitution": st.floats(0.05, 1.0, allow_nan=False),
    "material.density": st.floats(500.0, 8000.0, allow_nan=False),
    "seed": st.integers(0, 2**31 - 1),
}
runs = st.fixed_dictionaries(ARGS)


def key_of(run: dict, name="c", as_factors=(), save_state=False) -> str:
    """The key the campaign layer gives ``run``; ``as_factors``: arguments given as one-level
    factors instead of fixed arguments (the same run, spelled otherwise)."""
    fixed = {"material": dict(GLASS), "properties": {"type": "PairProperties"}}
    factors = {}
    for name_, value in run.items():
        if name_ == "seed":
            continue
        head, _, tail = name_.partition(".")
        if name_ in as_factors:
            (factors.setdefault(head, {}).__setitem__(tail, [value]) if tail
             else factors.__setitem__(head, [value]))
        elif tail:
            fixed[head][tail] = value
        else:
            fixed[head] = value
    if "properties" in factors:
        fixed["properties"].update({k: v[0] for k, v in factors.pop("properties").items()})
    if "material" in factors:
        fixed["material"].update({k: v[0] for k, v in factors.pop("material").items()})
    spec = {"name": name, "experiment": "BinaryImpact", "backend": "numpy", "seeds": [run["seed"]],
            "save_state": save_state, "fixed": fixed}
    if factors:
        spec["factors"] = factors
    (task,) = Spec.from_dict(spec).tasks()
    return task.key


@settings(max_examples=40, deadline=None)
@given(a=runs, b=runs, changed=st.sets(st.sampled_from(sorted(ARGS)), min_size=1))
def test_key_changes_exactly_when_a_determining_argument_changes(a, b, changed):
    """b differs from a in the arguments ``changed`` (when the drawn values differ): the keys
    are equal exactly when the runs are."""
    b = {k: (b[k] if k in changed else a[k]) for k in a}
    # equal runs: equal to the 10 significant digits a key keeps (refdem.serialize.content_key)
    assert (key_of(a) == key_of(b)) == (key_rounded(a) == key_rounded(b))


def test_key_keeps_ten_significant_digits():
    """Two machines whose calibration steps differ in the last bits (1.068841802489231 on an
    Intel, 1.0688418024892312 on an AMD CPU: measured, the same LM step) ask for one run; a
    difference in the tenth digit is another run."""
    intel, amd = 1.068841802489231, 1.0688418024892312
    assert intel != amd
    base = {"radius": 1e-3, "speed": 1.0, "angle_deg": 0.0, "target": "wall", "steps_per_contact": 100,
            "properties.restitution": 0.5, "material.density": 2500.0, "seed": 3}
    assert key_of({**base, "properties.friction": intel}) == key_of({**base, "properties.friction": amd})
    assert key_of({**base, "properties.friction": 1.068841802}) != \
        key_of({**base, "properties.friction": 1.068841803})
    assert key_rounded({"a": [amd, 2, True, "x"]}) == {"a": [1.068841802, 2, True, "x"]}


@settings(max_examples=15, deadline=None)
@given(a=runs, as_factors=st.sets(st.sampled_from(["radius", "speed", "angle_deg", "target"])))
def test_key_ignores_everything_that_does_not_determine_the_result(a, as_factors):
    """Campaign name, save_state, whether an argument is fixed or a (one-level) factor, and the
    spelling 1 vs 1.0 of a float argument leave the key alone."""
    k = key_of(a)
    assert key_of(a, name="another", save_state=True, as_factors=as_factors) == k
    if float(a["speed"]).is_integer():
        assert key_of({**a, "speed": int(a["speed"])}) == k


def test_key_ignores_arguments_that_only_record_and_changes_with_backend():
    base = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"],
            "fixed": {"a": 2.0, "x": 1.0}}
    (t,) = Spec.from_dict(base).tasks()
    (logged,) = Spec.from_dict({**base, "fixed": {**base["fixed"], "log": "/tmp/x.log"}}).tasks()
    (other_a,) = Spec.from_dict({**base, "fixed": {**base["fixed"], "a": 2.5}}).tasks()
    (other_seed,) = Spec.from_dict({**base, "seeds": [1]}).tasks()
    assert logged.key == t.key                       # `log` is in Parabola.NOT_IN_KEY
    assert len({t.key, other_a.key, other_seed.key}) == 3
    import refdem

    if "numba" in refdem.list_backends():
        (nb,) = Spec.from_dict({**base, "backend": "numba"}).tasks()
        assert nb.key != t.key
