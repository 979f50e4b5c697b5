"""Step meters and metered envs: counted at the simulator's step hook, refused past the budget (protocol/budget.py)."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.bench import BudgetExceeded, StepMeter, metering
from uavbench.bench.protocol.budget import EnvFactory, adaptation_env
from uavbench.core.dynamics import set_step_hook
from uavbench.tasks import make_task


def test_metering_counts_ready_decisions_and_stops_at_the_budget():
    task = make_task("uavbench/paper-v0", "train", 0)
    meter = StepMeter("pretrain", 20)
    factory = EnvFactory(meter)
    with metering(meter):
        venv = factory([task] * 4, kind="vector")
        venv.reset()
        for _ in range(5):
            venv.step(np.zeros(4, dtype=np.int64))
        assert meter.used == 20 and venv.steps_used == 20 and venv.steps_left == 0
        with pytest.raises(BudgetExceeded, match="would exceed the budget"):
            venv.step(np.zeros(4, dtype=np.int64))
        assert meter.used == 20 and venv.unwrapped.sim.steps[0] == 5  # the refused step never happened
    assert set_step_hook(None) is None  # the hook is gone after the phase
    meter.close()
    with pytest.raises(BudgetExceeded, match="after the phase ended"):
        venv.reset()


def test_parallel_env_with_two_uavs_counts_only_ready_uavs():
    task = make_task("uavbench/fleet-k2-v0", "test", 0)
    meter = StepMeter("adapt", 10_000)
    env = adaptation_env(task, meter)
    with metering(meter):
        obs, infos = env.reset()
        expected = 0
        while env.agents and expected < 40:
            ready = [a for a in env.agents if infos[a]["ready"]]
            expected += len(ready)
            obs, _, _, _, infos = env.step({a: 0 for a in ready})
    assert meter.used == expected and expected > 0


def test_env_stepped_outside_its_phase_is_a_violation():
    task = make_task("uavbench/paper-v0", "test", 0)
    meter = StepMeter("adapt", 100)
    env = adaptation_env(task, meter)
    with pytest.raises(BudgetExceeded):
        env.reset()  # the phase is not running
    assert meter.violation
