"""Glue for the MARL libraries people already use: TorchRL, BenchMARL and RLlib (docs/interop.md).

One module per library, none imported by `import uavbench` (install the libraries with
`pip install 'uavbench[interop]'`). Each imports its library when called, except
`benchmarl_task`, which imports BenchMARL when imported (its task classes subclass BenchMARL's):

- `uavbench.interop.torchrl_env`: `make_torchrl_env` (also `uavbench.interop.make_torchrl_env`), the
  env as a batched TorchRL `EnvBase` (`num_envs=B`, `torchrl_batched.py`) or TorchRL's `PettingZooWrapper`;
- `uavbench.interop.torchrl_agent`: `TorchRLPolicyAgent`, a TorchRL policy as a uavbench `Agent`;
- `uavbench.interop.benchmarl_task`: the fleet family as a BenchMARL task, `train` and `save_policy`
  / `load_policy` (a BenchMARL-trained policy as an `Agent`, for `evaluate` and the leaderboard);
- `uavbench.interop.rllib_env`: the env as an RLlib `ParallelPettingZooEnv` and a PPO config with
  a policy per UAV (or one shared); `uavbench.interop.mask_obs`: the action mask moved into the
  observation, where RLlib's action-masking module reads it.

How not-ready UAVs are shown to every library is decided once, in the env itself: every UAV is
in `env.agents` for the whole episode and gets an observation at every step; a busy UAV's
`action_mask` allows only the placeholder action 0, which the env ignores; its reward is 0.
"""

from typing import Any

from ._deps import INTEROP_EXTRA, MissingInteropDependency, require

__all__ = ["INTEROP_EXTRA", "MissingInteropDependency", "require", "make_torchrl_env"]


def make_torchrl_env(task: Any = None, **kwargs: Any) -> Any:
    """`uavbench.interop.torchrl_env.make_torchrl_env` (imported when called: TorchRL is optional)."""
    from .torchrl_env import make_torchrl_env as make

    return make(task, **kwargs)
