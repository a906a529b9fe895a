"""``refdem compare | diagnose | investigate | add``: measurements in, a verdict out (issue 11).

    refdem compare MEAS.csv [--model MODEL.toml] --out DIR        calibrate, then point by point
    refdem diagnose MEAS.csv [--model MODEL.toml] --out DIR       which effect is missing
    refdem investigate MEAS.csv [--model MODEL.toml] --out DIR    the loop until the model fits
    refdem add EFFECT MEAS.csv [--model MODEL.toml] --out DIR     one step by hand: add, refit, compare
    refdem plan MEAS.csv [--model MODEL.toml] [--time]            what investigate will cost, before it runs

Every DEM run goes through the campaign store (``--store``, default ``refdem-runs.sqlite``),
so a second command on the same measurements and model computes nothing again.
"""
from __future__ import annotations

import argparse

import importlib
import sys
from pathlib import Path


#: --jacobian's choices: "auto" and refdem.diagnosis.fit.JACOBIANS (kept literal here so that
#: building the parser imports no numerics)
JACOBIAN_CHOICES = ("auto", "broyden", "finite-difference")


def _common(p) -> None:
    p.add_argument("measurements", help="tidy CSV: experiment, condition columns, observable, value, std, n, unit")
    p.add_argument("--model", default=None, help="MODEL.toml (default: the paper's calibrated model)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--backend", default="numba", help="DEM backend (default numba)")
    p.add_argument("--seeds", default="1001,1002,1003",
                   help="seeds of the model's runs, comma-separated (not the measurements' seeds)")
    p.add_argument("--store", default="refdem-runs.sqlite", help="campaign store (SQLite file)")
    p.add_argument("--executor", default="processes", choices=["serial", "processes", "dask"])
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", default=None, help="dask scheduler address (tcp://HOST:PORT)")
    p.add_argument("--method", default="gauss-newton", choices=["gauss-newton", "bayes"],
                   help="calibration method")
    p.add_argument("--patience", type=int, default=None, metavar="N",
                   help="stop a calibration after N rejected trials in a row whose step promises "
                        "less than the seed noise of the comparison (fewer DEM runs; default: off)")
    _noise_tol(p, auto=True)
    p.add_argument("--jacobian", default="auto", choices=JACOBIAN_CHOICES,
                   help="gauss-newton's Jacobian after an accepted step: new finite differences "
                        "or Broyden's update (fewer DEM runs); auto (default): finite "
                        "differences, investigate's refits seeded with the Jacobian already paid for")
    p.add_argument("--modules", default="",
                   help="comma-separated modules to import first (your own experiments or effects)")


#: ``--noise-tol auto`` on DEM measurements: measured on the DEM negative controls, the
#: lack-of-fit p-values become uniform with it (they piled towards 1) and the first
#: calibration takes 57 % fewer runs; on the closed-form stand-ins it makes the test
#: anti-conservative, so auto leaves it off there (docs/diagnosis/study.md, "Stop within the noise")
DEM_NOISE_TOL = 0.5


def _tol_value(text: str):
    """``--noise-tol``'s value: a number >= 0, "off", or "auto" (resolved by :func:`noise_tol_for`)."""
    t = str(text).strip().lower()
    if t in ("auto", "off"):
        return t
    try:
        v = float(t)
    except ValueError:
        v = float("nan")
    if not (v >= 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"--noise-tol takes a number >= 0, 'auto' or 'off'; got {text!r}")
    return v


def noise_tol_for(value, measurements):
    """The noise_tol a command runs with: "auto" is :data:`DEM_NOISE_TOL` when every measured
    test is a DEM test and off (None) when any is a closed-form stand-in (``CLOSED_FORM``);
    "off" is None; a number is itself."""
    from refdem.experiments import EXPERIMENTS

    if value is None or value == "off":
        return None
    if value == "auto":
        closed = any(getattr(EXPERIMENTS.get(p.experiment), "CLOSED_FORM", False) for p in measurements)
        return None if closed else DEM_NOISE_TOL
    return float(value)


def _noise_tol(p, auto: bool = False) -> None:
    p.add_argument("--noise-tol", type=_tol_value, default="auto" if auto else None, metavar="F",
                   help="stop a calibration when its next step promises less than F times the "
                        "seed noise of the comparison that would judge it (fewer DEM runs, and no "
                        "choosing among trials the noise cannot tell apart; "
                        + (f"default auto: {DEM_NOISE_TOL:g} on DEM measurements, off on the "
                           "closed-form stand-ins; 'off' switches it off)" if auto else "default: off)"))


def _close_z(p) -> None:
    p.add_argument("--close-z", type=float, default=None, metavar="Z",
                   help="also refit a 'likely missing' runner-up whose evidence is fewer than Z "
                        "standard errors of the noise behind the leader's, while --max-contenders "
                        "leaves a place (default 2; 0: never)")


def _race_z(p) -> None:
    p.add_argument("--race-z", type=float, default=None, metavar="Z",
                   help="race every contender after the first against the best refit so far: "
                        "its search gives up once its linearised optimum, less Z standard errors "
                        "of the comparison's seed noise, cannot change the step's decision "
                        "(default 2; a negative value: never race)")


def _next_tests(p) -> None:
    p.add_argument("--next-tests", action="store_true",
                   help="when the calibrated model fits, name for each effect the test where a "
                        "new measurement would see the largest size of it these measurements "
                        "could have missed (DEM runs at up to 12 candidate conditions; "
                        "`refdem plan` prices them; not with --no-suggest)")
    p.add_argument("--candidates", default=None, metavar="CSV",
                   help="the candidate tests for the suggestions and --next-tests: a tidy table "
                        "with value, std and n empty (as next_measurements.csv); default: the "
                        "measured tests' standard conditions at the measured particle sizes")


def _candidates(args):
    """The candidate points the options ask for: none with --no-suggest, the table of
    --candidates, else None (refdem.diagnosis.candidates.default_candidates)."""
    from refdem.diagnosis.measurements import points_table

    if args.no_suggest:
        if getattr(args, "next_tests", False):
            raise SystemExit("--next-tests needs candidate tests, and --no-suggest leaves none: "
                             "use one or the other (--candidates CSV gives your own)")
        return []
    return points_table(args.candidates) if args.candidates else None


def add_subparser(sub) -> None:
    p = sub.add_parser("compare", help="calibrate the model to measurements and compare point by point")
    _common(p)
    p.add_argument("--no-calibrate", action="store_true", help="judge the model as given")
    p.add_argument("--fresh-seeds", default="", metavar="S1,S2,...",
                   help="also judge the calibrated point with the model at these seeds (none of "
                        "--seeds): a test free of the calibration's choice among noisy runs")
    p.set_defaults(func=_cmd_compare)
    p = sub.add_parser("diagnose", help="which physical effect is missing (score tests of effects)")
    _common(p)
    p.add_argument("--effects", default="", help="comma-separated effects (default: all registered)")
    p.add_argument("--no-suggest", action="store_true", help="do not look for a separating test")
    _next_tests(p)
    p.set_defaults(func=_cmd_diagnose)
    p = sub.add_parser("investigate", help="compare, diagnose, add the missing effect, repeat")
    _common(p)
    p.add_argument("--effects", default="", help="comma-separated effects (default: all registered)")
    p.add_argument("--max-steps", type=int, default=3)
    p.add_argument("--max-iterations", type=int, default=8,
                   help="Levenberg-Marquardt iterations per calibration (default 8)")
    p.add_argument("--refit-jacobian", default=None, choices=JACOBIAN_CHOICES[1:],
                   help="the refits' Jacobian alone (broyden: one batch of runs per iteration, "
                        "seeded from the diagnosis; default: as --jacobian)")
    p.add_argument("--no-suggest", action="store_true", help="do not look for a separating test")
    p.add_argument("--refit-max-iterations", type=int, default=None,
                   help="the refits' iteration bound alone (default: --max-iterations)")
    p.add_argument("--fresh-seeds", default="", metavar="S1,S2,...",
                   help="also judge the final model at these seeds (none of --seeds); decides nothing")
    p.add_argument("--max-contenders", type=int, default=2,
                   help="effects refitted on the DEM per step, the one lowering Akaike's "
                        "criterion most added (default 2: the calibrated point's leader and "
                        "the best nominated from the start point, or else a runner-up close "
                        "behind the leader, --close-z)")
    _close_z(p)
    _race_z(p)
    _next_tests(p)
    p.set_defaults(func=_cmd_investigate)
    p = sub.add_parser("add", help="add one effect to the model, recalibrate and compare")
    p.add_argument("effect", help="effect name (see `refdem effects`)")
    _common(p)
    p.set_defaults(func=_cmd_add)
    p = sub.add_parser("plan", help="what `investigate` will cost (DEM runs, and with --time "
                       "core-hours and wall time), before it runs")
    p.add_argument("measurements", help="tidy CSV, as for investigate")
    p.add_argument("--model", default=None, help="MODEL.toml (default: the paper's calibrated model)")
    p.add_argument("--seeds", default="1001,1002,1003", help="the model's seeds, as for investigate")
    p.add_argument("--effects", default="", help="comma-separated effects (default: all registered)")
    p.add_argument("--workers", type=int, default=None,
                   help="runs in parallel, for the wall time (default: this machine's cores)")
    p.add_argument("--time", action="store_true",
                   help="run each condition once at the start point (the first seed) to price "
                        "the runs; they go to --store, where the calibration finds them")
    p.add_argument("--backend", default="numba", help="DEM backend of the timed runs (default numba)")
    p.add_argument("--store", default="refdem-runs.sqlite", help="campaign store of the timed runs")
    p.add_argument("--executor", default="processes", choices=["serial", "processes", "dask"],
                   help="how the timed runs are run (default processes)")
    p.add_argument("--scheduler", default=None, help="dask scheduler address (tcp://HOST:PORT)")
    p.add_argument("--max-steps", type=int, default=None, help="as investigate's")
    p.add_argument("--max-contenders", type=int, default=None, help="as investigate's")
    p.add_argument("--no-suggest", action="store_true", help="as investigate's: no separating-test search")
    p.add_argument("--modules", default="", help="comma-separated modules to import first")
    p.set_defaults(func=_cmd_plan)
    p = sub.add_parser("effects", help="list the registered effects")
    p.set_defaults(func=_cmd_effects)
    p = sub.add_parser("diagnosis-study", help="how often the diagnosis finds a hidden effect "
                       "(hidden-effect cases × noise draws; issue 11 item 7)")
    p.add_argument("--world", default="standin", choices=["standin", "dem"],
                   help="standin: the closed-form stand-ins (minutes); dem: the DEM tests (hours)")
    p.add_argument("--draws", type=int, default=20)
    p.add_argument("--cases", default="", help="comma-separated case names (default: all; "
                   "a name with a comma in it, e.g. 'cohesion, funnel only', is recognised whole)")
    p.add_argument("--out", required=True)
    p.add_argument("--backend", default=None)
    p.add_argument("--executor", default="serial", choices=["serial", "processes", "dask"])
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--jacobian", default="auto", choices=JACOBIAN_CHOICES,
                   help="the calibrations' Jacobian update (see `refdem investigate --help`)")
    _noise_tol(p)
    _close_z(p)
    _race_z(p)
    p.add_argument("--model-seeds", default="per-draw", choices=["per-draw", "fixed"],
                   help="per-draw (default): each draw its own three model seeds, so the draws vary "
                   "the model's seed error as well as the laboratory's noise; fixed: the model at "
                   "seeds 1001-1003 in every draw (the tables made before 24 Dec 2026)")
    p.add_argument("--fresh", action="store_true",
                   help="also judge each draw's first and last calibrated points at fresh model "
                        "seeds (columns p0_fresh, p_final_fresh; one more batch per judgement)")
    p.set_defaults(func=_cmd_study)


def _inputs(args):
    """(measurements, model spec) of a command, after importing ``--modules``."""
    from refdem.diagnosis.measurements import Measurements
    from refdem.diagnosis.model_spec import ModelSpec

    for m in [m for m in args.modules.split(",") if m.strip()]:
        importlib.import_module(m.strip())
    meas = Measurements.from_csv(args.measurements)
    spec = ModelSpec.from_toml(args.model) if args.model else ModelSpec.default()
    return meas, spec


def _setup(args):
    from refdem.diagnosis.predict import Predictor

    meas, spec = _inputs(args)
    if hasattr(args, "noise_tol"):
        asked = args.noise_tol
        args.noise_tol = noise_tol_for(asked, meas)
        if asked == "auto":
            print(f"noise-tol: {args.noise_tol if args.noise_tol is not None else 'off'} "
                  f"(auto: {'closed-form stand-ins' if args.noise_tol is None else 'DEM measurements'}; "
                  "--noise-tol sets it)", flush=True)
    seeds = _seeds(args.seeds) or ()
    predictor = Predictor(meas, backend=args.backend, seeds=seeds, store=args.store,
                          executor=args.executor, workers=args.workers, progress=True,
                          **({"scheduler": args.scheduler} if args.scheduler else {}))
    return meas, spec, predictor


def _effects(args):
    from refdem.diagnosis.effects import EFFECTS, get_effect

    names = [e.strip() for e in getattr(args, "effects", "").split(",") if e.strip()]
    return [get_effect(n) for n in names] if names else list(EFFECTS.values())


def _seeds(text: str):
    """A comma-separated seed list (``--seeds``, ``--fresh-seeds``) as a tuple; None when empty."""
    return tuple(int(x) for x in text.split(",") if x.strip()) or None


def _jac(args) -> str:
    """A single calibration: "auto" means finite differences (see investigate's docstring)."""
    return "finite-difference" if args.jacobian == "auto" else args.jacobian


def _cmd_compare(args) -> int:
    from refdem.diagnosis.compare import compare

    meas, spec, predictor = _setup(args)
    cmp = compare(meas, spec, predictor=predictor, calibrate=not args.no_calibrate,
                  method=args.method, jacobian=_jac(args), max_rejections=args.patience,
                  noise_tol=args.noise_tol, fresh_seeds=_seeds(args.fresh_seeds))
    out = cmp.write(args.out)
    print(cmp.summary())
    print(f"report: {out / 'report.md'}")
    return 0


def _cmd_diagnose(args) -> int:
    from refdem.diagnosis.compare import compare
    from refdem.diagnosis.diagnose import diagnose

    meas, spec, predictor = _setup(args)
    cmp = compare(meas, spec, predictor=predictor, method=args.method, jacobian=_jac(args),
                  max_rejections=args.patience, noise_tol=args.noise_tol)
    diag = diagnose(cmp, predictor=predictor, effects=_effects(args), suggest=not args.no_suggest,
                    candidates=_candidates(args), next_tests=args.next_tests)
    out = Path(args.out)
    cmp.write(out / "compare")
    diag.write(out)
    print(cmp.summary())
    print(diag.printed_table().to_string(index=False))
    _print_next_tests(diag)
    print(f"report: {out / 'report.md'}")
    return 0


def _cmd_investigate(args) -> int:
    from refdem.diagnosis.investigate import investigate

    meas, spec, predictor = _setup(args)
    _say_plan(meas, spec, predictor.seeds, _effects(args), args)
    inv = investigate(meas, spec, predictor=predictor, max_steps=args.max_steps,
                      method=args.method, effects=_effects(args), jacobian=args.jacobian,
                      max_rejections=args.patience, max_iterations=args.max_iterations,
                      refit_jacobian=args.refit_jacobian, max_contenders=args.max_contenders,
                      refit_max_iterations=args.refit_max_iterations,
                      candidates=_candidates(args),
                      fresh_seeds=_seeds(args.fresh_seeds), noise_tol=args.noise_tol,
                      close_z=args.close_z, race_z=args.race_z, next_tests=args.next_tests)
    out = inv.write(args.out)
    print(inv.history().to_string(index=False))
    print(f"stopped because {inv.stopped_because}")
    if inv.steps[0][1] is not None:
        _print_next_tests(inv.steps[0][1])
    print(f"report: {out / 'report.md'}; final model: {out / 'MODEL.toml'}")
    return 0


def _print_next_tests(diag) -> None:
    """Where to measure next (``--next-tests``), one line per effect: its best row."""
    t = diag.next_tests
    if t is None or t.empty:
        return
    print("where to measure next (the largest size these measurements could miss, or one step; "
          "standard errors of a new measurement):")
    best = diag.best_next_tests()
    for r in best.itertuples():
        print(f"  {r.effect} ({r.parameter} = {r.size:.4g}, {r.size_is}): {r.best_test}, {r.separation:.1f}")


def _say_plan(meas, spec, seeds, effects, args) -> None:
    """One line of what the loop will cost (``refdem plan`` gives the whole table), with the
    loop's own options; said plainly where the plan does not model them."""
    from refdem.diagnosis.plan import plan_loop

    plan = plan_loop(meas, spec, seeds=seeds, effects=effects, max_steps=args.max_steps,
                     max_contenders=args.max_contenders, suggest=not args.no_suggest)
    runs = {name: n for name, n, _, _ in plan.totals()}
    unmodelled = [o for o, on in (("--method bayes", args.method == "bayes"),
                                  ("--jacobian broyden", args.jacobian == "broyden"),
                                  ("--refit-jacobian", args.refit_jacobian is not None),
                                  ("--patience", args.patience is not None)) if on]
    print(f"plan: one model = {plan.runs_per_model} DEM runs; the loop about "
          f"{runs['short']:,}–{runs['typical']:,} runs in its short and typical cases, "
          f"{runs['long']:,} in a long one (`refdem plan --time` prices them)"
          + (f"; priced for Gauss–Newton with finite differences, not {', '.join(unmodelled)}"
             if unmodelled else "") + (f"; plus the fresh-seed judgement, {plan.runs_per_model} runs"
                                      if _seeds(args.fresh_seeds) else ""), flush=True)


def _cmd_add(args) -> int:
    from refdem.diagnosis.compare import compare
    from refdem.diagnosis.effects import get_effect
    from refdem.diagnosis.investigate import add_effect

    meas, spec, predictor = _setup(args)
    new = add_effect(spec, get_effect(args.effect))
    cmp = compare(meas, new, predictor=predictor, method=args.method, jacobian=_jac(args),
                  max_rejections=args.patience, noise_tol=args.noise_tol)
    out = cmp.write(args.out)
    cmp.spec.to_toml(out / "MODEL.toml")
    print(cmp.summary())
    print(f"model with {args.effect}: {out / 'MODEL.toml'}")
    return 0


def _cmd_plan(args) -> int:
    import os

    from refdem.diagnosis.plan import plan_loop, time_conditions

    seeds = _seeds(args.seeds) or (1001, 1002, 1003)
    args.workers = args.workers or os.cpu_count() or 1
    timings = None
    if args.time:
        meas, spec, pred = _setup(args)
        with pred:
            timings = time_conditions(meas, spec, predictor=pred)
    else:
        meas, spec = _inputs(args)
    print(plan_loop(meas, spec, seeds=seeds, effects=_effects(args), timings=timings,
                    workers=args.workers, max_steps=args.max_steps,
                    max_contenders=args.max_contenders, suggest=not args.no_suggest).report())
    return 0


def _case_names(text: str, valid: list) -> list:
    """The case names in ``text``, comma-separated — a name may hold a comma itself
    ("cohesion, funnel only"): adjacent pieces are joined while they spell a valid name."""
    pieces, out, i = [p.strip() for p in text.split(",")], [], 0
    while i < len(pieces):
        for j in range(len(pieces), i, -1):      # the longest run of pieces that is a name
            name = ", ".join(pieces[i:j])
            if name in valid:
                out.append(name)
                i = j
                break
        else:
            out.append(pieces[i])                # unknown: reported by the caller
            i += 1
    return out


def _study_noise_tol(args):
    """The study's --noise-tol: off unless given; "auto" is :data:`DEM_NOISE_TOL` in the DEM world."""
    tol = args.noise_tol
    if tol == "auto":
        return DEM_NOISE_TOL if args.world == "dem" else None
    return None if tol in (None, "off") else float(tol)


def _cmd_study(args) -> int:
    from refdem.diagnosis import study

    cases = None
    if args.cases:
        allc = study.standin_cases() if args.world == "standin" else study.dem_cases()
        want = _case_names(args.cases, [c.name for c in allc])
        cases = [c for c in allc if c.name in want]
        missing = set(want) - {c.name for c in cases}
        if missing:
            raise SystemExit(f"unknown case(s) {sorted(missing)}; valid: {[c.name for c in allc]}")
    summary = study.run_study(args.out, world=args.world, draws=args.draws, cases=cases,
                              backend=args.backend, executor=args.executor, workers=args.workers,
                              jacobian=args.jacobian, model_seeds=args.model_seeds,
                              fresh=args.fresh, noise_tol=_study_noise_tol(args),
                              close_z=args.close_z, race_z=args.race_z)
    print(summary.to_string(index=False))
    return 0


def _cmd_effects(args) -> int:
    from refdem.diagnosis.effects import EFFECTS

    for name, e in sorted(EFFECTS.items()):
        params = ", ".join(f"{p.name} (null {p.null}, bounds {p.bounds})" for p in e.parameters)
        what = params or (f"{e.choice[0]} → {e.choice[1]}" if e.choice else "")
        print(f"{name}: {e.physics}\n    {what}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(0)
