"""Progress of a campaign (runs done/failed/running, ETA) and clean stopping on signals."""
from __future__ import annotations

import signal
import sys
import time
from contextlib import contextmanager


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


class CampaignProgress:
    """One status line on ``stream`` (stderr): ``done/total``, failed, running, elapsed and ETA.

    The ETA is the remaining runs times the observed time per completed run *of this session*
    (wall time between completions, so it already accounts for the number of workers).  On a
    terminal the line is redrawn in place; otherwise a line is printed at most every
    ``interval`` seconds and at the end.
    """

    def __init__(self, name: str, total: int, done: int = 0, failed: int = 0, stream=None,
                 interval: float | None = None, enabled: bool = True) -> None:
        self.name, self.total = name, total
        self.done0 = self.done = done
        self.failed = failed
        self.running = 0
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = interval if interval is not None else (0.5 if self.tty else 10.0)
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = -1e9

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.done0 + self.failed
        left = self.total - self.done - self.failed
        eta = f"ETA {_hms(left * elapsed / new)}" if new and left else ("ETA –" if left else "finished")
        return (f"[{self.name}] {self.done}/{self.total} done, {self.failed} failed, "
                f"{self.running} running, {_hms(elapsed)} elapsed, {eta}")

    def update(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < self.interval:
            return
        self.last = now
        if self.tty:
            print("\r" + self.line() + "\x1b[K", end="", file=self.stream, flush=True)
        else:
            print(self.line(), file=self.stream, flush=True)

    def finish(self) -> None:
        self.update(force=True)
        if self.enabled and self.tty:
            print(file=self.stream, flush=True)


class StopRequest:
    """Set by SIGINT (Ctrl-C) or SIGTERM: the coordinator stops dispatching, abandons the runs
    in flight (they return to pending) and returns.  A second signal is handled the same way
    (the stop is already under way; finished runs are in the store)."""

    def __init__(self) -> None:
        self.signal: int | None = None
        #: True only while a run executes in this very process (serial executor): then the
        #: handler raises CampaignStopped to abandon it; otherwise it only sets the flag
        self.interruptible = False

    def __bool__(self) -> bool:
        return self.signal is not None

    def _handler(self, signum, frame) -> None:
        self.signal = signum
        if self.interruptible:
            from refdem.campaign.errors import CampaignStopped

            raise CampaignStopped(signal.Signals(signum).name)

    @contextmanager
    def installed(self):
        """Handle SIGINT and SIGTERM while the block runs (main thread only; elsewhere no
        handler is installed)."""
        import threading

        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, h in old.items():
                signal.signal(s, h)
