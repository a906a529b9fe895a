#!/usr/bin/env bash
# Speed and memory of the reference backend on the dense bed (not part of the test suite).
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out
.venv/bin/python -m pytest tests/benchmarks -m "slow or not slow" --benchmark-enable \
    --benchmark-columns=mean,rounds --benchmark-json=out/bench_pytest.json "$@"
.venv/bin/refdem bench --backends numpy --particles 2000,10000,50000 --steps 100 --memory --json out/bench.json
