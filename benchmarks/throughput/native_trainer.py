"""Training throughput of the native batched trainer against SB3 PPO, measured in the same run.

    python -m benchmarks.throughput native-trainer [--task uavbench/paper-v0] [--threads 2]
        [--iterations 3] [--repeats 3] [--out-dir benchmarks/results]

End-to-end training (rollouts + updates), in env steps per second (one UAV decision of one copy),
on the pre-disaster layouts of the task's train tasks, `--threads` torch threads (2: the two cores
the issue asks about). Rows:
  * native PPO, cell picker (the `cellpick` network: Deep-Sets pointer, 16 candidates, width 32),
    4 epochs, 64 copies per iteration and minibatches of 256 decisions (as the standard tier
    trains, there with 32 copies), and 128 copies with minibatches of 1,024 (the paper tier's preset);
  * native PPO, the paper's MLP (2 x 512 tanh) over the paper observation, four masked moves,
    64 copies per iteration, 4 epochs;
  * SB3 PPO, the paper's MLP, on the project's batched SB3 VecEnv (the quick tier's PPO config).
The rows are measured alternately `--repeats` times; the table shows medians and the ratio of
each row to SB3 PPO from the same repetitions.
"""

from __future__ import annotations

import os

import benchmarks._common  # noqa: F401  # sets the single-thread env first

import argparse
import platform
import time

import numpy as np


def native_rate(kind: str, layouts, params, iterations: int, seed: int = 0, n_envs: int = 64,
                minibatch: int = 256) -> float:
    import torch

    from uavbench.agents.native.controllers import CELL_FEATURES, CellController, MoveController
    from uavbench.agents.native.networks import CellScorer, MovePolicy
    from uavbench.agents.native.ppo import NativeTrainer, PPOConfig

    torch.manual_seed(seed)
    if kind == "cell":
        net, make = CellScorer(len(CELL_FEATURES), 32), (lambda p, n: CellController(p, n, 16))
    else:
        net, make = MovePolicy(len(layouts[0]) + 2 * params.n_cells + 1), MoveController
    trainer = NativeTrainer(net, make, params, PPOConfig(n_envs=n_envs, minibatch=minibatch, ent_coef=0.0), seed=seed)
    episode = params.max_decisions * n_envs
    trainer.train(layouts, episode)  # warm-up: compilation, allocator
    start = time.perf_counter()
    before = trainer.total_steps
    trainer.train(layouts, iterations * episode)
    return (trainer.total_steps - before) / (time.perf_counter() - start)


def sb3_rate(layouts, params, steps: int, seed: int = 0) -> float:
    import torch
    from stable_baselines3 import PPO

    from uavbench.agents.sb3.config import load_config
    from uavbench.agents.sb3.vec_env import AoISB3VecEnv

    env = AoISB3VecEnv(layouts[:8], params)
    cfg = load_config("ppo", tier="quick", phase="pretrain", transfer=True)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": list(cfg.net_arch), "activation_fn": torch.nn.Tanh}, **dict(cfg.sb3_kwargs))
    rollout = env.num_envs * model.n_steps
    model.learn(total_timesteps=rollout)  # warm-up
    total = max(rollout, steps - steps % rollout)
    start = time.perf_counter()
    model.learn(total_timesteps=total, reset_num_timesteps=True)
    return total / (time.perf_counter() - start)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default="uavbench/paper-v0", help="task variant (its train layouts)")
    parser.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    parser.add_argument("--iterations", type=int, default=3, help="timed native iterations (64 episodes each)")
    parser.add_argument("--sb3-steps", type=int, default=16384, help="env steps of the timed SB3 PPO run")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repetitions; the table shows medians")


def run(args: argparse.Namespace) -> str:
    """The markdown table of this measurement."""

    import stable_baselines3
    import torch

    torch.set_num_threads(args.threads)
    import uavbench
    from uavbench import make_task

    tasks = [make_task(args.task, "train", i) for i in range(16)]
    layouts, params = [t.before for t in tasks], tasks[0].params
    rows = {"native PPO, cell picker, 64 copies, minibatch 256": lambda: native_rate("cell", layouts, params,
                                                                                    args.iterations),
            "native PPO, cell picker, 128 copies, minibatch 1024": lambda: native_rate(
                "cell", layouts, params, max(1, args.iterations - 1), n_envs=128, minibatch=1024),
            "native PPO, the paper's MLP (4 masked moves)": lambda: native_rate("move", layouts, params,
                                                                              max(1, args.iterations // 3)),
            "SB3 PPO, the paper's MLP (batched SB3 VecEnv)": lambda: sb3_rate(layouts, params, args.sb3_steps)}
    samples: dict[str, list[float]] = {name: [] for name in rows}
    for _ in range(args.repeats):
        for name, measure in rows.items():
            samples[name].append(measure())
            print(f"{name}: {samples[name][-1]:,.0f} steps/s", flush=True)
    sb3 = np.array(samples["SB3 PPO, the paper's MLP (batched SB3 VecEnv)"])
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, {args.threads} torch "
        f"thread(s); Python {platform.python_version()}, torch {torch.__version__}, SB3 {stable_baselines3.__version__}, "
        f"uavbench {uavbench.__version__}. Task {args.task}, train layouts before the disaster; end-to-end "
        f"training (rollouts + updates); medians of {args.repeats} interleaved repetitions.",
        "",
        "| trainer | env steps/s | x SB3 PPO |",
        "|---|---:|---:|",
    ]
    for name, values in samples.items():
        v = np.array(values)
        lines.append(f"| {name} | {np.median(v):,.0f} | {np.median(v / sb3):.1f} |")
    return "\n".join(lines)
