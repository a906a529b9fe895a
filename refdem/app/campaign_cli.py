"""``refdem campaign run|status|results|verify``: the command line of campaigns.

The ``refdem`` command adds these with :func:`add_subparser`; ``python -m refdem.app.campaign_cli``
runs them alone (:func:`main`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from refdem.campaign.errors import SpecError, StoreCorruptError
from refdem.campaign.executors import EXECUTORS
from refdem.campaign.store import DEFAULT_STORE, RunStore


def _store_arg(p) -> None:
    p.add_argument("--store", default=DEFAULT_STORE, metavar="PATH",
                   help=f"the run store (SQLite; default: ./{DEFAULT_STORE})")


def _open_existing(path) -> RunStore:
    if not Path(path).exists():
        raise SpecError(f"no run store at {path} (run a campaign first, or pass --store PATH)")
    return RunStore(path)


def cmd_run(args) -> int:
    from refdem.campaign.runner import run_campaign
    from refdem.campaign.spec import Spec

    spec = Spec.load(args.spec)
    if args.workers is not None and args.workers < 1:
        raise SpecError(f"--workers must be >= 1, got {args.workers}")
    with RunStore(args.store) as store:
        report = run_campaign(spec, store, args.executor, workers=args.workers,
                              scheduler=args.scheduler, retry_failed=args.retry_failed,
                              progress=not args.quiet, spec_text=Path(args.spec).read_text())
        print(report)
        if report.overhead.get("runs"):
            print(f"campaign overhead: {report.overhead['per_run_s'] * 1e3:.1f} ms per run "
                  f"({report.overhead['workers']} workers), setup {report.overhead['setup_s']:.2f} s")
        for r in store.rows(spec.name, state="failed"):
            print(f"  failed {r['key'][:12]}  {r['point'] if 'point' in r else ''}: {r['error']}")
    if report.stopped_by:
        return 130 if report.stopped_by == "SIGINT" else 143
    return 1 if report.failed else 0


def cmd_status(args) -> int:
    with _open_existing(args.store) as store:
        names = [args.campaign] if args.campaign else store.campaigns()
        print(f"store {args.store}: " + ", ".join(f"{k} {v}" for k, v in store.counts().items()))
        for name in names:
            c = store.counts(name)
            print(f"  {name}: {sum(c.values())} runs — " + ", ".join(f"{k} {v}" for k, v in c.items()))
            for r in store.rows(name, state="failed"):
                print(f"    failed {r['key'][:12]} {r['point']}: {r['error']}")
                if args.traceback and r["traceback"]:
                    print("      " + r["traceback"].rstrip().replace("\n", "\n      "))
    return 0


def cmd_results(args) -> int:
    with _open_existing(args.store) as store:
        df = store.results(args.campaign, state=None if args.all else "done")
    if args.csv:
        df.to_csv(args.csv, index=False)
        print(f"wrote {len(df)} runs to {args.csv}")
    else:
        import pandas as pd

        with pd.option_context("display.max_columns", 30, "display.width", 160):
            print(df)
    return 0


def cmd_verify(args) -> int:
    from refdem.campaign.verify import verify_store

    if args.workers is not None and args.workers < 1:
        raise SpecError(f"--workers must be >= 1, got {args.workers}")
    with _open_existing(args.store) as store:
        v = verify_store(store, campaign=args.campaign, per_condition=args.per_condition,
                         seed=args.seed, match=args.match, warmup=not args.no_warmup,
                         executor=args.executor, workers=args.workers,
                         scheduler=args.scheduler, progress=None if args.quiet else print)
    table = v.table()
    if args.csv:
        table.to_csv(args.csv, index=False)
        print(f"wrote {len(table)} conditions to {args.csv}")
    import pandas as pd

    with pd.option_context("display.max_columns", 30, "display.width", 200, "display.max_colwidth", 70):
        print(table.round(3).to_string(index=False))
    print(v.summary())
    return 0 if v.reproduced else 1


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Add ``campaign`` (with run, status, results) to the ``refdem`` command's subparsers;
    the parsed namespace's ``func(args)`` runs it and returns the exit code."""
    p = subparsers.add_parser("campaign", help="many runs: stored, resumable, in parallel",
                              description=__doc__.splitlines()[0])
    _build(p)
    return p


def _build(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="campaign_command", required=True)
    r = sub.add_parser("run", help="compute a campaign's runs that the store lacks")
    r.add_argument("spec", help="the campaign spec (TOML; see docs/campaigns.md)")
    _store_arg(r)
    r.add_argument("--executor", choices=EXECUTORS, default="processes",
                   help="where runs are computed (default: processes, one per core)")
    r.add_argument("--workers", type=int, default=None, help="parallel runs (default: cores)")
    r.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="a running Dask scheduler, tcp://HOST:PORT (with --executor dask)")
    r.add_argument("--retry-failed", action="store_true", help="compute failed runs again")
    r.add_argument("--quiet", action="store_true", help="no progress line")
    r.set_defaults(campaign_func=cmd_run)
    s = sub.add_parser("status", help="runs per state, failures with their errors")
    _store_arg(s)
    s.add_argument("--campaign", default=None, help="one campaign (default: all)")
    s.add_argument("--traceback", action="store_true", help="print the failed runs' tracebacks")
    s.set_defaults(campaign_func=cmd_status)
    t = sub.add_parser("results", help="the runs as a table (one row per run)")
    _store_arg(t)
    t.add_argument("--campaign", default=None, help="one campaign (default: every run)")
    t.add_argument("--csv", default=None, metavar="OUT", help="write CSV here instead of printing")
    t.add_argument("--all", action="store_true", help="include pending and failed runs")
    t.set_defaults(campaign_func=cmd_results)
    v = sub.add_parser("verify", help="rerun a sample of the store's runs here: still the same "
                       "results? what would the store's runs cost on this machine?")
    _store_arg(v)
    v.add_argument("--campaign", default=None, help="one campaign (default: every done run)")
    v.add_argument("--per-condition", type=int, default=2, metavar="N",
                   help="runs rerun per condition (an experiment with its non-parameter arguments; default 2)")
    v.add_argument("--seed", type=int, default=0, help="which runs are drawn (default 0)")
    v.add_argument("--match", action="append", default=None, metavar="TEXT",
                   help="only the conditions whose name contains TEXT, e.g. 'rpm=10.0' "
                        "(repeat it: all must match)")
    v.add_argument("--executor", choices=EXECUTORS, default="processes",
                   help="where the reruns are computed (default: processes, one thread each)")
    v.add_argument("--workers", type=int, default=None, help="parallel reruns (default: cores)")
    v.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="a running Dask scheduler, tcp://HOST:PORT (with --executor dask)")
    v.add_argument("--no-warmup", action="store_true",
                   help="time every rerun, the workers' first too (by default each worker first "
                        "does one untimed run: a fresh worker's first run loads the compiled code)")
    v.add_argument("--csv", default=None, metavar="OUT", help="also write the per-condition table here")
    v.add_argument("--quiet", action="store_true", help="no line per rerun")
    v.set_defaults(campaign_func=cmd_verify)
    p.set_defaults(func=run_command)


def run_command(args) -> int:
    """Dispatch parsed ``campaign`` arguments; errors become one clear line and exit code 2
    (``verify`` returns 1 when a rerun does not reproduce its stored result)."""
    try:
        return args.campaign_func(args)
    except (SpecError, StoreCorruptError, KeyError, ValueError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"refdem campaign: error: {msg}", file=sys.stderr)
        return 2


def main(argv=None) -> int:
    """``refdem campaign …`` on its own: ``main(["run", "spec.toml", "--workers", "2"])``."""
    parser = argparse.ArgumentParser(prog="refdem campaign", description=__doc__.splitlines()[0])
    _build(parser)
    args = parser.parse_args(argv)
    return run_command(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
