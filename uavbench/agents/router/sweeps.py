"""Sweeps as the router sees them: cells as coordinates, the eight grid symmetries, lengths in moves.

A sweep is a closed order of the occupied cells; its length in moves (the sum of the Manhattan
distances of its legs) is what the router minimises: flown as a cycle, one lap takes length x move
time plus the hover times, and the hovers do not depend on the order. The eight symmetries of the
square grid (rotations, reflections) keep every Manhattan distance, so a map and its seven images
have the same best sweeps: training draws them as more maps, inference decodes all eight and keeps
the shortest sweep.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray

__all__ = ["cell_coords", "symmetries", "sweep_lengths", "TrainingMaps"]


def cell_coords(cells: NDArray[np.int64], cells_per_side: int) -> NDArray[np.int64]:
    """(G,) flat cells -> (G, 2) integer (col, row)."""
    cells = np.asarray(cells, dtype=np.int64)
    return np.stack([cells % cells_per_side, cells // cells_per_side], axis=-1)


def symmetries(xy: torch.Tensor, cells_per_side: int) -> torch.Tensor:
    """(..., G, 2) integer coordinates -> (8, ..., G, 2): the images under the square's eight symmetries."""
    top = cells_per_side - 1
    x, y = xy[..., 0], xy[..., 1]
    images = [(x, y), (y, x), (top - x, y), (top - y, x), (x, top - y), (y, top - x), (top - x, top - y),
              (top - y, top - x)]
    return torch.stack([torch.stack(pair, dim=-1) for pair in images])


def sweep_lengths(xy: torch.Tensor, tours: torch.Tensor) -> torch.Tensor:
    """Closed-sweep lengths in moves: xy (B, G, 2) integer coords, tours (B, P, G) -> (B, P)."""
    b, p, g = tours.shape
    pts = xy.unsqueeze(1).expand(b, p, g, 2).gather(2, tours.unsqueeze(-1).expand(b, p, g, 2))
    return (pts - pts.roll(-1, dims=2)).abs().sum(dim=(-1, -2))


class TrainingMaps:
    """Draws batches of training maps from the occupied cells of the training layouts.

    One map: a training layout's occupied cells, under a random grid symmetry, a share of them
    (uniform in [0, `jitter`]) dropped, then cut or filled with random empty cells to the batch's size. Every map of a batch has the same number of cells G (drawn per
    batch from the training layouts' sizes), so a batch needs no padding.
    """

    def __init__(self, cell_sets: list[NDArray[np.int64]], cells_per_side: int, *, jitter: float = 0.1,
                 seed: int = 0) -> None:
        sets = [np.unique(np.asarray(s, dtype=np.int64)) for s in cell_sets if len(s) >= 3]
        if not sets:
            raise ValueError("the router needs training layouts with at least 3 occupied cells")
        if not 0.0 <= jitter < 1.0:
            raise ValueError(f"jitter must be in [0, 1), got {jitter!r}")
        self.sets, self.c, self.jitter = sets, int(cells_per_side), float(jitter)
        self.sizes = np.array([s.size for s in sets])
        self.rng = np.random.default_rng(seed)

    def _one(self, size: int) -> NDArray[np.int64]:
        rng = self.rng
        cells = self.sets[int(rng.integers(len(self.sets)))]
        kept = max(3, int(round(cells.size * (1.0 - rng.uniform(0.0, self.jitter)))))
        keep = rng.permutation(cells)[: min(kept, size)]
        empty = np.setdiff1d(np.arange(self.c * self.c), keep)
        chosen = np.concatenate([keep, rng.permutation(empty)[: size - keep.size]])
        return cell_coords(chosen, self.c)

    def batch(self, n_maps: int) -> torch.Tensor:
        """(n_maps, G, 2) integer coordinates, under random symmetries."""
        size = int(self.rng.choice(self.sizes))
        xy = torch.as_tensor(np.stack([self._one(size) for _ in range(n_maps)]))
        which = torch.as_tensor(self.rng.integers(0, 8, size=n_maps))
        return symmetries(xy, self.c)[which, torch.arange(n_maps)]
