"""The ``refdem`` command line."""
from __future__ import annotations

import argparse
import sys


def _cmd_reproduce_paper(args: argparse.Namespace) -> int:
    from refdoe.reproduce import reproduce_paper

    reproduce_paper(args.out)
    print(f"report written to {args.out}/report.md and {args.out}/checks.csv")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="refdem", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("reproduce-paper",
                       help="recompute the paper's statistics from its own tables")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_reproduce_paper)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
