"""The wall-candidate scan of a numba rebuild, with and without its bounding-box test.

Captures the arguments of ``refdem_numba.loop.build_wall_rows`` at every rebuild of one
``refdem speed-e2e`` experiment on numba (one thread, every phase capped at ``MAX_TIME`` s of
simulated time), then times the scan on those states both ways — the full distance to every
wall for every sphere (``prefilter=False``) and with the bounding-box test first — alternately,
the best of ``--repeat`` for each state, and checks that both give the same candidates:

    python scripts/bench_wall_rows.py drum 1.0
    python scripts/bench_wall_rows.py funnel 1.5
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import refdem
from refdem.app import speed_e2e


def main(argv=None) -> int:
    from refdem_numba import loop as L

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("experiment", choices=speed_e2e.EXPERIMENTS)
    p.add_argument("max_time", type=float, help="cap on every phase, s of simulated time")
    p.add_argument("--particle-diameter", type=float, default=0.006, help="m (default 0.006)")
    p.add_argument("--states", type=int, default=20, help="rebuild states timed, spread over the run")
    p.add_argument("--repeat", type=int, default=30, help="timings per state and form (the best counts)")
    a = p.parse_args(argv)
    seen, scan = [], L.build_wall_rows

    def capture(x, radius, wkind, wpar, skin, t, prefilter=True):
        seen.append((x.copy(), radius.copy(), wkind.copy(), wpar.copy(), skin, t))
        return scan(x, radius, wkind, wpar, skin, t, prefilter)

    L.build_wall_rows = capture
    ex, condition = speed_e2e.make_experiment(a.experiment, a.particle_diameter)
    be = refdem.get_backend("numba")
    be.set_workers(1)
    res = be.run(speed_e2e._simulation(ex, be, 1, a.max_time), seed=1)
    L.build_wall_rows = scan
    pick = [seen[i] for i in np.linspace(0, len(seen) - 1, min(a.states, len(seen))).astype(int)]
    best = {True: [], False: []}
    for args in pick:
        assert all(np.array_equal(u, v) for u, v in zip(scan(*args, True), scan(*args, False)))
        times = {True: np.inf, False: np.inf}
        for _ in range(a.repeat):
            for form in (False, True):
                t0 = time.perf_counter()
                scan(*args, form)
                times[form] = min(times[form], time.perf_counter() - t0)
        for form in times:
            best[form].append(times[form])
    full, pre = 1e3 * np.median(best[False]), 1e3 * np.median(best[True])
    print(f"{a.experiment} ({condition}): {len(seen)} rebuilds in {res.steps} steps, {len(pick)} states timed, "
          f"{len(res.final['x'])} particles at the end, walls per state: {sorted({len(s[2]) for s in pick})}")
    print(f"wall-candidate scan, median over the states of the best of {a.repeat}: "
          f"full test {full:.3f} ms, with the bounding-box test {pre:.3f} ms ({full / pre:.2f}x); "
          f"both give the same candidates")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
