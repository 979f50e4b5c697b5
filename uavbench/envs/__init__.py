"""The faces of the simulator: PettingZoo (parallel + AEC), Gymnasium single-UAV, vector env."""

from .parallel import AoIParallelEnv, env, parallel_env, raw_env
from .single import AoIEnv
from .vector import AoIVectorEnv

__all__ = ["AoIParallelEnv", "AoIEnv", "AoIVectorEnv", "parallel_env", "env", "raw_env"]
