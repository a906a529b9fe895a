"""A cheap stand-in experiment for the campaign tests (registered only when tests import it).

``Parabola`` follows the experiment contract (frozen dataclass, to_dict/from_dict, key, run ->
Observables) without running DEM: y = a (x - b)² with seed noise.  ``sleep`` makes a run take
time (to stop or kill it midway), ``fail`` makes it raise, ``exit_code`` kills its process, and ``log`` (not in the key: it only
records) names a file where each run appends ``start|end <key> <pid>``, so that tests can count
how often each run was computed.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from refdem.experiments import EXPERIMENTS, Experiment, register_experiment
from refdem.observables import Observables


@dataclass(frozen=True)
class Parabola(Experiment):
    a: float = 1.0
    b: float = 0.0
    x: float = 0.0
    noise: float = 0.0
    sleep: float = 0.0
    fail: bool = False
    exit_code: int = 0
    log: str = ""

    NOT_IN_KEY = ("log",)
    UNITS = {"y": "m", "y_noisy": "m"}

    def _log(self, what: str, key: str) -> None:
        if self.log:
            with open(self.log, "a") as fh:
                fh.write(f"{what} {key} {os.getpid()}\n")

    def run(self, backend="numpy", seed: int = 0, progress=None) -> Observables:
        key = self.key(backend, seed)
        self._log("start", key)
        t0 = time.perf_counter()
        if self.sleep:
            time.sleep(self.sleep)
        if self.exit_code:  # the process dies under the run (a segfault, the OOM killer)
            os._exit(self.exit_code)
        if self.fail:
            raise RuntimeError(f"Parabola asked to fail at x = {self.x}")
        y = self.a * (self.x - self.b) ** 2
        noisy = y + self.noise * np.random.default_rng(seed).standard_normal()
        self._log("end", key)
        return Observables({"y": y, "y_noisy": float(noisy)}, self.UNITS,
                           info={"backend": "none", "seed": seed,
                                 "wall_time": time.perf_counter() - t0})


if "Parabola" not in EXPERIMENTS:
    register_experiment(Parabola)
