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


def test_an_unjudged_effect_that_fits_better_leaves_the_likely_one_unproven():
    """Cohesion absorbed ≥ 0.9 ("cannot tell" on its own) but fitting far better than the
    "likely missing" wall friction: both are rivals, the better fit first (the stand-ins'
    hidden-cohesion case, seed set 4 of scripts/loop_test_rates.py rival_resolved)."""
    s = _scores(wall=1e-4, cohesion=1e-6)
    v = {"cohesion": CANNOT_TELL, "wall": LIKELY}
    assert rival_explanations(s, v, {"cohesion": 22.9, "wall": 142.0}) == ["cohesion", "wall"]


def test_nothing_likely_nothing_to_compare():
    s = _scores(a=1e-4, b=1e-5)
    assert rival_explanations(s, {"a": CANNOT_TELL, "b": NOT_INDICATED}, {"a": 1.0, "b": 1.0}) == []


# ------------------------------------------------------------------ contenders for the refits
def _diagnosis(second_look_order, top=None):
    from refdem.diagnosis.diagnose import Diagnosis

    scores = [NS(effect=top, statistic=1.0)] if top else []
    verdicts = {top: LIKELY} if top else {}
    d = Diagnosis(comparison=None, probes=[], scores=scores, similarity=None, verdicts=verdicts,
                  estimates={})
    d.second_look = NS(ranked=lambda: list(second_look_order))
    return d


def test_contenders_count_physical_effects_and_keep_every_form_of_one():
    """Two forms of cohesion (SJKR, JKR) nominated from the start point are one physical effect:
    both are refitted, and the limit counts the next effect separately."""
    order = ["cohesion_jkr", "cohesion", "wall_friction", "restitution"]
    assert _diagnosis(order).contenders(limit=1) == ["cohesion_jkr", "cohesion"]
    assert _diagnosis(order).contenders(limit=2) == ["cohesion_jkr", "cohesion", "wall_friction"]
    # the calibrated point's leader comes first and uses one of the places
    assert _diagnosis(order, top="rolling_law").contenders(limit=2) == ["rolling_law", "cohesion_jkr", "cohesion"]
    assert _diagnosis([], top="rolling_law").contenders(limit=2) == ["rolling_law"]


def test_effect_kinds():
    from refdem.diagnosis import get_effect

    assert get_effect("cohesion").kind == get_effect("cohesion_jkr").kind == "cohesion"
    assert get_effect("polydispersity").kind == get_effect("polydispersity_sieve").kind == "polydispersity"
    assert get_effect("wall_friction").kind == "wall_friction"
