"""One family's leaderboard computed twice, by the local process pool and by a Ray cluster: same J?

    python -m benchmarks.experiments.ray_parity [--family grid] [--tier smoke] [--workers 2]
        [--agents tour greedy-max-aoi random cellpick ppo] [--address HOST:6379]
        [--out leaderboards/ray_parity.md] [--leaderboards DIR]

Runs `uavbench run --family F` with `--executor local` and with `--executor ray` (a local Ray
instance of `--workers` CPUs, or the cluster at `--address`) into two fresh stores, then compares
every record of the same cell (agent, variant, test task, seed): status and every metric must be
equal (timings and creation times are not compared). Prints, and writes to `--out`, one table row
per cell and the verdict; `--leaderboards DIR` also renders the leaderboard of the Ray store there.
Exit status 1 when any cell differs. Docs: docs/protocol.md, "Executors".
"""

from __future__ import annotations

from benchmarks._common import emit_table  # sets the single-thread env first

import argparse
import tempfile
import time
from pathlib import Path

METRICS = ("J", "time_avg_aoi", "time_max_aoi", "moves", "zero_shot_J", "adapt_auc", "normalized")


def _run(executor: str, args: argparse.Namespace, store: Path) -> tuple[dict, float]:
    from uavbench.bench import run_protocol
    from uavbench.tasks import families

    fams = {f.family: f for f in families()}
    if args.family not in fams:
        raise SystemExit(f"unknown family {args.family!r}; families are {sorted(fams)}")
    t0 = time.perf_counter()
    recs = run_protocol(args.agents, [v.task_id for v in fams[args.family].variants], args.tier, seeds=args.seeds, store=store,
                        executor=executor, workers=args.workers, address=args.address if executor == "ray" else None,
                        progress=False, indices=args.indices)
    return {(r.agent, r.task_id, r.index, r.seed): r for r in recs}, time.perf_counter() - t0


def _same(a, b) -> bool:
    return a.status == b.status and all(a.metrics.get(k) == b.metrics.get(k) for k in METRICS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--family", default="grid")
    parser.add_argument("--tier", default="smoke")
    parser.add_argument("--agents", nargs="+", default=["tour", "greedy-max-aoi", "random", "cellpick", "ppo"])
    parser.add_argument("--seeds", nargs="+", type=int, default=None)
    parser.add_argument("--indices", nargs="+", type=int, default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--address", default=None, help="a running Ray cluster (default: start a local instance)")
    parser.add_argument("--out", type=Path, default=None, help="also write the table here (markdown)")
    parser.add_argument("--leaderboards", type=Path, default=None, help="render the Ray store's leaderboard here")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        local, local_s = _run("local", args, Path(tmp) / "local.sqlite")
        ray, ray_s = _run("ray", args, Path(tmp) / "ray.sqlite")
        if args.leaderboards is not None:
            from uavbench.bench.report.leaderboard import render_leaderboard

            render_leaderboard(list(ray.values()), args.leaderboards)
    cells = sorted(set(local) | set(ray))
    lines = [f"# Local pool against Ray: the `{args.family}` family, tier `{args.tier}`", "",
             f"`python -m benchmarks.experiments.ray_parity --family {args.family} --tier {args.tier} "
             f"--workers {args.workers} --agents {' '.join(args.agents)}`: {len(cells)} cells; local pool {local_s:.0f} s, Ray "
             f"{'at ' + args.address if args.address else '(local instance)'} {ray_s:.0f} s, "
             f"{args.workers} workers each.", "",
             "| agent | variant | test task | seed | status (local / Ray) | J local | J Ray | same |",
             "|---|---|---:|---:|---|---:|---:|---|"]
    differ = 0
    for key in cells:
        a, b = local.get(key), ray.get(key)
        same = a is not None and b is not None and _same(a, b)
        differ += not same

        def j(rec) -> str:
            return "—" if rec is None or rec.metrics.get("J") is None else f"{rec.metrics['J']:.2f}"

        lines.append(f"| {key[0]} | `{key[1]}` | {key[2]} | {key[3]} | {a.status if a else '—'} / "
                     f"{b.status if b else '—'} | {j(a)} | {j(b)} | {'yes' if same else '**no**'} |")
    verdict = (f"All {len(cells)} cells agree: same status and the same {', '.join(METRICS)}."
               if not differ else f"{differ} of {len(cells)} cells differ.")
    emit_table("\n".join(lines + ["", verdict]), args.out)
    raise SystemExit(1 if differ else 0)


if __name__ == "__main__":
    main()
