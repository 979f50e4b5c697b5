"""Resolve the keyword arguments every env face accepts into one validated scenario."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.belief import check_information
from ..core.grid import validate_positions
from ..core.layout import random_positions
from ..core.macro import check_action_mode, check_cell_mask
from ..core.observe import OBS_MODES
from ..core.params import SystemParams
from ..core.rewards import DEFAULT_REWARD, REWARDS, RewardFn

if TYPE_CHECKING:
    from ..tasks import Task

__all__ = ["Scenario", "resolve_scenario", "RENDER_MODES"]

RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")


@dataclass(frozen=True)
class Scenario:
    """A sensor map, the system parameters, the fleet size and how the env shows itself.

    Under the "discover" information model (`prior` given) `positions` is the true map the
    simulator flies and `prior` the deployment map an agent is given; an env hands agents
    `public()`, whose `positions` are the prior. Under "full" information the two are the same.
    """

    positions: NDArray[np.float64]
    params: SystemParams
    n_uavs: int
    obs_mode: str
    render_mode: str | None
    task_id: str | None = None
    prior: NDArray[np.float64] | None = None
    """The deployment map agents are given ("discover" model), None under full information."""
    action_mode: str = "step"
    """"step" (the paper's moves, Discrete(4)) or "cell" (fly to a cell, Discrete(C*C)); core/macro.py."""
    cell_mask: str = "any"
    """With cell actions, the cells a deciding UAV may pick: "any" (but its own) or "occupied" (believed)."""
    reward: "str | RewardFn" = DEFAULT_REWARD
    """The reward the env hands out: a name in `uavbench.REWARDS` or a callable of a `RewardStep`."""

    @property
    def information(self) -> str:
        """"discover" when the env hides the true map behind a prior, else "full"."""
        return "full" if self.prior is None else "discover"

    def public(self) -> "Scenario":
        """What an agent may read: itself under full information, else the prior in place of the true map."""
        if self.prior is None:
            return self
        return replace(self, positions=self.prior)


def resolve_scenario(
    *,
    n_uavs: int | None = None,
    sensor_positions: ArrayLike | None = None,
    n_sensors: int | None = None,
    seed: int | None = None,
    params: SystemParams | None = None,
    obs_mode: str = "paper",
    render_mode: str | None = None,
    task: "str | Task | None" = None,
    split: str = "test",
    index: int = 0,
    phase: str = "after",
    prior_positions: ArrayLike | None = None,
    information: str | None = None,
    action_mode: str = "step",
    cell_mask: str = "any",
    reward: "str | RewardFn | None" = None,
    **param_overrides: Any,
) -> Scenario:
    """Build the scenario from either a registered task, explicit positions, or a seeded random map.

    `task` is a registered task id (with `split` and `index`) or a `uavbench.tasks.Task` itself
    (what `make_task` returns; its own split and index). Random placement (the paper's: N sensors
    uniform over the area) is used when neither `task` nor `sensor_positions` is given; it draws from `seed` (default 0) once, so the map is fixed
    for the life of the env. Keyword overrides of `SystemParams` fields are applied last.

    The information model (docs/model.md): a task's own (`information="discover"` for the v1
    ids: the prior is its pre-disaster layout); `information="full"` or `"discover"` overrides it
    (e.g. a v0 task flown under discovery). With a map of your own, `prior_positions` (N, 2) is
    the deployment map agents are given and switches on discovery.

    `action_mode="cell"` gives every face "fly to cell" actions (`uavbench.core.macro`), with the
    deciding UAVs' masks per `cell_mask`; the default `"step"` is the paper's per-move actions.

    `reward`: what the env hands out, a name in `uavbench.REWARDS` (default `"paper"`, eq. 14) or a
    callable of a `uavbench.core.rewards.RewardStep`; it never changes the dynamics or J.
    """
    check_action_mode(action_mode)
    check_cell_mask(cell_mask)
    if cell_mask != "any" and action_mode != "cell":
        raise ValueError(f"cell_mask={cell_mask!r} goes with action_mode='cell' (got action_mode={action_mode!r})")
    if information is not None:
        check_information(information)
    if obs_mode not in OBS_MODES:
        raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
    if params is not None and not isinstance(params, SystemParams):
        raise TypeError(f"params must be a uavbench.SystemParams, got {type(params).__name__}")
    task_id = None
    if task is not None:
        if sensor_positions is not None or n_sensors is not None:
            raise TypeError("give either task=... or sensor_positions/n_sensors, not both")
        from ..tasks import Task, make_task

        if isinstance(task, Task):
            spec = task
        elif isinstance(task, str):
            spec = make_task(task, split=split, index=index)
        else:
            raise TypeError(f"task must be a task id (str) or a uavbench.tasks.Task, got {type(task).__name__}")
        task_id = spec.task_id
        positions = spec.layout(phase)
        if prior_positions is not None:
            raise TypeError("prior_positions is for a map of your own: a task's prior is its pre-disaster layout")
        if (spec.information if information is None else information) == "discover":
            prior_positions = spec.before
        base = spec.params if params is None else params
        if n_uavs is None:
            n_uavs = spec.n_uavs
    else:
        base = SystemParams() if params is None else params
        positions = None
    resolved = base.with_overrides(param_overrides) if param_overrides else base
    if task is None:
        if sensor_positions is not None:
            if n_sensors is not None and n_sensors != len(sensor_positions):
                raise ValueError(f"n_sensors={n_sensors} disagrees with len(sensor_positions)={len(sensor_positions)}")
            positions = validate_positions(sensor_positions, resolved)
        else:
            if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
                raise TypeError(f"seed must be an int or None, got {type(seed).__name__} {seed!r}")
            rng = np.random.default_rng(0 if seed is None else int(seed))
            positions = random_positions(120 if n_sensors is None else n_sensors, resolved, rng)
    else:
        positions = validate_positions(positions, resolved)
    prior = None
    if information == "discover" and prior_positions is None:
        raise TypeError("information='discover' on a map of your own needs prior_positions (the deployment map)")
    if prior_positions is not None and information != "full":
        prior = validate_positions(prior_positions, resolved, name="prior_positions")
        if prior.shape != positions.shape:
            raise ValueError(f"prior_positions has shape {prior.shape}, the sensor map {positions.shape}: "
                             "the prior must place the same N sensors")
        prior = np.array(prior, dtype=np.float64)
        prior.setflags(write=False)
    n_uavs = 1 if n_uavs is None else n_uavs
    if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)) or n_uavs < 1:
        raise ValueError(f"n_uavs must be an int >= 1, got {n_uavs!r}")
    reward = REWARDS.resolve(reward)[1] if callable(reward) else REWARDS.resolve(reward)[0]  # an unknown name: ValueError
    return Scenario(np.array(positions, dtype=np.float64), resolved, int(n_uavs), obs_mode, render_mode, task_id, prior,
                    action_mode=action_mode, cell_mask=cell_mask, reward=reward)
