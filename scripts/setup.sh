#!/usr/bin/env bash
# One-step set-up on a fresh machine: a virtual environment in .venv with refdem, the doe
# package and every backend whose system dependencies are present, plus the test tools.
# Usage: bash scripts/setup.sh        (library + CLI)
#        bash scripts/setup.sh --test (also pytest, pytest-benchmark, hypothesis)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
# The LIGGGHTS backend drives the real program (Debian's LIGGGHTS-PUBLIC 3.8.0).
if ! command -v liggghts >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "installing LIGGGHTS (apt-get install -y liggghts) ..."
  (apt-get install -y -q liggghts >/dev/null 2>&1 || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q liggghts >/dev/null; }) \
    || echo "warning: could not install liggghts; the liggghts backend will be absent"
fi
[ -x .venv/bin/python ] || "$PY" -m venv .venv
extras=""
[ "${1:-}" = "--test" ] && extras="[test]"
.venv/bin/python -m pip install --quiet --upgrade pip
pkgs=(-e "./doe${extras}" -e ".${extras}")
for b in backends/*/; do
  [ -f "$b/pyproject.toml" ] && pkgs+=(-e "./$b")
done
.venv/bin/python -m pip install --quiet "${pkgs[@]}"
echo "refdem installed in $(pwd)/.venv"
