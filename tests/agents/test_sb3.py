"""The SB3 baselines: smoke-tier runs of the six agents and fleet PPO, budgets, curves, checkpoints.

Small on purpose (2 shared cores): every agent trains a few thousand env steps at most, once
per module (`trained` fixture), and the other tests reuse those agents.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
torch.set_num_threads(1)

import uavbench  # noqa: E402
from uavbench import SystemParams, make_task  # noqa: E402
from uavbench.agents import agent_spec, evaluate, list_agents, make_agent  # noqa: E402
from uavbench.agents.saved import load_saved_agent  # noqa: E402
from uavbench.agents.sb3 import CheckpointError, SB3Agent, SharedPPOAgent  # noqa: E402
from uavbench.agents.sb3.budget import curve_steps, fit_rollout  # noqa: E402
from uavbench.agents.sb3.config import CONFIG_DIR, load_config, read_config_file  # noqa: E402
from uavbench.agents.sb3.fleet import DropReadyFlag, ReadyMaskedPolicy  # noqa: E402
from uavbench.agents.sb3.vec_env import AoISB3VecEnv, make_dummy_vec_env  # noqa: E402
from uavbench.envs.vector import AoIVectorEnv  # noqa: E402

# The module's fixtures train once per process: keep the tests on one xdist worker
# (effective with `pytest -n 2 --dist loadgroup`).
pytestmark = pytest.mark.xdist_group("sb3")

SINGLE = "uavbench/density-n40-v0"
FLEET = "uavbench/fleet-k2-v0"
PRETRAIN, ADAPT = 2001, 1001          # odd on purpose: rollouts of 4 copies cannot tile them exactly
FLEET_PRETRAIN, FLEET_ADAPT = 401, 301
SIX = ("tlppo", "tla2c", "tldqn", "ppo", "a2c", "dqn")
TIERS = ("smoke", "quick", "standard", "paper")


# ---------------------------------------------------------------------------- training once
@pytest.fixture(scope="module")
def spy_steps():
    """Counts env steps of every training AoIVectorEnv (num_envs > 1) independently of the agent."""
    counts: dict[int, int] = {}
    original = AoIVectorEnv.step

    def step(self, actions):
        if self.num_envs > 1:
            counts[id(self)] = counts.get(id(self), 0) + self.num_envs
        return original(self, actions)

    AoIVectorEnv.step = step
    yield counts
    AoIVectorEnv.step = original


@pytest.fixture(scope="module")
def trained(spy_steps):
    train = [make_task(SINGLE, "train", i) for i in range(6)]
    test = make_task(SINGLE, "test", 0)
    out = {}
    for name in SIX:
        agent = make_agent(name, tier="smoke", seed=0)
        spy_steps.clear()
        summary = agent.pretrain(train, budget_steps=PRETRAIN)
        pre_spy = sum(spy_steps.values())
        spy_steps.clear()
        curve = agent.adapt(test, budget_steps=ADAPT)
        out[name] = dict(agent=agent, summary=summary, curve=curve, pre_spy=pre_spy, adapt_spy=sum(spy_steps.values()))
    return out


@pytest.fixture(scope="module")
def fleet_trained():
    train = [make_task(FLEET, "train", i) for i in range(3)]
    test = make_task(FLEET, "test", 0)
    out = {}
    for name in ("tlppo-shared", "ppo-shared"):
        agent = make_agent(name, tier="smoke", seed=0)
        summary = agent.pretrain(train, budget_steps=FLEET_PRETRAIN)
        curve = agent.adapt(test, budget_steps=FLEET_ADAPT)
        out[name] = dict(agent=agent, summary=summary, curve=curve)
    return out


def _obs_batch(task_id: str, n: int = 5, seed: int = 0) -> np.ndarray:
    """Observations of a few states of a random-action episode: (n, obs_dim)."""
    env = uavbench.AoIEnv(task=task_id, split="test", index=0)
    obs, _ = env.reset()
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        for _ in range(7):
            obs, *_ = env.step(int(rng.integers(4)))
        rows.append(obs)
    return np.stack(rows).astype(np.float32)


# ---------------------------------------------------------------------------- registry, configs
def test_registered():
    for name in (*SIX, "ppo-shared", "tlppo-shared"):
        assert name in list_agents()
    with pytest.raises(TypeError, match="unknown config key"):
        make_agent("tlppo", tierr="smoke")


@pytest.mark.parametrize("name", ["ppo", "a2c", "dqn", "ppo_shared"])
def test_config_files_resolve_every_tier(name):
    data = read_config_file(CONFIG_DIR / f"{name}.toml")
    assert set(data["tiers"]) == set(TIERS)
    for tier in TIERS:
        for phase in ("pretrain", "adapt"):
            for transfer in (True, False):
                cfg = load_config(name, tier=tier, phase=phase, transfer=transfer)
                assert cfg.net_arch == (512, 512) and cfg.activation == "tanh"
                assert cfg.n_envs >= 1 and cfg.own["curve_points"] >= 2


def test_config_file_comments_every_key():
    """RL Zoo style: every key of the [defaults*] sections carries a comment saying why."""
    for path in CONFIG_DIR.glob("*.toml"):
        section = ""
        for i, line in enumerate(path.read_text().splitlines()):
            s = line.strip()
            if s.startswith("["):
                section = s
            elif "=" in s and not s.startswith("#") and section.startswith("[defaults"):
                assert "#" in s, f"{path.name}:{i + 1} {s!r} has no comment"


def test_config_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown tier 'smok'.*smoke"):
        load_config("ppo", tier="smok", phase="adapt", transfer=True)
    with pytest.raises(ValueError, match="unknown override key.*'n_step'.*n_steps"):
        load_config("ppo", tier="smoke", phase="adapt", transfer=True, overrides={"n_step": 3})
    bad = tmp_path / "bad.toml"
    bad.write_text('algo = "dqn"\n[defaults]\nexploration_fractoin = 0.1\n[tiers.smoke]\n')
    with pytest.raises(ValueError, match="exploration_fractoin.*exploration_fraction"):
        load_config(bad, tier="smoke", phase="pretrain", transfer=False)
    with pytest.raises(ValueError, match="algo"):
        SB3Agent(algo="sac")


def test_budget_helpers():
    assert fit_rollout(1500, 4, 128) == 125          # 3 rollouts of 4 x 125 = 1500 exactly
    assert 4 * fit_rollout(1001, 4, 128) * 2 <= 1001
    assert fit_rollout(100, 4, 128) == 25
    assert fit_rollout(3, 4, 128) == 0               # not even one step of 4 copies fits
    assert curve_steps(1000, 3) == [0, 500, 1000] and curve_steps(8, 5) == [0, 2, 4, 6, 8]


# ---------------------------------------------------------------------------- the six agents
@pytest.mark.parametrize("name", SIX)
def test_smoke_end_to_end(trained, name):
    run = trained[name]
    agent, summary, curve = run["agent"], run["summary"], run["curve"]
    transfer = agent_spec(name).fixed["transfer"]
    if transfer:
        assert 0.95 * PRETRAIN <= summary["steps"] <= PRETRAIN
        assert run["pre_spy"] == summary["steps"] == agent.history["pretrain_steps"]
    else:
        assert summary["steps"] == 0 and run["pre_spy"] == 0
    # the adaptation budget is never exceeded, counted independently of the agent
    assert 0.95 * ADAPT <= run["adapt_spy"] <= ADAPT
    assert agent.history["adapt_steps"] == run["adapt_spy"]
    # learning curve: zero-shot point, the tier's 3 points, finite J
    assert [p.steps for p in curve][0] == 0 and len(curve) == 3
    assert curve[-1].steps == run["adapt_spy"]
    assert all(np.isfinite(p.eval_J) and p.eval_J > 0 for p in curve)
    # actions in both shapes (without a context, a sampling agent is a function of the observations)
    obs = _obs_batch(SINGLE)
    a = agent.act(obs)
    assert a.shape == (5,) and a.dtype == np.int64 and ((a >= 0) & (a <= 3)).all()
    assert np.array_equal(agent.act(obs[:, None, :]), a[:, None])
    result = evaluate(agent, SINGLE, "test", 0, episodes=1, bound=False)
    if agent.act_mode == "greedy":
        # the harness's evaluation agrees with the curve's last point (after the last update)
        assert result.mean("J") == pytest.approx(curve[-1].eval_J, rel=1e-12)
    else:
        # sampled with the harness's seeded generator: the same seed gives the same episode
        again = evaluate(agent, SINGLE, "test", 0, episodes=1, bound=False)
        assert result.mean("J") == again.mean("J") and np.isfinite(result.mean("J"))


def test_transfer_restarts_from_pretrained_weights_on_each_new_task(trained):
    """A TL agent's zero-shot point is its pre-trained policy, for every new task in turn."""
    agent = copy.deepcopy(trained["tlppo"]["agent"])
    first = trained["tlppo"]["curve"][0]
    agent.adapt(make_task(SINGLE, "test", 1), budget_steps=200, curve_points=0)   # another task: a new session
    again = agent.adapt(make_task(SINGLE, "test", 0), budget_steps=8, curve_points=1)
    assert again[0].steps == 0 and (again[0].eval_J, again[0].eval_return) == (first.eval_J, first.eval_return)


def test_adaptation_in_chunks_continues_one_session():
    """The harness adapts in chunks: each call on the same task continues where the last stopped."""
    agent = make_agent("dqn", tier="smoke")
    task = make_task(SINGLE, "test", 2)
    c1 = agent.adapt(task, budget_steps=302, curve_points=2)
    c2 = agent.adapt(uavbench.AoIEnv(task=SINGLE, split="test", index=2), budget_steps=302, curve_points=2)
    assert c2[0].steps == c1[-1].steps > 0 and c2[0].eval_J == c1[-1].eval_J
    assert agent.history["adapt_steps"] == c2[-1].steps <= 604
    assert [p.steps for p in agent.curve] == [p.steps for p in c1] + [p.steps for p in c2[1:]]


def test_deepcopy_of_a_pretrained_agent(trained):
    """The harness deep-copies the pre-trained agent for every test task."""
    for name in ("tla2c", "tlppo", "tldqn"):
        original = trained[name]["agent"]
        clone = copy.deepcopy(original)
        obs = _obs_batch(SINGLE)
        assert np.array_equal(clone.act(obs), original.act(obs))
        before = {k: v.clone() for k, v in original._policy.state_dict().items()}
        clone.adapt(make_task(SINGLE, "test", 3), budget_steps=64, curve_points=0)
        assert all(torch.equal(v, original._policy.state_dict()[k]) for k, v in before.items())


def test_under_the_harness_meter():
    """Every simulator step is metered by the harness: pre-training and chunked adaptation fit."""
    budget = pytest.importorskip("uavbench.bench.protocol.budget")
    for name, task_id in (("tldqn", SINGLE), ("tlppo-shared", FLEET)):
        agent = make_agent(name, tier="smoke")
        meter = budget.StepMeter("pretrain", 301)
        with budget.metering(meter):
            agent.pretrain([make_task(task_id, "train", i) for i in range(3)], budget.EnvFactory(meter), 301)
        meter.close()
        assert meter.violation is None and meter.used == agent.history["pretrain_steps"] > 0
        meter = budget.StepMeter("adapt", 0)
        env = budget.adaptation_env(make_task(task_id, "test", 0), meter)
        for cap in (101, 202):
            meter.limit = cap
            with budget.metering(meter):
                curve = agent.adapt(env, cap - meter.used)
            assert curve == [] and meter.violation is None  # no evaluation episodes on the metered budget
            assert meter.used == agent.history["adapt_steps"] <= cap
        meter.close()


def test_adapt_needs_pretraining_and_right_task():
    agent = make_agent("tldqn", tier="smoke")
    with pytest.raises(RuntimeError, match="pretrain"):
        agent.adapt(make_task(SINGLE, "test", 0), budget_steps=100)
    with pytest.raises(RuntimeError, match="no policy"):
        agent.act(np.zeros((1, 841), np.float32))
    with pytest.raises(ValueError, match="ppo-shared"):
        make_agent("ppo", tier="smoke").adapt(make_task(FLEET, "test", 0), budget_steps=100)
    with pytest.raises(TypeError, match="budget_steps is required"):
        agent.pretrain([make_task(SINGLE, "train", 0)])


def test_curve_reports_training_episodes():
    """On a short-horizon task episodes finish during adaptation and the curve reports them."""
    short = SystemParams(horizon_s=120.0)
    task = dataclasses.replace(make_task(SINGLE, "test", 0), params=short)
    curve = make_agent("a2c", tier="smoke").adapt(task, budget_steps=800)
    assert sum(p.train_episodes for p in curve) >= 10  # ~47 steps per episode, 4 copies
    assert all(p.train_J is not None for p in curve[1:])


def test_same_seed_same_result():
    task = make_task(SINGLE, "test", 1)
    runs = [make_agent("ppo", tier="smoke", seed=3) for _ in range(2)]
    curves = [agent.adapt(task, budget_steps=300, curve_points=2) for agent in runs]
    assert curves[0] == curves[1]
    obs = _obs_batch(SINGLE)
    assert np.array_equal(runs[0].act(obs), runs[1].act(obs))


def test_adapt_accepts_an_env():
    env = uavbench.AoIEnv(task=SINGLE, split="test", index=0)
    curve = make_agent("ppo", tier="smoke").adapt(env, budget_steps=200, curve_points=2)
    assert curve[-1].steps <= 200


# ---------------------------------------------------------------------------- checkpoints
@pytest.mark.parametrize("name", ["tlppo", "a2c", "tldqn"])
def test_save_load_same_actions(trained, tmp_path, name):
    agent = trained[name]["agent"]
    obs = _obs_batch(SINGLE, n=16)
    path = agent.save(tmp_path / name)
    meta = json.loads((path / "agent.json").read_text())
    assert meta["algo"] == agent_spec(name).fixed["algo"] and meta["versions"]["stable_baselines3"]
    loaded = SB3Agent.from_checkpoint(path)
    assert np.array_equal(loaded.act(obs), agent.act(obs))
    fresh = make_agent(name, tier="smoke").load(path)
    assert np.array_equal(fresh.act(obs), agent.act(obs))
    assert loaded.history == agent.history and len(loaded.curve) == 3
    if agent_spec(name).fixed["transfer"]:  # the pre-trained weights travel too: the loaded agent can adapt again
        again = loaded.adapt(make_task(SINGLE, "test", 0), budget_steps=8)
        assert again[0].eval_J == trained[name]["curve"][0].eval_J


def test_bad_checkpoints(trained, tmp_path):
    agent = trained["tlppo"]["agent"]
    good = agent.save(tmp_path / "good")
    with pytest.raises(CheckpointError, match="no checkpoint"):
        SB3Agent.from_checkpoint(tmp_path / "missing")
    # corrupted weights: one flipped byte
    bad = Path(agent.save(tmp_path / "flipped"))
    blob = bytearray((bad / "weights.pt").read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (bad / "weights.pt").write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match="corrupted"):
        SB3Agent.from_checkpoint(bad)
    # corrupted metadata
    broken = Path(agent.save(tmp_path / "broken"))
    (broken / "agent.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        SB3Agent.from_checkpoint(broken)
    # a foreign JSON
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "agent.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(CheckpointError, match="not a uavbench SB3 checkpoint"):
        SB3Agent.from_checkpoint(foreign)
    # an SB3 zip (pickle inside) is refused without being opened
    from stable_baselines3 import PPO

    env = AoISB3VecEnv([make_task(SINGLE, "train", 0).before], make_task(SINGLE, "train", 0).params)
    PPO("MlpPolicy", env, n_steps=8, batch_size=8, policy_kwargs={"net_arch": [8]}).save(tmp_path / "sb3_model")
    with pytest.raises(CheckpointError, match="zip"):
        SB3Agent.from_checkpoint(tmp_path / "sb3_model.zip")
    # a pickle smuggled into weights.pt (checksum updated) is refused by weights_only loading
    evil = Path(agent.save(tmp_path / "evil"))
    torch.save({"policy": {"x": os.getcwd}}, evil / "weights.pt")
    _fix_checksum(evil)
    with pytest.raises(CheckpointError, match="could not be read|dict of state dicts"):
        SB3Agent.from_checkpoint(evil)
    # weights of another network (right format, wrong shapes)
    other = Path(trained["tldqn"]["agent"].save(tmp_path / "dqn"))
    with pytest.raises(CheckpointError, match="dqn"):
        make_agent("tlppo", tier="smoke").load(other)
    wrong = Path(agent.save(tmp_path / "wrong"))
    torch.save({"policy": {"mlp_extractor.policy_net.0.weight": torch.zeros(3, 3)}, "pretrained": {}},
               wrong / "weights.pt")
    _fix_checksum(wrong)
    with pytest.raises(CheckpointError, match="do not fit"):
        SB3Agent.from_checkpoint(wrong)
    assert SB3Agent.from_checkpoint(good).name == "tlppo"


def _fix_checksum(root: Path) -> None:
    import hashlib

    meta = json.loads((root / "agent.json").read_text())
    meta["weights_sha256"] = hashlib.sha256((root / "weights.pt").read_bytes()).hexdigest()
    (root / "agent.json").write_text(json.dumps(meta))


# ---------------------------------------------------------------------------- the vector env adaptor
def test_adaptor_matches_dummy_vec_env():
    """Same layouts, same actions: the batched adaptor and SB3's DummyVecEnv of AoIEnvs agree."""
    params = SystemParams(horizon_s=60.0)
    layouts = [make_task(SINGLE, "train", i).before for i in range(3)]
    ours, ref = AoISB3VecEnv(layouts, params), make_dummy_vec_env(layouts, params)
    assert np.array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(60):
        a = rng.integers(0, 4, size=3)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        assert np.array_equal(o1, o2) and np.allclose(r1, r2) and np.array_equal(d1, d2)
        for x, y in zip(i1, i2):
            if "episode" in y:
                ends += 1
                assert np.array_equal(x["terminal_observation"], y["terminal_observation"])
                assert x["episode"]["J"] == pytest.approx(y["episode"]["J"])
                assert x["episode"]["r"] == pytest.approx(y["episode"]["r"])
                assert x["episode"]["l"] == y["episode"]["l"]
    assert ends >= 3


def test_adaptor_cycles_layouts_with_truncation():
    params = SystemParams(horizon_s=30.0)
    layouts = [make_task(SINGLE, "train", i).before for i in range(5)]
    env = AoISB3VecEnv(layouts, params, n_envs=2)
    env.reset()
    seen = {id(x) for x in env.current_layouts}
    rng = np.random.default_rng(0)
    truncations = 0
    for _ in range(200):
        _, _, dones, infos = env.step(rng.integers(0, 4, size=2))
        truncations += sum(bool(i.get("TimeLimit.truncated")) for i in infos)
        assert all(("terminal_observation" in i) == bool(d) for i, d in zip(infos, dones))
        seen |= {id(x) for x in env.current_layouts}
    assert env.rotations >= 3 and len(seen) == 5
    assert truncations <= env.rotations * 2  # only copies caught mid-episode by a rotation


# ---------------------------------------------------------------------------- several UAVs
@pytest.mark.parametrize("name", ["tlppo-shared", "ppo-shared"])
def test_fleet_ppo_runs_on_k2(fleet_trained, tmp_path, name):
    run = fleet_trained[name]
    agent, summary, curve = run["agent"], run["summary"], run["curve"]
    if name.startswith("tl"):
        assert 0 < summary["steps"] <= FLEET_PRETRAIN
    assert 0 < agent.history["adapt_steps"] <= FLEET_ADAPT
    assert curve[0].steps == 0 and curve[-1].steps == agent.history["adapt_steps"]
    result = evaluate(agent, FLEET, "test", 0, episodes=1, bound=False)
    assert result.n_uavs == 2 and result.mean("J") == pytest.approx(curve[-1].eval_J, rel=1e-12)
    obs = _fleet_obs()
    a = agent.act(obs)
    assert a.shape == (5, 2) and a.dtype == np.int64
    saved = agent.save(tmp_path / name)
    loaded = load_saved_agent(saved)
    assert type(loaded).__name__ == "SharedPPOAgent" and np.array_equal(loaded.act(obs), a)
    assert np.array_equal(SharedPPOAgent.from_checkpoint(saved).act(obs), a)
    with pytest.raises(CheckpointError, match="SharedPPOAgent.from_checkpoint"):
        SB3Agent.from_checkpoint(saved)


def test_fleet_env_counts_decisions_and_cycles_layouts():
    from uavbench.agents.sb3.fleet import FleetSB3VecEnv

    params = SystemParams(horizon_s=30.0)
    layouts = [make_task(FLEET, "train", i).before for i in range(3)]
    env = FleetSB3VecEnv(layouts, params, n_uavs=2, n_envs=2)
    obs = env.reset()
    assert obs.shape == (4, env.observation_space.shape[0]) and (obs[:, -1] == 1).all()
    rng = np.random.default_rng(0)
    ready_sum, episodes = 0, 0
    for _ in range(120):
        ready_sum += int(obs[:, -1].sum())
        obs, rewards, dones, infos = env.step(rng.integers(0, 4, size=4))
        # a UAV is paid only at the epoch its own move ends (it is ready again, or the episode ended)
        assert ((rewards == 0) | (obs[:, -1] == 1) | dones).all()
        episodes += sum("episode" in i for i in infos)
    assert env.decisions == ready_sum and episodes >= 4
    assert env.pool._cursor == (2 + episodes // 2) % 3  # each copy took the next layout at its episode end


def _fleet_obs(n: int = 5, seed: int = 0) -> np.ndarray:
    """Observations of a few states of a random-action fleet episode: (n, K, obs_dim)."""
    env = uavbench.parallel_env(task=FLEET, split="test", index=0)
    obs, infos = env.reset()
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        for _ in range(7):
            obs, _, _, _, infos = env.step({a: int(rng.integers(4)) for a in env.agents if infos[a]["ready"]})
        rows.append(np.stack([obs[a] for a in env.possible_agents]))
    return np.stack(rows).astype(np.float32)


def test_masked_policy_ignores_busy_slots():
    """Busy slots: action 0 with log-prob 0, entropy 0 and no gradient into the policy."""
    from gymnasium import spaces

    dim = 6
    space = spaces.Box(-np.inf, np.inf, shape=(dim + 1,), dtype=np.float32)
    policy = ReadyMaskedPolicy(space, spaces.Discrete(4), lambda _: 1e-3, net_arch=[16, 16],
                               features_extractor_class=DropReadyFlag)
    obs = torch.randn(6, dim + 1)
    obs[:, -1] = torch.tensor([1.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    busy = obs[:, -1] == 0
    actions, _, log_prob = policy(obs)
    assert (actions[busy] == 0).all() and torch.all(log_prob[busy] == 0)
    values, log_prob, entropy = policy.evaluate_actions(obs, torch.tensor([0, 0, 1, 0, 0, 2]))
    assert torch.all(log_prob[busy] == 0) and torch.all(entropy[busy] == 0) and torch.all(entropy[~busy] > 0)
    log_prob[busy].sum().backward()
    assert all(p.grad is None or torch.all(p.grad == 0) for p in policy.action_net.parameters())
    # the ready flag is not an input of the network: same logits whatever its value
    flipped = obs.clone()
    flipped[:, -1] = 1.0
    d1 = policy.get_distribution(flipped).distribution.logits
    ready = ~busy
    assert torch.allclose(d1[ready], policy.get_distribution(obs).distribution.logits[ready])


def test_the_fleet_env_pays_every_uav_the_teams_aoi_drop():
    """K = 2, one sensor next to the hangar: every epoch pays both slots the same reward, positive only at
    the epoch the packet arrives; eq. 14 mode pays each UAV its own reward (busy: 0)."""
    from uavbench.agents.sb3.fleet import FleetSB3VecEnv

    params = SystemParams(area_side_m=150.0, horizon_s=60.0)
    layout = np.array([[75.0, 25.0]])  # cell (1, 0), right of the hangar
    env = FleetSB3VecEnv([layout], params, n_uavs=2, train_reward="aoi_drop")
    env.reset()
    paid = []
    for actions in ([3, 0], [0, 0], [0, 0]):  # UAV 0 flies right (collects); UAV 1 up; then both up
        _, rewards, _, _ = env.step(np.array(actions))
        assert rewards[0] == rewards[1]
        paid.append(float(rewards[0]))
    assert sum(r > 0 for r in paid) == 1, paid  # the one reception (UAV 0's, 9 ms after UAV 1's move ended)
    paper = FleetSB3VecEnv([layout], params, n_uavs=2, train_reward="paper")
    paper.reset()
    _, rewards, _, _ = paper.step(np.array([3, 0]))
    assert rewards[0] == 0 and rewards[1] > 0  # only UAV 1's (empty) move has ended: its own eq. 14 reward
