"""What the split evaluation costs: an agent evaluated in the harness's process vs. in a sandboxed one.

    python -m benchmarks.throughput split-overhead [--agent examples/nearest_stale_agent.py:NearestStaleAgent]
                                        [--task uavbench/paper-v0] [--tier smoke] [--repeats 5] [--out-dir DIR]

Both sides run the same agent on the same test task with the same seed: `LocalHost.evaluate`
(the agent in this process) and `RemoteHost.evaluate` (the agent in a sandboxed child, one
round trip per step of the batch). It checks that the episodes are bit-identical, then
reports the seconds per evaluation (the tier's E episodes as one batch), the overhead per
step, and the protocol's whole cell both ways (`timings.eval_s` of the records).
"""

from __future__ import annotations

import benchmarks._common  # noqa: F401  # sets the single-thread env first

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _job(ref: str, task: str, tier: str):
    from uavbench.bench.protocol.job import Job

    return Job(ref, ref, ref, False, task, 0, tier, ())


def _cpu_s(pid: int | None) -> float:
    """CPU seconds (user + system) this process, plus the process `pid` if given, have used."""
    total = time.process_time()
    if pid is not None:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def _time_evaluations(host, agent: str, task: str, tier, repeats: int) -> tuple[list[float], float, object]:
    """Wall seconds of each of `repeats` evaluations, CPU seconds of them all (both processes), the last result."""
    from uavbench.bench.results.records import eval_seed

    host.build(_job(agent, task, tier.name), 1)
    assert host.pretrain(task, tier.pretrain_steps, None) is None
    host.fork(True)
    host.begin_cell(task, 0, None)
    pid = host.child.proc.pid if hasattr(host, "child") else None
    result = host.evaluate(task, 0, tier.eval_episodes, eval_seed(0))  # warm-up: imports, Numba
    times, cpu0 = [], _cpu_s(pid)
    for _ in range(repeats):
        t = time.perf_counter()
        result = host.evaluate(task, 0, tier.eval_episodes, eval_seed(0))
        times.append(time.perf_counter() - t)
    return times, _cpu_s(pid) - cpu0, result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--agent", default="examples/nearest_stale_agent.py:NearestStaleAgent")
    parser.add_argument("--task", default="uavbench/paper-v0")
    parser.add_argument("--tier", default="smoke")
    parser.add_argument("--repeats", type=int, default=5)


def run(args: argparse.Namespace) -> str:
    """The markdown table of this measurement."""
    if args.agent.rpartition(":")[0].endswith(".py"):
        args.agent = f"{Path(args.agent.rpartition(':')[0]).resolve()}:{args.agent.rpartition(':')[2]}"
    from uavbench.bench.protocol.host import LocalHost
    from uavbench.bench.execution.run import run_protocol
    from uavbench.bench.submission.remote import RemoteHost
    from uavbench.bench.submission.sandbox import Limits, spawn_sandboxed
    from uavbench.bench.submission.split import run_split
    from uavbench.bench.protocol.tiers import get_tier

    tier = get_tier(args.tier)
    local_t, local_cpu, local_res = _time_evaluations(LocalHost(), args.agent, args.task, tier, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        limits = Limits(timeout_s=3600)
        remote = RemoteHost(spawn_sandboxed(Path(tmp) / "run", limits), timeout_s=3600,
                            wall_deadline=time.monotonic() + 3600, wall_s=3600)
        remote.start()
        try:
            remote_t, remote_cpu, remote_res = _time_evaluations(remote, args.agent, args.task, tier, args.repeats)
        finally:
            remote.close()
        identical = all(np.array_equal(getattr(local_res, m), getattr(remote_res, m))
                        for m in ("J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves", "epochs"))
        steps = int(local_res.epochs.max())  # steps of the batch: one round trip each
        cell_local = run_protocol([args.agent], [args.task], tier.name, store=Path(tmp) / "s.sqlite",
                                  executor="inline", progress=False)[0]
        cell_split = run_split(args.agent, [args.task], tier.name, run_dir=Path(tmp) / "run2", limits=limits,
                               run_timeout_s=3600).records[0]
    lm, rm = statistics.median(local_t), statistics.median(remote_t)
    lc, rc = local_cpu / args.repeats, remote_cpu / args.repeats
    rows = [
        "| path | wall s per evaluation (median) | CPU s per evaluation (both processes) | steps | wall us per step "
        "| CPU us per step | cell eval_s | cell wall_s |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        f"| in-process | {lm:.3f} | {lc:.3f} | {steps} | {1e6 * lm / steps:.0f} | {1e6 * lc / steps:.0f} | "
        f"{cell_local.timings['eval_s']:.2f} | {cell_local.wall_s:.2f} |",
        f"| split (sandboxed agent) | {rm:.3f} | {rc:.3f} | {steps} | {1e6 * rm / steps:.0f} | "
        f"{1e6 * rc / steps:.0f} | {cell_split['timings']['eval_s']:.2f} | {cell_split['wall_s']:.2f} |",
    ]
    table = (f"Split evaluation overhead: {args.agent} on {args.task}, tier {tier.name} "
             f"(E = {tier.eval_episodes}), {args.repeats} evaluations each; bit-identical: {identical}; "
             f"overhead {rm - lm:+.3f} s wall per evaluation = {1e6 * (rm - lm) / steps:.0f} us per step "
             f"({100 * (rm - lm) / lm:+.0f} %), {1e6 * (rc - lc) / steps:.0f} us of CPU per step\n\n" + "\n".join(rows))
    return table
