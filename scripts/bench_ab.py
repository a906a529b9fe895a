#!/usr/bin/env python
"""Before/after timing of the numba backend: two source trees, interleaved, fresh processes.

This VM's speed drifts by tens of per cent within minutes, so a change is measured against
its base in alternation — base, this tree, base, this tree, … — each run in a fresh process
on the bench bed (refdem/app/bench.py: settled ``--settle`` steps, then ``--steps`` timed),
and each figure is the median over ``--rounds``.  The base is any checkout of refdem, e.g.

    git worktree add /tmp/base main        # the commit to compare with
    .venv/bin/python scripts/bench_ab.py --base /tmp/base --particles 50000 --workers 1,2 --rounds 7

Prints, per tree, particle count and thread count, the median particle-steps/s and the
medians of the run's time split (force pass, rebuild, kick + drift), and with ``--json``
writes every run.  Both trees run on this tree's virtual environment; only ``refdem`` and
``refdem_numba`` are taken from the base (PYTHONPATH).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, sys
from refdem.app.bench import run_bed
n, w, steps, settle = (int(a) for a in sys.argv[1:5])
print(json.dumps(run_bed("numba", n, steps=steps, settle_steps=settle, workers=w)))
"""


ROOT = Path(__file__).resolve().parents[1]


def run_one(tree: Path | None, n: int, w: int, steps: int, settle: int) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), str(tree / "backends" / "refdem_numba")])
    # run in the tree's own folder: ``python -c`` puts the working folder first on sys.path,
    # which would otherwise serve this tree's refdem to the base
    out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(w), str(steps), str(settle)], env=env,
                         cwd=tree or ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", type=Path, required=True, help="a refdem checkout to compare with")
    p.add_argument("--particles", default="50000", help="comma-separated (default 50000)")
    p.add_argument("--workers", default="1,2", help="comma-separated thread counts (default 1,2)")
    p.add_argument("--rounds", type=int, default=5, help="runs per tree and case (default 5)")
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--settle", type=int, default=100)
    p.add_argument("--json", help="write every run to this file")
    a = p.parse_args(argv)
    if not (a.base / "refdem").is_dir() or not (a.base / "backends" / "refdem_numba").is_dir():
        p.error(f"--base {a.base}: not a refdem checkout (no refdem/ and backends/refdem_numba/)")
    cases = [(int(n), int(w)) for n in a.particles.split(",") for w in a.workers.split(",")]
    runs = []
    for r in range(a.rounds):
        for n, w in cases:
            for label, tree in (("base", a.base.resolve()), ("this", None)):
                rec = run_one(tree, n, w, a.steps, a.settle)
                rec.update(tree=label, round=r)
                runs.append(rec)
                print(f"round {r + 1}: {label:4s} {n:>8d} particles {w} thread(s) "
                      f"{rec['particle_steps_per_s'] / 1e6:6.2f} M particle-steps/s", flush=True)
    print(f"\nmedians over {a.rounds} rounds (force pass, rebuild, kick + drift: s per run)")
    for n, w in cases:
        for label in ("base", "this"):
            sel = [x for x in runs if x["tree"] == label and x["particles"] == n and x["workers"] == w]
            splits = [x.get("time_split_s") for x in sel]   # (absent from a base older than 23 Dec 2026)
            rate = statistics.median(x["particle_steps_per_s"] for x in sel) / 1e6
            parts = "; no time split recorded" if None in splits else "".join(
                f", {name} {statistics.median(s[key] for s in splits):.3f}"
                for name, key in (("forces", "forces"), ("rebuild", "rebuild"), ("kick+drift", "kick_drift")))
            print(f"{label:4s} {n:>8d} particles {w} thread(s): {rate:6.2f} M/s{parts}")
    if a.json:
        Path(a.json).write_text(json.dumps(runs, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
