"""Where a numba neighbour rebuild's time goes (docs/speed/end_to_end.md).

Wraps the pieces of ``NumbaNeighbours.build`` — ``build_pairs``, ``build_wall_rows``,
``row_keys``, ``carry_history``, ``build_csr``, ``row_constants`` — in timers (the functions
themselves are not changed, so the run is the same) and runs one experiment of
``refdem speed-e2e`` on numba at one thread, every phase capped at ``MAX_TIME`` seconds:

    python scripts/numba_rebuild_parts.py funnel 1.5
    python scripts/numba_rebuild_parts.py drum 1.0

Prints the driver's time split and each piece's total, calls and time per call.
"""
from __future__ import annotations

import argparse
import collections
import time

import refdem
from refdem.app import speed_e2e


def timed(name, f, acc, calls):
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            acc[name] += time.perf_counter() - t
            calls[name] += 1
    return wrapper


def main(argv=None) -> int:
    from refdem_numba import loop as L

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("experiment", choices=speed_e2e.EXPERIMENTS)
    p.add_argument("max_time", type=float, help="cap on every phase, s of simulated time")
    p.add_argument("--particle-diameter", type=float, default=0.006, help="m (default 0.006)")
    a = p.parse_args(argv)
    acc, calls = collections.defaultdict(float), collections.Counter()
    for name in ("build_wall_rows", "row_keys", "build_csr"):   # called as L.<name> by the build
        setattr(L, name, timed(name, getattr(L, name), acc, calls))
    for kernels in (L.PARALLEL, L.SERIAL):                       # called as k.<name>
        for name in ("build_pairs", "carry_history", "row_constants"):
            setattr(kernels, name, timed(name, getattr(kernels, name), acc, calls))
    ex, condition = speed_e2e.make_experiment(a.experiment, a.particle_diameter)
    be = refdem.get_backend("numba")
    be.set_workers(1)
    res = be.run(speed_e2e._simulation(ex, be, 1, a.max_time), seed=1)
    split, builds = res.info["time_split_s"], res.info["neighbour_builds"]
    print(f"{a.experiment} ({condition}), every phase capped at {a.max_time:g} s: {res.steps} steps, "
          f"{builds} builds, {len(res.final['x'])} particles")
    print("time split (s):", {k: round(v, 2) for k, v in split.items()})
    for name in acc:
        print(f"  {name:16s} {acc[name]:7.2f} s over {calls[name]} calls, {1e3 * acc[name] / calls[name]:.3f} ms a call")
    print(f"  rebuild          {split['rebuild']:7.2f} s, {1e3 * split['rebuild'] / builds:.3f} ms a build; "
          f"forces {1e3 * split['forces'] / res.steps:.3f} ms a step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
