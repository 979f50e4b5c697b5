"""The router's learning curve (issue 25): sweep length against the tour's, over POMO updates.

    python -m benchmarks.experiments.router_curve --updates 400 --threads 2 \\
        --out benchmarks/results/router_curve.json

Trains the `router` network (uavbench/agents/router) on the training layouts of a task family, as
`RouterAgent.pretrain` does, and at every `--eval-every` updates decodes the sweep of each held-out
test task's post-disaster map (greedy, all starts, 8 symmetries) and divides its length in moves by
the OR-Tools tour's (`uavbench.tasks.tsp.solve_tour`, the `tour` reference's cycle). A ratio of 1.00
is the tour's cycle; J follows the sweep length closely (docs/router.md). Writes a JSON record and a
PNG plot beside it.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="uavbench/paper-v0")
    ap.add_argument("--updates", type=int, default=400)
    ap.add_argument("--eval-every", type=int, default=50)
    ap.add_argument("--dim", type=int, default=128)
    ap.add_argument("--layers", type=int, default=3)
    ap.add_argument("--distance-bias", action="store_true", help="the network's nearest-neighbour prior (model.py)")
    ap.add_argument("--imitate", type=int, default=0, help="teacher-forcing updates on the training maps' tours first")
    ap.add_argument("--starts", type=int, default=32)
    ap.add_argument("--maps", type=int, default=16)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tests", type=int, default=5, help="held-out test tasks scored at every point")
    ap.add_argument("--out", default=None, help="JSON record (a .png plot is written beside it)")
    ap.add_argument("--save", default=None, help="also save the trained router as a checkpoint directory")
    args = ap.parse_args()

    import torch

    from uavbench.agents.router.model import RouterNet
    from uavbench.agents.router.train import (RouterTrainConfig, decode_sweep, imitate_router, tour_teacher,
                                              train_router)
    from uavbench.core.layout import compile_layout
    from uavbench.tasks.registry import make_task, n_tasks
    from uavbench.tasks.tsp import solve_tour

    torch.set_num_threads(args.threads)
    params = make_task(args.task, "train", 0).params
    c = params.cells_per_side
    train_sets = []
    for i in range(n_tasks(args.task, "train")):
        task = make_task(args.task, "train", i)
        for pos in (task.before, task.after):
            train_sets.append(compile_layout(pos, task.params).occupied_cells)
    tests = [compile_layout(make_task(args.task, "test", i).after, params).occupied_cells for i in range(args.tests)]
    tour_moves = [solve_tour(cells, c).moves for cells in tests]

    torch.manual_seed(args.seed)
    net = RouterNet(dim=args.dim, heads=8, layers=args.layers, distance_bias=args.distance_bias)
    config = RouterTrainConfig(updates=args.updates, maps_per_update=args.maps, starts=args.starts, lr=args.lr,
                               eval_every=args.eval_every)
    points: list[dict] = []
    t0 = time.perf_counter()
    decode_total = 0.0

    def score(update: int) -> None:
        nonlocal decode_total
        t = time.perf_counter()
        moves = [decode_sweep(net, cells, c)[1] for cells in tests]
        ratio = float(np.mean(np.asarray(moves) / np.asarray(tour_moves)))
        spent = time.perf_counter() - t
        points.append(dict(update=update, train_wall_s=round(t - t0 - decode_total, 1), moves=moves,
                           ratio=round(ratio, 4), decode_s=round(spent, 1)))
        decode_total += spent
        print(f"update {update:5d}  sweep/tour {ratio:.4f}  moves {moves}  tour {tour_moves}", flush=True)

    score(0)
    imitation = None
    offset = 0
    if args.imitate:
        imitation = imitate_router(net, train_sets, tour_teacher(c), c, updates=args.imitate, lr=args.lr,
                                   eval_every=args.eval_every, seed=args.seed, check_sets=tests[:1],
                                   on_check=score).as_dict()
        offset = args.imitate
    history = train_router(net, train_sets, c, config, seed=args.seed, check_sets=tests[:1],
                           on_check=lambda u: score(offset + u))
    if args.save:
        from uavbench.agents.router.agent import RouterAgent

        agent = RouterAgent(dim=args.dim, layers=args.layers, distance_bias=args.distance_bias,
                            imitation_updates=args.imitate, updates=args.updates, maps_per_update=args.maps,
                            starts=args.starts, lr=args.lr, eval_every=args.eval_every, threads=args.threads,
                            seed=args.seed)
        agent.net.load_state_dict(net.state_dict())
        agent.history = {"cells_per_side": c, "training_maps": len(train_sets), "simulator_steps": 0,
                         **history.as_dict(), "imitation": imitation or {}}
        print(f"saved {agent.save(args.save)}")
    record = dict(task=args.task, args=vars(args), tour_moves=tour_moves, points=points, history=history.as_dict(),
                  imitation=imitation,
                  machine=platform.processor() or platform.machine(), torch=torch.__version__)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(record, indent=1))
        _plot(record, out.with_suffix(".png"))
        print(f"wrote {out} and {out.with_suffix('.png')}")


def _plot(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = record["points"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([p["update"] for p in pts], [p["ratio"] for p in pts], marker="o", label="router sweep / tour")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="tour (OR-Tools)")
    ax.axhline(1.05, color="grey", lw=0.8, ls=":", label="+5 %")
    if record.get("imitation"):
        ax.axvline(record["args"]["imitate"], color="grey", lw=0.8)
        ax.set_xlabel("updates (imitation of the tour, then POMO)")
    else:
        ax.set_xlabel("POMO updates")
    ax.set_ylabel("sweep length / tour length")
    ax.set_title(f"router on {record['task']} test maps")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
