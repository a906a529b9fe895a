"""Measure the actual error behind every tolerance in the tests (a pytest plugin).

Each ``x == pytest.approx(y, ...)`` and ``numpy.testing.assert_allclose`` in a test records the
absolute and relative difference it saw, with the test id and the line, in a JSON-lines log;
the comparison itself is unchanged.  Tolerances are set to ~10x the worst value measured
(issue 15 item 8), and the measured value is written beside them.

    cd <checkout>
    export PYTHONPATH=$PWD:$PWD/doe:$PWD/backends/refdem_numba:$PWD/backends/refdem_liggghts:$PWD/scripts
    MEASURE_LOG=/tmp/measure.jsonl python -m pytest -q -p measure_tolerances tests/test_hertz_elastic.py
    python scripts/measure_tolerances.py /tmp/measure.jsonl     # worst error per line, per test id
"""
from __future__ import annotations

import collections
import json
import math
import os
import sys
import traceback

LOG = os.environ.get("MEASURE_LOG", "measure.jsonl")
_current = {"id": None}


def _where() -> str:
    for fr in reversed(traceback.extract_stack()[:-2]):
        if "/tests/" in fr.filename:
            return f"{os.path.basename(fr.filename)}:{fr.lineno}"
    return "?"


def _log(**kw) -> None:
    kw.update(test=_current["id"], where=_where())
    with open(LOG, "a") as f:
        f.write(json.dumps(kw, default=float) + "\n")


def _install() -> None:
    import numpy as np
    from _pytest import approx as approx_mod

    orig_eq = approx_mod.ApproxScalar.__eq__

    def eq(self, actual):
        try:
            exp, act = float(self.expected), float(actual)
            err = abs(act - exp)
            _log(kind="approx", expected=exp, actual=act, abs_err=err,
                 rel_err=err / abs(exp) if exp else (0.0 if err == 0 else math.inf),
                 rel=self.rel, abs=self.abs)
        except (TypeError, ValueError):
            pass
        return orig_eq(self, actual)

    approx_mod.ApproxScalar.__eq__ = eq
    orig_allclose = np.testing.assert_allclose

    def allclose(actual, desired, rtol=1e-7, atol=0, *a, **k):
        try:
            A, D = np.asarray(actual, float), np.asarray(desired, float)
            err = np.abs(A - D)
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.where(D != 0, err / np.abs(D), np.where(err == 0, 0.0, np.inf))
            _log(kind="allclose", abs_err=float(np.nanmax(err, initial=0.0)),
                 rel_err=float(np.nanmax(rel, initial=0.0)), rtol=rtol, atol=atol)
        except (TypeError, ValueError):
            pass
        return orig_allclose(actual, desired, rtol, atol, *a, **k)

    np.testing.assert_allclose = allclose


if "pytest" in sys.modules and __name__ != "__main__":
    import pytest

    _install()

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_call(item):
        _current["id"] = item.nodeid
        yield


def summarise(path: str) -> None:
    """Worst absolute and relative error per assertion line and per test id."""
    worst = collections.OrderedDict()
    for line in open(path):
        r = json.loads(line)
        w = worst.setdefault((r["where"], r["test"]), [0.0, 0.0])
        w[0] = max(w[0], r["abs_err"])
        w[1] = max(w[1], r["rel_err"] if r["rel_err"] == r["rel_err"] else 0.0)
    for (where, test), (a, rel) in worst.items():
        print(f"{where:32s} abs {a:9.3g} rel {rel:9.3g}  {test}")


if __name__ == "__main__":
    summarise(sys.argv[1])
