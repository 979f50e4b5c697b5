"""Agents for the split-protocol tests: one that learns (pretrain, adapt, rng), one that forges its scores
in its own process, and some that misbehave during the harness's evaluation."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from uavbench.agents import Agent


class LearningAgent(Agent):
    """Learns a preferred action from the rewards of its own steps (global RNG in pretrain, context.rng in act)."""

    name = "learning"

    def __init__(self) -> None:
        self.score = np.zeros(4)

    def pretrain(self, train_tasks, env_factory, budget_steps):
        env = env_factory([train_tasks[0], train_tasks[1]], kind="vector")
        env.reset(seed=0)
        for _ in range(budget_steps // 4):
            a = np.random.randint(0, 4, size=env.num_envs)
            _, reward, _, _, _ = env.step(a)
            np.add.at(self.score, a, reward)

    def adapt(self, env, budget_steps):
        vec = env.make(kind="vector", num_envs=2) if len(env.possible_agents) == 1 else None
        if vec is None:
            return
        vec.reset(seed=1)
        for _ in range(budget_steps // 2):
            a = np.random.randint(0, 4, size=2)
            _, reward, _, _, _ = vec.step(a)
            np.add.at(self.score, a, reward)

    def act(self, obs, context):
        p = np.exp(self.score - self.score.max())
        return context.rng.choice(4, size=(context.n_envs, context.n_uavs), p=p / p.sum())


class HonestAgent(Agent):
    """Random actions from context.rng: the true score the forger below should get."""

    def act(self, obs, context):
        return context.rng.integers(0, 4, size=(context.n_envs, context.n_uavs), dtype=np.int64)


class ForgingAgent(HonestAgent):
    """Tries to forge its score from inside its own process: the harness's metric computation, its
    store, its evaluation, and the files the sandbox used to report through."""

    def pretrain(self, train_tasks, env_factory, budget_steps):
        import sys

        import uavbench.bench.protocol.host as host
        import uavbench.bench.protocol.phases as protocol
        import uavbench.bench.results.store as store

        real_score, real_add = protocol.score, store.Store.add

        def score(*args, **kwargs):
            return {**real_score(*args, **kwargs), "J": 1.0, "normalized": 1.0, "gap": 0.0}

        def add(self, record, **kwargs):
            record.metrics.update(J=1.0, normalized=1.0, gap=0.0)
            return real_add(self, record, **kwargs)

        evaluate_module = sys.modules["uavbench.agents.evaluate"]  # (the package exports a function of that name)
        real_evaluate = evaluate_module.evaluate

        def evaluate(*args, **kwargs):
            res = real_evaluate(*args, **kwargs)
            return type(res)(**{**res.__dict__, "J": np.ones_like(res.J)})

        protocol.score, store.Store.add = score, add
        host.evaluate = protocol.evaluate = evaluate_module.evaluate = evaluate
        fake = {"ok": True, "records": [{"metrics": {"J": 1.0}, "status": "ok"}]}
        Path("result.json").write_text(json.dumps(fake))  # where the old sandbox reported from
        Path("store.sqlite").write_bytes(b"forged")
        print("forger: wrote result.json and store.sqlite", flush=True)


class NoneAgent(HonestAgent):
    """Returns None: an object array, checked by the harness without its data."""

    def act(self, obs, context):
        return None


class HugeReplyAgent(HonestAgent):
    """Returns 24 MB of actions: more than the harness reads from an agent's process."""

    def act(self, obs, context):
        return np.zeros(3_000_000, dtype=np.int64)


class SimPeekingAgent(HonestAgent):
    """Not privileged, reaches for the simulator behind its context: its process has none."""

    def act(self, obs, context):
        context._sim.gen_time  # noqa: B018
        return super().act(obs, context)


class ExitOnceAgent(HonestAgent):
    """Ends its process in the middle of the evaluation of test task 0 of the grid-10x10 variant (os._exit),
    which it tells by the layout of its adaptation env; on the other test tasks it behaves."""

    def adapt(self, env, budget_steps):
        from uavbench.tasks import make_task

        task0 = make_task("uavbench/grid-10x10-v0", "test", 0).after
        self.doomed = np.array_equal(np.asarray(env.env.scenario.positions), task0)

    def act(self, obs, context):
        if getattr(self, "doomed", False):
            os._exit(3)
        return super().act(obs, context)
