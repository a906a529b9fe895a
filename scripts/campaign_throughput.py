"""Campaign throughput (issue 10 item 9): funnel runs per hour, and the layer's own cost per run.

Two measurements, each with its own sub-command:

* ``overhead`` — the campaign layer's own cost per run, on the test suite's stand-in
  (``tests/campaign_standin.py``: a run that only sleeps ``--sleep`` s), for the serial,
  processes and Dask executors: (loop wall time × workers − Σ run wall times) / runs on warm
  workers, by :func:`campaign_overhead.measure` (``scripts/campaign_overhead.py``), which
  this script reuses.  Cheap: seconds.
* ``funnel`` — DEM funnel runs per hour at each ``--sizes-mm`` through each ``--executors``
  with ``--workers`` workers: a fresh store per executor, one warm-up campaign of one cheap
  funnel run per worker (starts the workers, loads numba's compiled kernels), then ``--runs``
  funnel runs at the paper's optimum (distinct seeds); reports runs per hour, the mean wall time
  of one run, the packing efficiency Σ run wall / (elapsed × workers) and the unused worker
  time per run (elapsed × workers − Σ run wall, per run: with a few runs this is mostly the
  batch's tail, one worker idle while the other finishes; the layer's own cost is what
  ``overhead`` measures).  Expensive: at 10 mm a run is ~20 s on one core, at 6 mm ~25–40 s.

    PYTHONPATH=.:doe:tests:backends/refdem_numba python scripts/campaign_throughput.py overhead --runs 200
    PYTHONPATH=.:doe:tests:backends/refdem_numba python scripts/campaign_throughput.py funnel \\
        --sizes-mm 10,6 --runs 8 --workers 2 --executors processes,dask --json out/throughput.json
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[0] / "tests"))

from refdem.campaign import RunStore, Spec, make_executor, run_campaign  # noqa: E402

#: a funnel pour that ends in seconds (12 mm, a degenerate pile): warms a worker up
WARM_UP_DIAMETER = 0.012


def _funnel_spec(name: str, d: float, seeds, backend: str) -> Spec:
    return Spec.from_dict({"experiment": "FunnelRepose", "backend": backend, "seeds": list(seeds),
                           "fixed": {"particle_diameter": d}}, name)


def funnel(executor: str, workers: int, d_mm: float, runs: int, backend: str) -> dict:
    """Runs per hour of the funnel test at ``d_mm`` through ``executor``."""
    with tempfile.TemporaryDirectory() as tmp, RunStore(Path(tmp) / "runs.sqlite") as store, \
            make_executor(executor, workers) as ex:
        t0 = time.perf_counter()
        run_campaign(_funnel_spec("warm-up", WARM_UP_DIAMETER, range(10**6, 10**6 + ex.slots), backend),
                     store, ex, progress=False)
        warm = time.perf_counter() - t0
        t0 = time.perf_counter()
        rep = run_campaign(_funnel_spec(f"funnel-{d_mm:g}mm", d_mm / 1e3, range(1, runs + 1), backend),
                           store, ex, progress=False)
        elapsed = time.perf_counter() - t0
        df = store.results(f"funnel-{d_mm:g}mm")
    if rep.computed != runs:
        raise RuntimeError(f"{rep}")
    run_wall = float(df["wall_time"].sum())
    return {"executor": executor, "workers": ex.slots, "size_mm": d_mm, "runs": runs, "backend": backend,
            "warm_up_s": warm, "elapsed_s": elapsed, "runs_per_hour": 3600.0 * runs / elapsed,
            "mean_run_s": run_wall / runs, "efficiency": run_wall / (elapsed * ex.slots),
            "overhead_per_run_ms": 1e3 * rep.overhead["per_run_s"],
            "mean_angle_deg": float(df["angle_height_deg"].mean())}


def overhead(executors, runs: int, sleep: float, workers: int) -> list[dict]:
    from campaign_overhead import measure

    out = []
    for ex in executors:
        m = measure(ex, runs, sleep, None if ex == "serial" else workers)
        m["pct_of_20s_run"] = m["per_run_ms"] / 200.0
        out.append(m)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    o = sub.add_parser("overhead", help="the layer's own cost per run, on a stand-in (cheap)")
    o.add_argument("--runs", type=int, default=200)
    o.add_argument("--sleep", type=float, default=0.05, help="seconds each stand-in run takes")
    o.add_argument("--workers", type=int, default=2)
    o.add_argument("--executors", default="serial,processes,dask")
    f = sub.add_parser("funnel", help="funnel runs per hour (expensive)")
    f.add_argument("--sizes-mm", default="10,6")
    f.add_argument("--runs", type=int, default=8, help="timed runs per size and executor")
    f.add_argument("--workers", type=int, default=2)
    f.add_argument("--executors", default="processes,dask")
    f.add_argument("--backend", default="numba")
    for p in (o, f):
        p.add_argument("--json", default=None, help="write the records here too")
    args = ap.parse_args(argv)
    if args.what == "overhead":
        recs = overhead(args.executors.split(","), args.runs, args.sleep, args.workers)
        for m in recs:
            print(f"{m['executor']:>9} ({m['workers']} workers): start-up {m['startup_s']:.2f} s once; "
                  f"{m['runs']} runs of {args.sleep} s in {m['total_s']:.2f} s; overhead "
                  f"{m['per_run_ms']:.1f} ms per run = {m['pct_of_20s_run']:.3f} % of a 20 s run")
    else:
        recs = []
        for ex in args.executors.split(","):
            for d in (float(x) for x in args.sizes_mm.split(",")):
                m = funnel(ex, args.workers, d, args.runs, args.backend)
                recs.append(m)
                print(f"{ex:>9} ({m['workers']} workers), {d:g} mm: {m['runs_per_hour']:.0f} runs/h "
                      f"({m['runs']} runs in {m['elapsed_s']:.0f} s, one run {m['mean_run_s']:.1f} s, "
                      f"packing {100 * m['efficiency']:.0f} %, unused worker time {m['overhead_per_run_ms']:.0f} ms/run; "
                      f"warm-up {m['warm_up_s']:.0f} s once)", flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(recs, indent=1))


if __name__ == "__main__":
    main()
