#!/usr/bin/env bash
# Create .venv (if needed) and install uavbench with everything its jobs and tests use.
# PyTorch's CPU build is installed first, so that no dependency pulls a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
. .venv/bin/activate
stamp=".venv/.uavbench-installed"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  python -m pip install --quiet --upgrade pip
  python -m pip install --quiet "torch==2.13.0"
  # torch pinned again in the same resolve: else pip takes the newest torchvision (the interop
  # extra's BenchMARL needs one) and, with it, a newer torch: the CUDA build.
  python -m pip install --quiet -e ".[test,learn,bench,interop]" "torch==2.13.0"
  touch "$stamp"
fi
