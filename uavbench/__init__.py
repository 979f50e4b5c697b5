"""uavbench: a benchmark of UAV trajectory planning for fresh data collection (age of information)."""

from .core import BatchedSim, SystemParams
from .envs import AoIEnv, AoIParallelEnv, AoIVectorEnv, env, parallel_env, raw_env
from .envs.registration import register_gym_ids

__version__ = "0.1.0"

register_gym_ids()

__all__ = [
    "SystemParams", "BatchedSim", "AoIParallelEnv", "AoIEnv", "AoIVectorEnv",
    "parallel_env", "env", "raw_env", "__version__",
]
