"""Train MAPPO and IPPO (BenchMARL) on uavbench/fleet-k2-v0 for a short budget, then rank them with uavbench.

    python examples/benchmarl_fleet.py                          # both, 20,000 frames each: 8 min each here
    python examples/benchmarl_fleet.py --algorithms mappo --frames 4000

Each policy is trained on train task 0 of the fleet variant (K = 2, after its disaster), saved to
`OUT/<algorithm>/` (`benchmarl.json` + `weights.pt`, no pickle) and evaluated on held-out test task
0 through `uavbench.agents.evaluate`, next to the random and greedy references. A saved policy is
a uavbench `Agent`: `uavbench evaluate OUT/mappo` scores it. For the leaderboard, the protocol
trains the agent itself, within the tier's budget, in a sandbox that sees only the agent's file:

    uavbench submit examples/benchmarl_fleet.py:BenchMARLPolicy --name benchmarl-mappo --tier smoke \\
        --tasks uavbench/fleet-k2-v0

(`BenchMARLPolicy` below runs MAPPO in the protocol's `pretrain`.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from uavbench.agents import Agent, AgentContext, evaluate, make_agent

DEFAULT_OUT = Path("runs/benchmarl")
TASK = "uavbench/fleet-k2-v0"


class BenchMARLPolicy(Agent):
    """BenchMARL's MAPPO as a leaderboard submission (`uavbench submit examples/benchmarl_fleet.py:BenchMARLPolicy`).

    Without a saved policy it trains in `pretrain`, within the tier's budget, on the first train
    task it is given (every frame costs at most K decisions, so it takes budget // K frames); with
    `folder=` (a folder this script saved) it loads that policy and `pretrain` does nothing.
    """

    name = "benchmarl-mappo"

    def __init__(self, folder: str | None = None, algorithm: str = "mappo") -> None:
        from uavbench.interop.benchmarl_task import load_policy

        self.algorithm = algorithm
        self._policy = load_policy(folder) if folder else None

    def pretrain(self, train_tasks, env_factory=None, budget_steps: int = 0):
        from uavbench.interop.benchmarl_task import UavbenchTask, make_experiment, train

        if self._policy is not None or budget_steps <= 0 or not train_tasks:
            return None
        from uavbench.interop.torchrl_agent import TorchRLPolicyAgent

        task = train_tasks[0]
        member = UavbenchTask.FLEET_K4 if task.n_uavs == 4 else UavbenchTask.FLEET_K2  # a name; the config rules
        batch = max(budget_steps // task.n_uavs // 2, 1)
        experiment = make_experiment(self.algorithm, member, max_frames=2 * batch, frames_per_batch=batch, n_envs=1,
                                     minibatch_size=max(batch // 2, 1),
                                     task_config={"task": task.task_id, "split": task.split, "index": task.index})
        train(experiment)
        self._policy = TorchRLPolicyAgent(experiment.policy)
        return {"frames": int(experiment.total_frames)}

    def act(self, obs: np.ndarray, context: AgentContext) -> np.ndarray:
        if self._policy is None:
            raise RuntimeError("BenchMARLPolicy has no policy: give folder= or let the harness call pretrain")
        return self._policy.act(obs, context)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--algorithms", nargs="+", default=["mappo", "ippo"], help="BenchMARL algorithms")
    parser.add_argument("--frames", type=int, default=20_000, help="training frames (env steps) per algorithm")
    parser.add_argument("--frames-per-batch", type=int, default=2_000, help="frames collected per iteration")
    parser.add_argument("--episodes", type=int, default=4, help="evaluation episodes on the test task")
    parser.add_argument("--horizon-s", type=float, default=None, help="override T (s), e.g. for a quick check")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="where the policies and logs go")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    from uavbench.interop.benchmarl_task import UavbenchTask, load_policy, make_experiment, save_policy, train

    overrides = {} if args.horizon_s is None else {"horizon_s": args.horizon_s}
    eval_kw = dict(split="test", index=0, episodes=args.episodes, seed=0, bound=False, params=None)
    if overrides:
        import uavbench

        eval_kw["params"] = uavbench.task_spec(TASK).params.with_overrides(overrides)
    rows = []
    for algorithm in args.algorithms:
        experiment = make_experiment(algorithm, UavbenchTask.FLEET_K2, task_config={"overrides": overrides},
                                     max_frames=args.frames, frames_per_batch=min(args.frames_per_batch, args.frames),
                                     minibatch_size=min(500, args.frames_per_batch), seed=args.seed,
                                     folder=str(args.out / algorithm / "logs"))
        train(experiment)
        folder = save_policy(experiment, args.out / algorithm)
        result = evaluate(load_policy(folder), TASK, **eval_kw)
        rows.append((f"{algorithm} ({experiment.total_frames:,} frames)", result.mean("J"), str(folder)))
    for name in ("random", "greedy-max-aoi"):
        rows.append((name + " (reference)", evaluate(make_agent(name), TASK, **eval_kw).mean("J"), ""))
    print(f"\n{TASK}, test task 0, {args.episodes} episodes (J, lower is better):")
    for name, j, folder in rows:
        print(f"  {name:<32} J = {j:9.1f}  {folder}")
    print(f"\nscore a saved policy again: uavbench evaluate {args.out / args.algorithms[0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
