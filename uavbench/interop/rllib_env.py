"""The env as RLlib sees it: `ParallelPettingZooEnv` over `uavbench.parallel_env`, and a PPO config.

    >>> from uavbench.interop.rllib_env import ppo_config
    >>> algo = ppo_config(task="uavbench/fleet-k2-v0").build_algo()
    >>> result = algo.train()

RLlib's wrapper is used unchanged. Every UAV is in the observation dict at every step, so RLlib
asks every UAV's policy for an action at every step; a busy UAV's action is ignored by the env
and its reward is 0 (docs/interop.md). RLlib reads an action mask only from the observation, so
`action_mask_in_obs=True` (in `env_config`) turns each observation into RLlib's masking layout,
`{"observations": obs, "action_mask": mask}`, and `ppo_config(masked=True)` (the default) uses
RLlib's `ActionMaskingTorchRLModule`: a busy UAV then draws the placeholder action, as in TorchRL.
With K > 1 each UAV gets its own policy (`uav_<k>`, `policy_mapping_fn` maps the agent id to it)
or, with `shared=True`, all map to one, `"uav"`. `ppo_config(action_mode="cell")` trains on "fly
to cell" actions (`Discrete(C*C)`); it needs the mask (`masked=True`): an unmasked policy would
pick forbidden cells (its own), which the env refuses; for the same reason RLlib's pre-flight env
check (unmasked random actions) is off with cell actions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

from ._deps import require

if TYPE_CHECKING:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

__all__ = ["ENV_NAME", "make_rllib_env", "register_env", "policy_ids", "policy_mapping_fn", "ppo_config"]

#: The name under which `register_env` registers the env creator with RLlib.
ENV_NAME = "uavbench_parallel"
SHARED_POLICY = "uav"


def make_rllib_env(env_config: dict[str, Any] | None = None) -> "ParallelPettingZooEnv":
    """RLlib's `ParallelPettingZooEnv` of `uavbench.parallel_env(**env_config)`.

    `env_config["action_mask_in_obs"] = True` wraps the env in `MaskInObservation` first.
    """
    require("ray.rllib", "uavbench.interop.rllib_env")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    import uavbench

    from .mask_obs import MaskInObservation

    config = dict(env_config or {})
    masked = bool(config.pop("action_mask_in_obs", False))
    env = uavbench.parallel_env(**config)
    return ParallelPettingZooEnv(MaskInObservation(env) if masked else env)


def register_env(name: str = ENV_NAME) -> str:
    """Register `make_rllib_env` with RLlib under `name` (so that env runners can build it); returns it."""
    require("ray.rllib", "uavbench.interop.rllib_env")
    from ray.tune.registry import register_env as _register

    _register(name, make_rllib_env)
    return name


def _n_uavs(env_config: dict[str, Any]) -> int:
    import uavbench

    if env_config.get("n_uavs") is not None:
        return int(env_config["n_uavs"])
    if env_config.get("task") is not None:
        return uavbench.task_spec(env_config["task"]).n_uavs
    return 1


def policy_ids(n_uavs: int, *, shared: bool = False) -> list[str]:
    """The policy ids: one per UAV (`uav_<k>`), or the single shared `"uav"`."""
    return [SHARED_POLICY] if shared else [f"uav_{k}" for k in range(n_uavs)]


def policy_mapping_fn(shared: bool = False) -> Callable[..., str]:
    """RLlib's agent id -> policy id: the UAV's own policy, or the shared one."""
    if shared:
        return lambda agent_id, episode=None, **kwargs: SHARED_POLICY
    return lambda agent_id, episode=None, **kwargs: str(agent_id)


def ppo_config(*, shared: bool = False, masked: bool = True, hidden: tuple[int, ...] = (64, 64),
               train_batch_size: int = 4_000, minibatch_size: int = 500, num_epochs: int = 2, lr: float = 3e-4,
               seed: int = 0, **env_config: Any) -> "PPOConfig":
    """An RLlib `PPOConfig` on `uavbench.parallel_env(**env_config)`, local sampling and learning.

    `train_batch_size` counts agent steps of all UAVs together; one env runner (the driver) and
    one local learner, so it runs on a laptop (scale with `.env_runners(...)`, `.learners(...)`).
    `masked`: the action mask in the observation and RLlib's action-masking module (see above).
    """
    require("ray.rllib", "uavbench.interop.rllib_env")
    if env_config.get("action_mode") == "cell" and not masked:
        raise ValueError("action_mode='cell' needs masked=True: a deciding UAV may not pick its own cell, and "
                         "RLlib applies the mask only with the action-masking module")
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    name = register_env()
    ids = policy_ids(_n_uavs(env_config), shared=shared)
    module = {"fcnet_hiddens": list(hidden), "vf_share_layers": False}
    module_class = None
    if masked:
        from ray.rllib.examples.rl_modules.classes.action_masking_rlm import ActionMaskingTorchRLModule

        module_class = ActionMaskingTorchRLModule
        env_config = {**env_config, "action_mask_in_obs": True}
    return (
        PPOConfig()
        # RLlib's pre-flight env check steps unmasked random actions, which cell actions may refuse
        .environment(name, env_config=dict(env_config), disable_env_checking=env_config.get("action_mode") == "cell")
        .env_runners(num_env_runners=0, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .multi_agent(policies=set(ids), policy_mapping_fn=policy_mapping_fn(shared), policies_to_train=ids)
        .rl_module(rl_module_spec=MultiRLModuleSpec(
            rl_module_specs={pid: RLModuleSpec(module_class=module_class, model_config=dict(module)) for pid in ids}))
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size,
                  num_epochs=num_epochs, lr=lr)
        .debugging(seed=seed)
    )
