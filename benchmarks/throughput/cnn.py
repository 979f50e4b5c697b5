"""Training throughput of the CNN over the grid against the paper's MLP: MLDRL and SB3 PPO, one core.

    python -m benchmarks.throughput cnn [--task uavbench/paper-v0] [--I 2] [--W 2]
        [--ppo-steps 4096] [--repeats 2] [--out-dir benchmarks/results]

MLDRL: one meta-iteration (full episodes, `--I` tasks x `--W` trajectories, second order, the
default hyperparameters and 512 hidden units) after an untimed warm-up one, per network, with the
time of every part. SB3: `SB3Agent(algo="ppo", tier="quick").pretrain` on `--ppo-steps` env
steps (rollouts and updates), the MLP with its config file's 2 x 512 tanh, the CNN with the
overrides of `uavbench.agents.sb3.cnn_variants` (conv stack, one 512-unit tanh layer). The networks are measured
alternately `--repeats` times; the table shows medians of env steps per second of process CPU time
(one torch thread, pinned to one core: on a shared machine CPU time is what wall time is on an
idle core).
"""

from __future__ import annotations

import os

from benchmarks._common import pin_to_one_core  # sets the single-thread env first

import argparse
import platform
import statistics
import time

NETWORKS = ("mlp", "cnn")


def mldrl_rate(task: str, network: str, n_tasks: int, w: int) -> tuple[float, int, dict[str, float]]:
    """(env steps/s, env steps, seconds per part) of one timed meta-iteration after a warm-up one."""
    from uavbench.agents.mldrl.agent import _obs_dim
    from uavbench.agents.mldrl.config import MLDRLConfig
    from uavbench.agents.mldrl.rollout import max_episode_steps
    from uavbench.agents.mldrl.trainer import MLDRLTrainer
    from uavbench.tasks import make_task

    tasks = [make_task(task, "train", i) for i in range(n_tasks)]
    params = tasks[0].params
    trainer = MLDRLTrainer(MLDRLConfig(I=n_tasks, W=w, network=network), _obs_dim(tasks[0].before, params, network),
                           params)
    layouts = [t.before for t in tasks]
    trainer.meta_iteration(layouts, max_episode_steps(params))  # warm-up
    start = time.process_time()
    log = trainer.meta_iteration(layouts, max_episode_steps(params))
    return log.env_steps / (time.process_time() - start), log.env_steps, log.times


def ppo_rate(task: str, network: str, steps: int) -> float:
    """Env steps per CPU second of SB3 PPO (quick tier) pre-training for `steps` env steps."""
    from uavbench.agents.sb3.cnn_variants import SB3_CNN_OVERRIDES
    from uavbench.agents.sb3.agent import SB3Agent
    from uavbench.tasks import make_task

    overrides = dict(SB3_CNN_OVERRIDES) if network == "cnn" else None
    agent = SB3Agent(algo="ppo", transfer=True, tier="quick", overrides=overrides)
    tasks = [make_task(task, "train", i) for i in range(8)]
    start = time.process_time()
    summary = agent.pretrain(tasks, budget_steps=steps)
    return summary["steps"] / (time.process_time() - start)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default="uavbench/paper-v0")
    parser.add_argument("--I", type=int, default=2, help="MLDRL tasks per meta-iteration")
    parser.add_argument("--W", type=int, default=2, help="MLDRL trajectories per task")
    parser.add_argument("--ppo-steps", type=int, default=4096, help="env steps of the PPO pre-training")
    parser.add_argument("--repeats", type=int, default=2, help="alternated repetitions; the table shows medians")
    parser.add_argument("--skip", choices=("mldrl", "ppo"), default=None, help="leave one of the two out")


def run(args: argparse.Namespace) -> str:
    """The markdown table of this measurement."""

    pinning = pin_to_one_core()
    import torch

    torch.set_num_threads(1)
    from uavbench.agents.mldrl.timing import set_clock

    set_clock("cpu")  # the parts in CPU time too
    mldrl: dict[str, list[float]] = {n: [] for n in NETWORKS}
    parts: dict[str, dict[str, float]] = {}
    ppo: dict[str, list[float]] = {n: [] for n in NETWORKS}
    steps = {}
    for r in range(args.repeats):
        for net in NETWORKS:
            if args.skip != "mldrl":
                rate, steps[net], parts[net] = mldrl_rate(args.task, net, args.I, args.W)
                mldrl[net].append(rate)
                print(f"repeat {r} MLDRL {net}: {rate:,.0f} env steps/s", flush=True)
            if args.skip != "ppo":
                ppo[net].append(ppo_rate(args.task, net, args.ppo_steps))
                print(f"repeat {r} PPO {net}: {ppo[net][-1]:,.0f} env steps/s", flush=True)

    lines = [f"# CNN over the grid vs the paper's MLP: training throughput on {args.task}", "",
             f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, torch "
             f"{torch.__version__}, one thread, {pinning}; medians of {args.repeats} alternated repetition(s), "
             "env steps per second of process CPU time.", "",
             "| learner | mlp | cnn | cnn / mlp |", "|---|---:|---:|---:|"]
    if args.skip != "mldrl":
        m, c = statistics.median(mldrl["mlp"]), statistics.median(mldrl["cnn"])
        lines.append(f"| MLDRL meta-iteration (I = {args.I}, W = {args.W}, {steps['mlp']:,} env steps) | {m:,.0f} | "
                     f"{c:,.0f} | {c / m:.2f} |")
    if args.skip != "ppo":
        m, c = statistics.median(ppo["mlp"]), statistics.median(ppo["cnn"])
        lines.append(f"| SB3 PPO pre-training (quick tier, {args.ppo_steps:,} env steps) | {m:,.0f} | {c:,.0f} | "
                     f"{c / m:.2f} |")
    if parts:
        lines += ["", "MLDRL CPU seconds per part of the meta-iteration (last repetition):", "", "| part | mlp | cnn |",
                  "|---|---:|---:|"]
        for key in parts["mlp"]:
            lines.append(f"| {key} | {parts['mlp'][key]:.2f} | {parts['cnn'][key]:.2f} |")
    try:
        load = os.getloadavg()
        lines += ["", f"Load average at the end (1/5/15 min): {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}."]
    except OSError:
        pass
    return "\n".join(lines)
