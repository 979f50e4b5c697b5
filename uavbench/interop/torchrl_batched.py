"""A batched TorchRL env: B copies of a uavbench task stepped by one compiled `BatchedSim`.

    >>> from uavbench.interop import make_torchrl_env
    >>> env = make_torchrl_env("uavbench/fleet-k2-v0", num_envs=256, action_mode="cell")
    >>> td = env.rollout(100)            # (256, 100): random cell actions drawn within the masks

`torchrl.envs.PettingZooWrapper` steps one PettingZoo env from Python (about 6.5 ms a step here);
this env steps every copy in one call of the simulator core (`uavbench.core`; with cell actions
through `uavbench.core.macro.MacroFlight`), as VMAS does for BenchMARL. Its keys are those of the
wrapper's: one group `"uav"` of K agents with `("uav", "observation")`, `("uav", "action_mask")`
(bool), `("uav", "info")` (`ready`, `t`, `episode_J`), `("uav", "reward")` and `("uav", "action")`;
`done`, `terminated` and `truncated` (always False) are per copy at the root, as in VMAS. Finished
copies are reset by TorchRL's own partial reset (`"_reset"`, what `rollout` and the collectors do
through `step_and_maybe_reset`). `rand_action` draws within the masks; so does any masked policy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.dynamics import BatchedSim
from ..core.grid import N_MOVES
from ..core.macro import MacroFlight
from ..core.observe import make_observer
from ..core.rewards import RewardTracker
from ..envs.config import resolve_scenario
from ..envs.session import PLACEHOLDER_ACTION
from ._deps import require

require("torchrl", "uavbench.interop.torchrl_batched")

import torch  # noqa: E402
from tensordict import TensorDict, TensorDictBase  # noqa: E402
from torchrl.data import Binary, Categorical, Composite, Unbounded  # noqa: E402
from torchrl.envs import EnvBase  # noqa: E402

if TYPE_CHECKING:
    from ..tasks import Task

__all__ = ["BatchedAoIEnv", "MoveBudget", "GROUP", "INFO_KEYS", "masked_uniform"]

#: The TorchRL group of the K UAVs (the same as `make_torchrl_env`'s PettingZoo wrapper).
GROUP = "uav"
#: The per-UAV info entries, float32 except `ready` (bool).
INFO_KEYS = ("ready", "t", "episode_J")

_BUSY_STEP_MASK = np.zeros(N_MOVES, dtype=bool)
_BUSY_STEP_MASK[PLACEHOLDER_ACTION] = True


def masked_uniform(masks: np.ndarray, rng: np.random.Generator, tries: int = 4) -> np.ndarray:
    """(..., n) bool masks -> (...) int64: an allowed index drawn uniformly for each row (each has one).

    Draws by rejection (cheap when most entries are allowed), then exactly by counting for the rows
    still rejected after `tries` draws."""
    rows = masks.reshape(-1, masks.shape[-1])
    m, n = rows.shape
    out = rng.integers(0, n, size=m)
    bad = ~rows[np.arange(m), out]
    for _ in range(tries):
        if not bad.any():
            break
        idx = np.flatnonzero(bad)
        out[idx] = rng.integers(0, n, size=idx.size)
        bad[idx] = ~rows[idx, out[idx]]
    if bad.any():
        idx = np.flatnonzero(bad)
        sub = rows[idx]
        pick = (rng.random(idx.size) * sub.sum(axis=1)).astype(np.int64)
        out[idx] = (np.cumsum(sub, axis=1) <= pick[:, None]).sum(axis=1)
    return out.reshape(masks.shape[:-1])


class MoveBudget:
    """A budget of simulator moves (the harness's currency) that one or more batched envs draw from.

    An env refuses a step that *could* pass `limit` (each UAV of each copy may move its longest
    flight, 2 (C - 1) moves, in one cell-action step): it stays where it is, reports every copy
    done with reward 0 and sets `exhausted`, so a trainer stops there and never overdraws."""

    def __init__(self, limit: int) -> None:
        if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 0:
            raise ValueError(f"a move budget must be an int >= 0, got {limit!r}")
        self.limit, self.used, self.exhausted = int(limit), 0, False

    @property
    def left(self) -> int:
        return max(self.limit - self.used, 0)

    def __repr__(self) -> str:
        return f"MoveBudget(used={self.used}, limit={self.limit}, exhausted={self.exhausted})"


def _scenarios(task: Any, index: Any, action_mode: str, obs_mode: str, env_kwargs: dict[str, Any]) -> list[Any]:
    """One scenario, or one per index of a sequence `index` (the copies cycle over them)."""
    if isinstance(index, (list, tuple, np.ndarray)):
        if len(index) == 0:
            raise ValueError("index must be an int or a non-empty sequence of ints")
        out = [resolve_scenario(task=task, index=int(i), action_mode=action_mode, obs_mode=obs_mode, **env_kwargs)
               for i in index]
        first = out[0]
        for i, sc in zip(index, out):
            if sc.params != first.params or sc.n_uavs != first.n_uavs or len(sc.positions) != len(first.positions):
                raise ValueError(f"index {i} of {task!r} has other parameters, fleet or sensor count than index "
                                 f"{index[0]}: the copies of one batched env must share them")
        return out
    return [resolve_scenario(task=task, index=index, action_mode=action_mode, obs_mode=obs_mode, **env_kwargs)]


class BatchedAoIEnv(EnvBase):
    """`num_envs` copies of one uavbench task (same layout, same information model) as a TorchRL `EnvBase`.

    Arguments: `task` (a task id or `Task`; `split`, `index`, `phase` as for `uavbench.parallel_env`),
    or any other keyword of `uavbench.parallel_env` that picks a map (`index` may be a sequence: copy b flies
    the layout of `index[b % len(index)]`); `num_envs`, `action_mode`
    ("step", the paper's moves, by default as on every face; "cell" for fly-to-cell), `cell_mask`, `obs_mode`, `device`, `seed` (seeds `rand_action`; the dynamics are deterministic).
    Rewards, masks, episode end and `J` are those of `uavbench.parallel_env` with the same arguments.
    `moves_taken` counts the simulator moves stepped (every UAV's, every copy's); `move_budget` (an int or a
    `MoveBudget` shared by several envs) stops the env before a step could pass it (see `MoveBudget`).
    """

    batch_locked = True

    def __init__(self, task: "str | Task | None" = None, *, num_envs: int = 1, action_mode: str = "step",
                 obs_mode: str = "paper", device: str = "cpu", seed: int | None = 0, index: Any = 0,
                 move_budget: "int | MoveBudget | None" = None, **env_kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("the batched TorchRL env does not render; render a uavbench.parallel_env instead")
        scenarios = _scenarios(task, index, action_mode, obs_mode, env_kwargs)
        scenario = scenarios[0]
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        b, k = int(num_envs), scenario.n_uavs
        per_copy = [scenarios[i % len(scenarios)] for i in range(b)]
        self.scenario = scenario.public()
        self.params = scenario.params
        priors = None if scenario.prior is None else [sc.prior for sc in per_copy]
        self._sim = BatchedSim([sc.positions for sc in per_copy], scenario.params, n_uavs=k, priors=priors)
        self.budget = MoveBudget(move_budget) if isinstance(move_budget, (int, np.integer)) else move_budget
        self.moves_taken = 0
        # the most moves one step can take: every UAV of every copy its longest flight (one move per step)
        self._worst_step = b * k * (2 * (scenario.params.cells_per_side - 1) if scenario.action_mode == "cell" else 1)
        self._observer = make_observer(self._sim, scenario.obs_mode)
        self._macro = MacroFlight(self._sim, scenario.cell_mask) if scenario.action_mode == "cell" else None
        self._reward = RewardTracker(scenario.reward, scenario.params, b)   # reward=: a name in uavbench.REWARDS
        self.n_actions = N_MOVES if self._macro is None else self._macro.n_actions
        self.n_agents = k
        self.agent_names = [f"uav_{i}" for i in range(k)]
        self.group_map = {GROUP: list(self.agent_names)}
        self._rng = np.random.default_rng(seed)
        self._masks = np.ones((b, k, self.n_actions), dtype=bool)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        b, k, n = self.batch_size[0], self.n_agents, self.n_actions
        low, _ = self._observer.low_high()
        obs_shape = tuple(low.shape)
        info = Composite({"ready": Categorical(2, shape=(b, k), dtype=torch.bool),
                          "t": Unbounded(shape=(b, k), dtype=torch.float32),
                          "episode_J": Unbounded(shape=(b, k), dtype=torch.float32)}, shape=(b, k))
        group = Composite({"observation": Unbounded(shape=(b, k, *obs_shape), dtype=torch.float32),
                           "action_mask": Binary(n=n, shape=(b, k, n), dtype=torch.bool),
                           "info": info}, shape=(b, k))
        self.observation_spec = Composite({GROUP: group}, shape=(b,))
        self.action_spec = Composite(
            {GROUP: Composite({"action": Categorical(n, shape=(b, k), dtype=torch.int64)}, shape=(b, k))}, shape=(b,))
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded(shape=(b, k, 1), dtype=torch.float32)}, shape=(b, k))}, shape=(b,))
        flag = Categorical(2, shape=(b, 1), dtype=torch.bool)
        self.done_spec = Composite({"done": flag, "terminated": flag.clone(), "truncated": flag.clone()}, shape=(b,))

    # ------------------------------------------------------------------ state -> tensors
    def _refresh_masks(self) -> None:
        if self._macro is not None:
            self._masks = self._macro.action_masks()
        else:
            ready = self._sim.ready
            self._masks[ready] = True
            self._masks[~ready] = _BUSY_STEP_MASK

    def _observe(self, reward: np.ndarray | None) -> TensorDictBase:
        sim = self._sim
        b, k = sim.n_envs, sim.n_uavs
        ready = sim.ready if self._macro is None else self._macro.deciding
        j = np.broadcast_to(sim.objective.astype(np.float32)[:, None], (b, k))
        t = np.broadcast_to(sim.t.astype(np.float32)[:, None], (b, k))
        info = TensorDict({"ready": torch.from_numpy(ready.copy()), "t": torch.from_numpy(t.copy()),
                           "episode_J": torch.from_numpy(j.copy())}, batch_size=[b, k])
        group = {"observation": torch.from_numpy(self._observer().copy()),
                 "action_mask": torch.from_numpy(self._masks.copy()), "info": info}
        if reward is not None:
            group["reward"] = torch.from_numpy(reward.astype(np.float32)[..., None])
        done = torch.from_numpy(sim.terminated.copy()).unsqueeze(-1)
        out = TensorDict({GROUP: TensorDict(group, batch_size=[b, k]), "done": done, "terminated": done.clone(),
                          "truncated": torch.zeros_like(done)}, batch_size=[b])
        return out if self.device is None or self.device == torch.device("cpu") else out.to(self.device)

    # ------------------------------------------------------------------ EnvBase
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(-1).cpu().numpy().astype(bool)
        self._sim.reset(mask)
        self._reward.reset(mask)
        if self._macro is not None:
            self._macro.reset(mask)
        self._refresh_masks()
        out = self._observe(None)
        out.set("done", torch.zeros_like(out.get("done")))
        out.set("terminated", torch.zeros_like(out.get("done")))
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action")).cpu().numpy().astype(np.int64, copy=False)
        if actions.shape != (self._sim.n_envs, self._sim.n_uavs):
            raise ValueError(f"('uav', 'action') must have shape (B, K) = {(self._sim.n_envs, self._sim.n_uavs)}, "
                             f"got {actions.shape}")
        budget = self.budget
        if budget is not None and (budget.exhausted or budget.used + self._worst_step > budget.limit):
            budget.exhausted = True   # refuse: every copy reported done, nothing stepped (MoveBudget)
            out = self._observe(np.zeros((self._sim.n_envs, self._sim.n_uavs)))
            out.set("done", torch.ones_like(out.get("done")))
            out.set("terminated", torch.ones_like(out.get("done")))
            return out
        before = int(self._sim.moves.sum())
        if self._macro is not None:
            result = self._macro.step(actions, masks=self._masks)
            reward = self._reward(self._sim, result.reward, ended=self._macro.deciding, dt=result.dt)
        else:
            if ((actions < 0) | (actions > 3)).any():
                raise ValueError("('uav', 'action') must hold moves in 0..3 with action_mode='step'")
            if self._sim.needs_reset.any():
                raise RuntimeError("a copy's episode has ended: reset it (TorchRL's '_reset') before stepping")
            reward = self._reward(self._sim, self._sim.step(actions, validate=False).reward)
        taken = int(self._sim.moves.sum()) - before
        self.moves_taken += taken
        if budget is not None:
            budget.used += taken
        self._refresh_masks()
        return self._observe(reward)

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        """Uniform random actions within every UAV's current action mask."""
        action = torch.from_numpy(masked_uniform(self._masks, self._rng))
        if tensordict is None:
            tensordict = TensorDict({}, batch_size=self.batch_size, device=self.device)
        tensordict.set((GROUP, "action"), action.to(self.device))
        return tensordict

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)

    # ------------------------------------------------------------------ reading
    @property
    def knowledge(self):
        """What an agent may know now of every copy (`uavbench.core.belief.KnowledgeView`)."""
        return self._sim.knowledge()

    def episode_stats(self) -> dict[str, np.ndarray]:
        """Per copy: J (float64, exact), time-averaged AoI, moves and epochs of the episode so far."""
        sim = self._sim
        return {"J": sim.objective.copy(), "time_avg_aoi": sim.time_avg_aoi.copy(),
                "time_max_aoi": sim.time_max_aoi.copy(), "moves": sim.moves.sum(axis=1),
                "decision_epochs": sim.steps.copy(), "t_end": sim.t.copy()}
