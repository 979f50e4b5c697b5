"""A first look: the non-learning references on one task of the paper's setting.

    python -m uavbench.demo [--task uavbench/paper-v0] [--index 0] [--out out/demo]

Prints J (eq. 9), the time-averaged average and maximum AoI, and the gap to the lower bound of
each reference, and writes the trajectory picture of each one episode.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .agents import AgentContext, evaluate, make_agent
from .envs import parallel_env


def trajectory_picture(agent_name: str, task: str, index: int, path: Path, seed: int = 0) -> None:
    """Fly one episode of `agent_name` in the PettingZoo env and save its trajectory."""
    agent = make_agent(agent_name)
    env = parallel_env(task=task, split="test", index=index, obs_mode=agent.obs_mode)
    obs, infos = env.reset(seed=seed)
    context = AgentContext(n_envs=1, n_uavs=len(env.possible_agents), obs_mode=agent.obs_mode,
                           rng=np.random.default_rng(seed), task_id=task,
                           _sim=env.sim, _privileged=bool(agent.privileged))
    agent.reset(context)
    while env.agents:
        batch = np.stack([obs[a] for a in env.possible_agents])[None]
        actions = agent.act(batch, context)[0]
        obs, _, _, _, infos = env.step({a: int(actions[k]) for k, a in enumerate(env.possible_agents)})
    env.save_trajectory(str(path), title=f"{agent_name} on {task} test {index}")
    env.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uavbench.demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="uavbench/paper-v0")
    parser.add_argument("--index", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("out/demo"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"{args.task}, test task {args.index}, post-disaster layout, {args.episodes} episodes each")
    print(f"{'agent':<16}{'J':>10}{'avg AoI (s)':>13}{'max AoI (s)':>13}{'gap to bound':>14}")
    for name in ("random", "greedy-max-aoi", "tour"):
        res = evaluate(name, args.task, split="test", index=args.index, episodes=args.episodes, seed=0)
        print(f"{name:<16}{res.mean('J'):>10.1f}{res.mean('time_avg_aoi'):>13.1f}"
              f"{res.mean('time_max_aoi'):>13.1f}{res.gap:>13.1%}")
        picture = args.out / f"trajectory_{name}.png"
        trajectory_picture(name, args.task, args.index, picture)
    print(f"lower bound on J: {res.bound.objective:.1f}; trajectory pictures in {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
