"""Training throughput of SB3 PPO on uavbench: our batched VecEnv adaptor against SB3's DummyVecEnv.

    python -m benchmarks.throughput sb3 [--task uavbench/density-n40-v0] [--steps 8192]
                                        [--repeats 3] [--out-dir benchmarks/results]

One process, one torch thread, pinned to one core; the two envs are measured alternately
`--repeats` times and the medians reported. Three columns per env:
  * env only: random actions through the SB3 VecEnv API (no network);
  * PPO rollout: SB3 PPO collecting rollouts (policy forward pass + env), no update;
  * PPO learn: rollouts + updates, the end-to-end training throughput.
PPO is the quick tier's (uavbench/agents/configs/ppo.toml: 8 copies, n_steps 256, minibatch 512,
4 epochs, 2 x 512 tanh) on the pre-disaster layouts of the task's first 8 train tasks. An env
step is one UAV decision of one copy.
"""

from __future__ import annotations

import os

from benchmarks._common import pin_to_one_core  # sets the single-thread env first

import argparse
import platform
import time

import numpy as np


def env_only(env, seconds: float) -> float:
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 4, size=(256, env.num_envs))
    for i in range(20):
        env.step(actions[i])
    done, start, i = 0, time.perf_counter(), 0
    while (elapsed := time.perf_counter() - start) < seconds:
        env.step(actions[i & 255])
        i += 1
        done += env.num_envs
    return done / elapsed


def ppo_rates(env, steps: int, seed: int = 0) -> tuple[float, float]:
    import torch
    from stable_baselines3 import PPO

    from uavbench.agents.sb3.config import load_config

    cfg = load_config("ppo", tier="quick", phase="pretrain", transfer=True)
    kwargs = dict(cfg.sb3_kwargs)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": list(cfg.net_arch), "activation_fn": torch.nn.Tanh}, **kwargs)
    rollout = env.num_envs * model.n_steps
    # rollouts only
    _, callback = model._setup_learn(rollout, None, True, "bench", False)
    model.collect_rollouts(env, callback, model.rollout_buffer, model.n_steps)  # warm-up
    start = time.perf_counter()
    for _ in range(2):
        model.collect_rollouts(env, callback, model.rollout_buffer, model.n_steps)
    collect = 2 * rollout / (time.perf_counter() - start)
    # end to end
    total = max(rollout, steps - steps % rollout)
    start = time.perf_counter()
    model.learn(total_timesteps=total, reset_num_timesteps=True)
    learn = total / (time.perf_counter() - start)
    return collect, learn


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--task", default="uavbench/density-n40-v0", help="task variant (its train layouts)")
    parser.add_argument("--steps", type=int, default=8192, help="env steps of the end-to-end PPO run")
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time of the env-only rows")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repetitions; the table shows medians")


def run(args: argparse.Namespace) -> str:
    """The markdown table of this measurement."""

    pinning = pin_to_one_core()
    import stable_baselines3
    import torch

    torch.set_num_threads(1)
    import uavbench
    from uavbench import make_task
    from uavbench.agents.sb3.vec_env import AoISB3VecEnv, make_dummy_vec_env

    tasks = [make_task(args.task, "train", i) for i in range(8)]
    layouts, params = [t.before for t in tasks], tasks[0].params
    makers = {
        "AoISB3VecEnv (one batched AoIVectorEnv)": lambda: AoISB3VecEnv(layouts, params),
        "DummyVecEnv of 8 AoIEnv": lambda: make_dummy_vec_env(layouts, params),
    }
    samples: dict[str, list[tuple[float, float, float]]] = {name: [] for name in makers}
    for _ in range(args.repeats):  # interleaved, so that a busy moment of a shared machine hits both
        for name, make in makers.items():
            only = env_only(make(), args.seconds)
            samples[name].append((only, *ppo_rates(make(), args.steps)))
    rows = [(name, *np.median(np.array(values), axis=0)) for name, values in samples.items()]

    obs_dim = AoISB3VecEnv(layouts[:1], params).observation_space.shape[0]
    lines = [
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores ({pinning}), 1 torch thread; "
        f"Python {platform.python_version()}, torch {torch.__version__}, SB3 {stable_baselines3.__version__}, "
        f"uavbench {uavbench.__version__}. Task {args.task} (obs {obs_dim}), PPO quick tier, "
        f"{args.steps} env steps end to end; medians of {args.repeats} interleaved repetitions.",
        "",
        "| VecEnv | env only (steps/s) | PPO rollout (steps/s) | PPO learn (steps/s) |",
        "|---|---:|---:|---:|",
    ]
    lines += [f"| {n} | {a:,.0f} | {b:,.0f} | {c:,.0f} |" for n, a, b, c in rows]
    return "\n".join(lines)
