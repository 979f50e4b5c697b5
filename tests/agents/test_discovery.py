"""The references of the "discover" information model: tour-stale, greedy-belief, tour-replan."""

from __future__ import annotations

import copy

import pytest

from uavbench.agents import evaluate, make_agent
from uavbench.bench.protocol.budget import StepMeter, adaptation_env, metering
from uavbench.tasks import make_task

V0, V1 = "uavbench/grid-10x10-v0", "uavbench/grid-10x10-v1"


@pytest.mark.parametrize("name", ["tour-stale", "greedy-belief", "tour-replan"])
def test_they_are_not_privileged(name: str) -> None:
    assert make_agent(name).privileged is False


def test_under_full_information_they_are_the_map_knowing_references() -> None:
    tour = evaluate(make_agent("tour"), V0, index=0, episodes=1, bound=False).mean("J")
    greedy = evaluate(make_agent("greedy-max-aoi"), V0, index=0, episodes=1, bound=False).mean("J")
    assert evaluate(make_agent("tour-stale"), V0, index=0, episodes=1, bound=False).mean("J") == tour
    assert evaluate(make_agent("greedy-belief"), V0, index=0, episodes=1, bound=False).mean("J") == greedy


def _adapted(agent, task_id: str, index: int, budget: int):
    task = make_task(task_id, "test", index)
    meter = StepMeter("adapt", budget)
    with metering(meter):
        info = agent.adapt(adaptation_env(task, meter), budget)
    assert meter.used == info["steps"] <= budget
    return info


def test_tour_replan_finds_the_map_in_adaptation_and_flies_the_oracle_tour() -> None:
    oracle = evaluate(make_agent("tour"), V1, index=2, episodes=1, bound=False).mean("J")
    agent = make_agent("tour-replan")
    zero_shot = evaluate(agent, V1, index=2, episodes=2, bound=False).mean("J")
    info = _adapted(agent, V1, 2, 5_000)
    assert info["cells_unsensed"] == 0 and info["sensors_lost"] == 0
    after = evaluate(copy.deepcopy(agent), V1, index=2, episodes=2, bound=False).mean("J")
    assert after == pytest.approx(oracle, rel=0.01)  # the remembered map: the oracle's cycle
    assert after < zero_shot
    assert _adapted(agent, V1, 2, 5_000)["steps"] == 0  # nothing left to explore


def test_tour_replan_stops_at_its_budget_and_keeps_what_it_sensed() -> None:
    agent = make_agent("tour-replan")
    info = _adapted(agent, V1, 0, 40)
    assert info["steps"] <= 40 and 0 < info["cells_unsensed"] < 100


def test_bad_configuration_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="radius must be an int >= 0"):
        make_agent("tour-replan", radius=-1)
    with pytest.raises(TypeError, match="adapts on a uavbench env"):
        make_agent("tour-replan").adapt(object(), 100)


def _explore_then_learn(name: str) -> tuple[list, float, float, int]:
    """`name` (smoke tier) pre-trained on two v1 train tasks, then adapted on a test task: its adapt logs,
    J before and after, and the adaptation steps used."""
    from uavbench.bench.protocol.budget import EnvFactory

    task_id = "uavbench/disaster-severe-v1"
    agent = make_agent(name, tier="smoke")
    train = [make_task(task_id, "train", i) for i in range(2)]
    meter = StepMeter("pretrain", 3_000)
    with metering(meter):
        agent.pretrain(train, EnvFactory(meter, "grid"), 3_000)
    zero_shot = evaluate(agent, task_id, index=0, episodes=1, bound=False).mean("J")
    meter = StepMeter("adapt", 3_000)
    with metering(meter):
        logs = agent.adapt(adaptation_env(make_task(task_id, "test", 0), meter, "grid"), 3_000)
    after = evaluate(agent, task_id, index=0, episodes=1, bound=False).mean("J")
    return logs, zero_shot, after, meter.used


def test_cellpick_explores_a_v1_task_then_fine_tunes_on_the_map_it_found() -> None:
    """Under discovery the native agent cannot build the task's simulator: it explores first (metered),
    then fine-tunes on the map found, and acts on that map (its zero-shot belief is the stale one)."""
    logs, zero_shot, after, used = _explore_then_learn("cellpick")
    assert logs[0]["phase"] == "explore" and logs[0]["cells_unsensed"] == 0
    assert len(logs) > 1 and used <= 3_000  # fine-tuning iterations after the sweep, within the budget
    assert after < 0.8 * zero_shot  # the map found, not the stale belief


def test_mldrl_cell_explores_a_v1_task_then_runs_its_inner_rule_on_the_map_it_found() -> None:
    """mldrl-cell adapts as cellpick does under discovery: the sweep first, then the inner update rule
    (from the meta-parameters) on the map found; its act reads that map, not the stale belief."""
    logs, zero_shot, after, used = _explore_then_learn("mldrl-cell")
    assert logs[0]["phase"] == "explore" and logs[0]["cells_unsensed"] == 0
    assert len(logs) > 1 and used <= 3_000  # inner-rule batches after the sweep, within the budget
    assert after < 0.95 * zero_shot  # smoke-tier meta-parameters: weaker than cellpick's, on the map found
