"""The CNN over the grid observation: MLDRL's meta-gradient and Fisher products against references,
grouped forwards, end to end for MLDRL and SB3, checkpoints, and the errors of a wrong obs mode or kind."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from torch.func import hessian, jacrev, vmap  # noqa: E402

from uavbench.agents.base import AgentContext  # noqa: E402
from uavbench.agents.training.grid_conv import conv_features, conv_layers  # noqa: E402
from uavbench.agents.mldrl.agent import MLDRLAgent  # noqa: E402
from uavbench.agents.mldrl.checkpoint import CheckpointError  # noqa: E402
from uavbench.agents.mldrl.cnn_policy import GridCodec, cnn, init_cnn  # noqa: E402
from uavbench.agents.mldrl.config import MLDRLConfig  # noqa: E402
from uavbench.agents.mldrl.meta import (  # noqa: E402
    MetaProblem, adapt_tasks, flatten, inner_loss, kl_one, surrogate_one, unflatten,
)
from uavbench.agents.mldrl.policy_kinds import forward, forward_obs, grouped_policy  # noqa: E402
from uavbench.agents.mldrl.mlp_policy import log_probs  # noqa: E402
from uavbench.envs import AoIVectorEnv  # noqa: E402
from uavbench.tasks import make_task  # noqa: E402

pytestmark = [
    pytest.mark.filterwarnings("ignore:`torch.jit.script` is deprecated:DeprecationWarning"),
    pytest.mark.filterwarnings("ignore:Detected pickle protocol:UserWarning"),
]

F64 = torch.float64
TASK = "uavbench/density-n40-v0"
SHORT = {"horizon_s": 30.0}  # 12 decisions per episode
SHAPE = (6, 3, 3)  # the grid of a 3 x 3 area


# ----------------------------------------------------------------------------- geometry
def test_conv_geometry_of_the_paper_grid():
    assert conv_layers((6, 20, 20), (16, 32, 32)) == [(6, 16, 2, 10), (16, 32, 2, 5), (32, 32, 1, 5)]
    assert conv_features((6, 20, 20), (16, 32, 32)) == 800
    theta = init_cnn((6, 20, 20), (16, 32, 32), 512, 4, 0.01, gen=torch.Generator().manual_seed(0))
    assert sum(v.numel() for v in theta.values()) == 880 + 4640 + 9248 + 410112 + 2052
    assert cnn(theta, (6, 20, 20), torch.zeros(7, 2400)).shape == (7, 4)
    assert cnn(theta, (6, 20, 20), torch.zeros(2, 3, 2400)).shape == (2, 3, 4)


# ----------------------------------------------------------------------------- tiny float64 problem
def tiny_problem(*, steps: int = 1, first_order: bool = False, n_tasks: int = 2, n: int = 5, seed: int = 0,
                 channels: tuple[int, ...] = (2, 3, 2)):
    """A float64 meta-problem of the CNN (3 conv layers: strides 2, 2, 1; 3 dense units) on random 6 x 3 x 3 grids."""
    gen = torch.Generator().manual_seed(seed)
    ct = GridCodec(SHAPE).tensors("cpu", F64)
    theta = init_cnn(SHAPE, channels, 3, 4, 1.0, gen=gen, dtype=F64)
    theta = {k: v + 0.3 * torch.randn(v.shape, generator=gen, dtype=F64) for k, v in theta.items()}
    dim = int(np.prod(SHAPE))

    def batch():
        mask = torch.ones(n_tasks, n, dtype=F64)
        mask[0, -2:] = 0.0
        return {"obs": torch.rand(n_tasks, n, dim, generator=gen, dtype=F64),
                "act": torch.randint(0, 4, (n_tasks, n), generator=gen),
                "adv": torch.randn(n_tasks, n, generator=gen, dtype=F64) * mask,
                "weight": mask / n, "mask": mask}

    tr, val = batch(), batch()
    with torch.no_grad():
        adapted = adapt_tasks(theta, ct, tr, 0.5, steps, first_order)
        logits = vmap(lambda th, d: forward(th, ct, d["obs"]))(adapted, val)
    val["logits_old"] = logits
    val["logp_old"] = log_probs(logits, val["act"])
    val["kl_weight"] = val["mask"] / val["mask"].sum(1, keepdim=True)
    sub = {k: val[k] for k in ("obs", "logits_old", "kl_weight")}
    return theta, MetaProblem(ct, tr, val, tr, sub, 0.5, steps, first_order), ct


@pytest.mark.parametrize("steps", [1, 2])
def test_cnn_meta_gradient_matches_central_differences_and_autograd(steps):
    theta, problem, ct = tiny_problem(steps=steps)
    g = flatten(problem.meta_gradient(theta))
    flat, h = flatten(theta), 1e-6
    # central differences on 64 seeded coordinates (every parameter tensor has a few); autograd below checks all
    coords = torch.randperm(len(flat), generator=torch.Generator().manual_seed(steps))[:64]
    fd = torch.zeros(len(coords), dtype=F64)
    for i, j in enumerate(coords):
        e = torch.zeros_like(flat)
        e[j] = h
        up, down = problem.evaluate(unflatten(flat + e, theta))[0], problem.evaluate(unflatten(flat - e, theta))[0]
        fd[i] = (up - down) / (2 * h)
    scale = float(fd.abs().max())
    assert scale > 1e-3
    assert torch.allclose(g[coords], fd, atol=1e-7 * max(1.0, scale), rtol=1e-6), (g[coords] - fd).abs().max()
    # plain autograd through the inner steps (create_graph), per task
    leaves = {k: v.detach().clone().requires_grad_(True) for k, v in theta.items()}
    total = 0.0
    for i in range(problem.n_tasks):
        tr = {k: v[i] for k, v in problem.tr.items()}
        th = dict(leaves)
        for _ in range(steps):
            grads = torch.autograd.grad(inner_loss(th, ct, tr), list(th.values()), create_graph=True)
            th = {k: v - problem.lr * gr for (k, v), gr in zip(th.items(), grads)}
        total = total + surrogate_one(th, ct, {k: v[i] for k, v in problem.val.items()}) / problem.n_tasks
    ref = torch.cat([x.reshape(-1) for x in torch.autograd.grad(total, list(leaves.values()))])
    assert torch.allclose(g, ref, atol=1e-10, rtol=1e-9)


def test_cnn_fisher_vector_product_is_the_explicit_fisher_and_the_kl_hessian():
    theta, problem, ct = tiny_problem(steps=2)
    flat0 = flatten(theta)
    fvp = problem.fisher_operator(theta)
    vs = torch.randn(len(flat0), 6, generator=torch.Generator().manual_seed(0), dtype=F64)  # 6 random directions
    products = torch.stack([flatten(fvp(unflatten(v, theta))) for v in vs.T], 1)

    def logits_of(flat):
        adapted = adapt_tasks(unflatten(flat, theta), ct, problem.tr, problem.lr, problem.steps)
        return vmap(lambda th, d: forward(th, ct, d["obs"]))(adapted, problem.val_sub)

    jac = jacrev(logits_of)(flat0)
    p = torch.softmax(problem.val_sub["logits_old"], -1)
    w = problem.val_sub["kl_weight"] / problem.n_tasks
    m = torch.diag_embed(p) - p.unsqueeze(-1) * p.unsqueeze(-2)
    fisher = torch.einsum("inap,in,inab,inbq->pq", jac, w, m, jac)
    assert torch.allclose(products, fisher @ vs, atol=1e-10, rtol=1e-8)

    def kl_of(flat):
        adapted = adapt_tasks(unflatten(flat, theta), ct, problem.tr, problem.lr, problem.steps)
        return vmap(lambda th, d: kl_one(th, ct, d))(adapted, problem.val).sum() / problem.n_tasks

    assert torch.allclose(products, hessian(kl_of)(flat0) @ vs, atol=1e-9, rtol=1e-7)


# ----------------------------------------------------------------------------- grouped forwards, codec
@pytest.fixture(scope="module")
def n40():
    train = [make_task(TASK, "train", i) for i in range(2)]
    return train, make_task(TASK, "test", 0), train[0].params


def test_grouped_cnn_equals_per_task_forwards_on_simulator_grids(n40):
    train, _, params = n40
    env = AoIVectorEnv(6, layouts=[t.before for t in train for _ in range(3)], params=params, obs_mode="grid")
    obs, _ = env.reset()
    obs = env.step(np.arange(6) % 4)[0]
    codec = GridCodec.of(params)
    assert codec.shape == (6, 20, 20) and obs.shape == (6, 6, 20, 20)
    code = codec.encode(obs)
    assert np.array_equal(codec.decode(code), obs)
    gen = torch.Generator().manual_seed(1)
    base = init_cnn(codec.shape, (4, 8), 16, 4, 1.0, gen=gen)
    stacked = {k: torch.stack([v, v + 0.1 * torch.randn(v.shape, generator=gen)]) for k, v in base.items()}
    ct = codec.tensors("cpu", torch.float32)
    out = grouped_policy(stacked, ct, 2)(torch.from_numpy(code))
    for i in range(2):
        th = {k: v[i] for k, v in stacked.items()}
        rows = slice(3 * i, 3 * i + 3)
        assert torch.allclose(out[rows], forward(th, ct, torch.from_numpy(code[rows])), atol=1e-6)
        assert torch.allclose(out[rows], forward_obs(th, codec, torch.from_numpy(obs[rows])), atol=1e-6)
    with pytest.raises(ValueError, match="grid observation"):
        codec.encode(np.zeros((2, 841), dtype=np.float32))


# ----------------------------------------------------------------------------- MLDRL end to end
def _context(obs_mode: str) -> AgentContext:
    return AgentContext(n_envs=1, n_uavs=1, obs_mode=obs_mode, rng=np.random.default_rng(0))


def test_mldrl_cnn_pretrain_adapt_act_within_budget_and_under_the_harness(n40):
    budget = pytest.importorskip("uavbench.bench.protocol.budget")
    train, test, params = n40
    agent = MLDRLAgent(I=2, W=2, hidden=16, conv_channels=(4, 8), network="cnn", param_overrides=SHORT, seed=1)
    assert agent.obs_mode == "grid" and MLDRLAgent().obs_mode == "paper"
    hist = agent.pretrain(train, budget_steps=300)
    assert agent.trainer.total_steps <= 300 and len(hist) >= 2 and all(h["kl"] <= 0.01 for h in hist)
    assert all(v.dim() == 4 for k, v in agent.trainer.theta.items() if k.startswith("conv") and k.endswith("_w"))
    curve = agent.adapt(test, 100)
    assert agent.trainer.adapt_steps_used <= 100 and curve[0]["env_steps"] == 0 and math.isfinite(curve[0]["mean_J"])
    env = AoIVectorEnv(3, layouts=[test.after] * 3, params=params, obs_mode="grid")
    obs, _ = env.reset()
    a = agent.act(obs)
    assert a.shape == (3,) and a.dtype == np.int64 and ((a >= 0) & (a < 4)).all()
    assert np.array_equal(agent.act(obs[:, None])[:, 0], a)
    agent.reset(_context("grid"))
    with pytest.raises(ValueError, match="obs_mode='grid'.*got obs_mode='paper'"):
        agent.reset(_context("paper"))
    with pytest.raises(ValueError, match="observations must have shape"):
        agent.act(np.zeros((3, 841), dtype=np.float32))
    with pytest.raises(ValueError, match="network='mlp'.*got obs_mode='grid'"):
        MLDRLAgent().reset(_context("grid"))
    # the harness's adaptation env: grid batches made on its budget
    harness = copy.deepcopy(agent)
    harness.param_overrides = {}
    meter = budget.StepMeter("adapt", 1400)
    with budget.metering(meter):
        points = harness.adapt(budget.adaptation_env(test, meter, "grid"), 1400)
    assert points and meter.used <= 1400 and meter.violation is None
    with pytest.raises(ValueError, match="obs_mode='paper'"):
        copy.deepcopy(agent).adapt(AoIVectorEnv(2, layouts=[test.after] * 2, params=params), 100)


def test_mldrl_cnn_config_validation():
    with pytest.raises(ValueError, match=r"MLDRLConfig.network must be one of \('mlp', 'cnn'\)"):
        MLDRLConfig(network="rnn")
    with pytest.raises(ValueError, match="MLDRLConfig.conv_channels"):
        MLDRLConfig(conv_channels=())
    cfg = MLDRLConfig(network="cnn", conv_channels=[8, 8])
    assert cfg.conv_channels == (8, 8) and MLDRLConfig.from_dict(cfg.to_dict()) == cfg
    from uavbench.agents.registry import make_agent

    assert make_agent("mldrl", tier="smoke", network="cnn").obs_mode == "grid"


@pytest.fixture(scope="module")
def mldrl_ckpts(n40, tmp_path_factory):
    train, test, params = n40
    root = tmp_path_factory.mktemp("cnn")
    out = {}
    for network in ("cnn", "mlp"):
        agent = MLDRLAgent(I=2, W=2, hidden=16, conv_channels=(4, 8), network=network, param_overrides=SHORT)
        agent.pretrain(train, budget_steps=150)
        agent.adapt(test, 50)
        agent.save(root / network)
        out[network] = (agent, root / network)
    env = AoIVectorEnv(4, layouts=[test.after] * 4, params=params, obs_mode="grid")
    return out, env.reset()[0]


def test_mldrl_cnn_checkpoint_round_trip_and_kind_errors(mldrl_ckpts):
    from uavbench.agents.mldrl.cnn_variant import MLDRLCnn

    ckpts, obs = mldrl_ckpts
    agent, path = ckpts["cnn"]
    for again in (MLDRLAgent.load(path), MLDRLCnn.load(path)):
        assert again.obs_mode == "grid" and again.config.network == "cnn"
        for mode in ("sample", "greedy"):
            agent.config, again.config = agent.config.replace(act_mode=mode), again.config.replace(act_mode=mode)
            assert np.array_equal(agent.act(obs), again.act(obs))
        assert all(torch.equal(again.trainer.theta[k], agent.trainer.theta[k]) for k in agent.trainer.theta)
    _, mlp_path = ckpts["mlp"]
    with pytest.raises(CheckpointError, match="network='mlp', not network='cnn'"):
        MLDRLCnn.load(mlp_path)
    with pytest.raises(CheckpointError, match="network='cnn', not network='mlp'"):
        MLDRLAgent.load(path, network="mlp")
    assert MLDRLAgent.load(mlp_path).obs_mode == "paper"


# ----------------------------------------------------------------------------- SB3
sb3 = pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def ppo_cnn(n40, tmp_path_factory):
    from uavbench.agents.sb3.cnn_variants import TLPPOCnn

    train, test, _ = n40
    agent = TLPPOCnn(tier="smoke", seed=0)
    summary = agent.pretrain(train, budget_steps=401)
    curve = agent.adapt(test, budget_steps=201)
    path = tmp_path_factory.mktemp("sb3cnn") / "tlppo-cnn"
    agent.save(path)
    return agent, summary, curve, path


def test_sb3_ppo_cnn_trains_acts_and_round_trips(ppo_cnn, n40):
    from uavbench.agents.sb3 import SB3Agent
    from uavbench.agents.sb3.cnn_extractor import GridCNN

    agent, summary, curve, path = ppo_cnn
    _, test, params = n40
    assert agent.name == "tlppo-cnn" and agent.obs_mode == "grid" and summary["steps"] <= 401
    assert isinstance(agent._policy.features_extractor, GridCNN) and curve and curve[-1].steps <= 201
    env = AoIVectorEnv(3, layouts=[test.after] * 3, params=params, obs_mode="grid")
    obs, _ = env.reset()
    a = agent.act(obs)
    assert a.shape == (3,) and agent.act(obs[:, None]).shape == (3, 1)
    again = SB3Agent.from_checkpoint(path)
    assert again.network == "cnn" and np.array_equal(again.act(obs), a)
    assert np.array_equal(copy.deepcopy(agent).act(obs), a)
    with pytest.raises(CheckpointError, match="network='cnn'.*network='mlp'"):
        SB3Agent(algo="ppo", transfer=True).load(path)
    agent.reset(_context("grid"))
    with pytest.raises(ValueError, match="grid observation.*got obs_mode='paper'"):
        agent.reset(_context("paper"))
    with pytest.raises(ValueError, match="obs must be"):
        agent.act(np.zeros((3, 841), dtype=np.float32))


def test_sb3_dqn_cnn_from_the_registry_and_refusals(n40):
    from uavbench.agents.registry import make_agent
    from uavbench.agents.sb3 import SharedPPOAgent

    train, test, _ = n40
    agent = make_agent("dqn", tier="smoke", overrides={"network": "cnn", "net_arch": [32]})
    assert agent.obs_mode == "grid" and agent.name == "dqn-cnn"
    agent.pretrain(train, budget_steps=0)
    points = agent.adapt(test, budget_steps=101, curve_points=0)
    assert points == [] and agent.act(np.zeros((2, 6, 20, 20), dtype=np.float32)).shape == (2,)
    with pytest.raises(ValueError, match="single-UAV agents only"):
        SharedPPOAgent(algo="ppo", overrides={"network": "cnn"})
    with pytest.raises(ValueError, match="network must be one of"):
        make_agent("ppo", overrides={"network": "resnet"})


def test_the_cnn_agents_load_by_reference_for_the_harness():
    from uavbench.bench.protocol.loading import load_agent

    factory = load_agent("uavbench.agents.sb3.cnn_variants:TLPPOCnn")
    agent = factory.make(seed=3, tier="smoke")
    assert factory.name == "tlppo-cnn" and agent.seed == 3 and agent.obs_mode == "grid"
    factory = load_agent("uavbench.agents.mldrl.cnn_variant:MLDRLCnn")
    agent = factory.make(seed=2, tier="quick")
    assert factory.name == "mldrl-cnn" and agent.config.seed == 2 and agent.config.I == 4
    assert agent.obs_mode == "grid"
