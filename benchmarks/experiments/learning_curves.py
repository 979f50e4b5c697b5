"""Learning curves of the learned references on a task family: J on held-out test tasks against env steps.

    python -m benchmarks.experiments.learning_curves --agent cellpick [--task uavbench/paper-v0]
        [--tier standard] [--steps 10000000] [--every 250000] [--seed 0] [--threads 1]
        [--csv leaderboards/paper/curves/cellpick.csv] [--state leaderboards/paper/curves/state/cellpick]
    python -m benchmarks.experiments.learning_curves --agent mldrl --tier paper --steps 20000000 \\
        --state leaderboards/paper/curves/state/mldrl
    python -m benchmarks.experiments.learning_curves --plot leaderboards/paper/curves/*.csv \\
        --png leaderboards/paper/learning_curves.png --summary benchmarks/results/learning_curves.md

Pre-trains the agent as `pretrain` does (the `--tier` preset: copies per iteration, MLDRL's I and
W; for `cellpick` the standard tier's imitation steps first) but on a budget of `--steps`, and every
`--every` env steps evaluates the current policy, without adaptation, on the post-disaster layouts
of test tasks 0-4 (one episode each, the agent's own act mode): the zero-shot J a reader would get
from a checkpoint of that budget. Native agents and MLDRL continue their training across
`pretrain` calls; MLDRL is called one whole meta-iteration at a time (2 I W episodes), so that no
iteration is cut short by the points.

Rows are appended to the CSV as they come, so a run that is stopped keeps its points. With
`--state DIR`, the agent is saved after every point as its own checkpoint (`agent.save`: tensors in
safetensors or `weights.pt` read with `weights_only=True`, the rest JSON; never a pickle) with a
`curve.json` beside it (agent, task, seed, tier, wall clock), and a later run with the same `--state`
continues from the last point (`load_saved_agent`: weights, history and step count), so a curve of many
CPU-hours can be computed over several sittings or machines. The optimiser's moments and the random
generators start afresh at a resume, so a resumed curve is continuous but not bit-identical to one run in
a single sitting. A state is a cache to resume from, not a result: it is not committed (`.gitignore`);
rebuild one by re-running the command that made the curve (the CSV keeps the points).
The plot draws every CSV with the greedy heuristic and the tour on the same test tasks as lines,
and prints (`--summary`: writes) whether each curve has flattened: the slope of J on log2(steps)
over its last doubling of steps, with a 95 % CI; "still falling" when the whole CI is below 0.
"""

from __future__ import annotations

from benchmarks._common import emit_table  # sets the single-thread env first (import before numpy)

import argparse
import csv
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

def _test_layouts(task_id: str, n: int):
    from uavbench.tasks import make_task

    return [make_task(task_id, "test", i) for i in range(n)]


def _evaluate(agent, tests) -> float:
    from uavbench.agents import evaluate

    return float(np.mean([evaluate(agent, t.task_id, "test", t.index, episodes=1, seed=0, bound=False).mean("J")
                          for t in tests]))


def _iteration_budget(agent, params) -> int | None:
    """Env steps of one whole training iteration where a chunk must not cut one short (MLDRL), else None."""
    cfg = agent.config
    if hasattr(cfg, "I") and hasattr(cfg, "W"):
        return 2 * cfg.I * cfg.W * params.max_decisions
    return None


def _train_j(history: list[dict], start: int) -> str:
    """Mean J of the training episodes of the last (up to 4) iterations since `start`."""
    values = [h.get("mean_J", h.get("pre_J")) for h in history[start:]]
    values = [float(v) for v in values if v is not None and np.isfinite(v)]
    return f"{np.mean(values[-4:]):.2f}" if values else ""


#: The file beside the agent's checkpoint in a `--state` folder: what curve it belongs to, the wall clock so far.
STATE_FILE = "curve.json"


def _save_state(path: Path, agent, info: dict) -> None:
    """Save `agent` (its own pickle-free checkpoint) and `info` (JSON) to the folder `path`, atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    agent.save(tmp)
    (tmp / STATE_FILE).write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
    old = path.with_name(path.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)  # a run killed while writing keeps the previous state (in .old at worst)
    shutil.rmtree(old, ignore_errors=True)


def _load_state(path: Path):
    """(agent, info) of a `--state` folder; the agent through `load_saved_agent`, which unpickles nothing."""
    from uavbench.agents.saved import load_saved_agent

    if not (path / STATE_FILE).is_file():
        raise SystemExit(f"{path} is not a learning-curve state (no {STATE_FILE}); states are folders now "
                         "(older .pkl states are not read: rebuild the state by re-running the curve)")
    return load_saved_agent(path), json.loads((path / STATE_FILE).read_text())


def train_curve(args: argparse.Namespace) -> None:
    import torch

    torch.set_num_threads(args.threads)
    from uavbench.agents import make_agent
    from uavbench.tasks import make_task, task_spec

    spec = task_spec(args.task)
    tasks = [make_task(args.task, "train", i) for i in range(spec.train_seeds.count)]
    tests = _test_layouts(args.task, args.test_tasks)
    state = None
    if args.state is not None and args.state.exists():
        agent, state = _load_state(args.state)
        if (state["agent_name"], state["task"], state["seed"], state["tier"]) != (args.agent, args.task, args.seed,
                                                                              args.tier):
            raise SystemExit(f"{args.state} holds the curve of {state['agent_name']} on {state['task']} (seed "
                             f"{state['seed']}, tier {state['tier']}), not this one: pass another --state")
        wall_before = float(state["wall_s"])
        print(f"resuming {args.agent} from {agent_steps(agent):,} env steps ({args.state})", flush=True)
    else:
        agent, wall_before = make_agent(args.agent, tier=args.tier, seed=args.seed), 0.0
    args.csv.parent.mkdir(parents=True, exist_ok=True)
    fresh = not args.csv.exists()
    with args.csv.open("a", newline="") as fh:
        writer = csv.writer(fh)
        if fresh:
            writer.writerow(["agent", "task", "seed", "env_steps", "test_J", "train_J", "wall_s"])
        start = time.perf_counter()

        def wall() -> float:
            return wall_before + time.perf_counter() - start

        def point(history_start: int) -> None:
            j = _evaluate(agent, tests)
            steps = agent_steps(agent)
            writer.writerow([args.agent, args.task, args.seed, steps, f"{j:.2f}",
                             _train_j(agent.history, history_start), f"{wall():.1f}"])
            fh.flush()
            print(f"{args.agent} {steps:,} steps: test J {j:,.0f} ({wall():,.0f} s)", flush=True)
            if args.state is not None:
                _save_state(args.state, agent, {"agent_name": args.agent, "task": args.task, "seed": args.seed,
                                                "tier": args.tier, "wall_s": wall()})

        teacher = getattr(agent.config, "teacher", None)
        if state is None and teacher is not None and args.imitation_steps > 0:
            agent.config = agent.config.replace(imitation_fraction=1.0)
            agent.pretrain(tasks, None, args.imitation_steps)
            point(0)
        if teacher is not None:
            agent.config = agent.config.replace(imitation_fraction=0.0)  # the rest is PPO
        chunk = _iteration_budget(agent, tasks[0].params)
        while agent_steps(agent) < args.steps:
            before, history_start = agent_steps(agent), len(agent.history)
            target = min(before + args.every, args.steps)
            if chunk is None:
                agent.pretrain(tasks, None, target - before)
            else:  # whole iterations only, as many as reach the next point
                while agent_steps(agent) + chunk <= args.steps:
                    agent.pretrain(tasks, None, chunk)
                    if agent_steps(agent) >= target:
                        break
            if agent_steps(agent) == before:  # less than one iteration left
                break
            point(history_start)


def agent_steps(agent) -> int:
    """Env steps the agent has pre-trained on so far (native agents count them; MLDRL's trainer does)."""
    if hasattr(agent, "total_steps"):
        return int(agent.total_steps)
    trainer = getattr(agent, "trainer", None)
    return int(trainer.total_steps) if trainer is not None else 0


def last_doubling_trend(points: list[tuple[int, float]]) -> dict[str, float] | None:
    """Has a curve flattened? The OLS slope of test J on log2(env steps) over its last doubling of steps.

    The slope is the change of J per doubling of the budget, with its 95 % confidence interval (Student
    t on the regression's standard error); None with fewer than 4 points in the last doubling.
    """
    from scipy import stats

    last = max(s for s, _ in points)
    window = sorted(p for p in points if p[0] >= last / 2)
    if len(window) < 4:
        return None
    fit = stats.linregress(np.log2([s for s, _ in window]), [j for _, j in window])
    half = float(stats.t.ppf(0.975, len(window) - 2) * fit.stderr)
    return {"from": float(window[0][0]), "to": float(last), "points": float(len(window)),
            "mean_J": float(np.mean([j for _, j in window])), "slope": float(fit.slope),
            "low": float(fit.slope) - half, "high": float(fit.slope) + half}


def trend_verdict(trend: dict[str, float] | None) -> str:
    if trend is None:
        return "too few points"
    if trend["high"] < 0:
        return "still falling"
    if trend["low"] > 0:
        return "rising"
    return "no trend (the CI holds 0)"


def trend_table(series: dict[str, list[tuple[int, float]]]) -> str:
    """Markdown: per curve, its first and last points and the trend of its last doubling."""
    rows = ["| agent | first point | last point | last doubling (points) | mean J there | "
            "J change per doubling [95% CI] | verdict |", "|---|---:|---:|---|---:|---:|---|"]
    for name, points in sorted(series.items()):
        points = sorted(points)
        trend = last_doubling_trend(points)
        (s0, j0), (s1, j1) = points[0], points[-1]
        span = "" if trend is None else (f"{trend['from'] / 1e6:.2f}-{trend['to'] / 1e6:.2f} M "
                                         f"({trend['points']:.0f})")
        mean = "" if trend is None else f"{trend['mean_J']:,.0f}"
        slope = "" if trend is None else f"{trend['slope']:+,.0f} [{trend['low']:+,.0f}, {trend['high']:+,.0f}]"
        rows.append(f"| {name} | {j0:,.0f} at {s0 / 1e6:.2f} M | {j1:,.0f} at {s1 / 1e6:.2f} M | {span} | "
                    f"{mean} | {slope} | {trend_verdict(trend)} |")
    return "\n".join(rows)


def plot(args: argparse.Namespace) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavbench.agents import evaluate

    series: dict[str, list[tuple[int, float]]] = {}
    task = None
    for path in args.plot:
        with open(path) as fh:
            for row in csv.DictReader(fh):
                series.setdefault(row["agent"], []).append((int(row["env_steps"]), float(row["test_J"])))
                task = row["task"]
    fig, ax = plt.subplots(figsize=(8, 5))
    for name, points in sorted(series.items()):
        points.sort()
        trend = last_doubling_trend(points)
        label = name if trend is None else (f"{name} (last doubling: {trend['slope']:+,.0f} "
                                            f"[{trend['low']:+,.0f}, {trend['high']:+,.0f}] per doubling)")
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", ms=3, label=label)
    if task is not None:
        tests = _test_layouts(task, args.test_tasks)
        for ref, style in (("greedy-max-aoi", "--"), ("tour", ":")):
            j = float(np.mean([evaluate(ref, t.task_id, "test", t.index, episodes=1, bound=False).mean("J")
                               for t in tests]))
            ax.axhline(j, ls=style, color="k", lw=1, label=f"{ref} ({j:,.0f})")
    ax.set_xscale("log")
    ax.set_xlabel("pre-training env steps")
    ax.set_ylabel(f"J on test tasks 0-{args.test_tasks - 1} (zero-shot, lower is better)")
    ax.set_title(f"Learning curves on {task}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=120)
    print(args.png)
    emit_table(trend_table(series), args.summary)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agent", default="cellpick",
                        help="a learned reference whose training continues across pretrain calls: cellpick, "
                             "cellpick-rl, ppo-mlp or mldrl")
    parser.add_argument("--task", default="uavbench/paper-v0")
    parser.add_argument("--tier", default="standard",
                        help="the budget tier whose preset configures the agent (copies per iteration; MLDRL's "
                             "I and W)")
    parser.add_argument("--steps", type=int, default=10_000_000, help="pre-training env steps in all")
    parser.add_argument("--every", type=int, default=250_000, help="env steps between evaluations")
    parser.add_argument("--imitation-steps", type=int, default=90_000,
                        help="env steps of imitation first, for agents with a teacher (default: the standard "
                             "tier's share, 30 %% of 300,000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--test-tasks", type=int, default=5)
    parser.add_argument("--csv", type=Path, default=None, help="append the points here")
    parser.add_argument("--state", type=Path, default=None,
                        help="save the agent's checkpoint (a folder, no pickle) here after every point, and resume "
                             "from it if it exists")
    parser.add_argument("--plot", nargs="+", default=None, help="draw these CSVs instead of training")
    parser.add_argument("--png", type=Path, default=Path("leaderboards/paper/learning_curves.png"))
    parser.add_argument("--summary", type=Path, default=None,
                        help="with --plot: also write the table of trends (has each curve flattened?) here")
    args = parser.parse_args()
    if args.plot:
        plot(args)
        return
    if args.csv is None:
        args.csv = Path(f"leaderboards/paper/curves/{args.agent}.csv")
    train_curve(args)


if __name__ == "__main__":
    main()
