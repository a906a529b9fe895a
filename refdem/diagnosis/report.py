"""Markdown reports of a comparison, a diagnosis and an investigation (plain words first)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from refdem.diagnosis.statistics import p_phrase
from refdoe.paper.section import md_table

MEANING = {
    "likely missing": "the residuals lean the way this effect pushes, beyond what recalibration can do",
    "not indicated": "the residuals give no sign of it",
    "cannot tell with these measurements": "its fingerprint is mimicked by the base parameters "
                                           "or by another effect, or lost in the noise: these "
                                           "tests cannot tell",
}


def _params(spec) -> str:
    vals = spec.values()
    free = set(spec.free_names())
    rows = [{"parameter": k, "value": v, "free": "free" if k in free else "fixed"}
            for k, v in sorted(vals.items())]
    return md_table(pd.DataFrame(rows), index=False)


def comparison_markdown(cmp) -> str:
    lof = cmp.lof
    fit = cmp.fit
    lines = ["# The model against the measurements", "",
             f"**{cmp.summary()}**", "",
             f"{len(cmp.measurements)} measured points, {len(fit.names)} free parameters "
             f"calibrated ({fit.method}, {fit.runs} DEM runs on {cmp.backend}), the model's "
             f"mean over seeds {list(cmp.prediction.seeds)}.", "",
             "z = (measured − model) / σ with σ² = std²/n + τ²/m (the measurement's uncertainty "
             "of its mean and the model's over its m seeds).  χ² = Σ z², dof = points − free "
             "parameters; p is the chance that a model that is right would fit this badly.", ""]
    if cmp.notes:
        lines += ["Notes:", ""] + [f"* {n}" for n in cmp.notes] + [""]
    if cmp.fresh is not None:
        f = cmp.fresh
        lines += ["## Judged at fresh seeds", "",
                  f"The calibrated point run again at seeds {list(f.seeds)}, none of the "
                  f"calibration's: χ²_F = {f.lof.chi2:.3g}, p {p_phrase(f.lof.p_text())} "
                  f"({f.lof.note}).  The calibration chose its point among runs that each carry "
                  "their own seed noise, so its own χ² can run low; the fresh runs carry none of "
                  "that choice, and their χ² is judged against its own null distribution "
                  "(`statistics.fresh_lack_of_fit`).  Columns `model_fresh`, `z_fresh` below.", ""]
    lines += ["## Calibrated model", "", _params(cmp.spec), ""]
    if fit.history:
        lines += ["## Calibration", "", md_table(pd.DataFrame(fit.history), index=False), ""]
        if fit.stopped_because:
            lines += [f"The search stopped: {fit.stopped_because}.", ""]
        if fit.chi2_linearised is not None:
            lines += [f"At the linearised optimum (the local linear model's best within the "
                      f"bounds, from the last finite-difference Jacobian) χ² would be "
                      f"{fit.chi2_linearised:.3g}, {fit.chi2 - fit.chi2_linearised:.2g} below the "
                      f"calibrated {fit.chi2:.3g}: the improvement left by where the search "
                      "stopped, as far as that model can tell (columns `chi2_linearised` and "
                      "`comparison_noise` above, per iteration).  Not a test: on a chaotic flow the "
                      "finite differences share the base runs' seed noise, and the linear model "
                      "takes some of that noise for misfit (docs/diagnosis/study.md, \"Stop within "
                      "the noise\").", ""]
    lines += ["## Worst points", "", md_table(cmp.worst(5).round(4), index=False), "",
              "## Every point", "", md_table(cmp.table().round(4), index=False), "",
              "Pictures: `parity.png` (model against measurement, ±2σ), `residuals.png` "
              "(z against each condition, one row per test).", ""]
    return "\n".join(lines)


def diagnosis_markdown(diag) -> str:
    from refdem.diagnosis.diagnose import CANNOT_TELL

    cmp = diag.comparison
    lines = ["# Which physical effect is missing?", "", f"Starting point: {cmp.summary()}", ""]
    if diag.nothing_missing:
        blind = [e for e, v in diag.verdicts.items() if v == CANNOT_TELL]
        t = diag.detectable_table()
        # effects none of whose parameters these points could reveal anywhere in its bounds
        beyond = [e for e in dict.fromkeys(t.effect) if e not in blind
                  and not t[(t.effect == e) & t.seen & t.within_bounds].shape[0]]
        lines += ["**Nothing missing**: the calibrated model fits within the noise."
                  + (f"  That says nothing about {', '.join(blind)}: these measurements could "
                     "not have shown them (absorbed by the base parameters, or below the noise; "
                     "table below)." if blind else "")
                  + (f"  Nor about {', '.join(beyond)}: these points would reveal them only "
                     "beyond their bounds (\"How large each effect would have had to be\")."
                     if beyond else "")
                  + "  Any effect smaller than the size given for it under \"How large each "
                    "effect would have had to be to show\" could be present.", ""]
        if diag.detectable is not None:
            t = pd.DataFrame({"point": [p.label() for p in cmp.measurements],
                              "smallest revealed shift": diag.detectable})
            lines += ["The smallest shift of each point's mean that this test would have "
                      "revealed (α = 0.05, power 0.8; ∞: the base parameters absorb any shift "
                      "there):", "", md_table(t, index=False), ""]
    top = diag.top_missing()
    if top:
        lines += [f"**Most likely missing: {top}** — "
                  f"{_physics(diag, top)}", ""]
    if diag.rivals:
        from refdem.diagnosis.diagnose import RIVAL_DELTA_AIC

        fits = ", ".join(f"{e} {diag.refit_aic[e]:.3g}" for e in diag.rivals)
        lines += [f"**Rival explanations: {', '.join(diag.rivals)}** — each would explain part "
                  f"of the lack of fit, and none of them clearly better than the best \"likely "
                  f"missing\" one (every other ends its bounded linear refit within ΔAIC "
                  f"{RIVAL_DELTA_AIC:g} of it, or below it; χ² + 2k: {fits}), so these measurements "
                  "cannot tell which is missing; all are \"cannot tell\""
                  + (" (\"Which test would tell\" below names the measurement that would separate them)."
                     if diag.suggestions else "."), ""]
    lines += ["| effect | statistic | p | p (Holm) | share of χ² | absorbed | estimate | verdict | meaning |",
              "|---|---|---|---|---|---|---|---|---|"]
    for _, r in diag.printed_table().iterrows():
        lines.append(f"| {r.effect} | {r.statistic:.3g} | {r.p_value} | {r.p_adjusted} | "
                     f"{r.explained_share:.2f} | {r.absorbed_fraction:.2f} | {r.estimate} | "
                     f"{r.verdict} | {MEANING[r.verdict]} |")
    lines += ["",
              "* statistic: the score (Lagrange-multiplier) test of the effect's parameter at its "
              "null value, after removing what the free base parameters can mimic; p from χ² "
              "(χ̄² for a one-sided parameter); p (Holm): adjusted for testing every effect; "
              "\"< x\": no bootstrap draw was as large, so p is below the bootstrap's resolution.",
              "* share of χ²: how much of the lack of fit the effect explains when fitted.",
              "* absorbed: the fraction of the effect's fingerprint that recalibrating the base "
              "parameters reproduces (≥ 0.9: these measurements cannot see it).",
              "* estimate: the one-step (Gauss–Newton) value of its parameter.", ""]
    lines += _detectable_effects_section(diag)
    bound = diag.comparison.fit.at_bound
    if bound:
        lines += [f"**On a bound after the calibration: {', '.join(bound)}.** The measurements "
                  "pull these beyond the range the model allows.  An effect whose fingerprint "
                  "they would mimic beyond the bound cannot be told from \"the range is too "
                  "narrow\"; the table's absorbed fraction is the free one.  Within the bounds "
                  "(and χ² after the effect is added, to first order, within every bound):", "",
                  "| effect | absorbed within bounds | χ² + 2k after a bounded linear refit |", "|---|---|---|"]
        lines += [f"| {e} | {diag.absorbed_in_bounds[e]:.2f} | {diag.refit_aic[e]:.3g} |"
                  for e in diag.refit_aic]
        lines += [""]
    for e, why in diag.not_applicable.items():
        lines += [f"Not tested: {e} — {why}.", ""]
    for e, where in diag.no_value.items():
        lines += [f"Not judged: {e} — its runs gave no value at {', '.join(where)}.", ""]
    # the effects with no parameter column above its own noise (diag.unseen; the p shown is
    # the joint one of all its columns, which can be small while no single column passes)
    weak = [e for e in diag.unseen if e not in diag.no_value]
    if weak:
        lines += ["Not scored (verdict \"cannot tell\") — no parameter of theirs has a fingerprint "
                  "above the noise of its own finite differences at these conditions (p of \"only "
                  "noise\" ≥ 0.01 for each; the joint p is shown), so they can neither be scored "
                  "nor be another effect's twin; "
                  "`refdem fingerprints` says which test and condition would see them: "
                  + ", ".join(f"{e} (p = {diag.fingerprint_p[e]:.2g})" for e in weak) + ".", ""]
    look = diag.second_look
    if look is not None:
        v0 = look.comparison.spec.values()
        where = ", ".join(f"{n} = {v0[n]:.4g}" for n in look.comparison.fit.names)
        lines += ["## Second look from the start point", "",
                  f"The calibration started from {where} and moved the base parameters by more "
                  "than their finite-difference steps; an effect it absorbed on the way can be "
                  "invisible at the calibrated point.  The "
                  "effects left \"cannot tell\" were tested again at the start point: their "
                  "fingerprints there, against the start's residual, beyond what the base "
                  "parameters' Jacobian there can mimic.  This linearisation only nominates; "
                  "a refit on the DEM decides (`refdem investigate`).", "",
                  f"Bounded linear refit from the start, base parameters alone: χ² {look.base_chi2:.1f}.", "",
                  "| effect | fingerprint seen (p of only noise) | statistic | p (Holm) | χ² with it | ΔAIC | estimate | nominated |",
                  "|---|---|---|---|---|---|---|---|"]
        by = {sc.effect: sc for sc in look.scores}
        for pr in look.probes:
            e = pr.effect.name
            seen, pn = look.screen[e]
            sc = by.get(e)
            if sc is None:
                lines.append(f"| {e} | {'yes' if seen else 'no'} ({pn:.2g}) | — | — | — | — | — | no |")
                continue
            est = "; ".join(f"{k} = {v:.4g}" for k, v in look.estimates[e].items())
            lines.append(f"| {e} | yes ({pn:.2g}) | {sc.statistic:.3g} | {sc.p_adjusted_text()} | "
                         f"{look.refit_chi2[e]:.1f} | {look.delta_aic(e):.1f} | {est} | "
                         f"{'**yes**' if e in look.indicated else 'no'} |")
        lines += ["", f"DEM runs of the second look: {look.runs}.", ""]
    if diag.suggestions:
        lines += ["## Which test would tell", ""] + [f"* **{e}**: {s}" for e, s in diag.suggestions.items()] + [""]
        if diag.suggested_points:
            lines += ["`next_measurements.csv` lists these points as rows of a measurements table "
                      "with value, std and n left empty: measured and filled in, they append to "
                      "the measurements file as they are.", ""]
    lines += _next_tests_section(diag)
    lines += ["## Similarity of the effects' projected fingerprints (|cos|)", "",
              md_table(diag.similarity.round(3)), "",
              "Close to 1: the two effects push the measured points the same way (beyond the "
              "base parameters), so these measurements cannot tell them apart.", "",
              f"DEM runs for this diagnosis: {diag.runs}.  Picture: `fingerprints.png`.", ""]
    for pr in diag.probes:
        lines.append(f"* {pr.effect.name}: {pr.effect.physics}")
    return "\n".join(lines) + "\n"


def _next_tests_section(diag) -> list:
    """Where a new measurement would see what these could have missed (diag.next_tests)."""
    t = diag.next_tests
    if t is None:
        return []
    from refdem.diagnosis.candidates import NEW_REPLICATES

    lines = ["## Where to measure next", "",
             "The model fits, so whatever is missing is smaller than these measurements can "
             "show.  For each effect parameter moved alone by the size its score test would "
             "just reveal here (\"largest missed\", power 0.8), or by one fingerprint step "
             "where no size within its bounds would show (\"one step\"): the candidate test "
             "where it would differ most from what the base parameters can mimic on the "
             f"measured points, in standard errors of a new measurement there ({NEW_REPLICATES} "
             "replicates; > 3: that one measurement would show it).  Only candidates where the "
             "parameter's own finite difference rises above its seed noise count (\"seen at\": "
             "how many did); \"—\": none did, at these seeds.", ""]
    if t.empty:
        return lines + ["No candidate test (no unmeasured condition of the measured tests' family).", ""]
    lines += ["| effect | parameter | size | best test | separation | next best | separation | seen at |",
              "|---|---|---|---|---:|---|---:|---:|"]

    def num(x):
        return "—" if not np.isfinite(x) else f"{x:.1f}"

    for r in t.itertuples():
        lines.append(f"| {r.effect} | {r.parameter} | {r.size:.4g} ({r.size_is}) | {r.best_test or '—'} | "
                     f"{num(r.separation)} | {r.second_test or '—'} | {num(r.second_separation)} | "
                     f"{r.candidates_seen} of {r.candidates} |")
    return lines + ["", "Also in `next_tests.csv`; each effect's best test is a row of "
                    "`next_measurements.csv`.", ""]


def _detectable_effects_section(diag) -> list:
    """How large each effect would have had to be for these measurements to flag it."""
    t = diag.detectable_table()
    if t.empty:
        return []
    n = len(diag.scores)
    lines = ["## How large each effect would have had to be to show", "",
             f"The smallest value of each effect parameter, moved alone from its null, at which "
             f"its score test would have flagged it (p below 0.05/{n}, the least Holm's "
             f"procedure over the {n} effects asks; power 0.8; σ taken as known, so a lower "
             "bound; linear in the effect from the fingerprint measured over one step).  An "
             "effect smaller than this can be present and still give the verdicts above.", "",
             "| effect | parameter | null | revealed from | its bounds | fingerprint step | reading |",
             "|---|---|---|---|---|---|---|"]
    for _, r in t.iterrows():
        if not r.seen:
            shown, reading = "—", "its fingerprint is below its own noise: no size can be given"
        elif not np.isfinite(r.departure):
            shown, reading = "∞", "the base parameters absorb it entirely"
        else:
            shown = (f"≤ {r.null - r.departure:.3g} or ≥ {r.smallest_revealed:.3g}" if r.two_sided
                     else f"{'≥' if r.smallest_revealed > r.null else '≤'} {r.smallest_revealed:.3g}")
            far = abs(r.departure) / abs(r.fingerprint_step)
            if not r.within_bounds:
                reading = "beyond its bounds: these measurements cannot reveal it"
            elif far > 3:
                reading = f"{far:.0f} × the step: an extrapolation"
            else:
                reading = "within its bounds"
        lines.append(f"| {r.effect} | {r.parameter} | {r.null:.4g} | {shown} | "
                     f"[{r.low:.4g}, {r.high:.4g}] | {r.fingerprint_step:.3g} | {reading} |")
    return lines + ["", "Also in `detectable_effects.csv`.", ""]


def _physics(diag, name) -> str:
    for pr in diag.probes:
        if pr.effect.name == name:
            return pr.effect.physics
    return ""


def investigation_markdown(inv) -> str:
    h = inv.history()
    lines = ["# Investigation: compare → diagnose → add → recalibrate", "",
             f"Stopped because {inv.stopped_because}.", "",
             md_table(h.round(4), index=False), "",
             "Per test:", "", md_table(inv.history_by_experiment().round(4), index=False), "",
             "`history.png`: χ² and RMS z against the step.  Each step's comparison and "
             "diagnosis are in `stepK/compare` and `stepK/diagnose`; the final model is "
             "`MODEL.toml`.", ""]
    first, last = h.iloc[0], h.iloc[-1]
    if len(h) > 1:
        lines += [f"RMS z fell from {first.rms_z:.2f} to {last.rms_z:.2f} "
                  f"({100 * (1 - last.rms_z / first.rms_z):.0f} % lower); χ² from "
                  f"{first.chi2:.1f} to {last.chi2:.1f} (p {inv.steps[0][0].lof.p_text()} → "
                  f"{inv.steps[-1][0].lof.p_text()}).", ""]
    d0 = inv.steps[0][1]
    if d0 is not None and d0.next_tests is not None and not d0.next_tests.empty:
        # the model fitted at once: where a new measurement would see what these could miss
        best = d0.best_next_tests()
        blind = [e for e in dict.fromkeys(d0.next_tests.effect) if e not in set(best.effect)]
        lines += ["Where to measure next (each effect at the largest size these measurements "
                  "could have missed, or one step; standard errors of a new measurement there): "
                  + "; ".join(f"{r.effect} — {r.best_test} ({r.separation:.1f})" for r in best.itertuples())
                  + (f"; seen above its noise at no candidate: {', '.join(blind)}" if blind else "")
                  + ".  `step0/diagnose/report.md` has the table, `step0/diagnose/next_measurements.csv` "
                  "the rows to fill in.", ""]
    final = inv.steps[-1][0]
    if final.fresh is not None:
        lines += [f"The final model judged {final.fresh.summary()} (its calibration's runs "
                  "left out: `stepK/compare/report.md`, \"Judged at fresh seeds\").", ""]
    if inv.trials:
        t = inv.trials_table()
        lines += ["## The contenders refitted on the DEM", "",
                  "At each step the diagnosis nominates its leading effect at the calibrated "
                  "point, when the calibration moved far the best one seen from the start "
                  "point, and a `likely missing` runner-up whose evidence is within `close_z` "
                  "(default 2) standard errors of the noise of the leader's (another draw of "
                  "the laboratory's noise could have ranked it first); each is added and every "
                  "free parameter refitted on the DEM.  "
                  "ΔAIC = χ²(the step's model) − χ²(refit) − 2k (k: the parameters it adds; "
                  "Akaike 1974): the one with the largest positive ΔAIC is added; none if no "
                  "refit lowers the criterion, none if two different effects end within 2 of "
                  "each other (two forms of one effect that close: the better form, and a "
                  "note that the form cannot be told).  Before its refit, each effect parameter "
                  "the diagnosis had left fixed (its fingerprint at the null value was noise) "
                  "gets one finite difference at the refit's start, and is freed when that "
                  "rises above its noise (`freed_at_start`; the parameters of an effect can "
                  "act together).  With more than one contender they are refitted in the "
                  "order of the χ² their linearised optimum promises at the start "
                  "(`chi2_promised_at_start`, plus 2k), and each after the first races the "
                  "best so far: it gives up (`stopped_because`: \"outrun by …\") once even "
                  "its linearised optimum, less `race_z` (default 2) standard errors of the "
                  "comparison's seed noise, cannot bring it within ΔAIC 2 of the best — its "
                  "χ² and ΔAIC are then where it stopped, not where it would have ended.  "
                  "`dem_runs`: the runs each refit needed, found in the store "
                  "or computed.", "",
                  md_table(t.round(4), index=False), ""]
        lines += [f"* {n}" for n in inv.notes] + ([""] if inv.notes else [])
    lines += ["## Final model", "", _params(inv.final_spec), ""]
    return "\n".join(lines)
