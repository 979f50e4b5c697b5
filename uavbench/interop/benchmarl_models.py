"""A BenchMARL model over the per-cell table (obs_mode "cells"): one logit per cell, a pooled value.

    >>> from uavbench.interop.benchmarl_models import CellPointerConfig
    >>> experiment = make_experiment("mappo", UavbenchTask.FLEET_K2, model="cell_pointer", ...)

BenchMARL's MLP reads the (C*C, F) table flattened, so it must learn the same rule once per cell
from a 1,400-wide input: on fleet-k2 it ends worse than random cells (docs/interop.md). This model
is the pointer network that a choice among cells asks for (the same design as `sb3-maskppo`'s
policy): one MLP shared by every cell embeds each row; the actor scores each cell from its embedding
and the UAV's pooled context, so the action distribution is over cells whatever C; the critic is an
MLP of the mean- and max-pooled embeddings (a centralised critic, MAPPO's, also pools over the UAVs).
`candidates=k > 0` keeps only the k occupied cells of largest max-AoI (column `max_aoi`; the UAV's
own cell excluded) selectable, as `sb3-maskppo`'s candidate cut, read from the observation alone; the
other cells get a logit of -1e9 (above the mask's fill, so a UAV whose mask allows no candidate still
draws within its mask), and only the k rows are embedded: a step costs k rows, not C*C.
Registered in BenchMARL's `model_config_registry` as "cell_pointer" when this module is imported.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._deps import require

require("benchmarl", "uavbench.interop.benchmarl_models")

import torch  # noqa: E402
from benchmarl.models import model_config_registry  # noqa: E402
from benchmarl.models.common import Model, ModelConfig  # noqa: E402
from tensordict import TensorDictBase  # noqa: E402
from torch import nn  # noqa: E402

from ..core.observe import CELL_FEATURES  # noqa: E402

__all__ = ["CellPointer", "CellPointerConfig", "MODEL_NAME"]

#: The model's name in BenchMARL's registry (what `make_experiment(model=...)` and saved policies name).
MODEL_NAME = "cell_pointer"

_COUNT, _MAX_AOI, _OWN = (CELL_FEATURES.index(n) for n in ("count", "max_aoi", "own"))
_CUT = -1e9   # the logit of a cell outside the candidates: above the mask's fill value, so a lone allowed cell stays drawable
_BASE = ("input_spec", "output_spec", "agent_group", "input_has_agent_dim", "n_agents", "centralised",
         "share_params", "device", "action_spec", "model_index", "is_critic")


def candidates_of(obs: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., J, F) tables -> ((..., k) cell indices, (..., k) bool "selectable"): the k believed-occupied cells
    (not the UAV's own) of largest max-AoI (ties broken by index); slots past the occupied cells are not selectable."""
    allowed = (obs[..., _COUNT] > 0) & (obs[..., _OWN] <= 0)
    score = torch.where(allowed, obs[..., _MAX_AOI], torch.full_like(obs[..., _MAX_AOI], -torch.inf))
    top = score.topk(min(k, score.shape[-1]), dim=-1)
    return top.indices, torch.isfinite(top.values)


class CellPointer(Model):
    """Per-cell logits (actor) or a pooled value (critic) from (..., K, J, F) per-cell tables (module doc).

    With `candidates=k > 0` only the k candidate rows are embedded (the others get no logit), so a step
    costs k rows, not J: the critic pools them too, beside the mean of the raw table over all cells.
    The weights are shared by every cell and every UAV (a UAV is told apart by its own columns), so
    `share_params=False` changes nothing but the copies BenchMARL keeps.
    """

    def __init__(self, hidden: int, candidates: int, **kwargs) -> None:
        super().__init__(**{k: kwargs.pop(k) for k in _BASE})
        if kwargs:
            raise TypeError(f"CellPointer got unknown arguments {sorted(kwargs)}")
        self.hidden, self.candidates = int(hidden), int(candidates)
        shape = self.input_spec[self.in_keys[0]].shape
        n_features = int(shape[-1])
        self.n_cells = int(shape[-2])
        h = self.hidden
        self.embed = nn.Sequential(nn.Linear(n_features, h, device=self.device), nn.ReLU(),
                                   nn.Linear(h, h, device=self.device), nn.ReLU())
        out = int(self.output_leaf_spec.shape[-1])
        if self.is_critic:
            view = 2 * h + n_features
            width = 2 * view if self.centralised and self.output_has_agent_dim else view
            self.head = nn.Sequential(nn.Linear(width, h, device=self.device), nn.ReLU(),
                                      nn.Linear(h, out, device=self.device))
        else:
            if out != self.n_cells:
                raise ValueError(f"CellPointer scores cells: the action space has {out} actions, the table "
                                 f"{self.n_cells} rows (train it on action_mode='cell')")
            self.head = nn.Linear(3 * h, 1, device=self.device)
            nn.init.orthogonal_(self.head.weight, gain=0.01)
            nn.init.zeros_(self.head.bias)

    def _perform_checks(self) -> None:
        super()._perform_checks()
        if len(self.in_keys) != 1:
            raise ValueError(f"CellPointer reads one input, the per-cell table; got {self.in_keys}")
        shape = self.input_spec[self.in_keys[0]].shape
        if not self.input_has_agent_dim or len(shape) != 3 or shape[0] != self.n_agents:
            raise ValueError(f"CellPointer needs the (K, J, F) per-cell table of obs_mode='cells' (not flattened: "
                             f"task config flatten_cells=False), got an input of shape {tuple(shape)}")

    def _rows(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """The rows embedded: (..., K, k, F) candidates with their indices and selectability, or every row."""
        if self.candidates <= 0:
            return x, None, None
        idx, ok = candidates_of(x, self.candidates)
        rows = torch.gather(x, -2, idx.unsqueeze(-1).expand(*idx.shape, x.shape[-1]))
        return rows, idx, ok

    def _forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        x = tensordict.get(self.in_keys[0])                       # (..., K, J, F)
        rows, idx, ok = self._rows(x)
        h = self.embed(rows)                                      # (..., K, k or J, H)
        if self.is_critic:
            view = torch.cat([h.mean(dim=-2), h.amax(dim=-2), x.mean(dim=-2)], dim=-1)   # (..., K, 2H + F)
            if not self.centralised:
                res = self.head(view)
            elif self.output_has_agent_dim:
                team = view.mean(dim=-2, keepdim=True).expand_as(view)
                res = self.head(torch.cat([view, team], dim=-1))
            else:
                res = self.head(view.mean(dim=-2))
        else:
            context = torch.cat([h.mean(dim=-2, keepdim=True), h.amax(dim=-2, keepdim=True)], dim=-1)
            scores = self.head(torch.cat([h, context.expand(*h.shape[:-1], context.shape[-1])], dim=-1)).squeeze(-1)
            if idx is None:
                res = scores
            else:
                scores = torch.where(ok, scores, torch.full_like(scores, _CUT))
                res = torch.full(x.shape[:-1], _CUT, dtype=scores.dtype, device=scores.device).scatter(-1, idx, scores)
        tensordict.set(self.out_key, res)
        return tensordict


@dataclass
class CellPointerConfig(ModelConfig):
    """BenchMARL config of `CellPointer`: `hidden` units per layer, `candidates` (0: every cell)."""

    hidden: int = 64
    candidates: int = 8

    @staticmethod
    def associated_class():
        return CellPointer


model_config_registry.setdefault(MODEL_NAME, CellPointerConfig)
