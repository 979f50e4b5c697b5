#!/usr/bin/env bash
# The main job: install what is needed, then run the quick benchmark on the default tasks.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MPLBACKEND=Agg
python -m uavbench.demo --out out/demo "$@"
