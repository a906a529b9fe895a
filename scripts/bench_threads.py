#!/usr/bin/env python
"""Numba thread scaling and OpenMP's wait policy, with and without another program on a core
(issue 12 item 2).

For each wait policy (GNU OpenMP's default — spin a while, then sleep —, ``PASSIVE``: sleep
at once, ``ACTIVE``: spin for ever) and each load (the machine idle, or one busy process
started beside the run: a core held by another program), the bench bed
(refdem/app/bench.py) runs in a fresh process (the policy is read when OpenMP starts) at
1 and at ``--threads`` threads.  Prints particle-steps/s and the speed-up over one thread.

    .venv/bin/python scripts/bench_threads.py --particles 50000 --json out/threads.json
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

CHILD = """
import json, sys
from refdem.app.bench import run_bed
r = run_bed("numba", {n}, steps={steps}, settle_steps=50, workers={w})
print(json.dumps(r))
"""


def run(n: int, steps: int, workers: int, policy: str | None) -> dict:
    env = dict(os.environ)
    env.pop("OMP_WAIT_POLICY", None)
    if policy:
        env["OMP_WAIT_POLICY"] = policy
    out = subprocess.run([sys.executable, "-c", CHILD.format(n=n, steps=steps, w=workers)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=50000)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json")
    a = ap.parse_args()
    rows = []
    print(f"{'policy':>8s} {'load':>10s} {'threads':>7s} {'M p-steps/s':>11s} {'speed-up':>8s}", flush=True)
    for busy in (False, True):
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
        try:
            for policy in (None, "PASSIVE", "ACTIVE"):
                one = None
                for w in (1, a.threads):
                    r = run(a.particles, a.steps, w, policy)
                    r.update(policy=policy or "default", load="1 core busy" if busy else "idle")
                    one = one or r["particle_steps_per_s"]
                    r["speedup"] = r["particle_steps_per_s"] / one
                    rows.append(r)
                    print(f"{r['policy']:>8s} {r['load']:>10s} {w:7d} {r['particle_steps_per_s'] / 1e6:11.2f} "
                          f"{r['speedup']:8.2f}", flush=True)
        finally:
            if hog:
                hog.kill()
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
