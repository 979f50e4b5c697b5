#!/usr/bin/env bash
# The main job: install what is needed, then the quick benchmark on the default task
# (every registered reference on uavbench/paper-v0, protocol v0, tier quick): it prints the
# leaderboard table and writes out/leaderboards/ (Markdown, plots, HTML) and trajectory pictures.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
export MPLBACKEND=Agg
status=0
uavbench run --tier quick --store out/results.sqlite --out out "$@" || status=$?  # 1: some runs failed (listed last)
for agent in tour greedy-max-aoi; do
  uavbench render "$agent" --task uavbench/paper-v0 --out out/render
done
exit "$status"
