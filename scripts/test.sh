#!/usr/bin/env bash
# The test command: install what is needed, then run the whole pytest suite on 2 workers.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MPLBACKEND=Agg
python -m pytest -n "${PYTEST_WORKERS:-2}" --dist loadgroup -p no:cacheprovider "$@" tests
