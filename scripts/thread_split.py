"""Where the numba step's time goes at one and at two threads (issue 12 item 2).

    python scripts/thread_split.py 50000 200      # the bench bed, 50,000 spheres, 200 timed steps

The bed is settled first (refdem.app.bench.settled_bed_simulation); then the same run at 1, 2,
1 and 2 threads, each printing the run driver's time split (``info["time_split_s"]``) and the
force pass, the per-particle gather (threads) or finish (one thread) and the kick + drift,
each timed around its compiled call inside the run.  The kernels are wrapped, not changed, so
the runs are the ones the bench makes.  The machine should be idle.
"""
from __future__ import annotations

import argparse
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("particles", type=int, nargs="?", default=50000)
    ap.add_argument("steps", type=int, nargs="?", default=200)
    a = ap.parse_args(argv)

    import refdem_numba.backend as nb
    import refdem_numba.loop as L
    from refdem.app.bench import settled_bed_simulation

    acc: dict[str, float] = {}

    def timed(name, f):
        def g(*args):
            t = time.perf_counter()
            r = f(*args)
            acc[name] = acc.get(name, 0.0) + time.perf_counter() - t
            return r
        return g

    specialised = nb.specialised

    def timed_specialised(*args):
        f, dt = specialised(*args)
        return timed("force_pass", f), dt

    nb.specialised = timed_specialised          # the backend calls it by its module name
    for name in ("gather_and_kick", "finish_and_kick", "kick_drift"):
        if hasattr(L.PARALLEL, name):
            setattr(L.PARALLEL, name, timed(name, getattr(L.PARALLEL, name)))
    sim = settled_bed_simulation("numba", a.particles, steps=a.steps)
    for threads in (1, 2, 1, 2):
        acc.clear()
        t0 = time.perf_counter()
        res = nb.NumbaBackend(workers=threads).run(sim, seed=0, progress=False)
        wall = time.perf_counter() - t0
        split = ", ".join(f"{k} {v:.2f}" for k, v in res.info["time_split_s"].items() if v > 0.005)
        alone = ", ".join(f"{k} {v:.2f}" for k, v in acc.items())
        print(f"threads {threads}: wall {wall:.2f} s, {a.particles * a.steps / wall / 1e6:.2f} M "
              f"particle-steps/s; split: {split} | timed alone: {alone}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
