#!/usr/bin/env python
"""Time per step and peak memory of the numba backend from 10⁴ to 10⁶ particles (issue 12 item 5).

Each size runs in a fresh process on the bench's dense FCC bed (refdem/app/bench.py).
Memory: the process's first run (``--steps`` steps of the bed as built, whose contacts are
loaded from the start); per particle = (peak resident size during that run − the resident
size just before it) / N (Linux: the peak is reset through /proc/self/clear_refs and read
as VmHWM).  That counts every array numba or NumPy allocated for the run (particles, Verlet
rows, history, the cell list, the build's temporaries) and nothing of the interpreter or the
input bed; it must be the first run, since freed memory stays with the allocator.
Time: the bed settled for ``--settle`` untimed steps, then ``--steps`` steps timed (the
bench's protocol).

    .venv/bin/python scripts/bench_scaling.py --particles 10000,100000,1000000 --json out/scaling.json
"""
from __future__ import annotations

import argparse
import gc
import json
import subprocess
import sys
import time


def one(n: int, steps: int, settle: int, threads: int) -> dict:
    import numba

    numba.set_num_threads(threads)
    from refdem.app.bench import bed_simulation, settled_bed_simulation
    from refdem.backend import get_backend
    from refdem_numba.backend import _warm_up

    be = get_backend("numba")
    _warm_up()
    # memory: the first run in this process, on the bed as built (its contacts are loaded
    # from the first step: the lattice overlaps 0.05 % of R), so no freed memory is reused
    sim = bed_simulation(n, steps=steps, model=type(be).native_model(rolling="cdt"))
    gc.collect()
    with open("/proc/self/clear_refs", "w") as f:   # reset the peak (VmHWM) to the current size
        f.write("5")
    base = _status_kb("VmRSS") * 1024               # the input bed is already in memory
    first = be.run(sim, seed=0)
    peak = _status_kb("VmHWM") * 1024
    del first
    # time: the bed settled for ``settle`` untimed steps (the bench's protocol), then timed
    t0 = time.perf_counter()
    sim = settled_bed_simulation(be, n, steps=steps, settle_steps=settle)
    t_settle = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = be.run(sim, seed=0)
    wall = time.perf_counter() - t0
    return {"particles": n, "threads": threads, "steps": res.steps, "wall_s": wall, "settle_s": t_settle,
            "s_per_step": wall / res.steps, "us_per_particle_step": wall / res.steps / n * 1e6,
            "particle_steps_per_s": n * res.steps / wall, "peak_rss_bytes": peak, "base_rss_bytes": base,
            "bytes_per_particle": (peak - base) / n, "contacts_per_particle": res.info["contacts"] / n,
            "neighbour_builds": res.info["neighbour_builds"], "reorders": res.info.get("reorders")}


def _status_kb(field: str) -> int:
    """A field of /proc/self/status in kB (VmRSS: resident now; VmHWM: peak since the reset)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"{field} not in /proc/self/status (Linux only)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", default="10000,100000,1000000")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--settle", type=int, default=50)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)   # the child process
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.one, a.steps, a.settle, a.threads)))
        return
    rows = []
    print(f"{'particles':>10s} {'threads':>7s} {'s/step':>8s} {'µs/particle-step':>17s} {'M p-steps/s':>11s} "
          f"{'peak MB':>8s} {'bytes/particle':>14s}", flush=True)
    for n in (int(v) for v in a.particles.split(",")):
        out = subprocess.run([sys.executable, __file__, "--one", str(n), "--steps", str(a.steps),
                              "--settle", str(a.settle), "--threads", str(a.threads)],
                             capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"{n:10d} {r['threads']:7d} {r['s_per_step']:8.4f} {r['us_per_particle_step']:17.3f} "
              f"{r['particle_steps_per_s'] / 1e6:11.2f} {r['peak_rss_bytes'] / 1e6:8.0f} {r['bytes_per_particle']:14.0f}",
              flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
