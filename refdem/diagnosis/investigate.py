"""The loop: compare → diagnose → add the most likely missing effect → recalibrate → compare …

It stops when the lack-of-fit test passes (p > 0.05: nothing left that the noise cannot
explain), when no effect is ``likely missing`` (the rest is either not indicated or cannot be
told apart with these measurements — the report says which, and which test would tell), or
after ``max_steps``.  Every comparison recalibrates all free parameters, the added effect's
included, starting from the diagnosis's one-step estimate.  The error history (χ², RMS z,
DEM runs, per step and per test) is what the user watches fall.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

HISTORY_COLUMNS = ["step", "model", "chi2", "dof", "p_value", "rms_z", "dem_runs"]


def add_effect(spec, effect, estimate: dict | None = None, only=None):
    """``spec`` with ``effect`` added: a discrete effect's choice made; a continuous effect's
    parameters freed within their bounds, started at ``estimate`` (clipped into the bounds).
    ``only``: free just these of its parameters (the ones whose fingerprint rose above the
    noise in the diagnosis); the others stay at their null values.  A parameter the data
    cannot see would only feed noise into the refit's finite differences (every change of a
    DEM run's inputs gives another trajectory) and stall it."""
    if effect.discrete:
        return effect.apply(spec)
    if only is not None:
        from dataclasses import replace

        effect = replace(effect, parameters=tuple(p for p in effect.parameters if p.name in set(only)))
    new = effect.add_to(spec)       # applies the effect's choice (e.g. cohesion = sjkr) too
    if estimate:
        start = {}
        for p in effect.parameters:
            if p.name in estimate:
                lo, hi = p.bounds
                v = float(np.clip(estimate[p.name], lo, hi))
                start[p.name] = v
        new = new.with_values(start)
    return new


@dataclass
class Investigation:
    steps: list = field(default_factory=list)        # (comparison, diagnosis or None, added effect)
    stopped_because: str = ""

    @property
    def final_spec(self):
        return self.steps[-1][0].spec

    def history(self) -> pd.DataFrame:
        rows, total = [], 0
        for k, (cmp, diag, added) in enumerate(self.steps):
            total += cmp.fit.runs + (diag.runs if diag is not None else 0)
            rows.append({"step": k, "model": model_label(self.steps, k), "chi2": cmp.lof.chi2,
                         "dof": cmp.lof.dof, "p_value": cmp.lof.p_value, "rms_z": cmp.lof.rms_z,
                         "dem_runs": total})
        return pd.DataFrame(rows, columns=HISTORY_COLUMNS)

    def history_by_experiment(self) -> pd.DataFrame:
        rows = []
        for k, (cmp, _, _) in enumerate(self.steps):
            z = cmp.z
            exps = np.array([p.experiment for p in cmp.measurements])
            for e in sorted(set(exps)):
                sel = exps == e
                rows.append({"step": k, "experiment": e, "chi2": float(z[sel] @ z[sel]),
                             "points": int(sel.sum()), "rms_z": float(np.sqrt(np.mean(z[sel] ** 2)))})
        return pd.DataFrame(rows)

    def write(self, out) -> Path:
        from refdem.diagnosis import plots, report

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        self.history().to_csv(out / "history.csv", index=False)
        self.history_by_experiment().to_csv(out / "history_by_experiment.csv", index=False)
        plots.history(self, out / "history.png")
        for k, (cmp, diag, _) in enumerate(self.steps):
            cmp.write(out / f"step{k}" / "compare")
            if diag is not None:
                diag.write(out / f"step{k}" / "diagnose")
        tables = [d.table() for _, d, _ in self.steps if d is not None]
        if tables:
            pd.concat(tables).to_csv(out / "diagnosis.csv", index=False)
        self.final_spec.to_toml(out / "MODEL.toml")
        (out / "report.md").write_text(report.investigation_markdown(self))
        return out


def model_label(steps, k) -> str:
    added = [a for _, _, a in steps[1:k + 1] if a]
    return "baseline" + "".join(f" + {a}" for a in added)


def investigate(measurements, spec=None, *, predictor, max_steps: int = 3, method="gauss-newton",
                effects=None, candidates=None, alpha: float = 0.05, progress=print,
                max_iterations: int = 8, jacobian: str = "auto",
                max_rejections: int | None = None, refit_jacobian: str | None = None) -> Investigation:
    """Run the loop from ``spec`` (default: the paper's model) on ``measurements``.
    ``jacobian``: how the calibrations update their Jacobian (:func:`refdem.diagnosis.fit.fit`):
    ``"auto"`` — finite differences at every accepted step, a refit's search seeded with the
    Jacobian already paid for (the base parameters' from the last calibration, the effect's
    fingerprint); ``"finite-difference"`` — no seeding either; ``"broyden"`` — Broyden's
    update after each accepted step, the refits seeded (fewest runs; measured on the
    stand-ins it stops its refits at a higher χ²: tests/test_diagnosis_jacobian.py).
    ``max_rejections``: every calibration's patience (:func:`refdem.diagnosis.fit.fit`).
    ``refit_jacobian``: the refits' Jacobian update alone (e.g. ``"broyden"``: a refit then
    costs one batch of runs per iteration, its Jacobian seeded from the diagnosis; the first
    calibration, which the diagnosis judges, keeps ``jacobian``'s)."""
    from refdem.diagnosis.compare import compare, refresh
    from refdem.diagnosis.diagnose import diagnose
    from refdem.diagnosis.effects import get_effect
    from refdem.diagnosis.fit import JACOBIANS
    from refdem.diagnosis.model_spec import ModelSpec

    spec = ModelSpec.default() if spec is None else spec
    if jacobian not in ("auto", *JACOBIANS):
        from refdem.errors import InvalidParameterError

        raise InvalidParameterError(f"unknown jacobian {jacobian!r}; valid: {['auto', *JACOBIANS]}")

    def jac_of(step):
        if step > 0 and refit_jacobian is not None:
            return refit_jacobian
        return "finite-difference" if jacobian == "auto" else jacobian

    inv = Investigation()
    added_names: list[str] = []
    J0 = None
    for k in range(max_steps + 1):
        if progress:
            progress(f"=== step {k}: baseline" + "".join(f" + {a}" for a in added_names))
        # a refit starts from the Jacobian the last step already paid for (the base
        # parameters' J and the added effect's fingerprint) and skips the finite differences
        # at its end unless a diagnosis follows (refresh below): the runs they cost are the
        # bulk of a refit's
        cmp = compare(measurements, spec, predictor=predictor, method=method,
                      max_iterations=max_iterations, progress=progress,
                      jacobian=jac_of(k),
                      initial_jacobian=J0 if (jacobian != "finite-difference" or jac_of(k) == "broyden") else None,
                      final_jacobian=(k == 0 or jac_of(k) != "broyden"),
                      label="calibration" if k == 0 else "refit",
                      max_rejections=max_rejections)
        if progress:
            progress(cmp.summary())
        if cmp.lof.p_value > alpha:
            # the baseline fits: still diagnosed, so that the report shows the scores and the
            # smallest shift each point could have revealed ("nothing missing" is a finding)
            diag = (diagnose(cmp, predictor=predictor, effects=effects or _all_effects(),
                             suggest=False, alpha=alpha, progress=progress, step=k)
                    if k == 0 else None)
            inv.steps.append((cmp, diag, added_names[-1] if k else None))
            inv.stopped_because = "the lack-of-fit test passes: nothing missing"
            break
        if k == max_steps:
            inv.steps.append((cmp, None, added_names[-1] if k else None))
            inv.stopped_because = f"max_steps = {max_steps} reached with the model still not fitting"
            break
        remaining = [e for e in (effects or _all_effects()) if e.name not in added_names]
        if k > 0:
            cmp = refresh(cmp, predictor)
            if cmp.lof.p_value > alpha:
                # σ steadied by the new finite-difference neighbours: the fit now passes
                inv.steps.append((cmp, None, added_names[-1]))
                inv.stopped_because = "the lack-of-fit test passes: nothing missing"
                break
        diag = diagnose(cmp, predictor=predictor, effects=remaining, candidates=candidates,
                        alpha=alpha, progress=progress, step=k)
        inv.steps.append((cmp, diag, added_names[-1] if k else None))
        top = diag.top_missing()
        if top is None:
            undecided = [e for e, v in diag.verdicts.items() if v.startswith("cannot")]
            inv.stopped_because = ("no effect is likely missing" + (
                f"; cannot tell with these measurements: {', '.join(undecided)}" if undecided else ""))
            break
        added_names.append(top)
        # the refit starts from the values the user gave (not from the last fit's, which a
        # missing effect may have pushed to a bound) with the new effect at its estimate
        start = spec.with_values({k: v for k, v in cmp.spec.values().items()
                                  if k not in spec.free_names()})
        seen = next((p.names for p in diag.probes if p.effect.name == top), None)
        spec = add_effect(start, get_effect(top), diag.estimates.get(top), only=seen)
        J0 = seed_jacobian(spec, cmp, diag, top)
    return inv


def seed_jacobian(spec, cmp, diag, effect: str):
    """The refit's starting Jacobian over ``spec.free_names()``: the base parameters' columns
    from the last calibration (at its θ̂), the added effect's from its fingerprint (at its
    null value) — the best linear model already paid for.  None when a column is not known
    (a discrete effect, or a parameter neither computed), and the refit then starts from
    finite differences."""
    S = diag.sensitivities.get(effect)
    probe = next((p for p in diag.probes if p.effect.name == effect), None)
    if S is None or probe is None or probe.discrete:
        return None
    cols = []
    for name in spec.free_names():
        if name in cmp.fit.names:
            cols.append(cmp.fit.jacobian[:, cmp.fit.names.index(name)])
        elif name in probe.names:
            cols.append(S[:, probe.names.index(name)])
        else:
            return None
    return np.column_stack(cols) if cols else None


def _all_effects():
    from refdem.diagnosis.effects import EFFECTS

    return list(EFFECTS.values())
