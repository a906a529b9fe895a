"""Which physical effect is missing?  Score tests of candidate effects at the calibrated model.

Starting from a :class:`~refdem.diagnosis.compare.Comparison` (the model calibrated to the
measurements, its residuals r and uncertainties σ, and the Jacobian J of its predictions with
respect to the free base parameters), each registered effect (:mod:`refdem.diagnosis.effects`)
is switched on a little from its null value — where it vanishes — and the change of every
predicted point is measured with the same seeds as the baseline (common random numbers).  That
change per unit of the effect's parameter is the effect's *fingerprint* s.

What the free base parameters can already do is removed: the part of s that a change of θ
could mimic (its projection onto the columns of J, all whitened by σ) is no evidence for the
effect.  What is left, P s, is compared with the residuals by the score (Lagrange-multiplier)
test of :mod:`refdem.diagnosis.statistics`: a large statistic says the residuals lean the way
the effect would push them, beyond what re-calibration would do.  The *absorbed fraction*
1 − |P s|²/|s|² says how much of the fingerprint the base parameters can mimic; when it is
≥ 0.9, or two effects leave the same projected fingerprint, the measurements cannot tell, and
the diagnosis names the test and condition that would (``suggest``).

When the model does not fit and the calibration moved the base parameters far, the effects
left "cannot tell" get a second look from the user's start point (:class:`SecondLook`): a
calibration can absorb a missing effect where its small step no longer shows.  The second
look only nominates; refits on the DEM decide (:mod:`refdem.diagnosis.investigate`).

Cost: one batch of (number of effect parameters) specs at the comparison's seeds, plus, for a
suggestion, the baseline, its Jacobian and the undecided effects at the candidate points, plus,
for a second look, the baseline and the undecided effects' steps at the start point.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from refdem.diagnosis import statistics

#: columns of diagnosis.csv (issue 11 item 5)
DIAGNOSIS_COLUMNS = ["step", "effect", "statistic", "p_value", "p_adjusted", "explained_share",
                     "absorbed_fraction", "estimate", "verdict"]
LIKELY, NOT_INDICATED, CANNOT_TELL = "likely missing", "not indicated", "cannot tell with these measurements"


@dataclass
class Probe:
    """One effect as tested: which of its parameters, where, and by how much."""
    effect: object
    names: list                  # effect parameters tested (those not already free)
    nulls: dict                  # name -> null value
    steps: dict                  # name -> finite-difference step (signed: the physical side)
    specs: list                  # one ModelSpec per tested parameter (or the discrete choice)
    discrete: bool = False


def probes_for(spec, effects) -> list[Probe]:
    """The specs that switch each effect on by one step from its null value.

    A parameter already free in ``spec`` is not an effect any more (the base parameters
    cover it); an effect with nothing left to test is skipped.  A discrete effect (another
    sub-model) is tested as a switch λ from 0 (as now) to 1 (the alternative), so its
    fingerprint is the whole change and its "estimate" is the fraction of it the data want.
    """
    free = set(spec.free_names())
    out = []
    for eff in effects:
        if eff.not_applicable(spec):
            continue
        if eff.discrete:
            slot, choice = eff.choice
            if spec.choice(slot) == choice:
                continue
            name = f"{slot}={choice}"
            out.append(Probe(eff, [name], {name: 0.0}, {name: 1.0}, [eff.apply(spec)], discrete=True))
            continue
        nulls = eff.null_values(spec)
        names = [p.name for p in eff.parameters if p.name not in free]
        if not names:
            continue
        steps, specs = {}, []
        for nm in names:
            values, h = eff.step_values(spec, nm)
            steps[nm] = h
            specs.append(eff.apply(spec, values))
        out.append(Probe(eff, names, {n: nulls[n] for n in names}, steps, specs))
    return out


def sensitivity_seeds(seeds) -> tuple:
    """Seeds for the sensitivities, disjoint from the residual's: when the baseline runs of the
    residual also formed the difference, its seed noise would enter both and bias every score
    upwards (measured: 46 % false alarms instead of 5 %; :mod:`refdem.diagnosis.statistics`)."""
    return tuple(int(s) + 1_000_000 for s in seeds)


def crn_sensitivity(base, shifted, step: float, points) -> tuple[np.ndarray, np.ndarray]:
    """(S, se): the change of every point per unit of a parameter from a finite difference of
    ``step`` at common seeds — the mean of the per-seed differences ``shifted − base`` over the
    step — and its standard error, from the spread of those differences (pooled per experiment
    and observable, as τ)."""
    from refdem.diagnosis.fit import pooled_tau

    diff = shifted.per_seed - base.per_seed                  # (m, n) per-seed differences
    m = base.per_seed.shape[0]
    spread = pooled_tau(points, diff)                        # std of one seed's difference
    return np.mean(diff, axis=0) / step, spread / np.sqrt(max(m, 1)) / abs(step)


def fingerprints(comparison, probes, predictor, seeds=None, base=None,
                 with_errors: bool = False):
    """Per effect, (n, k) change of every point per unit of each tested parameter: CRN
    differences (effect on − baseline, the same ``seeds`` on both sides) divided by the step.
    ``base``: the baseline's Prediction at ``seeds`` if already computed (else it is run).
    ``with_errors``: also return, per effect, (n, k) standard errors of those sensitivities,
    from the spread of the per-seed differences (pooled per experiment and observable, as τ)."""
    specs = [s for pr in probes for s in pr.specs]
    if base is None:
        specs = [comparison.spec] + specs
    # a probe whose runs fail (e.g. a size spread the drum's fill lattice has no room for)
    # gives nan there: that effect is then not judged (diagnose: no_value), the others are
    preds = predictor.predict_many(specs, seeds=seeds, failed="nan") if specs else []
    if base is None:
        base, preds = preds[0], preds[1:]
    out, err, i = {}, {}, 0
    for pr in probes:
        cols, ecols = [], []
        for nm in pr.names:
            col, ecol = crn_sensitivity(base, preds[i], pr.steps[nm], predictor.points)
            cols.append(col)
            ecols.append(ecol)
            i += 1
        out[pr.effect.name] = np.column_stack(cols)
        err[pr.effect.name] = np.column_stack(ecols)
    return (out, err) if with_errors else out


def measurable(S: np.ndarray, se: np.ndarray, m: int, alpha: float = 0.01) -> tuple[bool, float]:
    """Does an effect change the measured points by more than the noise of its own finite
    difference?  F = Σ_i (S_i / se_i)² over the points and columns is χ² with as many dof
    when the effect changes nothing (the differences are then pure seed noise); its p-value
    below ``alpha`` says the fingerprint is real.  An effect whose fingerprint is noise cannot
    be scored (a random direction lines up with a large residual by chance) nor be anyone's
    twin.  With m seeds the per-point standard errors are themselves uncertain: the pooled
    spread has (m − 1) × (points in its group) dof, enough for this screen."""
    from scipy import stats

    if m < 2:
        return True, float("nan")      # no spread to judge by: assume real
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(se > 0, (S / se) ** 2, np.where(S != 0, np.inf, 0.0))
    F = float(np.sum(t))
    p = float(stats.chi2.sf(F, t.size)) if np.isfinite(F) else 0.0
    return p < alpha, p


def screen_fingerprints(probes, S, S_err, m, comparison, predictor):
    """Each parameter's fingerprint screened against its own finite-difference noise.

    A column that is only noise is dropped (a random direction lines up with a large residual
    by chance, and would make a real effect's estimate or another effect's twin out of
    nothing); an effect with no real column left is not judged.  A probe whose runs gave no
    value somewhere (e.g. no heap to fit a line to) is not judged either, and ``broken`` says
    where.  Returns (probes with only their real columns, S, S_err, screen: effect ->
    (seen, p of "only noise"), broken)."""
    S, S_err = dict(S), dict(S_err)
    screen, kept, broken = {}, [], {}
    for pr in probes:
        name = pr.effect.name
        bad = ~np.isfinite(S[name]).all(axis=1)
        if bad.any():
            # a run of the effect gave no value there (e.g. no heap to fit a line to): the
            # effect is not judged, and the report says where
            broken[name] = [comparison.measurements[i].label() for i in np.flatnonzero(bad)]
            errors = sorted({err.split("\n")[0] for idx, _, err in getattr(predictor, "failures", {}).values()
                             if set(idx) & set(np.flatnonzero(bad))})
            if errors:
                broken[name] = broken[name] + [f"(run failed: {e})" for e in errors[:2]]
            S[name] = np.zeros_like(S[name])
            S_err[name] = np.ones_like(S_err[name])
        cols = [j for j in range(len(pr.names))
                if measurable(S[name][:, j], S_err[name][:, j], m)[0]]
        screen[name] = measurable(S[name], S_err[name], m)
        if cols and len(cols) < len(pr.names):
            pr = Probe(pr.effect, [pr.names[j] for j in cols], {pr.names[j]: pr.nulls[pr.names[j]] for j in cols},
                       {pr.names[j]: pr.steps[pr.names[j]] for j in cols}, [pr.specs[j] for j in cols],
                       pr.discrete)
            S[name], S_err[name] = S[name][:, cols], S_err[name][:, cols]
        screen[name] = (bool(cols), screen[name][1])
        kept.append(pr)
    return kept, S, S_err, screen, broken


def _whitened_base(comparison):
    """(r_w, J_w, lower, upper) of a comparison's linearised base fit: the residual and the
    base parameters' Jacobian whitened by σ, and the steps each parameter may take within its
    bounds from its current value."""
    fit = comparison.fit
    sig = comparison.sigma
    rw = comparison.residual / sig
    Jw = fit.jacobian / sig[:, None]
    vals = comparison.spec.values()
    bounds = np.asarray(comparison.spec.bounds(), float).reshape(-1, 2) if fit.names else np.zeros((0, 2))
    th = np.array([vals[n] for n in fit.names])
    return rw, Jw, bounds[:, 0] - th, bounds[:, 1] - th


def probe_signs(probes) -> dict:
    """{effect: the physical sign of each tested parameter} (a discrete switch: +1, only
    towards the alternative)."""
    return {pr.effect.name: [1] if pr.discrete else
            [next(p.sign for p in pr.effect.parameters if p.name == nm) for nm in pr.names]
            for pr in probes}


def score_probes(comparison, probes, S):
    """:func:`refdem.diagnosis.statistics.score_tests` of ``probes`` (their fingerprints in
    ``S``) against ``comparison``'s residual, each parameter with its physical sign (a
    discrete switch: only towards the alternative), Holm-adjusted."""
    signs = probe_signs(probes)
    return statistics.score_tests(
        comparison.residual, comparison.sigma, comparison.fit.jacobian,
        {pr.effect.name: S[pr.effect.name] for pr in probes}, signs, adjust="holm",
        parameters={pr.effect.name: pr.names for pr in probes},
        nulls={pr.effect.name: [pr.nulls[n] for n in pr.names] for pr in probes},
        chi2_total=comparison.lof.chi2, noise=comparison.fit.noise)


def bounded_refit(comparison, probe, S_e) -> tuple[float, np.ndarray, float]:
    """The effect added and every free parameter refitted, to first order and *within the
    bounds*: min |r_w − J_w Δθ − S_w Δψ|² over Δθ inside the base parameters' bounds and Δψ
    inside the effect's (its physical sign included), by bounded linear least squares (scipy's
    ``lsq_linear``; Stark & Parker 1995).  Returns (χ² after, Δψ, the fraction of the fitted
    effect Δψ·S the base parameters could mimic *within their bounds*).

    The score test's projection treats the base parameters as free in every direction; a fit
    that ended on a bound (the data pulling a friction beyond its range, as a missing effect
    often does) makes that wrong both ways: such a parameter cannot absorb more in the
    outward direction, but can move back inward once the effect is there.  This refit sees
    both, so the diagnosis ranks the effects by what they achieve in it (no DEM run)."""
    from scipy.optimize import lsq_linear

    sig = comparison.sigma
    rw, Jw, lo, hi = _whitened_base(comparison)
    lo, hi = list(lo), list(hi)
    Sw = np.asarray(S_e, float).reshape(len(sig), -1) / sig[:, None]
    for nm in probe.names:
        if probe.discrete:
            lo.append(0.0)
            hi.append(1.0)
            continue
        par = next(p for p in probe.effect.parameters if p.name == nm)
        null = probe.nulls[nm]
        a, b = par.bounds[0] - null, par.bounds[1] - null
        if par.sign > 0:
            a = max(a, 0.0)
        elif par.sign < 0:
            b = min(b, 0.0)
        lo.append(a)
        hi.append(b)
    A = np.hstack([Jw, Sw])
    lo, hi = np.array(lo, float), np.array(hi, float)
    scale = np.maximum(np.linalg.norm(A, axis=0), 1e-300)   # columns of very different units
    res = lsq_linear(A / scale, rw, bounds=(lo * scale, hi * scale), method="bvls")
    x = res.x / scale
    k = Jw.shape[1]
    dpsi = x[k:]
    chi2_after = float(np.sum((rw - A @ x) ** 2))
    # how much of the fitted effect the base parameters alone could reproduce, within bounds
    eff = Sw @ dpsi
    if k and np.linalg.norm(eff) > 0:
        m = lsq_linear(Jw / scale[:k], eff, bounds=(lo[:k] * scale[:k], hi[:k] * scale[:k]), method="bvls")
        absorbed = 1.0 - float(np.sum((eff - Jw @ (m.x / scale[:k])) ** 2)) / float(eff @ eff)
    else:
        absorbed = 0.0 if np.linalg.norm(eff) > 0 else 1.0
    return chi2_after, dpsi, absorbed


@dataclass
class Diagnosis:
    comparison: object
    probes: list
    scores: list                 # statistics.EffectScore, in probe order
    similarity: pd.DataFrame
    verdicts: dict               # effect -> verdict
    estimates: dict              # effect -> {parameter: value}
    suggestions: dict = field(default_factory=dict)   # effect -> sentence
    suggested_points: dict = field(default_factory=dict)   # effect -> the Point to measure next
    detectable: np.ndarray | None = None
    #: effect -> {parameter: the smallest value, alone, its score test would have flagged}
    #: (statistics.detectable_effect); only the effects and columns seen above their noise
    detectable_effects: dict = field(default_factory=dict)
    runs: int = 0
    step: int = 0
    fingerprint_p: dict = field(default_factory=dict)   # effect -> p of "its fingerprint is noise"
    refit_aic: dict = field(default_factory=dict)      # effect -> χ² + 2k after the bounded linear refit
    absorbed_in_bounds: dict = field(default_factory=dict)  # effect -> absorbed fraction within bounds
    no_value: dict = field(default_factory=dict)        # effect -> points where its runs gave no value
    unseen: list = field(default_factory=list)          # effects whose fingerprint is below its noise
    sensitivities: dict = field(default_factory=dict)   # effect -> (n, k) ∂μ/∂ψ at the null (probe's names)
    not_applicable: dict = field(default_factory=dict)  # effect -> why it was not tested on this spec
    second_look: object = None                          # SecondLook from the user's start, or None
    #: effects called "cannot tell" because their bounded refits fit these data about equally
    #: well (rival_explanations), the best first; empty when one effect fits clearly best
    rivals: list = field(default_factory=list)
    #: where to measure next when the model fits (candidates.blind_spot_tests; one row per
    #: effect parameter: the candidate that would see the largest size these measurements
    #: could have missed), or None when not asked for (``diagnose(next_tests=True)``)
    next_tests: pd.DataFrame | None = None
    #: effect -> the Point of its best row in ``next_tests``
    next_test_points: dict = field(default_factory=dict)

    @property
    def nothing_missing(self) -> bool:
        return self.comparison.lof.p_value > 0.05

    def ranked(self) -> list:
        """Effect scores, the best explanation first: the effects with some evidence (likely
        missing or cannot tell) before those not indicated, and among them the lowest χ² + 2k
        after the bounded linearised refit (the effect that, added with its k parameters,
        would explain the most; Akaike's criterion), then the largest statistic."""
        order = {LIKELY: 0, CANNOT_TELL: 0, NOT_INDICATED: 1}
        big = float("inf")
        # an effect these measurements cannot see comes last: its "refit" fits noise columns
        return sorted(self.scores, key=lambda s: (2 if s.effect in self.unseen else
                                                  order[self.verdicts[s.effect]],
                                                  self.refit_aic.get(s.effect, big), -s.statistic))

    def top_missing(self):
        """The effect to add next, or None.  Only the best explanation is ever added, and only
        when it is ``likely missing``: if the best one cannot be told apart (from the base
        parameters or from another effect), adding a worse one would be a guess."""
        ranked = self.ranked()
        if ranked and self.verdicts[ranked[0].effect] == LIKELY:
            return ranked[0].effect
        return None

    def close_runners_up(self, z_max: float | None = None) -> list:
        """The ``likely missing`` effects of another kind than the leader (:meth:`top_missing`)
        whose evidence is within ``z_max`` (default :data:`CLOSE_Z`) standard errors of the
        measurement noise of the leader's (:func:`refdem.diagnosis.statistics.order_z`), the
        closest first: another draw of the laboratory's noise could have ranked them first,
        so the order between them is no finding and a refit must decide.  Measured
        (docs/diagnosis/study.md, "A runner-up close behind the leader"): on the DEM cohesion
        led the rolling law 242 to 228 at z 0.76, its refit alone deciding before this rule;
        on the stand-ins the rule acted in 13 of 300 loops and replaced a wrong first
        addition by the right one in 2.  ``z_max`` ≤ 0: none."""
        from refdem.diagnosis.effects import get_effect

        z_max = CLOSE_Z if z_max is None else z_max
        top = self.top_missing()
        if top is None or self.similarity is None or z_max <= 0:
            return []
        kind = get_effect(top).kind
        close = []
        for s in self.scores:
            if (s.effect == top or self.verdicts.get(s.effect) != LIKELY or s.effect in self.unseen
                    or get_effect(s.effect).kind == kind):
                continue
            z = self.behind_the_leader(s.effect)
            if z < z_max:
                close.append((z, s.effect))
        return [e for _, e in sorted(close)]

    def behind_the_leader(self, effect: str) -> float:
        """:func:`~refdem.diagnosis.statistics.order_z` of the leader (:meth:`top_missing`)
        over ``effect``: how many standard errors of the noise the leader's evidence is ahead
        (negative: ``effect``'s statistic is the larger, the leader ranked first by its
        bounded refit).  NaN when there is no leader."""
        top = self.top_missing()
        if top is None or self.similarity is None:
            return float("nan")
        stat = {s.effect: s.statistic for s in self.scores}
        return statistics.order_z(stat[top], stat[effect], self.similarity.loc[top, effect])

    def contenders(self, limit: int = 2, close_z: float | None = None) -> list:
        """The effects worth a full refit on the DEM, best first: the ``likely missing`` effect
        of the calibrated point (:meth:`top_missing`), then the best physical effect the second
        look from the user's start point indicates among those the calibrated point could not
        judge (:class:`SecondLook`) — every form of it the look indicates (SJKR and JKR
        cohesion: :attr:`~refdem.diagnosis.effects.Effect.kind`) — then, while places are
        left, the ``likely missing`` effects whose evidence the noise could have put ahead of
        the leader's (:meth:`close_runners_up` with ``close_z``; every close form of one).
        ``limit`` counts physical effects, not forms.  A refit, not this linear test, decides
        between them (:func:`refdem.diagnosis.investigate.investigate`)."""
        from refdem.diagnosis.effects import get_effect

        top = self.top_missing()
        out = [top] if top else []
        top_kind = get_effect(top).kind if top else None
        nominated = []                             # the physical effects added after the leader
        candidates = list(self.second_look.ranked() if self.second_look is not None else [])
        candidates += self.close_runners_up(close_z)
        for e in candidates:
            kind = get_effect(e).kind
            if e in out or kind == top_kind:
                continue
            if kind in nominated:
                out.append(e)                      # another form of a nominated effect
            elif len(nominated) + bool(top) < limit:
                nominated.append(kind)
                out.append(e)
        return out

    def table(self) -> pd.DataFrame:
        rows = []
        for s in self.ranked():
            est = "; ".join(f"{k} = {v:.4g}" for k, v in self.estimates[s.effect].items())
            rows.append({"step": self.step, "effect": s.effect, "statistic": s.statistic,
                         "p_value": s.p_value, "p_adjusted": s.p_adjusted,
                         "explained_share": s.explained_share,
                         "absorbed_fraction": s.absorbed_fraction, "estimate": est,
                         "verdict": self.verdicts[s.effect]})
        return pd.DataFrame(rows, columns=DIAGNOSIS_COLUMNS)

    def printed_table(self) -> pd.DataFrame:
        """:meth:`table` for a reader: the p-values as text, a bound ("< 0.00025") where the
        bootstrap saw no draw as large (``diagnosis.csv`` keeps the numbers)."""
        df = self.table()
        by = {s.effect: s for s in self.scores}
        df["p_value"] = [by[e].p_text() for e in df.effect]
        df["p_adjusted"] = [by[e].p_adjusted_text() for e in df.effect]
        return df

    def detectable_table(self) -> pd.DataFrame:
        """One row per tested parameter: how large it would have had to be, alone, for its
        effect's score test to flag it (α after Holm, power 0.8; ``detectable_effects``), in
        parameter units, beside its null, bounds and the fingerprint's finite-difference step
        (the size is linear in the effect: read it with that step in mind).  ``departure``:
        |smallest_revealed − null|; ``two_sided``: a parameter that may move either way, revealed
        from null ± departure (``smallest_revealed`` is the upper side).  ``seen``: its
        fingerprint rose above its own noise (else no size can be given)."""
        rows = []
        for pr in self.probes:
            e = pr.effect.name
            sizes = self.detectable_effects.get(e, {})
            pars = {p.name: p for p in pr.effect.parameters}
            for nm in pr.names:
                null = pr.nulls[nm]
                size = sizes.get(nm, float("nan"))
                if pr.discrete:
                    lo, hi = 0.0, 1.0
                else:
                    lo, hi = pars[nm].bounds
                two_sided = not pr.discrete and pars[nm].sign == 0
                sgn = 1.0 if pr.discrete else (pars[nm].sign or 1.0)
                value = null + sgn * size if np.isfinite(size) else float("nan")
                # a two-sided parameter is revealed from null ± size: within bounds on either side
                inside = np.isfinite(value) and (lo <= value <= hi or (two_sided and lo <= null - size))
                rows.append({"step": self.step, "effect": e, "parameter": nm, "null": null,
                             "smallest_revealed": value, "departure": size, "two_sided": two_sided,
                             "low": lo, "high": hi, "within_bounds": bool(inside),
                             "fingerprint_step": pr.steps[nm],
                             "seen": e not in self.unseen and nm in sizes})
        return pd.DataFrame(rows, columns=["step", "effect", "parameter", "null", "smallest_revealed",
                                           "departure", "two_sided", "low", "high", "within_bounds",
                                           "fingerprint_step", "seen"])

    def best_next_tests(self) -> pd.DataFrame:
        """Each effect's best row of :attr:`next_tests` (the largest separation among its
        parameters' rows, the first on a tie), the best effect first; rows with no candidate
        that sees them left out; empty when no next tests were asked for."""
        if self.next_tests is None:
            return pd.DataFrame()
        return (self.next_tests.dropna(subset=["separation"])
                .sort_values("separation", ascending=False, kind="stable").drop_duplicates("effect"))

    def next_measurements(self) -> pd.DataFrame:
        """The suggested points (:attr:`suggested_points`, each once) as a measurements table to
        fill in (:func:`~refdem.diagnosis.measurements.tidy_table`: value, std and n empty), so
        the rows, once measured, append to the user's MEAS.csv as they are."""
        from refdem.diagnosis.measurements import tidy_table

        return tidy_table(dict.fromkeys([*self.suggested_points.values(),
                                         *self.next_test_points.values()]))

    def write(self, out) -> Path:
        from refdem.diagnosis import plots, report

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        if self.suggested_points or self.next_test_points:
            self.next_measurements().to_csv(out / "next_measurements.csv", index=False)
        if self.next_tests is not None:
            self.next_tests.to_csv(out / "next_tests.csv", index=False)
        self.table().to_csv(out / "diagnosis.csv", index=False)
        self.detectable_table().to_csv(out / "detectable_effects.csv", index=False)
        self.similarity.to_csv(out / "similarity.csv")
        plots.fingerprints(self, out / "fingerprints.png")
        (out / "report.md").write_text(report.diagnosis_markdown(self))
        return out


#: two explanations whose bounded refits end within this much of each other in χ² + 2k cannot
#: be told apart by the data (Burnham & Anderson, *Model Selection and Multimodel Inference*,
#: 2nd ed., §2.6: ΔAIC ≤ 2, "substantial support" for both)
RIVAL_DELTA_AIC = 2.0
#: a runner-up whose evidence is fewer than this many standard errors of the noise behind the
#: leader's is refitted too (Diagnosis.close_runners_up; statistics.order_z)
CLOSE_Z = 2.0


def rival_explanations(scores, verdicts: dict, refit_aic: dict, *, alpha: float = 0.05,
                       delta: float = RIVAL_DELTA_AIC) -> list:
    """The effects to call "cannot tell" because the data explain them about equally well.

    The twin rule of :func:`refdem.diagnosis.statistics.verdicts` compares the *directions* of
    two projected fingerprints (|cos| ≥ 0.95).  Two effects with distinct directions can still
    fit these particular data equally well — the cohesion and the wall friction of the
    stand-ins' lifted cylinder differ only through the grain size, and with two sizes the
    data sometimes preferred the wrong one (4 of 20 draws in an earlier study; the loop adds
    wall friction first in 1 of 60 draws now, docs/diagnosis/study.md).  What
    decides is whether the best ``likely missing`` effect fits clearly better than every other
    plausible one (its own p < alpha): if another ends its bounded refit within ``delta`` of
    it in χ² + 2k — or below it: an effect the verdict rule could not judge on its own (its
    fingerprint absorbed by the base parameters) that fits better leaves the best ``likely
    missing`` one unproven — all of them are "cannot tell", and the suggestion step looks for
    the test that separates each from its closest rival (refdem.diagnosis.candidates).
    Returned best-fitting first (lowest χ² + 2k); empty when one effect fits clearly best."""
    best = [s for s in scores if verdicts.get(s.effect) == LIKELY]
    if not best:
        return []
    top = min(best, key=lambda s: refit_aic.get(s.effect, np.inf))
    a_top = refit_aic.get(top.effect, np.inf)
    close = [s.effect for s in scores
             if s.effect != top.effect and s.p_value < alpha
             and refit_aic.get(s.effect, np.inf) - a_top < delta]
    return sorted([top.effect, *close], key=lambda e: refit_aic.get(e, np.inf)) if close else []


@dataclass
class SecondLook:
    """The effects the calibrated point could not judge, looked at from the user's start point.

    A calibration can absorb a missing effect into a base parameter pushed far from its
    starting value (cohesion into a rolling friction raised from 0.46 to 0.81, measured on the
    DEM: docs/diagnosis/dem_three_tests).  There the effect's small step changes little — the
    heaps are already held — and the local score test cannot see it.  From the point the user
    started from, the same step can be large.  The second look repeats the test there: the
    fingerprints at θ0 (CRN, the sensitivity seeds), the residual at θ0, the base parameters'
    Jacobian at θ0 (the calibration's first, so no new run), the score test, and the bounded
    linearised refit from θ0 of the base parameters alone and with the effect.

    It is a linearisation at a point that is not a fit, so it only *nominates*: an effect it
    indicates (seen above its noise, p (Holm) < α, and ΔAIC = χ²_base − χ²_effect − 2k > 2 in
    the bounded refits from θ0) is refitted on the DEM beside the calibrated point's leader,
    and the refits' χ² decide."""
    comparison: object           # at θ0, not calibrated (its J at θ0)
    probes: list
    scores: list
    screen: dict                 # effect -> (seen, p of "only noise")
    refit_chi2: dict             # effect -> χ² after the bounded linear refit from θ0 (+ effect)
    base_chi2: float             # χ² after the bounded linear refit from θ0, base parameters alone
    estimates: dict              # effect -> {parameter: value} of that refit (within bounds)
    sensitivities: dict          # effect -> (n, k) fingerprint at θ0 (the probe's names)
    indicated: list              # effects that pass, in ranked order
    runs: int = 0

    def delta_aic(self, effect: str) -> float:
        k = len(next(p.names for p in self.probes if p.effect.name == effect))
        return self.base_chi2 - self.refit_chi2[effect] - 2 * k

    def ranked(self) -> list:
        return list(self.indicated)


def bounded_base_refit(comparison) -> float:
    """χ² after the bounded linear refit of the base parameters alone (:func:`bounded_refit`
    with no effect): what recalibration from this point achieves to first order."""
    from scipy.optimize import lsq_linear

    rw, Jw, lo, hi = _whitened_base(comparison)
    if not comparison.fit.names:
        return float(rw @ rw)
    scale = np.maximum(np.linalg.norm(Jw, axis=0), 1e-300)
    res = lsq_linear(Jw / scale, rw, bounds=(lo * scale, hi * scale), method="bvls")
    return float(np.sum((rw - Jw @ (res.x / scale)) ** 2))


def second_look(comparison, diag, *, predictor, effects, alpha: float = 0.05,
                progress=print) -> SecondLook | None:
    """:class:`SecondLook` of the effects ``diag`` left "cannot tell" — and, when it has no
    ``likely missing`` effect, those "not indicated" too — (those whose runs failed, or that
    do not apply, excepted), from ``comparison.start``; None when there is no start
    point, nothing to look at, or the calibration did not move any free parameter by more
    than its finite-difference step (the start point would then see what the calibrated
    point saw).  Cost: the baseline and each tested parameter at θ0 with the sensitivity
    seeds; the start's Jacobian is the calibration's first, already stored."""
    from refdem.diagnosis.compare import _comparison
    from refdem.diagnosis.fit import fit as fit_model

    start = getattr(comparison, "start", None)
    if start is None or not comparison.fit.names:
        return None
    v0, v1 = start.values(), comparison.spec.values()
    if not any(abs(v1[n] - v0[n]) > abs(comparison.fit.steps[n]) for n in comparison.fit.names):
        return None
    # the effects to look at again: those the calibrated point could not judge; and, when it
    # names nothing although the model does not fit, those it called "not indicated" too — a
    # calibration that took up most of an effect (absorbed < 0.9, yet enough to sink its
    # score below Holm's bar) leaves the same misfit unexplained (docs/diagnosis/study.md:
    # most misses of the hidden spread and wall friction were "not indicated" there)
    judged_again = {CANNOT_TELL} if diag.top_missing() is not None else {CANNOT_TELL, NOT_INDICATED}
    which = [e for e in effects if diag.verdicts.get(e.name) in judged_again
             and e.name not in diag.no_value and e.name not in diag.not_applicable]
    if not which:
        return None
    runs0 = predictor.runs_needed_total()
    meas = comparison.measurements
    seeds = comparison.prediction.seeds
    predictor.label = "sensitivities"
    # the start point as the calibration first saw it: θ0, its runs and its Jacobian
    result = fit_model(meas, start, predictor, max_iterations=0, seeds=seeds, progress=None)
    start_cmp = _comparison(meas, result, predictor, True, comparison.backend)
    probes = probes_for(start, which)
    if not probes:
        return None
    if progress:
        progress(f"second look from the start point ({', '.join(f'{n} = {v0[n]:.4g}' for n in comparison.fit.names)}): "
                 f"{', '.join(p.effect.name for p in probes)}")
    S, S_err = fingerprints(start_cmp, probes, predictor, seeds=sensitivity_seeds(seeds), with_errors=True)
    probes, S, S_err, screen, _ = screen_fingerprints(probes, S, S_err, len(seeds), start_cmp, predictor)
    seen = [pr for pr in probes if screen[pr.effect.name][0]]
    base_chi2 = bounded_base_refit(start_cmp)
    scores, refit_chi2, estimates = [], {}, {}
    if seen:
        scores = score_probes(start_cmp, seen, S)
        for pr in seen:
            chi2_after, dpsi, _ = bounded_refit(start_cmp, pr, S[pr.effect.name])
            refit_chi2[pr.effect.name] = chi2_after
            estimates[pr.effect.name] = {nm: pr.nulls[nm] + float(d) for nm, d in zip(pr.names, dpsi)}
    look = SecondLook(start_cmp, probes, scores, screen, refit_chi2, base_chi2, estimates,
                      {pr.effect.name: S[pr.effect.name] for pr in probes}, [])
    ok = [sc.effect for sc in scores if sc.p_adjusted < alpha and look.delta_aic(sc.effect) > RIVAL_DELTA_AIC]
    look.indicated = sorted(ok, key=lambda e: -look.delta_aic(e))
    look.runs = predictor.runs_needed_total() - runs0
    if progress:
        for sc in scores:
            progress(f"  {sc.effect}: statistic {sc.statistic:.3g}, p (Holm) {sc.p_adjusted_text()}, "
                     f"ΔAIC {look.delta_aic(sc.effect):.3g} in the linear refit from the start"
                     + (" — indicated: it will be refitted" if sc.effect in ok else ""))
    return look



def diagnose(comparison, *, predictor, effects=None, candidates=None, suggest: bool = True,
             alpha: float = 0.05, progress=print, step: int = 0,
             look_from_start: bool = True, next_tests: bool = False) -> Diagnosis:
    """Score every effect (default: all registered) against ``comparison``'s residuals.

    ``candidates``: points (tests and conditions, :class:`~refdem.diagnosis.measurements.Point`)
    where an undecided pair could be told apart; default
    :func:`refdem.diagnosis.candidates.default_candidates` of the measurements.
    ``look_from_start``: when the model does not fit, give the effects left "cannot tell" a
    :class:`SecondLook` from ``comparison.start`` (the values the user calibrated from).
    ``next_tests``: when the model fits, also find for every effect the candidate that would
    see the largest size of it these measurements could have missed
    (:func:`refdem.diagnosis.candidates.blind_spot_tests`: DEM runs at the candidates).
    """
    from refdem.diagnosis.effects import EFFECTS

    effects = list(EFFECTS.values()) if effects is None else list(effects)
    runs0 = predictor.runs_needed_total()
    predictor.label = "sensitivities"
    probes = probes_for(comparison.spec, effects)
    all_probes = probes          # before the noise screen drops columns (blind_spot_tests)
    if progress:
        progress(f"diagnosis: {len(probes)} effects, "
                 f"{sum(len(p.specs) for p in probes)} perturbed models × {len(comparison.measurements)} points")
    S, S_err = fingerprints(comparison, probes, predictor,
                            seeds=sensitivity_seeds(comparison.prediction.seeds), with_errors=True)
    m = len(comparison.prediction.seeds)
    probes, S, S_err, screen, broken = screen_fingerprints(probes, S, S_err, m, comparison, predictor)
    scores = score_probes(comparison, probes, S)
    # the bounded linearised refit: what each effect achieves with the base parameters held
    # inside their bounds, and how much of it they could mimic there (bounded_refit)
    by_name = {pr.effect.name: pr for pr in probes}
    refit_aic, absorbed_in_bounds = {}, {}
    for sc in scores:
        chi2_after, _, absorbed_b = bounded_refit(comparison, by_name[sc.effect], S[sc.effect])
        # ranked by Akaike's criterion, χ² + 2k (Akaike 1974): an effect with more free
        # parameters fits better by chance alone; k = its parameters the data can see
        refit_aic[sc.effect] = chi2_after + 2 * len(by_name[sc.effect].names)
        absorbed_in_bounds[sc.effect] = absorbed_b
    # The verdicts keep the free projection's absorbed fraction: when a base parameter sits
    # on its bound, an effect it would mimic beyond the bound cannot be told from "the
    # parameter's range is too narrow" — the report says so instead of guessing
    similarity = statistics.similarity_matrix(scores)
    # effects whose fingerprint is below their own finite-difference noise are not scored
    # (and are nobody's twin): "cannot tell with these measurements" — the data could not
    # have shown them, present or not (calling them "not indicated" would claim a negative
    # the measurements cannot support); the report gives the reason
    real = [s for s in scores if screen[s.effect][0]]
    names_real = [s.effect for s in real]
    verdict_list = statistics.verdicts(real, similarity.loc[names_real, names_real],
                                       comparison.lof, alpha=alpha) if real else []
    unseen = [s.effect for s in scores if not screen[s.effect][0]]
    verdicts = {s.effect: CANNOT_TELL for s in scores}
    verdicts.update({s.effect: v for s, v in zip(real, verdict_list)})
    rivals = rival_explanations(real, verdicts, refit_aic, alpha=alpha)
    for name in rivals:
        verdicts[name] = CANNOT_TELL
    estimates = {s.effect: dict(s.estimate) for s in scores}
    detectable = None
    if comparison.lof.p_value > alpha:
        detectable = statistics.detectable_shift(comparison.sigma, comparison.jacobian_free, alpha=alpha)
    # how large each effect would have had to be to show (statistics.detectable_effect):
    # for the effects seen above their noise, Holm over every effect scored
    seen = {pr.effect.name: S[pr.effect.name] for pr in probes if pr.effect.name not in unseen}
    detectable_effects = {}
    if seen:
        sizes = statistics.detectable_effect(
            comparison.sigma, comparison.fit.jacobian, seen,
            {e: sg for e, sg in probe_signs(probes).items() if e in seen},
            alpha=alpha, n_tests=len(scores))
        detectable_effects = {pr.effect.name: dict(zip(pr.names, map(float, sizes[pr.effect.name])))
                              for pr in probes if pr.effect.name in sizes}
    diag = Diagnosis(comparison, probes, scores, similarity, verdicts, estimates,
                     detectable=detectable, detectable_effects=detectable_effects, step=step,
                     fingerprint_p={name: p for name, (_, p) in screen.items()},
                     refit_aic=refit_aic, absorbed_in_bounds=absorbed_in_bounds,
                     no_value=broken, unseen=unseen,
                     sensitivities={pr.effect.name: S[pr.effect.name] for pr in probes},
                     not_applicable={e.name: why for e in effects
                                     if (why := e.not_applicable(comparison.spec))},
                     rivals=rivals)
    # the suggestions are computed for the effects the data see but cannot single out; for
    # an unseen one, the fingerprint table (`refdem fingerprints`) says which test sees it
    undecided = [s.effect for s in scores if verdicts[s.effect] == CANNOT_TELL and s.effect not in unseen]
    if comparison.lof.p_value <= alpha and look_from_start:
        # something is missing: what the calibration may have absorbed gets a second look
        diag.second_look = second_look(comparison, diag, predictor=predictor, effects=effects,
                                       alpha=alpha, progress=progress)
    if suggest and undecided:
        from refdem.diagnosis.candidates import default_candidates, suggest_tests

        cands = default_candidates(comparison.measurements) if candidates is None else list(candidates)
        if cands:
            diag.suggestions, diag.suggested_points = suggest_tests(diag, undecided, cands, predictor,
                                                                    progress=progress)
    if next_tests and comparison.lof.p_value > alpha:
        # "nothing missing" is only as strong as the measurements: where would a new one see
        # what these could have missed?
        from refdem.diagnosis.candidates import blind_spot_tests, default_candidates

        cands = default_candidates(comparison.measurements) if candidates is None else list(candidates)
        diag.next_tests = blind_spot_tests(diag, all_probes, cands, predictor, progress=progress)
        by_label = {c.label(): c for c in cands}
        diag.next_test_points = {r.effect: by_label[r.best_test]
                                 for r in diag.best_next_tests().itertuples()}
    diag.runs = predictor.runs_needed_total() - runs0
    return diag
