"""Executors: where runs are computed.  One interface, three implementations.

The coordinator (:mod:`.runner`) is the same for all of them: it keeps at most ``slots`` runs
in flight, ``submit``s a task when a slot is free, and ``wait``s for outcomes.  An outcome is
the dict of :func:`.task.execute`, or ``{"key", "crashed": True, "error"}`` when the worker
process died under the run (killed, out of memory, a segfault in a backend).

* :class:`SerialExecutor` — in the coordinating process, one run at a time.
* :class:`ProcessExecutor` — the default: ``workers`` processes of this machine (default: the
  number of cores), one run each, every backend at one thread.  Each worker has its own pipe,
  so a worker that dies is known with the run it had; it is replaced.
* :class:`DaskExecutor` — a ``dask.distributed`` Client on a LocalCluster of ``workers``
  one-thread worker processes, or on a running scheduler (``scheduler="tcp://host:8786"``).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
from contextlib import contextmanager
from multiprocessing.connection import wait as mp_wait

from refdem.campaign.errors import SpecError
from refdem.campaign.task import ONE_THREAD_ENV, Task, execute

EXECUTORS = ("serial", "processes", "dask")


class Executor:
    name = "?"
    slots = 1

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()

    def submit(self, task: Task) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def wait(self, timeout: float | None) -> list[dict]:  # pragma: no cover - abstract
        """Outcomes of the runs that finished (possibly none when ``timeout`` passes)."""
        raise NotImplementedError

    def shutdown(self) -> None:
        """Stop every worker now; runs in flight are abandoned (the coordinator returns them to
        pending)."""


class SerialExecutor(Executor):
    """Runs each task in this process when :meth:`wait` is called (backends at their default
    thread count)."""

    name = "serial"

    def __init__(self) -> None:
        self.slots = 1
        self.queue: list[Task] = []

    def submit(self, task: Task) -> None:
        self.queue.append(Task(**{**task.__dict__, "one_thread": False}))

    def wait(self, timeout=None) -> list[dict]:
        return [execute(self.queue.pop(0))] if self.queue else []


@contextmanager
def _environment(extra: dict):
    """``os.environ`` with ``extra`` while child processes are started (a spawned child copies
    the parent's environment, before it imports anything)."""
    old = {k: os.environ.get(k) for k in extra}
    os.environ.update(extra)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


#: the first message of a worker that has started: a worker that dies before sending it died
#: while its process was being set up, not under a run
READY = "refdem-worker-ready"


class WorkerStartError(SpecError):
    """A worker process died before it could take a run (the runs are left pending)."""


def _worker_main(conn) -> None:
    """A worker process: say it is ready, then receive a task, send its outcome, until told to
    stop (None)."""
    # Ctrl-C reaches the whole process group: the coordinator handles it and stops the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn.send(READY)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(execute(task))


class _Worker:
    def __init__(self, ctx) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True,
                                name="refdem-campaign-worker")
        with _environment(ONE_THREAD_ENV):
            self.proc.start()
        child.close()
        self.task: Task | None = None
        self.ready = False


class ProcessExecutor(Executor):
    """``workers`` worker processes (default: ``os.cpu_count()``), started with ``spawn`` (safe
    with threaded libraries, the same on every platform)."""

    name = "processes"

    def __init__(self, workers: int | None = None) -> None:
        self.slots = int(workers or os.cpu_count() or 1)
        if self.slots < 1:
            raise SpecError(f"workers must be >= 1, got {workers}")
        self.ctx = mp.get_context("spawn")
        self.workers = [_Worker(self.ctx) for _ in range(self.slots)]

    def submit(self, task: Task) -> None:
        w = next(w for w in self.workers if w.task is None)
        w.task = task
        w.conn.send(task)

    def wait(self, timeout=None) -> list[dict]:
        busy = [w for w in self.workers if w.task is not None]
        if not busy:
            return []
        ready = set(mp_wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout))
        out = []
        for i, w in enumerate(self.workers):
            if w.task is None or (w.conn not in ready and w.proc.sentinel not in ready):
                continue
            try:
                while w.task is not None and w.conn.poll():
                    msg = w.conn.recv()
                    if msg == READY:
                        w.ready = True
                    else:
                        out.append(msg)
                        w.task = None
                if w.task is None or w.proc.sentinel not in ready:
                    continue
            except (EOFError, OSError):
                pass
            # the worker died (its pipe closed or its process ended)
            w.proc.join(timeout=5)
            if w.proc.is_alive():  # pragma: no cover - pipe broken, process hung
                w.proc.kill()
                w.proc.join()
            if not w.ready:
                # it died while it was being set up: the run never started, and would die the
                # same way on every worker (most often a driver script that starts runs at
                # import, which a spawned worker re-imports as its __main__)
                raise WorkerStartError(
                    f"a worker process died while starting (exit code {w.proc.exitcode}), before it "
                    "could take a run; the runs are left pending.  If you run refdem from a "
                    "script with the processes executor, put the script's work under "
                    "`if __name__ == \"__main__\":` (each worker process imports the script "
                    "again); otherwise see the worker's error above, or use executor='serial'")
            out.append({"key": w.task.key, "crashed": True,
                        "error": f"worker process {w.proc.pid} died during the run "
                                 f"(exit code {w.proc.exitcode})"})
            w.conn.close()
            self.workers[i] = _Worker(self.ctx)
        return out

    def shutdown(self) -> None:
        for w in self.workers:
            if w.task is None and w.proc.is_alive():
                try:
                    w.conn.send(None)
                except OSError:
                    pass
            else:
                w.proc.terminate()
        for w in self.workers:
            w.proc.join(timeout=5)
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()
            w.conn.close()
        self.workers = []


def dask_available() -> tuple[bool, str]:
    try:
        import dask.distributed  # noqa: F401
    except ImportError as e:
        return False, (f"dask.distributed is not installed ({e}); install refdem's extra: "
                       "pip install 'refdem[campaign]'")
    return True, ""


class DaskExecutor(Executor):
    """Runs on a ``dask.distributed`` cluster: a LocalCluster of ``workers`` processes with one
    thread each (default), or the scheduler at ``scheduler``.  Dask retries a run whose worker
    died (up to its ``allowed-failures``, then reports it, here as a crash)."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None) -> None:
        ok, why = dask_available()
        if not ok:
            raise SpecError(why)
        from dask.distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            self.client = Client(scheduler)
            n = sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values())
            self.slots = int(workers or max(n, 1))
        else:
            self.slots = int(workers or os.cpu_count() or 1)
            with _environment(ONE_THREAD_ENV):
                self.cluster = LocalCluster(n_workers=self.slots, threads_per_worker=1,
                                            processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
        self.futures = {}

    def submit(self, task: Task) -> None:
        fut = self.client.submit(execute, task, key=f"refdem-run-{task.key}-{os.getpid()}-{id(task)}",
                                 pure=False)
        self.futures[fut] = task

    def wait(self, timeout=None) -> list[dict]:
        from dask.distributed import wait as dask_wait
        from distributed.utils import TimeoutError as DaskTimeout

        if not self.futures:
            return []
        try:
            done, _ = dask_wait(list(self.futures), timeout=timeout, return_when="FIRST_COMPLETED")
        except (DaskTimeout, TimeoutError):
            return []
        out = []
        for fut in done:
            task = self.futures.pop(fut)
            if fut.status == "finished":
                out.append(fut.result())
            else:
                exc = fut.exception()
                out.append({"key": task.key, "crashed": True,
                            "error": f"dask could not compute the run: {type(exc).__name__}: {exc}"})
        return out

    def shutdown(self) -> None:
        try:
            if self.futures:
                self.client.cancel(list(self.futures))
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
        self.futures = {}


def check_executor(name: str, workers: int | None = None, scheduler: str | None = None) -> None:
    """Fail early (before any run) on an executor request that cannot work."""
    if name not in EXECUTORS:
        raise SpecError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SpecError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler and name != "dask":
        raise SpecError("--scheduler names a Dask scheduler; use it with --executor dask")
    if name == "serial" and workers not in (None, 1):
        raise SpecError("the serial executor runs one run at a time; drop --workers or use processes")
    if name == "dask":
        ok, why = dask_available()
        if not ok:
            raise SpecError(why)


def make_executor(name: str = "processes", workers: int | None = None,
                  scheduler: str | None = None) -> Executor:
    """The executor called ``name`` (one of :data:`EXECUTORS`)."""
    check_executor(name, workers, scheduler)
    if scheduler and name != "dask":
        raise SpecError("--scheduler names a Dask scheduler; use it with --executor dask")
    if name == "serial":
        if workers not in (None, 1):
            raise SpecError("the serial executor runs one run at a time; drop --workers or use processes")
        return SerialExecutor()
    if name == "processes":
        return ProcessExecutor(workers)
    if name == "dask":
        return DaskExecutor(workers, scheduler)
    raise SpecError(f"unknown executor {name!r}; choose one of {', '.join(EXECUTORS)}")
