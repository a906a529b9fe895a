"""The rival-explanation rule of the diagnosis (refdem.diagnosis.diagnose.rival_explanations):
two plausible effects whose bounded refits fit the data about equally well (Δ(χ² + 2k) < 2)
cannot be told apart by these data, even when their fingerprints point different ways."""
from types import SimpleNamespace as NS

from refdem.diagnosis.diagnose import CANNOT_TELL, LIKELY, NOT_INDICATED, RIVAL_DELTA_AIC, rival_explanations


def _scores(**p):
    return [NS(effect=k, p_value=v) for k, v in p.items()]


def test_a_clear_winner_keeps_its_verdict():
    s = _scores(cohesion=1e-6, wall=1e-3, spread=0.4)
    v = {"cohesion": LIKELY, "wall": NOT_INDICATED, "spread": NOT_INDICATED}
    assert rival_explanations(s, v, {"cohesion": 10.0, "wall": 10.0 + RIVAL_DELTA_AIC, "spread": 11.0}) == []


def test_a_plausible_rival_within_delta_makes_both_cannot_tell():
    s = _scores(cohesion=1e-6, wall=1e-3, spread=0.4)
    v = {"cohesion": LIKELY, "wall": NOT_INDICATED, "spread": NOT_INDICATED}
    # the wall fits almost as well; the spread fits as well but its own p says the data do not
    # want it, so it is no rival
    assert rival_explanations(s, v, {"cohesion": 10.0, "wall": 11.5, "spread": 10.5}) == ["cohesion", "wall"]


def test_the_best_likely_effect_is_the_one_compared():
    s = _scores(a=1e-4, b=1e-5)
    v = {"a": LIKELY, "b": LIKELY}
    assert rival_explanations(s, v, {"a": 20.0, "b": 5.0}) == []
    assert rival_explanations(s, v, {"a": 6.0, "b": 5.0}) == ["b", "a"]


def test_nothing_likely_nothing_to_compare():
    s = _scores(a=1e-4, b=1e-5)
    assert rival_explanations(s, {"a": CANNOT_TELL, "b": NOT_INDICATED}, {"a": 1.0, "b": 1.0}) == []
