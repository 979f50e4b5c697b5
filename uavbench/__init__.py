"""uavbench: a benchmark of UAV trajectory planning for fresh data collection (age of information).

    >>> import uavbench
    >>> env = uavbench.parallel_env(task="uavbench/paper-v0", split="test", index=0)
    >>> task = uavbench.make_task("uavbench/paper-v0", split="test", index=0)
"""

from .numerics import pin_float_kernels

pin_float_kernels()  # before anything imports torch: see uavbench/numerics.py

from .core import BatchedSim, SystemParams  # noqa: E402
from .core.rewards import REWARDS, RewardStep  # noqa: E402
from .envs import AoIEnv, AoIParallelEnv, AoIVectorEnv, env, parallel_env, raw_env  # noqa: E402
from .envs.registration import register_gym_ids  # noqa: E402
from .tasks import Task, list_tasks, make_task, task_spec  # noqa: E402

__version__ = "0.1.0"

register_gym_ids([tid for tid in list_tasks() if task_spec(tid).n_uavs == 1])

__all__ = [
    "SystemParams", "BatchedSim", "REWARDS", "RewardStep", "AoIParallelEnv", "AoIEnv", "AoIVectorEnv",
    "parallel_env", "env", "raw_env", "Task", "list_tasks", "make_task", "task_spec", "__version__",
]
