"""Throughput of the dense-bed scene (refdem.app.bench), one case per backend, measured with
pytest-benchmark (issue 12 item 6).

Default test run: the 2,000-particle case runs once per installed backend as a smoke test
(benchmarking is disabled in the pytest options, so nothing is timed and nothing asserts a
speed).  Measure for real with ``bash scripts/bench.sh``, which enables the benchmarks and
runs the slow sizes too; each case records particle-steps per second in ``extra_info``.
"""
import pytest

import refdem
from refdem.app.bench import settled_bed_simulation
from refdem.errors import BackendNotFoundError

BACKENDS = ["numpy", "numba", "liggghts"]


def _settled(backend, n):
    try:
        be = refdem.get_backend(backend)
    except BackendNotFoundError as exc:  # not installed on this machine
        pytest.skip(str(exc))
    if hasattr(be, "set_workers"):
        be.set_workers(1)    # the per-core figure; threads are scripts/bench_threads.py's
    return be, settled_bed_simulation(be, n, steps=50, settle_steps=50)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n", [2000, pytest.param(10000, marks=pytest.mark.slow),
                               pytest.param(50000, marks=pytest.mark.slow)])
def test_dense_bed_throughput(benchmark, backend, n):
    be, sim = _settled(backend, n)
    result = benchmark.pedantic(be.run, args=(sim,), rounds=1, iterations=1)
    assert result.steps == 50
    assert result.final["x"].shape == (n, 3)
    if benchmark.stats is not None and benchmark.stats.stats.mean:
        benchmark.extra_info["particle_steps_per_s"] = n * result.steps / benchmark.stats.stats.mean
