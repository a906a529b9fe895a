"""Measure the campaign layer's own cost per run (issue 10 item 9: goal < 1 % of a 20 s run).

Runs N runs of the test suite's stand-in experiment (``tests/campaign_standin.py``: a run that
does nothing but sleep ``--sleep`` seconds) through the serial and the processes executors into
a fresh store, and prints the wall time beyond the runs' own time, per run:

* serial: (loop wall time - sum of the runs' wall times) / N — exact: everything the coordinator
  does for a run (claim, build the task, rebuild the experiment, check its key, run
  bookkeeping, provenance, the one durable transaction);
* processes (W workers): (loop wall time * W - sum of run wall times) / N — the throughput lost
  against perfectly packed workers, on warm workers; their start-up (processes started, refdem
  imported) is printed apart: it is paid once per campaign, not per run.

    PYTHONPATH=.:doe:tests python scripts/campaign_overhead.py --runs 200 --sleep 0.05
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import campaign_standin  # noqa: E402,F401 - registers Parabola
from refdem.campaign import RunStore, Spec, make_executor, run_campaign  # noqa: E402


def _spec(name: str, runs: int, sleep: float, first_seed: int = 0) -> Spec:
    return Spec.from_dict({"experiment": "Parabola", "backend": "numpy",
                           "modules": ["campaign_standin"],
                           "seeds": list(range(first_seed, first_seed + runs)),
                           "fixed": {"sleep": sleep}}, name)


def measure(executor: str, runs: int, sleep: float, workers: int | None) -> dict:
    """Start-up (a first campaign of one run per worker: worker processes start and import
    refdem) and the steady state (a second campaign on the same, warm workers)."""
    with tempfile.TemporaryDirectory() as d, RunStore(Path(d) / "runs.sqlite") as store, \
            make_executor(executor, workers) as ex:
        t0 = time.perf_counter()
        run_campaign(_spec("warm-up", ex.slots, 0.0, first_seed=10**6), store, ex, progress=False)
        startup = time.perf_counter() - t0
        t0 = time.perf_counter()
        rep = run_campaign(_spec(f"overhead-{executor}", runs, sleep), store, ex, progress=False)
        total = time.perf_counter() - t0
    assert rep.computed == runs, rep
    return {"executor": executor, "workers": rep.overhead["workers"], "runs": runs,
            "startup_s": startup, "total_s": total, "setup_s": rep.overhead["setup_s"],
            "per_run_ms": 1e3 * rep.overhead["per_run_s"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--sleep", type=float, default=0.05, help="seconds each stand-in run takes")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    for ex, w in (("serial", None), ("processes", args.workers)):
        m = measure(ex, args.runs, args.sleep, w)
        print(f"{m['executor']:>9} ({m['workers']} workers): start-up {m['startup_s']:.2f} s once; "
              f"{m['runs']} runs in {m['total_s']:.2f} s, setup {m['setup_s']:.2f} s, "
              f"overhead {m['per_run_ms']:.1f} ms per run "
              f"= {m['per_run_ms'] / 200:.3f} % of a 20 s run")


if __name__ == "__main__":
    main()
