"""Tests and conditions that might separate what the measurements cannot: the suggestion step.

When the diagnosis cannot tell an effect from a recalibration of the base parameters (or from
another effect), it asks where a new measurement would differ most.  For an effect e with
whitened fingerprint s on the measured points, the base parameters mimic it with
β = argmin |s_w − J_w β| (the projection of :mod:`refdem.diagnosis.statistics`).  At a
candidate point c — a test and condition not measured — the effect changes the model by s_c
per unit of its parameter, and the mimicking recalibration by J_c β.  The difference
(s_c − J_c β) · Δ, with Δ the effect's size (its one-step estimate, or one step when that is
null), divided by the candidate's noise σ_c = τ_c √(1/m + 1/n_new) (τ_c the model's seed spread
there, n_new = 5 replicates assumed for the new measurement), is how many standard errors a new
measurement there would see the effect by.  For two effects that mimic each other the same is
done with the second effect's columns added to J.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

#: the conditions each test is usually run at (issue 14 item 5's fingerprint table), and the
#: family it belongs to: candidates are drawn only from the families of the measured tests (the
#: closed-form stand-ins never suggest a DEM run, nor the DEM tests a stand-in)
STANDARD_CONDITIONS = {
    "FunnelRepose": {"family": "dem", "key": "particle_diameter",
                     "observables": ("angle_height_deg", "angle_fit_deg")},
    "LiftedCylinder": {"family": "dem", "key": "cylinder_diameter", "levels": (0.05, 0.08, 0.12),
                       "observables": ("angle_height_deg", "angle_fit_deg")},
    "RotatingDrum": {"family": "dem", "key": "rpm", "levels": (10.0, 30.0),
                     "observables": ("dynamic_angle_deg",)},
    "StandinFunnel": {"family": "standin", "key": "particle_diameter",
                      "observables": ("angle_height_deg",)},
    "StandinCylinder": {"family": "standin", "key": "cylinder_diameter",
                        "levels": (0.05, 0.08, 0.12), "observables": ("angle_height_deg",)},
    "StandinDrum": {"family": "standin", "key": "rpm", "levels": (10.0, 30.0),
                    "observables": ("dynamic_angle_deg",)},
}
#: replicates assumed for a new measurement when its noise is estimated
NEW_REPLICATES = 5


def default_candidates(measurements, max_points: int = 12) -> list:
    """Unmeasured points of the tests of the measured ones' family: each test at its standard
    levels, at the measured particle sizes (the largest first: the cheapest runs), with the
    arguments the measured points of that test share (e.g. a lift speed) kept."""
    from refdem.diagnosis.measurements import Point

    measured = {(p.experiment, p.conditions) for p in measurements}
    families = {STANDARD_CONDITIONS[p.experiment]["family"] for p in measurements
                if p.experiment in STANDARD_CONDITIONS}
    sizes = sorted({dict(p.conditions).get("particle_diameter") for p in measurements
                    if dict(p.conditions).get("particle_diameter") is not None}, reverse=True)
    sizes = sizes or [0.010]
    out = []
    for exp, std in STANDARD_CONDITIONS.items():
        if std["family"] not in families or exp not in _registered():
            continue
        templates = [dict(p.conditions) for p in measurements if p.experiment == exp]
        common = dict(templates[0]) if templates else {}
        for t in templates[1:]:
            common = {k: v for k, v in common.items() if t.get(k) == v}
        levels = std.get("levels") or tuple(sizes)
        for d in sizes:
            for lev in levels:
                cond = {**common, "particle_diameter": d, std["key"]: lev}
                key = tuple(sorted(cond.items()))
                if (exp, key) in measured:
                    continue
                for obs in std["observables"]:
                    out.append(Point(exp, key, obs))
    return out[:max_points]


def _registered():
    from refdem.experiments import EXPERIMENTS

    return EXPERIMENTS


def sibling(predictor, points):
    """A predictor over other points that shares ``predictor``'s backend, seeds, store and
    workers, and counts its runs in the same ``runs_used`` and ``runs_needed`` (under the label "suggestions")."""
    from refdem.diagnosis.predict import Predictor

    sib = Predictor(points, backend=predictor.backend, seeds=predictor.seeds,
                    store=predictor.store, executor=predictor._get_executor(),
                    progress=predictor.progress, label="suggestions")
    sib.runs_used = predictor.runs_used
    sib.runs_needed, sib.keys_used = predictor.runs_needed, predictor.keys_used
    sib.wall_used = predictor.wall_used
    return sib


def suggest_tests(diag, undecided, candidates, predictor, progress=print) -> tuple[dict, dict]:
    """For each undecided effect: the candidate point where a new measurement would see it
    best, beyond the base parameters (and, if it is indistinguishable from another effect —
    a twin fingerprint, or a rival that fits these data about as well — beyond that effect
    too): ({effect: sentence}, {effect: the candidate Point}) (see the module docstring)."""
    from refdem.diagnosis import statistics

    wanted = set(undecided)
    partners = {}
    for e in undecided:
        if e in diag.similarity.index:
            sims = diag.similarity.loc[e].drop(labels=[e], errors="ignore")
            if len(sims) and float(sims.max()) >= 0.95:
                partners[e] = str(sims.idxmax())
                wanted.add(partners[e])
        rivals = [r for r in diag.rivals if r != e]
        if e not in partners and e in diag.rivals and rivals:
            # told apart from the base parameters but not from a rival explanation that fits
            # these data about as well (rival_explanations): separate it from the closest one
            partners[e] = min(rivals, key=lambda r: diag.refit_aic.get(r, np.inf))
            wanted.add(partners[e])
    cand, n, _ = _candidate_sensitivities(diag, wanted, candidates, predictor)
    out, points = {}, {}
    for e in undecided:
        pr = next(p for p in diag.probes if p.effect.name == e)
        est = diag.estimates[e]
        amp = [abs(est[nm] - pr.nulls[nm]) or abs(pr.steps[nm]) for nm in pr.names]
        sep = statistics.separating_point(e, partners.get(e), cand, amplitude=amp)
        row = sep.table.iloc[0]
        against = "the base parameters" + (f" and {partners[e]}" if e in partners else "")
        points[e] = candidates[sep.best_index - n]
        out[e] = (f"measure {sep.best} (a new measurement there, {NEW_REPLICATES} replicates, "
                  f"would differ by {row['separation']:.1f} standard errors between {e} and "
                  f"what {against} can mimic)")
        if progress:
            progress(f"suggestion for {e}: {out[e]}")
    return out, points


#: columns of Diagnosis.next_tests (next_tests.csv)
NEXT_TEST_COLUMNS = ["step", "effect", "parameter", "null", "size", "size_is", "best_test",
                     "separation", "second_test", "second_separation", "candidates_seen",
                     "candidates"]
#: a candidate counts only where the parameter's own finite difference there rises above its
#: seed noise (diagnose.measurable at this level, as the measured points are screened)
SEEN_ALPHA = 0.01


def blind_spot_tests(diag, probes, candidates, predictor, progress=print) -> pd.DataFrame:
    """Where to measure next when the model fits: for each parameter of each effect probed
    (``probes``: the diagnosis's probes *before* its noise screen, so that a parameter the
    measured points could not see at all gets its row), the candidate point where a new
    measurement would see the largest size of it these measurements could have missed (one
    row per parameter; :data:`NEXT_TEST_COLUMNS`).

    A passing lack-of-fit test says only that nothing large enough to show is missing
    (:meth:`~refdem.diagnosis.diagnose.Diagnosis.detectable_table` gives the sizes).  The
    parameter moved alone by that size (``size_is`` "largest missed": its score test's
    threshold at power 0.8) — or, where no size within its bounds would show here or its
    fingerprint on the measured points was below its own noise, by one fingerprint step
    (``size_is`` "one step") — changes the model at each candidate by (s_c − J_c β)·Δ beyond
    what the base parameters can mimic on the measured points (the module docstring, eq. (11)
    of :func:`~refdem.diagnosis.statistics.separating_point`); ``separation`` is that in
    standard errors of a new measurement there (:data:`NEW_REPLICATES` replicates),
    ``best_test`` the candidate where it is largest among those where the parameter's own
    finite difference rises above its seed noise (:func:`~refdem.diagnosis.diagnose.measurable`
    at :data:`SEEN_ALPHA`, as the measured points are screened; ``candidates_seen`` of
    ``candidates`` pass): with three seeds a candidate where the model jumps between two
    kinds of heap (the 10 mm funnel at a low rolling friction: 15° or 30° from seed to seed)
    shows a large difference and a small spread by chance, and is no suggestion.  None
    passing: ``best_test`` empty, ``separation`` NaN.  A fingerprint below its noise on the
    measured points is read as zero there: nothing of it is mimicked, and its separation is
    what it alone would do at the candidate.  A candidate whose runs gave no value is seen by
    nothing; the candidates are taken once each, the measured points left out.  An effect's
    best test (``Diagnosis.next_test_points``) is that of its row with the largest separation,
    whatever each row's size.  Costs (1 + free base parameters + the probes' models) ×
    candidate conditions × the comparison's seeds DEM runs (the store keeps them)."""
    from refdem.diagnosis import statistics
    from refdem.diagnosis.diagnose import measurable

    probes = [pr for pr in probes if pr.effect.name not in diag.no_value]
    measured = {q.as_point() for q in diag.comparison.measurements}
    candidates = [c for c in dict.fromkeys(candidates) if c not in measured]
    if not probes or not candidates:
        return pd.DataFrame(columns=NEXT_TEST_COLUMNS)
    cand, n, err = _candidate_sensitivities(diag, [pr.effect.name for pr in probes], candidates,
                                            predictor, probes=probes)
    m = len(diag.comparison.prediction.seeds)
    sizes = diag.detectable_table().set_index(["effect", "parameter"])
    rows = []
    for pr in probes:
        e = pr.effect.name
        for j, nm in enumerate(pr.names):
            r = sizes.loc[(e, nm)] if (e, nm) in sizes.index else None
            if (r is not None and bool(r.seen) and bool(r.within_bounds)
                    and np.isfinite(r.smallest_revealed)):
                shift, size_is = float(r.smallest_revealed - r["null"]), "largest missed"
                if r.two_sided and r.smallest_revealed > r.high:
                    shift = -float(r.departure)       # the side that lies within its bounds
            else:
                shift, size_is = float(pr.steps[nm]), "one step"
            amp = np.zeros(len(pr.names))
            amp[j] = shift
            sep = statistics.separating_point(e, None, cand, amplitude=amp)
            s_c = cand.sensitivities[e][n:, j]
            seen = [i for i in range(len(candidates))
                    if measurable(s_c[i:i + 1], err[e][i:i + 1, j], m, alpha=SEEN_ALPHA)[0]]
            # the table's rows (best first), kept where the candidate sees it
            t = sep.table[np.isin(sep.order - n, seen)]
            rows.append({"step": diag.step, "effect": e, "parameter": nm, "null": pr.nulls[nm],
                         "size": pr.nulls[nm] + shift, "size_is": size_is,
                         "best_test": t.label.iloc[0] if len(t) else "",
                         "separation": float(t.separation.iloc[0]) if len(t) else np.nan,
                         "second_test": t.label.iloc[1] if len(t) > 1 else "",
                         "second_separation": float(t.separation.iloc[1]) if len(t) > 1 else np.nan,
                         "candidates_seen": len(seen), "candidates": len(candidates)})
            if progress:
                where = (f"{t.label.iloc[0]}, {float(t.separation.iloc[0]):.1f} standard errors"
                         if len(t) else "no candidate sees it above its own noise")
                progress(f"next test for {e} ({nm} = {pr.nulls[nm] + shift:.4g}, {size_is}): {where}")
    return pd.DataFrame(rows, columns=NEXT_TEST_COLUMNS)


def _candidate_sensitivities(diag, wanted, candidates, predictor, *, probes=None):
    """(statistics.Candidates, n measured, {effect: (candidates, k) standard errors of its
    sensitivities there, from the per-seed differences}): the base parameters' Jacobian and the ``wanted``
    effects' sensitivities at the measured points (the diagnosis's, no run) and at the
    ``candidates`` (CRN runs there, the comparison's seeds), with each candidate's noise for a
    new measurement of :data:`NEW_REPLICATES` replicates.  ``probes``: the probes to evaluate
    at the candidates (default the diagnosis's, screened); a parameter whose fingerprint the
    diagnosis screened out as noise at the measured points (or an effect it could not score)
    is read as zero there: what the measurements say of it is that it did nothing visible,
    so nothing of it is mimicked."""
    from refdem.diagnosis import statistics
    from refdem.diagnosis.diagnose import fingerprints as _fp
    from refdem.diagnosis.fit import linearise, pooled_tau

    cmp = diag.comparison
    names = [nm for nm in cmp.fit.names if nm not in cmp.fit.at_bound]   # as in cmp.jacobian_free
    seeds = cmp.prediction.seeds
    pc = sibling(predictor, candidates)
    base_c, J_c, _ = linearise(None, cmp.spec, pc, names, seeds=seeds,
                               rel_step=None, steps=cmp.fit.steps)
    probes = [p for p in (diag.probes if probes is None else probes) if p.effect.name in set(wanted)]
    S_c, S_err_c = _fp(diag.comparison, probes, pc, seeds=seeds, base=base_c, with_errors=True)
    m = base_c.per_seed.shape[0]
    tau_c = pooled_tau(candidates, base_c.per_seed)
    sigma_c = np.maximum(tau_c * np.sqrt(1.0 / max(m, 1) + 1.0 / NEW_REPLICATES), 1e-12)
    # a candidate whose runs gave no value (a failed run, no heap to fit a line to) cannot be
    # judged: its noise is made huge and its differences zero, so that it separates nothing and
    # is seen by nothing, and the other candidates are judged as before
    J_c = np.asarray(J_c, float).reshape(len(candidates), -1)
    bad = ~np.isfinite(sigma_c) | ~np.isfinite(J_c).all(axis=1)
    S_err_c = {e: np.asarray(v, float).reshape(len(candidates), -1).copy() for e, v in S_err_c.items()}
    S_c = {e: np.asarray(v, float).reshape(len(candidates), -1).copy() for e, v in S_c.items()}
    for e in S_c:
        bad_e = ~np.isfinite(S_c[e]) | ~np.isfinite(S_err_c[e]) | bad[:, None]
        S_c[e][bad_e] = 0.0
        S_err_c[e][bad_e] = np.inf
    sigma_c = np.where(bad, 1e300, sigma_c)
    J_c = np.where(bad[:, None], 0.0, J_c)
    by_name = {s.effect: s for s in diag.scores}
    scored = {pr.effect.name: list(pr.names) for pr in diag.probes}
    n = len(cmp.sigma)

    def measured_rows(pr):
        e = pr.effect.name
        out = np.zeros((n, len(pr.names)))
        if e in diag.unseen or e not in by_name:
            return out
        # EffectScore.fingerprint is whitened (S / σ) over the columns the screen kept: back
        # to measurement units, each in its place
        fp = np.asarray(by_name[e].fingerprint, float).reshape(n, -1) * cmp.sigma[:, None]
        for j, nm in enumerate(pr.names):
            if nm in scored.get(e, []):
                out[:, j] = fp[:, scored[e].index(nm)]
        return out

    labels = [p.label() for p in cmp.measurements] + [p.label() for p in candidates]
    cand = statistics.Candidates(
        labels=tuple(labels), sigma=np.concatenate([cmp.sigma, sigma_c]),
        J_base=np.vstack([cmp.jacobian_free.reshape(n, -1), J_c]),
        sensitivities={pr.effect.name: np.vstack([measured_rows(pr), S_c[pr.effect.name]])
                       for pr in probes},
        measured=np.r_[np.ones(n, bool), np.zeros(len(candidates), bool)])
    return cand, n, S_err_c
