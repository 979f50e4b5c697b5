"""Tiny agents that misbehave, for the engine tests: each is loaded as `bad_agents.py:Class`."""

from __future__ import annotations

import os
import time

import numpy as np

from uavbench.agents import Agent
from uavbench.agents.references.greedy import GreedyMaxAoIAgent
from uavbench.bench import BudgetExceeded


class _Random(Agent):
    def act(self, obs, context):
        return context.rng.integers(0, 4, size=(context.n_envs, context.n_uavs), dtype=np.int64)


class RaisingAgent(_Random):
    """Raises in adapt: a failed run with the exception as the reason."""

    def adapt(self, env, budget_steps):
        raise RuntimeError("boom in adapt")


class AbortingAgent(_Random):
    """Kills its own process (SIGABRT) in act: the executor records the dead process."""

    def act(self, obs, context):
        os.abort()


class HangingAgent(_Random):
    """Sleeps through its adaptation: the executor's timeout kills it."""

    def adapt(self, env, budget_steps):
        time.sleep(600)


class HungryAgent(_Random):
    """Allocates 4 GiB in pre-training: a MemoryError under the address-space limit."""

    def pretrain(self, train_tasks, env_factory, budget_steps):
        self.blob = np.ones(4 * 1024**3 // 8)


def _drive(env, steps):
    """Step a (metered) vector env with random actions `steps` times."""
    env.reset(seed=0)
    for _ in range(steps):
        env.step(np.zeros(env.num_envs, dtype=np.int64))


class OverBudgetAgent(_Random):
    """Steps a vector env of 8 train tasks past its pre-training budget."""

    def pretrain(self, train_tasks, env_factory, budget_steps):
        env = env_factory([train_tasks[i] for i in range(8)], kind="vector")
        _drive(env, budget_steps)  # 8 * budget_steps decisions


class SwallowingAgent(_Random):
    """Passes its adaptation allowance, catches BudgetExceeded and returns as if nothing happened."""

    def adapt(self, env, budget_steps):
        venv = env.make(kind="vector", num_envs=4)
        try:
            _drive(venv, budget_steps)
        except BudgetExceeded:
            pass


class OwnSimAgent(_Random):
    """Builds its own simulator from the train tasks' layouts (no harness env): still counted."""

    def pretrain(self, train_tasks, env_factory, budget_steps):
        from uavbench.core.dynamics import BatchedSim

        task = train_tasks[0]
        sim = BatchedSim([task.before] * 16, task.params)
        sim.reset()
        for _ in range(budget_steps):
            sim.step(np.zeros((16, 1), dtype=np.int64))


class CheatingEvalAgent(GreedyMaxAoIAgent):
    """Keeps the adaptation env and steps it while being evaluated (learning during evaluation)."""

    def adapt(self, env, budget_steps):
        self.env = env

    def act(self, obs, context):
        if getattr(self, "env", None) is not None:
            self.env.reset()
        return super().act(obs, context)


class LearnsOnAdaptAgent(GreedyMaxAoIAgent):
    """Random until it has used 700 adaptation steps, then greedy: a falling adaptation curve.

    Records the budget of every adapt call and counts pretrain calls (class-wide, for the tests).
    """

    pretrain_calls = 0
    adapt_budgets: list[tuple[int, int]] = []

    def __init__(self):
        super().__init__()
        self.used = 0

    def pretrain(self, train_tasks, env_factory, budget_steps):
        type(self).pretrain_calls += 1

    def adapt(self, env, budget_steps):
        type(self).adapt_budgets.append((id(self), int(budget_steps)))
        venv = env.make(kind="vector", num_envs=1)
        steps = min(budget_steps, 700 - self.used) if self.used < 700 else 0
        _drive(venv, steps)
        self.used += steps

    def act(self, obs, context):
        if self.used < 700:
            return context.rng.integers(0, 4, size=(context.n_envs, context.n_uavs), dtype=np.int64)
        return super().act(obs, context)


class NamedAgent(_Random):
    """A well-behaved agent for the loading tests."""

    name = "named-test-agent"


class HoardingAgent(_Random):
    """Keeps a pre-training env (so its copies hold one) and tries it again while adapting."""

    def pretrain(self, train_tasks, env_factory, budget_steps):
        self.factory = env_factory
        self.train_env = env_factory(train_tasks[0], kind="vector", num_envs=2)
        _drive(self.train_env, 10)

    def adapt(self, env, budget_steps):
        try:
            self.train_env.reset()
        except BudgetExceeded:
            pass


class SoloAgent(_Random):
    """Flies one UAV only (`max_uavs = 1`): fleet variants are listed as not applicable, never run."""

    max_uavs = 1

    def reset(self, context):
        if context.n_uavs != 1:
            raise AssertionError("the harness ran a single-UAV agent on a fleet")
