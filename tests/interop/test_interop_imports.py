"""`import uavbench` (and `uavbench.interop`) loads none of the MARL libraries: they are imported when called."""

from __future__ import annotations

import subprocess
import sys

CODE = """
import sys
import uavbench, uavbench.interop, uavbench.interop.torchrl_env, uavbench.interop.rllib_env
import uavbench.interop.torchrl_agent, uavbench.interop.mask_obs
loaded = sorted(m for m in ("torchrl", "tensordict", "benchmarl", "ray", "hydra") if m in sys.modules)
print(",".join(loaded))
"""


def test_importing_uavbench_loads_no_marl_library():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == ""
