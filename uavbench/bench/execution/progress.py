"""What a person watches and keeps: tqdm bars per phase, and the adaptation curves as CSV / TensorBoard.

`ProgressUI` draws one bar over all cells (with the ETA) and, per worker slot, one bar of the
phase its job is in (env steps used of the budget in pre-training and adaptation). It is a
no-op with `enabled=False`. `write_curves(records, out)` writes every run's adaptation curve
to `out/curves.csv` and, when `tensorboard` is installed, to TensorBoard event files under
`out/tensorboard/` (scalar `adapt/J` against the adaptation steps).
"""

from __future__ import annotations

import csv
import importlib.util
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from ..results.records import RunRecord

__all__ = ["ProgressUI", "write_curves"]


class ProgressUI:
    """tqdm bars: the cells done of `total`, and one phase bar per worker slot."""

    def __init__(self, total: int, *, enabled: bool = True, slots: int = 1) -> None:
        self.enabled = bool(enabled) and total > 0
        self._bars: list[Any] = []
        self._overall = None
        self.counts = {"ok": 0, "failed": 0, "violation": 0}
        if not self.enabled:
            return
        from tqdm.auto import tqdm

        self._tqdm = tqdm
        self._overall = tqdm(total=total, desc="runs", unit="run", position=0, file=sys.stderr, dynamic_ncols=True)
        self._bars = [tqdm(total=1, desc=f"worker {s}", position=s + 1, file=sys.stderr, leave=False,
                           dynamic_ncols=True, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                                                          "[{elapsed}<{remaining}]") for s in range(slots)]

    def note(self, text: str) -> None:
        if self._overall is not None:
            self._overall.set_postfix_str(text, refresh=True)

    def phase(self, slot: int, label: str, phase: str, index: int | None, limit: int = 0) -> None:
        if not self._bars:
            return
        bar = self._bars[slot % len(self._bars)]
        where = "" if index is None else f" #{index}"
        bar.reset(total=max(int(limit), 1))
        bar.set_description_str(f"{label}{where} {phase}", refresh=True)

    def steps(self, slot: int, used: int, limit: int) -> None:
        if not self._bars:
            return
        bar = self._bars[slot % len(self._bars)]
        if bar.total != max(limit, 1):
            bar.total = max(limit, 1)
        bar.n = min(used, bar.total)
        bar.refresh()

    def cell_done(self, status: str) -> None:
        self.counts[status] = self.counts.get(status, 0) + 1
        if self._overall is not None:
            self._overall.update(1)
            self._overall.set_postfix(self.counts, refresh=True)

    def close(self) -> None:
        for bar in self._bars:
            bar.close()
        if self._overall is not None:
            self._overall.close()
        self._bars, self._overall = [], None


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def write_curves(records: Sequence[RunRecord], out: str | Path) -> dict[str, Any]:
    """Write the adaptation curves; returns {"csv": path, "tensorboard": folder or None}."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "curves.csv"
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["run_id", "agent", "agent_ref", "task_id", "index", "seed", "tier", "status", "point",
                         "budget_steps", "steps_used", "J"])
        for rec in records:
            for p, point in enumerate(rec.curve):
                used = rec.curve_steps_used[p] if p < len(rec.curve_steps_used) else ""
                writer.writerow([rec.run_id, rec.agent, rec.agent_ref, rec.task_id, rec.index, rec.seed, rec.tier,
                                 rec.status, p, int(point[0]), used, point[1]])
    tb_dir = None
    if importlib.util.find_spec("tensorboard") is not None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except Exception:  # torch missing or its tensorboard bridge broken: CSV only
            SummaryWriter = None
        if SummaryWriter is not None:
            tb_dir = out / "tensorboard"
            for rec in records:
                if not rec.curve:
                    continue
                run_dir = tb_dir / _slug(rec.agent) / _slug(f"{rec.task_id}_i{rec.index}_s{rec.seed}_{rec.tier}")
                writer = SummaryWriter(log_dir=str(run_dir))
                for steps, j in rec.curve:
                    if j is not None:
                        writer.add_scalar("adapt/J", float(j), int(steps))
                writer.close()
    return {"csv": path, "tensorboard": tb_dir}
