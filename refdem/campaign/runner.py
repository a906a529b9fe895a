"""The coordinator: register a campaign's runs in the store, compute those not done, record each.

Whatever the executor, the loop is the same: keep every slot busy with a pending run (marked
``running`` with this process as owner), record each outcome in one transaction as it arrives
(``done``, ``failed``, or back to ``pending`` when its worker died), and on SIGINT/SIGTERM stop
the workers and return the runs in flight to ``pending``.  Runs already done — in this campaign
or any other in the same store — are never computed again; failed runs only with
``retry_failed``.  The runs start longest first, by the run times the store already holds
(:mod:`.schedule`), so that a batch's long runs do not come last and hold it up.
"""
from __future__ import annotations

import hashlib
import json
import signal
import time
from dataclasses import dataclass

from refdem.campaign.errors import CampaignStopped
from refdem.campaign.executors import Executor, check_executor, make_executor
from refdem.campaign.progress import CampaignProgress, StopRequest
from refdem.campaign.schedule import ORDERS, longest_first, run_times
from refdem.campaign.spec import Spec
from refdem.campaign.store import RunStore, this_owner
from refdem.campaign.task import Task

#: a run whose worker died this many times is marked failed (it probably kills its worker)
MAX_CRASHES = 3


@dataclass
class CampaignReport:
    name: str
    runs: int            # distinct runs of the campaign
    computed: int        # runs completed in this call
    failed: int          # runs that failed in this call
    skipped_done: int    # already in the store
    skipped_failed: int  # failed earlier, not retried
    stopped_by: str | None
    overhead: dict       # seconds spent in the coordinator (not in runs), see below

    def __str__(self) -> str:
        s = (f"campaign {self.name!r}: {self.runs} runs; computed {self.computed}, failed "
             f"{self.failed}, already done {self.skipped_done}")
        if self.skipped_failed:
            s += f", {self.skipped_failed} failed earlier (not retried; --retry-failed)"
        if self.stopped_by:
            s += f"; stopped by {self.stopped_by} (the rest are pending: run it again to resume)"
        return s


def _unique(tasks):
    seen, out = set(), []
    for t in tasks:
        if t.key not in seen:
            seen.add(t.key)
            out.append(t)
    return out


def batch_identity(name: str) -> tuple[str, str]:
    """(spec text, spec sha256) recorded for a batch of tasks run under campaign ``name`` without
    a spec: one identity per name, so that later batches under that name add their runs to it
    (a prediction's runs accumulate), while a TOML campaign of the same name is refused."""
    text = json.dumps({"kind": "tasks", "name": name})
    return text, hashlib.sha256(text.encode()).hexdigest()


def run_campaign(spec: Spec, store: RunStore, executor: Executor | str = "processes", *,
                 workers: int | None = None, scheduler: str | None = None,
                 retry_failed: bool = False, progress: bool = True, stream=None,
                 spec_text: str = "", order: str = "longest-first") -> CampaignReport:
    """Compute the runs of ``spec`` that ``store`` does not hold yet and record them there."""
    if not isinstance(executor, Executor):
        check_executor(executor, workers, scheduler)
    return run_tasks(spec.tasks(), store, executor, name=spec.name, workers=workers,
                     scheduler=scheduler, retry_failed=retry_failed, progress=progress,
                     stream=stream, order=order,
                     spec_text=spec_text or json.dumps(spec.canonical(), indent=1),
                     spec_sha256=spec.sha256())


def run_tasks(tasks, store: RunStore, executor: Executor | str = "processes", *, name: str,
              workers: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, progress: bool = True, stream=None,
              spec_text: str | None = None, spec_sha256: str | None = None,
              order: str = "longest-first") -> CampaignReport:
    """Compute the :class:`~refdem.campaign.task.Task` s that ``store`` does not hold yet and
    record them there, under campaign ``name``.

    The tasks may be of any experiments, backends and seeds (one batch of a prediction mixes the
    funnel, the lifted cylinder and the drum).  Tasks with equal keys are one run; runs already
    ``done`` in the store (of any campaign) are not computed again, ``failed`` ones only with
    ``retry_failed``.  ``spec_text``/``spec_sha256`` identify the campaign when it comes from a
    spec (:func:`run_campaign`); without them the campaign is an open batch that later calls
    with the same ``name`` extend (:func:`batch_identity`).  ``order``: ``"longest-first"``
    (the default; :mod:`refdem.campaign.schedule`) or ``"given"`` (the tasks' own order).
    """
    t_setup = time.perf_counter()
    tasks = list(tasks)
    for t in tasks:
        if not isinstance(t, Task):
            raise TypeError(f"run_tasks takes refdem.campaign.Task objects, got {type(t).__name__}")
    if not isinstance(name, str) or not name:
        raise ValueError(f"run_tasks needs a campaign name (a non-empty string), got {name!r}")
    if order not in ORDERS:
        raise ValueError(f"unknown order {order!r}; valid: {list(ORDERS)}")
    if not isinstance(executor, Executor):
        check_executor(executor, workers, scheduler)
    if spec_sha256 is None:
        text, spec_sha256 = batch_identity(name)
        spec_text = spec_text or text
    store.check_campaign(name, spec_sha256)  # before any row is written
    store.add_runs({"key": t.key, "arguments": t.arguments, "modules": t.modules,
                    "backend": t.backend, "seed": t.seed, "save_state": t.save_state} for t in tasks)
    store.register_campaign(name, spec_text, spec_sha256, [(t.key, t.point) for t in tasks])
    store.reset_stale()
    unique = _unique(tasks)
    states = store.states(t.key for t in unique)
    wanted = {"pending"} | ({"failed"} if retry_failed else set())
    todo = [t for t in unique if states[t.key] in wanted]
    done0 = sum(states[t.key] == "done" for t in unique)
    failed0 = sum(states[t.key] == "failed" for t in unique)
    setup = time.perf_counter() - t_setup
    report = CampaignReport(name, len(unique), 0, 0, done0,
                            0 if retry_failed else failed0, None, {})
    bar = CampaignProgress(name, len(unique), done=done0,
                           failed=0 if retry_failed else failed0, stream=stream, enabled=progress)
    if not todo:
        bar.finish()
        report.overhead = {"setup_s": setup, "per_run_s": 0.0, "runs": 0}
        return report

    times = run_times(store)
    if order == "longest-first" and len(todo) > 1:
        todo = longest_first(todo, times)
    owner = this_owner()
    stop = StopRequest()
    in_flight: dict[str, object] = {}
    queue = list(reversed(todo))
    t_loop = time.perf_counter()
    run_time = 0.0       # seconds the runs themselves took (their provenance wall time)
    def record(outcomes) -> None:
        """Write each outcome in its own transaction as it arrives."""
        nonlocal run_time
        for o in outcomes:
            t = in_flight.pop(o["key"])
            if o.get("crashed"):
                if store.crashed(t.key, o["error"], MAX_CRASHES):
                    report.failed += 1
                    bar.failed += 1
                else:
                    queue.append(t)   # computed again (its worker died, not the run)
            elif o["ok"]:
                store.complete(t.key, o["observables"], o["provenance"], o.get("arrays"))
                run_time += o["provenance"]["wall_time"]
                times.add(t.backend, t.arguments, o["provenance"]["wall_time"])
                report.computed += 1
                bar.done += 1
            else:
                store.fail(t.key, o["error"], o["traceback"], o["provenance"])
                run_time += o["provenance"]["wall_time"]
                report.failed += 1
                bar.failed += 1

    owned = not isinstance(executor, Executor)
    ex = make_executor(executor, workers, scheduler) if owned else executor
    with stop.installed():
        try:
            while (queue or in_flight) and not stop:
                batch = []
                while queue and len(in_flight) + len(batch) < ex.slots and not stop:
                    batch.append(queue.pop())
                if batch:
                    store.claim([t.key for t in batch], owner)
                    for t in batch:
                        ex.submit(t)
                        in_flight[t.key] = t
                    bar.running = len(in_flight)
                stop.interruptible = ex.name == "serial"
                try:
                    outcomes = ex.wait(timeout=0.5)
                finally:
                    stop.interruptible = False
                record(outcomes)
                bar.running = len(in_flight)
                bar.update()
            if stop and in_flight and ex.name != "serial":
                record(ex.wait(timeout=0))  # runs that finished as the signal came are kept
        except CampaignStopped:
            pass
        finally:
            if owned:
                ex.shutdown()
            store.release(list(in_flight))
            bar.running = 0
            bar.finish()
    loop = time.perf_counter() - t_loop
    report.stopped_by = None if stop.signal is None else signal.Signals(stop.signal).name
    n = report.computed + report.failed
    slots = getattr(ex, "slots", 1)
    report.overhead = {
        "setup_s": setup, "runs": n, "workers": slots,
        # wall time of the loop beyond what the runs needed, per run: dispatch, pipes/pickling,
        # store transactions, worker start-up (for serial this is exact; in parallel it is the
        # loss of throughput against perfectly packed workers)
        "per_run_s": (loop * slots - run_time) / n if n else 0.0,
    }
    return report
