"""The order in which a batch's runs start: the longest first.

A batch mixes runs of very different lengths — one prediction of the three-test data set holds
lifted-cylinder runs of 4 s and drum runs of 30 s (docs/diagnosis/dem_three_tests) — and the
batch is done when its *last* run is.  Started in the order they were asked for, the long runs
that happen to come last leave every other worker idle while they finish.  Starting the longest
first (Graham's LPT rule: R. L. Graham, "Bounds on multiprocessing timing anomalies", SIAM J.
Appl. Math. 17 (1969) 416–429, finishes within 4/3 of the best possible schedule) puts the
short runs at the end, where they fill the gaps.

A run's length is not known before it runs, so it is estimated from the store: the median run
time (provenance ``wall_time``) of the finished runs of the same backend and *condition*
(:func:`refdem.campaign.verify.condition_of`: the experiment with its non-parameter arguments —
runs of one condition differ only in the model's parameters and the seed), else of the same
backend and experiment.  A run with no estimate starts first: it may be the longest, and once
it has run the next batch knows.  Ties and runs without estimates keep the order they were
asked in, so a batch on an empty store runs as it was given.

The order changes nothing but the wall time: every result is stored under its own key.
"""
from __future__ import annotations

import json
import math
import statistics
from collections import defaultdict

from refdem.campaign.verify import condition_of

#: the orders run_tasks knows
ORDERS = ("longest-first", "given")


class RunTimes:
    """Run times of finished runs, by (backend, condition) and by (backend, experiment)."""

    def __init__(self) -> None:
        self.by_condition: dict = defaultdict(list)
        self.by_experiment: dict = defaultdict(list)

    @classmethod
    def from_store(cls, store) -> "RunTimes":
        times = cls()
        rows = store.db.execute("SELECT arguments, backend, provenance FROM runs "
                                "WHERE state = 'done' AND provenance IS NOT NULL")
        for args, backend, prov in rows:
            seconds = json.loads(prov).get("wall_time")
            if seconds is not None:
                times.add(backend, json.loads(args), seconds)
        return times

    def add(self, backend: str, arguments: dict, seconds: float) -> None:
        if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds >= 0):
            return
        exp = arguments.get("experiment", "?")
        self.by_condition[(backend, condition_of(exp, arguments))].append(float(seconds))
        self.by_experiment[(backend, exp)].append(float(seconds))

    def estimate(self, backend: str, arguments: dict) -> float | None:
        """The median time of this run's condition, else of its experiment; None if neither ran."""
        exp = arguments.get("experiment", "?")
        for table, key in ((self.by_condition, (backend, condition_of(exp, arguments))),
                           (self.by_experiment, (backend, exp))):
            if table.get(key):
                return statistics.median(table[key])
        return None


def run_times(store) -> RunTimes:
    """The store's :class:`RunTimes`, read once per store object and kept up to date by
    :func:`refdem.campaign.run_tasks` as its runs finish (a run another coordinator stores
    meanwhile is missed until the store is opened again: the order is only an estimate)."""
    times = getattr(store, "_run_times", None)
    if times is None:
        times = RunTimes.from_store(store)
        store._run_times = times
    return times


def longest_first(tasks, times: RunTimes) -> list:
    """``tasks`` in the order to start them: no estimate first, then the longest estimate first;
    otherwise (ties, no estimates) in the order given."""
    def sort_key(item):
        i, t = item
        est = times.estimate(t.backend, t.arguments)
        return (-math.inf if est is None else -est, i)

    return [t for _, t in sorted(enumerate(tasks), key=sort_key)]
