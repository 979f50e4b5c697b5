"""Training throughput of MLDRL on this machine, the time per meta-iteration and its breakdown.

    python -m benchmarks.throughput mldrl [--task uavbench/paper-v0] [--I 4] [--W 4] [--iters 2]
        [--threads 1] [--horizon SECONDS] [--inner-lr 0.1] [--no-codec] [--out-dir benchmarks/results]

Runs `--warmup` + `--iters` meta-iterations of Algorithm 1 (full episodes unless `--horizon`
shortens them) on the task family's train layouts and times every part: the rollouts (simulator
vs network: encoding, policy forward and sampling), the value function (GAE values + Adam fit),
the inner step, the meta-gradient, CG with its Fisher-vector products, the line search.

Extrapolation to the paper's scale (I = 20, W = 20, full 1800 s episodes): the simulator and the
per-step network forward are *measured* at B = I * W = 400 copies (one episode's worth of steps,
outside training); the learning parts are scaled by the number of stored states (I * W * steps per
copy), which is how their cost grows (every one is a pass over all states or a fixed subsample
fraction of them). Env steps count `num_envs` per vector-env step, as the tiers do.
"""

from __future__ import annotations

import os

import benchmarks._common  # noqa: F401  # sets the single-thread env first

import argparse
import platform
import time

import numpy as np

PAPER_I, PAPER_W = 20, 20
LEARN_KEYS = ("value", "inner_step", "meta_gradient", "cg_fvp", "line_search")
LABELS = {
    "rollout_sim": "rollout: simulator (env.step)",
    "rollout_net": "rollout: network (encode, forward, sample)",
    "value": "value function (GAE values, Adam fit)",
    "inner_step": "inner step (eq. 19, all tasks) + batching",
    "meta_gradient": "meta-gradient (through the inner step)",
    "cg_fvp": "CG with Fisher-vector products",
    "line_search": "line search (KL, surrogate)",
}


def _rollout_rates(task_id: str, params, hidden: int, steps: int, torch) -> tuple[float, float]:
    """Seconds per step of the simulator and of the batched policy (grouped over 20 tasks) at B = 400."""
    from uavbench.agents.mldrl.trainer import MLDRLTrainer
    from uavbench.agents.mldrl.config import MLDRLConfig
    from uavbench.agents.mldrl.timing import clock
    from uavbench.envs import AoIVectorEnv
    from uavbench.tasks import make_task, task_spec

    tasks = [make_task(task_id, "train", i % task_spec(task_id).train_seeds.count) for i in range(PAPER_I)]
    env = AoIVectorEnv(PAPER_I * PAPER_W, layouts=[t.before for t in tasks for _ in range(PAPER_W)], params=params,
                       autoreset_mode="same_step")
    obs, _ = env.reset()
    trainer = MLDRLTrainer(MLDRLConfig(I=PAPER_I, W=PAPER_W, hidden=hidden), obs.shape[1], params)
    stacked = {k: v.unsqueeze(0).repeat(PAPER_I, *([1] * v.dim())) for k, v in trainer.theta.items()}
    policy = trainer._grouped_policy(stacked, PAPER_I)
    rng = np.random.default_rng(0)
    sim = net = 0.0
    gen = torch.Generator().manual_seed(0)
    for k in range(steps + 5):
        t0 = clock()
        x = trainer.codec.encode(obs, check=k == 0)
        with torch.no_grad():
            logl = torch.log_softmax(policy(torch.from_numpy(x)), -1)
            u = torch.rand(logl.shape, generator=gen)
            a = (logl - torch.log(-torch.log(u))).argmax(-1).numpy()
        t1 = clock()
        obs = env.step(a if k % 2 else rng.integers(0, 4, len(a)))[0]
        t2 = clock()
        if k >= 5:
            net += t1 - t0
            sim += t2 - t1
    return sim / steps, net / steps


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--task", default="uavbench/paper-v0")
    ap.add_argument("--I", type=int, default=4, help="tasks per meta-iteration")
    ap.add_argument("--W", type=int, default=4, help="trajectories per task")
    ap.add_argument("--iters", type=int, default=2, help="timed meta-iterations")
    ap.add_argument("--warmup", type=int, default=1, help="untimed meta-iterations first")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    ap.add_argument("--horizon", type=float, default=None, help="override T (s); default: the task's")
    ap.add_argument("--hidden", type=int, default=512)
    ap.add_argument("--inner-lr", type=float, default=None)
    ap.add_argument("--fvp-subsample", type=float, default=None)
    ap.add_argument("--task-chunk", type=int, default=0)
    ap.add_argument("--first-order", action="store_true")
    ap.add_argument("--no-codec", action="store_true", help="plain MLP over the full observation (no folding)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rollout-probe-steps", type=int, default=100, help="steps of the B = 400 rollout probe (0: skip)")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                    help="time the parts in process CPU time (robust on a shared machine, = wall time on an idle core "
                         "when single-threaded) or wall time")


def run(args: argparse.Namespace) -> str:
    """The markdown report of this measurement."""

    import torch

    torch.set_num_threads(args.threads)
    from uavbench.agents.mldrl.timing import clock, set_clock

    set_clock(args.clock)
    from uavbench.agents.mldrl.config import MLDRLConfig
    from uavbench.agents.mldrl.mlp_policy import ObsCodec, n_params
    from uavbench.agents.mldrl.rollout import max_episode_steps
    from uavbench.agents.mldrl.trainer import TIMER_KEYS, MLDRLTrainer
    from uavbench.tasks import make_task

    tasks = [make_task(args.task, "train", i) for i in range(args.I)]
    params = tasks[0].params
    if args.horizon is not None:
        params = params.with_overrides({"horizon_s": args.horizon})
    changes = {"I": args.I, "W": args.W, "hidden": args.hidden, "first_order": args.first_order,
               "device": args.device, "seed": args.seed, "task_chunk": args.task_chunk}
    if args.inner_lr is not None:
        changes["inner_lr"] = args.inner_lr
    if args.fvp_subsample is not None:
        changes["fvp_subsample"] = args.fvp_subsample
    cfg = MLDRLConfig(**changes)
    obs_dim = len(tasks[0].before) + 2 * params.n_cells + 1
    codec = ObsCodec.identity(obs_dim) if args.no_codec else None
    trainer = MLDRLTrainer(cfg, obs_dim, params, codec=codec)
    cap = max_episode_steps(params)
    layouts = [t.before for t in tasks]

    rows, walls, real = [], [], []
    for it in range(args.warmup + args.iters):
        t0, c0 = time.perf_counter(), clock()
        log = trainer.meta_iteration(layouts, cap)
        wall, cpu = time.perf_counter() - t0, clock() - c0
        timing = f"{wall:.1f} s wall" + (f", {cpu:.1f} s cpu" if args.clock == "cpu" else "")
        print(f"iteration {it}{' (warm-up)' if it < args.warmup else ''}: {timing}, {log.env_steps} env steps, "
              f"return {log.pre_return:.2f} -> {log.post_return:.2f} after the inner step, J {log.pre_J:.0f} -> "
              f"{log.post_J:.0f}, KL {log.kl:.4f}, step {log.step_fraction:g}", flush=True)
        if it >= args.warmup:
            rows.append(log)
            walls.append(cpu)
            real.append(wall)

    n = len(rows)
    mean = {k: sum(r.times[k] for r in rows) / n for k in TIMER_KEYS}
    wall = sum(walls) / n          # on the chosen clock
    wall_real = sum(real) / n
    steps = sum(r.env_steps for r in rows) / n
    per_copy = steps / (2 * args.I * args.W)          # mean vector-env steps per copy and phase
    states = 2 * args.I * args.W * per_copy
    full = max_episode_steps(make_task(args.task, "train", 0).params)
    paper_states = 2 * PAPER_I * PAPER_W * (full - 1)

    net = "plain MLP over the full observation" if args.no_codec else "first layer folded over the observation code"
    clock_name = "process CPU time (what wall time is on an idle core)" if args.clock == "cpu" else "wall time"
    lines = [
        f"# MLDRL training throughput: {args.task}",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, torch "
        f"{torch.__version__}, {args.threads} thread(s), device {args.device}. Policy: 2 x {args.hidden} tanh, "
        f"{n_params(trainer.theta):,} parameters; {net}.",
        f"Setting: I = {args.I}, W = {args.W}, {per_copy:.0f} steps per copy and phase "
        f"(T = {params.horizon_s:g} s), inner_lr = {cfg.inner_lr:g}, fvp_subsample = {cfg.fvp_subsample:g}, "
        f"cg_iters = {cfg.cg_iters}, {'first' if cfg.first_order else 'second'} order; mean of {n} meta-iteration(s) "
        f"after {args.warmup} warm-up. Times in {clock_name}"
        f"; wall time per meta-iteration was {wall_real:.1f} s.",
        "",
        f"**Throughput: {steps / wall:,.0f} env steps/s** ({steps:,.0f} env steps per meta-iteration in {wall:.1f} s); "
        f"the simulator alone runs at {steps / max(mean['rollout_sim'], 1e-9):,.0f} env steps/s and takes "
        f"{100 * mean['rollout_sim'] / wall:.1f} % of the time, the network (rollout inference and all learning) "
        f"{100 * (wall - mean['rollout_sim']) / wall:.1f} %.",
        "",
        "| part | seconds / meta-iteration | share |",
        "|---|---:|---:|",
    ]
    for k in TIMER_KEYS:
        lines.append(f"| {LABELS[k]} | {mean[k]:.2f} | {100 * mean[k] / wall:.1f} % |")
    lines.append(f"| **total** | **{wall:.2f}** | 100 % |")

    if args.rollout_probe_steps > 0:
        sim_step, net_step = _rollout_rates(args.task, make_task(args.task, "train", 0).params, args.hidden,
                                            args.rollout_probe_steps, torch)
        scale = paper_states / states
        ext = {"rollout_sim": sim_step * 2 * (full - 1), "rollout_net": net_step * 2 * (full - 1)}
        ext.update({k: mean[k] * scale for k in LEARN_KEYS})
        total = sum(ext.values())
        lines += [
            "",
            f"## Extrapolation to the paper's scale (I = {PAPER_I}, W = {PAPER_W}, "
            f"{full - 1} steps per copy and phase)",
            "",
            f"Rollout parts measured at B = {PAPER_I * PAPER_W} copies over {args.rollout_probe_steps} steps "
            f"({1e3 * sim_step:.2f} ms simulator, {1e3 * net_step:.2f} ms network per step); learning parts scaled "
            f"by the number of states ({paper_states:,.0f} / {states:,.0f} = {scale:.1f}x).",
            "",
            "| part | seconds / meta-iteration | share |",
            "|---|---:|---:|",
        ]
        for k in TIMER_KEYS:
            lines.append(f"| {LABELS[k]} | {ext[k]:.1f} | {100 * ext[k] / total:.1f} % |")
        lines.append(f"| **total** | **{total:.1f}** ({total / 60:.1f} min) | 100 % |")
        lines.append("")
        lines.append(f"Paper-scale throughput: {paper_states / total:,.0f} env steps/s; M = 100 meta-iterations: "
                     f"{100 * total / 3600:.1f} h.")
    try:
        import resource

        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB (Linux)
        lines += ["", f"Peak resident memory of the process: {rss:.2f} GiB (task_chunk = {cfg.task_chunk or 'all'})."]
    except (ImportError, AttributeError):
        pass
    try:
        load = os.getloadavg()
        lines += ["", f"Load average during the run (1/5/15 min): {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
                  f"on {os.cpu_count()} cores (other processes share the machine when it exceeds the threads used)."]
    except OSError:
        pass
    print()
    return "\n".join(lines)
