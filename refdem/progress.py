"""Progress display for long runs: simulated time, particles, kinetic energy, speed."""
from __future__ import annotations

import sys
import time


class Progress:
    """Prints one line at most every ``interval`` seconds of wall time (to stderr).

    ``Progress.make(True, t_end)`` for the default printer, ``Progress.make(callable, t_end)``
    to receive ``callable(t, n_particles, kinetic_energy)`` instead, ``None``/``False`` for none.
    """

    def __init__(self, t_end: float, interval: float = 2.0, stream=None, callback=None) -> None:
        self.t_end = t_end
        self.interval = interval
        self.stream = stream or sys.stderr
        self.callback = callback
        self.t0 = time.perf_counter()
        self.last = -1e9

    @classmethod
    def make(cls, spec, t_end: float):
        if not spec:
            return None
        if isinstance(spec, Progress):
            return spec
        if callable(spec):
            return cls(t_end, interval=0.0, callback=spec)
        return cls(t_end)

    def update(self, t: float, n: int, ke: float, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < self.interval:
            return
        self.last = now
        if self.callback is not None:
            self.callback(t, n, ke)
            return
        frac = min(t / self.t_end, 1.0) if self.t_end else 0.0
        print(f"  t = {t:9.4f} s ({frac:5.1%} of {self.t_end:g} s)  particles = {n:7d}  "
              f"kinetic energy = {ke:10.4e} J  wall = {now - self.t0:7.1f} s",
              file=self.stream, flush=True)

    def finish(self, t: float, n: int, ke: float) -> None:
        self.update(t, n, ke, force=True)
