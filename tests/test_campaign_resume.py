"""Stopping and resuming: a worker killed mid-run, the coordinator stopped by SIGTERM mid-campaign,
then a resume — every run is computed exactly once and none is lost (issue 10 items 3, 8)."""
from __future__ import annotations

import collections
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import campaign_standin  # noqa: F401 - registers Parabola here too
from refdem.campaign import RunStore, Spec, run_campaign

N_RUNS = 12
SLEEP = 0.6  # s per run: long enough to kill a worker or stop the coordinator midway


def _spec_text(log: Path) -> str:
    return f"""
name = "resume"
experiment = "Parabola"
backend = "numpy"
modules = ["campaign_standin"]
seeds = {N_RUNS // 3}
[fixed]
a = 1.0
sleep = {SLEEP}
log = "{log}"
[factors]
x = [0.0, 1.0, 2.0]
"""


def _log(log: Path) -> list[tuple[str, str, int]]:
    if not log.exists():
        return []
    return [(w, k, int(p)) for w, k, p in (line.split() for line in log.read_text().splitlines())]


def _wait_for(cond, timeout: float, what: str):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def test_killed_worker_and_sigterm_then_resume(tmp_path):
    log, store_path, spec_path = tmp_path / "runs.log", tmp_path / "runs.sqlite", tmp_path / "c.toml"
    spec_path.write_text(_spec_text(log))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), *sys.path])}
    coord = subprocess.Popen([sys.executable, "-m", "refdem.app.campaign_cli", "run", str(spec_path),
                              "--store", str(store_path), "--workers", "2", "--quiet"],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # kill the worker of the first run that starts, while it runs
        first = _wait_for(lambda: next((e for e in _log(log) if e[0] == "start"), None), 120,
                          "the first run to start")
        os.kill(first[2], signal.SIGKILL)
        # then stop the coordinator while runs are in flight
        _wait_for(lambda: sum(e[0] == "end" for e in _log(log)) >= 4, 120, "four runs to finish")
        coord.send_signal(signal.SIGTERM)
        ended = {k for w, k, _ in _log(log) if w == "end"}
        out, _ = coord.communicate(timeout=60)
    finally:
        if coord.poll() is None:
            coord.kill()
    assert coord.returncode == 143, out          # stopped by SIGTERM, cleanly
    assert "stopped by SIGTERM" in out, out

    with RunStore(store_path) as store:
        counts = store.counts("resume")
        done_before = {r["key"] for r in store.rows("resume", state="done")}
        killed = store.get(first[1])
    assert counts["running"] == 0 and counts["failed"] == 0, counts   # in-flight runs went back
    assert counts["pending"] == N_RUNS - counts["done"], counts
    # finished runs were kept (a run whose result was still in its worker's pipe when the
    # signal came may be among the pending: it had not been recorded, so it is not "done")
    assert done_before <= {k for w, k, _ in _log(log) if w == "end"}
    assert len(done_before) >= len(ended) - 2 >= 2, (done_before, ended)
    # the killed worker's run was not lost: computed again (done) or waiting (pending)
    assert killed["crashes"] == 1 and killed["state"] in ("done", "pending")
    n_lines = len(_log(log))

    with RunStore(store_path) as store:  # resume in this process
        rep = run_campaign(Spec.load(spec_path), store, "processes", workers=2, progress=False,
                           spec_text=spec_path.read_text())
        assert (rep.computed, rep.failed, rep.skipped_done) == (N_RUNS - counts["done"], 0, counts["done"])
        assert store.counts("resume") == {"pending": 0, "running": 0, "done": N_RUNS, "failed": 0}
        results = store.results("resume")
    assert len(results) == N_RUNS and results["key"].is_unique

    resumed = _log(log)[n_lines:]
    started_again = {k for w, k, _ in resumed if w == "start"}
    assert not started_again & done_before          # no finished run was computed again
    ends = collections.Counter(k for w, k, _ in resumed if w == "end")
    assert set(ends) == set(results["key"]) - done_before and set(ends.values()) == {1}


def test_a_run_that_kills_its_worker_every_time_fails_after_three_tries(tmp_path):
    d = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"],
         "factors": {"exit_code": [0, 3]}}
    with RunStore(tmp_path / "runs.sqlite") as store:
        rep = run_campaign(Spec.from_dict(d, "crash"), store, "processes", workers=1, progress=False)
        assert (rep.computed, rep.failed) == (1, 1)
        (bad,) = store.rows("crash", state="failed")
    assert bad["arguments"]["exit_code"] == 3 and bad["crashes"] == 3
    assert "died during the run (exit code 3)" in bad["error"] and "not retried" in bad["error"]


def test_ctrl_c_in_the_serial_executor_returns_the_run_to_pending(tmp_path):
    import threading

    log = tmp_path / "runs.log"
    d = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"],
         "fixed": {"sleep": 0.4, "log": str(log)}, "factors": {"x": [0.0, 1.0, 2.0, 3.0]}}

    def interrupt_second_run():  # Ctrl-C while the second run is computing
        _wait_for(lambda: sum(e[0] == "start" for e in _log(log)) >= 2, 60, "the second run")
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Thread(target=interrupt_second_run, daemon=True)
    with RunStore(tmp_path / "runs.sqlite") as store:
        timer.start()
        rep = run_campaign(Spec.from_dict(d, "s"), store, "serial", progress=False)
        timer.join()
        assert rep.stopped_by == "SIGINT"
        counts = store.counts("s")
        assert counts["running"] == 0 and counts["done"] == rep.computed >= 1
        assert counts["pending"] == 4 - rep.computed
        assert run_campaign(Spec.from_dict(d, "s"), store, "serial", progress=False).computed == counts["pending"]
        assert store.counts("s")["done"] == 4


def test_a_script_without_a_main_guard_is_told_so_and_its_runs_stay_pending(tmp_path):
    # with the spawn start method every worker imports the driver script again as its
    # __main__; a script that starts the campaign at import kills each worker before it can
    # take a run.  That is the script's fault, not the runs': they must stay pending (before,
    # they were marked failed after three "crashes" and never computed again)
    script = tmp_path / "driver.py"
    tests_dir = Path(__file__).resolve().parent
    script.write_text(f"""
import sys
sys.path.insert(0, {str(tests_dir)!r})
import campaign_standin
from refdem.campaign import RunStore, Spec, run_campaign
d = {{"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"],
     "factors": {{"x": [0.0, 1.0, 2.0]}}}}
with RunStore({str(tmp_path / "runs.sqlite")!r}) as store:
    run_campaign(Spec.from_dict(d, "noguard"), store, "processes", workers=2, progress=False)
""")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0
    assert "WorkerStartError" in out.stderr and 'if __name__ == "__main__":' in out.stderr
    with RunStore(tmp_path / "runs.sqlite") as store:
        counts = store.counts("noguard")
    assert counts["pending"] == 3 and counts["failed"] == 0 and counts["running"] == 0
