"""`router`: a learned sweep (attention encoder-decoder), patrolled like the tour; any fleet size.

What is learned: the order of the sweep. `pretrain` trains the network (model.py) on the training
tasks' layouts (before and after their disasters, under the grid's symmetries: sweeps.py): by
imitation of OR-Tools tours of those maps (train.imitate_router, the standard preset), then by
POMO (train.train_router, off in the presets: docs/router.md says why). At `reset` the network decodes a closed sweep of the occupied cells of the
map the agent is given (`context.knowledge`: the true map under v0, the deployment map under the
v1 "discover" model, never replanned), greedily from every start cell on the map's eight symmetric
images, and keeps the shortest. Then the UAVs patrol it as the `tour` reference patrols its cycle:
K UAVs on the one sweep, spread evenly in time, each entering it from the hangar (tour.py's rule).
Not privileged: it reads the map of the knowledge view, never `context.world`.
Simulator steps: none in training (a sweep's cost is its length in moves, what the simulator takes
to fly it); `adapt` does nothing (the map is given, and a sweep does not depend on the AoI).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ...core.layout import Layout, compile_layout
from ...core.params import SystemParams
from ..base import AgentContext
from ..references.discovery import layout_of_cells
from ..references.tour import TourAgent, choose_entries, plan_cycle

__all__ = ["RouterAgent"]

FORMAT = "uavbench-router"
_META = "router.json"
_NET_KEYS = ("dim", "heads", "layers", "distance_bias")
_TRAIN_KEYS = ("updates", "maps_per_update", "starts", "lr", "jitter", "eval_every", "imitation_updates")
_PLAN_KEYS = ("search_updates", "search_starts", "search_lr", "polish")


def _occupied(positions: NDArray[np.float64], params: SystemParams) -> NDArray[np.int64]:
    return compile_layout(positions, params).occupied_cells


def polish_sweep(order: NDArray[np.int64], cells_per_side: int) -> tuple[NDArray[np.int64], int]:
    """`order` improved by 2-opt and Or-opt moves until none shortens it (tsp.local_search): (order, moves)."""
    from ...core.grid import distance_matrix
    from ...tasks.tsp import local_search, tour_length

    order = np.asarray(order, dtype=np.int64)
    dist = distance_matrix(order, cells_per_side)
    best = local_search(dist, np.arange(order.size))
    return order[best], int(tour_length(dist, best))


class RouterAgent(TourAgent):
    """An attention router, trained by imitation of OR-Tools tours, plans the sweep; the UAVs patrol it (module doc).

    Args:
      dim, heads, layers: the network (model.py).
      imitation_updates: teacher-forcing updates on the OR-Tools tour of every training map first
        (train.imitate_router; 0: none), labelled † as an imitation start.
      updates, maps_per_update, starts, lr, jitter, eval_every: the POMO training (train.RouterTrainConfig).
      search_updates: active search at planning (train.search_sweep): POMO steps on a copy of the
        network on the map itself, from `search_starts` start cells per image, Adam at `search_lr`
        (0 updates: greedy decoding only).
      polish: end with 2-opt / Or-opt to a local optimum (tsp.local_search), a classical step that
        is not learned (a hybrid; no spec or leaderboard row uses it: docs/router.md).
      threads: torch's threads while training and decoding.
      seed: seeds the network's initial weights and the training maps.
    """

    name = "router"
    privileged = False
    training_note = ("imitation start: teacher forcing on OR-Tools tours of the training maps, no simulator steps; "
                     "a nearest-neighbour prior in its logits (docs/router.md)")

    def __init__(self, *, dim: int = 64, heads: int = 8, layers: int = 2, distance_bias: bool = True,
                 imitation_updates: int = 400, updates: int = 0,
                 maps_per_update: int = 16, starts: int = 32, lr: float = 3e-4, jitter: float = 0.1,
                 eval_every: int = 50, search_updates: int = 0, search_starts: int = 16, search_lr: float = 1e-3,
                 polish: bool = False,
                 threads: int = 1, seed: int = 0) -> None:
        super().__init__()
        for label, value in (("dim", dim), ("heads", heads), ("layers", layers), ("updates", updates),
                             ("imitation_updates", imitation_updates),
                             ("maps_per_update", maps_per_update), ("starts", starts), ("eval_every", eval_every),
                             ("threads", threads), ("search_updates", search_updates), ("search_starts", search_starts)):
            if isinstance(value, bool) or not isinstance(value, int) or value < (0 if label.endswith("updates") else 1):
                raise ValueError(f"{label} must be a positive int, got {value!r}")
        for label, value in (("lr", lr), ("search_lr", search_lr)):
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"{label} must be a positive number, got {value!r}")
        if not isinstance(distance_bias, bool):
            raise ValueError(f"distance_bias must be true or false, got {distance_bias!r}")
        self.net_config = dict(dim=dim, heads=heads, layers=layers, distance_bias=distance_bias)
        self.train_config = dict(updates=updates, maps_per_update=maps_per_update, starts=starts, lr=float(lr),
                                 jitter=float(jitter), eval_every=eval_every, imitation_updates=imitation_updates)
        if not isinstance(polish, bool):
            raise ValueError(f"polish must be true or false, got {polish!r}")
        self.plan_config = dict(search_updates=search_updates, search_starts=search_starts,
                                search_lr=float(search_lr), polish=polish)
        self.threads, self.seed = threads, int(seed)
        self.history: dict[str, Any] = {}
        self._net = None
        self._sweeps: dict[tuple[int, bytes], tuple[NDArray[np.int64], int]] = {}

    def __repr__(self) -> str:
        return f"RouterAgent({self.net_config}, {self.train_config}, {self.plan_config}, seed={self.seed})"

    # ------------------------------------------------------------------ the network
    def _fresh_net(self):
        import torch

        from .model import RouterNet

        torch.manual_seed(self.seed)
        return RouterNet(**self.net_config)

    @property
    def net(self):
        """The router's network (untrained until `pretrain` or `load`)."""
        if self._net is None:
            self._net = self._fresh_net()
        return self._net

    def pretrain(self, train_tasks: Sequence[Any], env_factory: Callable[..., Any] | None = None,
                 budget_steps: int = 0, progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
        """Train the network on the occupied cells of every training layout (before and after); no env step."""
        from ..training.threads import torch_threads
        from .train import RouterTrainConfig, imitate_router, tour_teacher, train_router

        tasks = list(train_tasks)
        if not tasks:
            raise ValueError("router.pretrain needs at least one training task")
        sizes = {t.params.cells_per_side for t in tasks}
        if len(sizes) != 1:
            raise ValueError(f"router.pretrain needs training tasks of one grid size, got {sorted(sizes)}")
        c = sizes.pop()
        cell_sets = [_occupied(pos, t.params) for t in tasks for pos in (t.before, t.after)]
        checks = cell_sets[1::2][:4]
        config = dict(self.train_config)
        imitation_updates = config.pop("imitation_updates")
        imitation: dict[str, Any] = {}
        with torch_threads(self.threads):
            if imitation_updates:
                total = imitation_updates + config["updates"]
                imitation = imitate_router(self.net, cell_sets, tour_teacher(c), c, updates=imitation_updates,
                                           lr=config["lr"], eval_every=config["eval_every"], seed=self.seed,
                                           check_sets=checks,
                                           on_update=(lambda u, _: progress(u, total)) if progress else None).as_dict()
            hist = train_router(self.net, cell_sets, c, RouterTrainConfig(**config), seed=self.seed, check_sets=checks,
                                on_update=(lambda u, n: progress(imitation_updates + u, imitation_updates + n))
                                if progress else None)
        self.history = {"cells_per_side": c, "training_maps": len(cell_sets), "simulator_steps": 0,
                        "check_maps": "the first 4 training tasks' post-disaster maps", **hist.as_dict(),
                        "imitation": imitation}
        self._sweeps.clear()
        return self.history

    # ------------------------------------------------------------------ planning
    def sweep(self, cells: NDArray[np.int64], cells_per_side: int) -> tuple[NDArray[np.int64], int]:
        """(the router's closed sweep of `cells`, its length in moves), cached per map."""
        from ..training.threads import torch_threads
        from .train import search_sweep

        cells = np.unique(np.asarray(cells, dtype=np.int64))
        key = (int(cells_per_side), cells.tobytes())
        if key not in self._sweeps:
            plan = self.plan_config
            with torch_threads(self.threads):
                order, moves = search_sweep(self.net, cells, cells_per_side, updates=plan["search_updates"],
                                            max_starts=plan["search_starts"], lr=plan["search_lr"], seed=self.seed)
            if plan["polish"]:
                order, moves = polish_sweep(order, cells_per_side)
            self._sweeps[key] = (order, moves)
        return self._sweeps[key]

    def plan(self, layout: Layout, params: SystemParams, n_uavs: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        occ = layout.occupied_cells
        if occ.size == 1:
            cycle = plan_cycle(layout, params)        # one cell: it and a neighbour (nothing to order)
        else:
            cycle = self.sweep(occ, params.cells_per_side)[0]
        return cycle, choose_entries(cycle, layout, params, n_uavs)

    def maps(self, context: AgentContext) -> list[Layout]:
        """The map the agent is given: the belief at reset (the true map under v0, the deployment map under v1)."""
        know = context.knowledge
        return [layout_of_cells(cells, know.params) for cells in know.sensor_cell]

    def view(self, context: AgentContext):
        return context.knowledge

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path) -> Path:
        """Write router.json (configs, curve) and the network's weights into the directory `path`."""
        from ..checkpoint import library_versions, save_checkpoint_dir

        meta = {"agent": self.name, "seed": self.seed, "net": self.net_config, "train": self.train_config,
                "plan": self.plan_config, "threads": self.threads, "history": self.history}
        return save_checkpoint_dir(path, dict(self.net.state_dict()), meta, format=FORMAT, format_version=1,
                                   meta_file=_META, versions=library_versions())

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> "RouterAgent":
        """The agent saved in `path` (its configs and trained weights)."""
        from ..checkpoint import CheckpointError, load_checkpoint_dir

        meta, weights = load_checkpoint_dir(path, format=FORMAT, format_version=1, kind_name="a router checkpoint",
                                            meta_file=_META)
        try:
            plan = meta.get("plan") or {}
            agent = cls(**{k: meta["net"][k] for k in _NET_KEYS}, **{k: meta["train"][k] for k in _TRAIN_KEYS},
                        **{k: plan[k] for k in _PLAN_KEYS if k in plan},
                        threads=int(meta.get("threads", 1)), seed=int(meta.get("seed", 0)))
            agent.net.load_state_dict(weights, strict=True)
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: not a router checkpoint of this version ({exc})") from None
        agent.history = dict(meta.get("history") or {})
        return agent
