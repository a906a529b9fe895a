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


# ------------------------------------------------------------------ a leader the noise could swap
def test_order_z_has_unit_variance_under_the_noise():
    """statistics.order_z: with whitened residuals r = signal + N(0, I), √S_a − √S_b of two
    one-parameter effects (S = (uᵀr)²) scatters with the standard deviation √(2(1 − |cos|))
    that order_z divides by — checked by drawing the noise, at three angles between them."""
    import numpy as np

    from refdem.diagnosis.statistics import order_z

    rng = np.random.default_rng(7)
    n = 10
    for c in (0.3, 0.8, 0.93):
        u = np.zeros(n)
        u[0] = 1.0
        v = np.zeros(n)
        v[0], v[1] = c, np.sqrt(1 - c * c)
        signal = 12.0 * u + 11.0 * v                   # both effects' evidence far from zero
        r = signal + rng.standard_normal((20000, n))
        z = np.array([order_z((ri @ u) ** 2, (ri @ v) ** 2, c) for ri in r[:4000]])
        assert abs(z.std() - 1.0) < 0.05, (c, z.std())
        # and the sign of the similarity does not matter (v's sign is a convention)
        assert order_z(9.0, 4.0, -c) == order_z(9.0, 4.0, c)


def _ranked_diagnosis(stats, verdicts, similarity, kinds_top=None, second=()):
    import pandas as pd

    from refdem.diagnosis.diagnose import Diagnosis

    names = list(stats)
    scores = [NS(effect=e, statistic=s) for e, s in stats.items()]
    sim = pd.DataFrame(1.0, index=names, columns=names)
    for (a, b), c in similarity.items():
        sim.loc[a, b] = sim.loc[b, a] = c
    d = Diagnosis(comparison=None, probes=[], scores=scores, similarity=sim, verdicts=verdicts,
                  estimates={}, refit_aic={e: 100.0 - s for e, s in stats.items()})
    d.second_look = NS(ranked=lambda: list(second)) if second else None
    return d


def test_a_runner_up_close_behind_the_leader_is_refitted_too():
    """The DEM three-test loop stopped within the noise (docs/diagnosis/study_noise_tol):
    cohesion 242.4, the rolling law 227.6 at similarity 0.796 — z 0.76, so both are refitted;
    wall friction at 176.3 (similarity 0.923) is 5.8 standard errors behind and is not; JKR
    (cohesion's other form) is no rival of cohesion's."""
    from refdem.diagnosis.diagnose import CLOSE_Z

    stats = {"cohesion": 242.44, "rolling_law": 227.57, "cohesion_jkr": 224.77, "wall_friction": 176.29}
    sim = {("cohesion", "rolling_law"): 0.796, ("cohesion", "cohesion_jkr"): 0.949,
           ("cohesion", "wall_friction"): 0.923}
    d = _ranked_diagnosis(stats, {e: LIKELY for e in stats}, sim)
    assert d.top_missing() == "cohesion"
    assert abs(d.behind_the_leader("rolling_law") - 0.759) < 0.005
    assert d.behind_the_leader("wall_friction") > CLOSE_Z
    assert d.close_runners_up() == ["rolling_law"]
    assert d.contenders(limit=2) == ["cohesion", "rolling_law"]
    assert d.contenders(limit=1) == ["cohesion"]
    assert d.contenders(limit=2, close_z=0) == ["cohesion"]
    # a runner-up the data do not want is not refitted, however close
    d = _ranked_diagnosis(stats, {**{e: LIKELY for e in stats}, "rolling_law": NOT_INDICATED}, sim)
    assert d.close_runners_up() == []


def test_the_second_look_keeps_its_place_before_a_close_runner_up():
    stats = {"rolling_law": 50.0, "wall_friction": 49.0, "cohesion": 1.0}
    d = _ranked_diagnosis(stats, {"rolling_law": LIKELY, "wall_friction": LIKELY, "cohesion": CANNOT_TELL},
                          {("rolling_law", "wall_friction"): 0.5}, second=["cohesion"])
    assert d.close_runners_up() == ["wall_friction"]
    assert d.contenders(limit=2) == ["rolling_law", "cohesion"]
    assert d.contenders(limit=3) == ["rolling_law", "cohesion", "wall_friction"]
