#!/usr/bin/env bash
# Create .venv (if needed) and install uavbench with everything its jobs and tests use.
# PyTorch's CPU build is installed first, so that no dependency pulls a multi-GB CUDA build.
# bubblewrap (the submission sandbox, docs/submit.md), util-linux's setpriv (as root it drops the uid and every
# capability before the sandbox's Python starts) and libseccomp2 (its seccomp filter) are installed with apt-get
# where this runs as root; without bubblewrap `uavbench submit` falls back to Landlock and says so.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v bwrap >/dev/null 2>&1 || ! command -v setpriv >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
    SANDBOX_PACKAGES="bubblewrap util-linux libseccomp2"
    (DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $SANDBOX_PACKAGES >/dev/null 2>&1 \
      || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $SANDBOX_PACKAGES >/dev/null)) \
      || echo "bubblewrap could not be installed: submissions will run in the Landlock fallback sandbox"
  else
    echo "note: bubblewrap (bwrap) is not installed: submissions run in the Landlock fallback sandbox" \
         "(Debian/Ubuntu: sudo apt-get install bubblewrap)"
  fi
fi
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
  # the learn and test extras bring sb3-contrib (MaskablePPO, the sb3-maskppo agent) with stable-baselines3
  python -m pip install --quiet -e ".[test,learn,bench,interop]" "torch==2.13.0"
  touch "$stamp"
fi
