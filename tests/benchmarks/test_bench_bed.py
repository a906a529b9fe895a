"""Throughput of the dense-bed scene (refdem.app.bench), measured with pytest-benchmark.

Default test run: the 2,000-particle case runs once as a smoke test (benchmarking is
disabled in pytest.ini options).  Measure for real with ``bash scripts/bench.sh``.
"""
import pytest

import refdem
from refdem.app.bench import settled_bed_simulation


def _settled(n):
    be = refdem.get_backend("numpy")
    return be, settled_bed_simulation(be, n, steps=50, settle_steps=50)


@pytest.mark.parametrize("n", [2000, pytest.param(10000, marks=pytest.mark.slow),
                               pytest.param(50000, marks=pytest.mark.slow)])
def test_dense_bed_throughput(benchmark, n):
    be, sim = _settled(n)
    result = benchmark.pedantic(be.run, args=(sim,), rounds=1, iterations=1)
    assert result.steps == 50
    if benchmark.stats is not None and benchmark.stats.stats.mean:
        benchmark.extra_info["particle_steps_per_s"] = n * result.steps / benchmark.stats.stats.mean
