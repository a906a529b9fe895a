"""The ``refdem`` command line.

    refdem demo [--out DIR] [--particles N]        the main job (impact table + pile)
    refdem backends                                installed backends and what they support
    refdem bench --backends numpy --particles 2000,10000 [--workers 1] [--steps 200] [--repeats 1] [--json PATH]
    refdem speed-e2e --experiment funnel --particle-diameter 0.006 --backends numba,liggghts [--json PATH]
                                                   whole experiments timed end to end (issue 12 item 3)
    refdem funnel --diameter-mm 10 [--seeds 1,2,3] [--out DIR] [--model native]  the funnel test
    refdem funnel-study --sizes-mm 10,8 --seeds 1,2,3 --out DIR  Table 5 levels vs published
    refdem funnel-pour-study --sizes-mm 6,8,10 --seeds 1,2,3 --out DIR  overflow vs fixed-mass pour
    refdem lifted-cylinder --diameter-mm 6 --cylinder-mm 80 --seeds 1,2,3 --out DIR  static angle

The contact model is the reference's conventions on every backend unless ``--model native``
asks for the chosen backend's own (e.g. LIGGGHTS's Coulomb cap on the total normal force).
    refdem funnel-compare --backends numpy,liggghts --seeds 1,2,3   cross-validate backends
    refdem reproduce-paper --out DIR               the paper's statistics from its own tables
    refdem chung-ooi --tests 1-8 --backend numpy --out DIR   Chung & Ooi (2011) curves: CSV + PNG
    refdem drum --diameter-mm 6 --rpm 20 --seeds 1,2,3 --backend numba --out DIR  the rotating drum
    refdem compare|diagnose|investigate MEAS.csv [--model MODEL.toml] --out DIR  model vs measurements
    refdem plan MEAS.csv [--model MODEL.toml] [--time]  what investigate will cost, before it runs
    refdem add EFFECT MEAS.csv --out DIR   add one physical effect, recalibrate, compare
    refdem fingerprints --tests funnel,cylinder,drum --seeds 1001,1002,1003 --out DIR  which test
                                                   separates which effect (issue 14 item 5)
    refdem calibrate CONFIG.toml --out DIR [--until STAGE]   the paper's calibration on the DEM
"""
from __future__ import annotations

import argparse
import sys

from refdem.app.calibrate_cli import add_subparser as add_calibrate_parser
from refdem.app.campaign_cli import add_subparser as add_campaign_parser
from refdem.app.diagnosis_cli import add_subparser as add_diagnosis_parser
from refdem.app.drum import add_subparser as add_drum_parser
from refdem.app.fingerprints import add_subparser as add_fingerprints_parser
from refdem.app.speed_e2e import add_subparser as add_speed_e2e_parser


def _ints(text: str) -> list[int]:
    return [int(t) for t in text.split(",") if t.strip()]


def _cmd_demo(args) -> int:
    from refdem.app.demo import main as demo

    demo(args.out, n_particles=args.particles, backend=args.backend, seed=args.seed)
    return 0


def _cmd_backends(args) -> int:
    from refdem.backend import backend_info

    for info in backend_info():
        status = "usable" if info.available else f"not usable: {info.reason}"
        print(f"{info.name}: {status}")
        if info.capabilities:
            for slot, names in info.capabilities.submodels.items():
                print(f"    {slot:10s} {', '.join(sorted(names))}")
    return 0


def _positive_int(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return v


def _cmd_bench(args) -> int:
    from refdem.app.bench import main as bench

    bench(args.backends.split(","), _ints(args.particles), _ints(args.workers), args.steps,
          args.json, measure_memory=args.memory, repeats=args.repeats)
    return 0


def _model(text: str):
    """``--model``: "reference" (None: the reference's conventions) or "native"."""
    return None if text == "reference" else text


def _cmd_funnel(args) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from refdem.experiments import FunnelRepose
    from refdem.experiments.plots import plot_funnel_profile, write_vtk

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    angles = {"angle_height_deg": [], "angle_fit_deg": []}
    for seed in _ints(args.seeds):
        ex = FunnelRepose(particle_diameter=args.diameter_mm / 1e3, rate=args.rate,
                          snapshot_every=args.snapshot_every, model=_model(args.model))
        obs = ex.run(backend=args.backend, seed=seed, progress=True)
        print(f"seed {seed} ({obs.info['backend']}):\n{obs.table()}")
        folder = out / f"seed{seed}"
        write_vtk(obs, folder)
        plot_funnel_profile(ex, obs, folder / "profile.png")
        (folder / "observables.json").write_text(json.dumps(obs.to_dict(), indent=2, allow_nan=False))
        for k in angles:
            angles[k].append(obs[k])
    for k, v in angles.items():
        v = np.array(v)
        sd = f" ± {v.std(ddof=1):.2f}" if len(v) > 1 else ""
        print(f"{k}: mean {v.mean():.2f}{sd} over {len(v)} seed(s)")
    print(f"results in {out}/seed*/ (profile.png, final.vtk, observables.json)")
    return 0


def _cmd_lifted_cylinder(args) -> int:
    from refdem.app.lifted_cylinder import run_lifted_cylinder

    run_lifted_cylinder(args.diameter_mm, args.cylinder_mm, _ints(args.seeds), backend=args.backend,
                        out_dir=args.out, lift_speed=args.lift_speed, model=_model(args.model),
                        snapshot_every=args.snapshot_every)
    return 0


def _cmd_funnel_study(args) -> int:
    from refdem.app.studies import steepest_climb

    sizes = [float(x) for x in args.sizes_mm.split(",")]
    steepest_climb(sizes_mm=sizes, seeds=_ints(args.seeds), backend=args.backend, out_dir=args.out,
                   model=_model(args.model))
    print(f"comparison written to {args.out}/steepest_climb_comparison.csv and .png")
    return 0


def _cmd_funnel_pour_study(args) -> int:
    from refdem.app.studies import pour_study

    from refdem.app.studies import level_properties, table5

    kw = {}
    if args.level != "optimum":
        row = table5().set_index("level").loc[int(args.level)]
        kw["soil_soil"], kw["soil_wall"] = level_properties(row)
    res = pour_study(sizes_mm=[float(x) for x in args.sizes_mm.split(",")], seeds=_ints(args.seeds),
                     mass=args.mass_kg, mass_rate=args.rate_kg_s, reference_mm=args.reference_mm,
                     backend=args.backend, out_dir=args.out, model=_model(args.model), **kw)
    for s in res["summary"]:
        print(f"{s['size_mm']:g} mm {s['pour']:>8s}: height {s['angle_height_deg_mean']:.2f} ± "
              f"{s['angle_height_deg_std']:.2f}°, fit {s['angle_fit_deg_mean']:.2f} ± {s['angle_fit_deg_std']:.2f}° "
              f"over {s['seeds']} seeds, {s['inserted_mass_kg_mean']:.3f} kg generated")
    print(f"M = {res['mass']:.4f} kg, W = {res['mass_rate']:.4f} kg/s; written to {args.out}/pour_summary.csv and "
          f"pour_angles.png")
    return 0


def _cmd_funnel_compare(args) -> int:
    from refdem.app.studies import compare_funnel

    res = compare_funnel(backends=args.backends.split(","), d_mm=args.diameter_mm, seeds=_ints(args.seeds),
                         level=None if args.level == "optimum" else int(args.level),
                         conventions=args.conventions, out_dir=args.out)
    for b, s in res["summary"].items():
        print(f"{b:>10s}: {s['mean_deg']:.2f} ± {s['std_deg']:.2f}° over {s['n']} seeds, "
              f"{s['wall_time_mean_s']:.0f} s wall per run")
    print(f"difference of means {res['difference_deg']:.2f}° vs replicate spread {res['spread_deg']:.2f}°: "
          f"{'agree' if res['agree'] else 'DISAGREE'}; results in {args.out}")
    return 0 if res["agree"] else 1


def _cmd_reproduce_paper(args) -> int:
    from refdoe.reproduce import reproduce_paper

    reproduce_paper(args.out)
    print(f"report written to {args.out}/report.md and {args.out}/checks.csv")
    return 0


def _cmd_chung_ooi(args) -> int:
    from refdem.app.chung_ooi import main as chung_ooi

    chung_ooi(args.tests, backend=args.backend, out_dir=args.out, model=_model(args.model),
              steps_per_contact=args.steps_per_contact)
    print(f"curves written to {args.out}/chung_ooi_test<N>.csv and .png")
    return 0


def _model_arg(p) -> None:
    p.add_argument("--model", choices=("reference", "native"), default="reference",
                   help="contact conventions: the reference's on every backend (default), or the "
                        "chosen backend's own")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="refdem", description="refdem: reference DEM toolkit")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="impact table and a pile poured onto a disc (the main job)")
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--particles", type=int, default=2000, help="particles in the pile (default 2000)")
    p.add_argument("--backend", default="numpy")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("backends", help="list installed backends and their sub-models")
    p.set_defaults(func=_cmd_backends)

    p = sub.add_parser("bench", help="particle-steps per second on a dense bed, backends side by side")
    p.add_argument("--backends", default="numpy", help="comma-separated backend names")
    p.add_argument("--particles", default="2000,10000", help="comma-separated particle counts")
    p.add_argument("--workers", default="1", help="comma-separated thread/rank counts")
    p.add_argument("--steps", type=int, default=200, help="timed steps per run")
    p.add_argument("--memory", action="store_true", help="also trace peak Python/NumPy memory (slower)")
    p.add_argument("--repeats", type=_positive_int, default=1,
                   help="time each case this many times from one settled bed and report the fastest "
                        "(by the program's own loop time where it tells one, else by wall time; every "
                        "repeat's times are in the JSON); 3 for LIGGGHTS, whose figure is noisy")
    p.add_argument("--json", default=None, help="write the records to this JSON file")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("funnel", help="the paper's funnel angle-of-repose test")
    p.add_argument("--diameter-mm", type=float, default=10.0)
    p.add_argument("--seeds", default="1")
    p.add_argument("--rate", type=float, default=None, help="particles/s (default: the paper's)")
    p.add_argument("--snapshot-every", type=int, default=0, help="steps between VTK snapshots (0: none)")
    p.add_argument("--backend", default="auto", help="backend name, or 'auto' (default): the fastest "
                   "installed one that runs the model as given")
    _model_arg(p)
    p.add_argument("--out", default="out/funnel")
    p.set_defaults(func=_cmd_funnel)

    p = sub.add_parser("lifted-cylinder", help="the lifted-cylinder static angle of repose (issue 14)")
    p.add_argument("--diameter-mm", type=float, default=6.0, help="particle diameter d (mm)")
    p.add_argument("--cylinder-mm", type=float, default=80.0, help="cylinder inner diameter Dc (mm)")
    p.add_argument("--lift-speed", type=float, default=0.05, help="m/s (default 0.05)")
    p.add_argument("--seeds", default="1")
    p.add_argument("--snapshot-every", type=int, default=0, help="steps between VTK snapshots (0: none)")
    p.add_argument("--backend", default="auto", help="backend name, or 'auto' (default)")
    _model_arg(p)
    p.add_argument("--out", default="out/lifted_cylinder")
    p.set_defaults(func=_cmd_lifted_cylinder)

    p = sub.add_parser("funnel-compare", help="the funnel test on several backends, same model and seeds")
    p.add_argument("--backends", default="numpy,liggghts")
    p.add_argument("--diameter-mm", type=float, default=10.0)
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--level", default="optimum", help="Table 5 level 1-5, or 'optimum' (default)")
    p.add_argument("--conventions", default=None,
                   help="backend whose contact conventions all use (default: the last named)")
    p.add_argument("--out", default="out/funnel_compare")
    p.set_defaults(func=_cmd_funnel_compare)

    p = sub.add_parser("funnel-study", help="funnel test at the Table 5 levels, compared with the paper")
    p.add_argument("--sizes-mm", default="10,8")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--backend", default="auto", help="backend name, or 'auto' (default)")
    _model_arg(p)
    p.add_argument("--out", default="out/funnel_study")
    p.set_defaults(func=_cmd_funnel_study)

    p = sub.add_parser("funnel-pour-study", help="funnel angle under the overflow rule and a fixed-mass pour "
                       "(issue 14 item 6)")
    p.add_argument("--sizes-mm", default="6,8,10")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--mass-kg", type=float, default=None,
                   help="mass poured (default: the overflow pour's mean at --reference-mm, run first)")
    p.add_argument("--rate-kg-s", type=float, default=None,
                   help="mass rate (default: the funnel's default rate at --reference-mm times the particle mass)")
    p.add_argument("--reference-mm", type=float, default=8.0)
    p.add_argument("--level", default="optimum", help="Table 5 level 1-5, or 'optimum' (default)")
    p.add_argument("--backend", default="numba")
    _model_arg(p)
    p.add_argument("--out", default="out/funnel_pour")
    p.set_defaults(func=_cmd_funnel_pour_study)

    p = sub.add_parser("reproduce-paper", help="recompute the paper's statistics from its own tables")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_reproduce_paper)

    p = sub.add_parser("chung-ooi", help="Chung & Ooi (2011) impact tests 1-8: per test a CSV and a "
                       "plot of the simulated curve against its closed form")
    p.add_argument("--tests", default="1-8", help="test numbers, e.g. 1-8 or 5,7,8 (default 1-8)")
    p.add_argument("--backend", default="numpy")
    # each backend in its own conventions by default, as the validation tests check it
    # (LIGGGHTS cannot run the reference's Coulomb cap on the elastic force)
    p.add_argument("--model", choices=("reference", "native"), default="native",
                   help="contact conventions: the chosen backend's own (default) or the reference's")
    p.add_argument("--steps-per-contact", type=int, default=1000, help="time steps per elastic contact time")
    p.add_argument("--out", default="out/chung_ooi")
    p.set_defaults(func=_cmd_chung_ooi)

    add_drum_parser(sub)       # refdem drum (refdem.app.drum)
    add_campaign_parser(sub)   # refdem campaign run|status|results|verify (refdem.app.campaign_cli)
    add_diagnosis_parser(sub)  # refdem compare|diagnose|investigate|add|plan|effects (refdem.app.diagnosis_cli)
    add_fingerprints_parser(sub)  # refdem fingerprints (refdem.app.fingerprints)
    add_calibrate_parser(sub)  # refdem calibrate CONFIG.toml --out DIR (refdem.app.calibrate_cli)
    add_speed_e2e_parser(sub)  # refdem speed-e2e (refdem.app.speed_e2e)

    args = parser.parse_args(argv)
    if args.command == "speed-e2e":   # the command line goes into its JSON
        args.command_line = "refdem " + " ".join(sys.argv[1:] if argv is None else argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
