"""What the split evaluation costs: an agent evaluated in the harness's process vs. in a sandboxed one.

    python benchmarks/split_overhead.py [--agent examples/nearest_stale_agent.py:NearestStaleAgent]
                                        [--task uavbench/paper-v0] [--tier smoke] [--repeats 5] [--out FILE]

Both sides run the same agent on the same test task with the same seed: `LocalHost.evaluate`
(the agent in this process) and `RemoteHost.evaluate` (the agent in a sandboxed child, one
round trip per step of the batch). It checks that the episodes are bit-identical, then
reports the seconds per evaluation (the tier's E episodes as one batch), the overhead per
step, and the protocol's whole cell both ways (`timings.eval_s` of the records).
"""

from __future__ import annotations

from _common import emit_table  # sets the single-thread env first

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


def _time_evaluations(host, task: str, tier, repeats: int) -> tuple[list[float], float, object]:
    """Wall seconds of each of `repeats` evaluations, CPU seconds of them all (both processes), the last result."""
    from uavbench.bench.results.records import eval_seed

    host.build(_job(ARGS.agent, task, tier.name), 1)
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


def main() -> None:
    from uavbench.bench.protocol.host import LocalHost
    from uavbench.bench.execution.run import run_protocol
    from uavbench.bench.submission.remote import RemoteHost
    from uavbench.bench.submission.sandbox import Limits, spawn_sandboxed
    from uavbench.bench.submission.split import run_split
    from uavbench.bench.protocol.tiers import get_tier

    tier = get_tier(ARGS.tier)
    local_t, local_cpu, local_res = _time_evaluations(LocalHost(), ARGS.task, tier, ARGS.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        limits = Limits(timeout_s=3600)
        remote = RemoteHost(spawn_sandboxed(Path(tmp) / "run", limits), timeout_s=3600,
                            wall_deadline=time.monotonic() + 3600, wall_s=3600)
        remote.start()
        try:
            remote_t, remote_cpu, remote_res = _time_evaluations(remote, ARGS.task, tier, ARGS.repeats)
        finally:
            remote.close()
        identical = all(np.array_equal(getattr(local_res, m), getattr(remote_res, m))
                        for m in ("J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves", "epochs"))
        steps = int(local_res.epochs.max())  # steps of the batch: one round trip each
        cell_local = run_protocol([ARGS.agent], [ARGS.task], tier.name, store=Path(tmp) / "s.sqlite",
                                  executor="inline", progress=False)[0]
        cell_split = run_split(ARGS.agent, [ARGS.task], tier.name, run_dir=Path(tmp) / "run2", limits=limits,
                               run_timeout_s=3600).records[0]
    lm, rm = statistics.median(local_t), statistics.median(remote_t)
    lc, rc = local_cpu / ARGS.repeats, remote_cpu / ARGS.repeats
    rows = [
        "| path | wall s per evaluation (median) | CPU s per evaluation (both processes) | steps | wall us per step "
        "| CPU us per step | cell eval_s | cell wall_s |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        f"| in-process | {lm:.3f} | {lc:.3f} | {steps} | {1e6 * lm / steps:.0f} | {1e6 * lc / steps:.0f} | "
        f"{cell_local.timings['eval_s']:.2f} | {cell_local.wall_s:.2f} |",
        f"| split (sandboxed agent) | {rm:.3f} | {rc:.3f} | {steps} | {1e6 * rm / steps:.0f} | "
        f"{1e6 * rc / steps:.0f} | {cell_split['timings']['eval_s']:.2f} | {cell_split['wall_s']:.2f} |",
    ]
    table = (f"Split evaluation overhead: {ARGS.agent} on {ARGS.task}, tier {tier.name} "
             f"(E = {tier.eval_episodes}), {ARGS.repeats} evaluations each; bit-identical: {identical}; "
             f"overhead {rm - lm:+.3f} s wall per evaluation = {1e6 * (rm - lm) / steps:.0f} us per step "
             f"({100 * (rm - lm) / lm:+.0f} %), {1e6 * (rc - lc) / steps:.0f} us of CPU per step\n\n" + "\n".join(rows))
    emit_table(table, ARGS.out)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="examples/nearest_stale_agent.py:NearestStaleAgent")
    parser.add_argument("--task", default="uavbench/paper-v0")
    parser.add_argument("--tier", default="smoke")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None)
    ARGS = parser.parse_args()
    if ARGS.agent.rpartition(":")[0].endswith(".py"):
        ARGS.agent = f"{Path(ARGS.agent.rpartition(':')[0]).resolve()}:{ARGS.agent.rpartition(':')[2]}"
    main()
