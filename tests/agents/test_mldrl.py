"""MLDRL: meta-gradient and Fisher products against independent references, CG, the trust region,
the observation codec, GAE, budgets end to end, checkpoints."""

from __future__ import annotations

import json
import math
import os
import pickle

import numpy as np
import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from torch.func import hessian, jacrev, vmap  # noqa: E402

from uavbench.agents.mldrl.agent import MLDRLAgent  # noqa: E402
from uavbench.agents.mldrl.checkpoint import CheckpointError  # noqa: E402
from uavbench.agents.mldrl.config import MLDRLConfig  # noqa: E402
from uavbench.agents.mldrl.meta import (  # noqa: E402
    MetaProblem, adapt_tasks, conjugate_gradient, flatten, inner_loss, inner_path, kl_one, surrogate_one,
    trpo_meta_step, unflatten,
)
from uavbench.agents.mldrl.mlp_policy import ObsCodec, init_mlp, log_probs, mlp, mlp_dense  # noqa: E402
from uavbench.agents.mldrl.rollout import collect, gae, max_episode_steps  # noqa: E402
from uavbench.agents.mldrl.trainer import MLDRLTrainer  # noqa: E402
from uavbench.envs import AoIVectorEnv  # noqa: E402
from uavbench.tasks import make_task  # noqa: E402

pytestmark = [
    # torch's own jvp decompositions use torch.jit.script
    pytest.mark.filterwarnings("ignore:`torch.jit.script` is deprecated:DeprecationWarning"),
    pytest.mark.filterwarnings("ignore:Detected pickle protocol:UserWarning"),
]

F64 = torch.float64
TASK = "uavbench/density-n40-v0"


# ----------------------------------------------------------------------------- tiny problems
def _codec_t(codec: ObsCodec, dtype=F64) -> dict:
    return codec.tensors("cpu", dtype)


def tiny_problem(*, steps: int = 1, first_order: bool = False, n_tasks: int = 2, n: int = 6, obs: int = 3,
                 hidden: int = 2, lr: float = 0.5, seed: int = 0):
    """A float64 meta-problem on random data: 2 hidden units, 3 observation entries, 2 tasks."""
    gen = torch.Generator().manual_seed(seed)
    ct = _codec_t(ObsCodec.identity(obs))
    theta = init_mlp(obs, hidden, 4, 1.0, gen=gen, dtype=F64)
    theta = {k: v + 0.3 * torch.randn(v.shape, generator=gen, dtype=F64) for k, v in theta.items()}

    def batch():
        mask = torch.ones(n_tasks, n, dtype=F64)
        mask[0, -2:] = 0.0  # padding of a shorter trajectory
        return {"obs": torch.randn(n_tasks, n, obs, generator=gen, dtype=F64),
                "act": torch.randint(0, 4, (n_tasks, n), generator=gen),
                "adv": torch.randn(n_tasks, n, generator=gen, dtype=F64) * mask,
                "weight": mask / n, "mask": mask}

    tr, val = batch(), batch()
    with torch.no_grad():
        adapted = adapt_tasks(theta, ct, tr, lr, steps, first_order)
        logits = vmap(lambda th, d: mlp(th, ct, d["obs"]))(adapted, val)
    val["logits_old"] = logits
    val["logp_old"] = log_probs(logits, val["act"])
    val["kl_weight"] = val["mask"] / val["mask"].sum(1, keepdim=True)
    sub = {k: val[k] for k in ("obs", "logits_old", "kl_weight")}
    problem = MetaProblem(ct, tr, val, tr, sub, lr, steps, first_order)
    return theta, problem, ct


def _autograd_meta_gradient(theta, problem, ct):
    """Second-order meta-gradient by plain autograd (create_graph through the inner steps), per task."""
    leaves = {k: v.detach().clone().requires_grad_(True) for k, v in theta.items()}
    total = 0.0
    for i in range(problem.n_tasks):
        tr = {k: v[i] for k, v in problem.tr.items()}
        val = {k: v[i] for k, v in problem.val.items()}
        th = dict(leaves)
        for _ in range(problem.steps):
            grads = torch.autograd.grad(inner_loss(th, ct, tr), list(th.values()), create_graph=True)
            th = {k: v - problem.lr * g for (k, v), g in zip(th.items(), grads)}
        total = total + surrogate_one(th, ct, val) / problem.n_tasks
    grads = torch.autograd.grad(total, list(leaves.values()))
    return torch.cat([g.reshape(-1) for g in grads])


@pytest.mark.parametrize("steps", [1, 2])
def test_meta_gradient_matches_central_differences_and_autograd(steps):
    theta, problem, ct = tiny_problem(steps=steps)
    g = flatten(problem.meta_gradient(theta))
    flat, h = flatten(theta), 1e-6
    fd = torch.zeros_like(flat)
    for j in range(len(flat)):
        e = torch.zeros_like(flat)
        e[j] = h
        up, down = problem.evaluate(unflatten(flat + e, theta))[0], problem.evaluate(unflatten(flat - e, theta))[0]
        fd[j] = (up - down) / (2 * h)
    scale = float(fd.abs().max())
    assert scale > 1e-3
    assert torch.allclose(g, fd, atol=1e-7 * max(1.0, scale), rtol=1e-6), (g - fd).abs().max()
    assert torch.allclose(g, _autograd_meta_gradient(theta, problem, ct), atol=1e-10, rtol=1e-9)


def test_first_order_gradient_is_the_mean_gradient_at_the_adapted_parameters():
    theta, problem, ct = tiny_problem(first_order=True)
    g = flatten(problem.meta_gradient(theta))
    ref = 0.0
    for i in range(problem.n_tasks):
        tr = {k: v[i] for k, v in problem.tr.items()}
        val = {k: v[i] for k, v in problem.val.items()}
        leaves = {k: v.clone().requires_grad_(True) for k, v in theta.items()}
        grads = torch.autograd.grad(inner_loss(leaves, ct, tr), list(leaves.values()))
        adapted = {k: (v - problem.lr * gr).detach().requires_grad_(True) for (k, v), gr in zip(theta.items(), grads)}
        gi = torch.autograd.grad(surrogate_one(adapted, ct, val), list(adapted.values()))
        ref = ref + torch.cat([x.reshape(-1) for x in gi]) / problem.n_tasks
    assert torch.allclose(g, ref, atol=1e-12, rtol=1e-10)
    g2 = flatten(tiny_problem(first_order=False)[1].meta_gradient(theta))
    assert not torch.allclose(g, g2, atol=1e-4)  # the second-order term matters here


def test_task_chunks_and_a_seeded_inner_path_change_nothing():
    theta, whole, ct = tiny_problem(n_tasks=3, steps=2)
    chunked = MetaProblem(ct, whole.tr, whole.val, whole.tr_sub, whole.val_sub, whole.lr, whole.steps, task_chunk=2)
    chunked.seed_path(theta, inner_path(theta, ct, whole.tr, whole.lr, whole.steps))
    assert torch.allclose(flatten(chunked.meta_gradient(theta)), flatten(whole.meta_gradient(theta)), atol=1e-12)
    v = unflatten(torch.linspace(-1, 1, len(flatten(theta)), dtype=F64), theta)
    fa, fb = chunked.fisher_operator(theta)(v), whole.fisher_operator(theta)(v)
    assert torch.allclose(flatten(fa), flatten(fb), atol=1e-12)
    assert chunked.evaluate(theta) == pytest.approx(whole.evaluate(theta), abs=1e-12)


def test_conjugate_gradient_matches_direct_solve():
    gen = torch.Generator().manual_seed(1)
    for dim, iters in ((8, 8), (30, 30)):
        q, _ = torch.linalg.qr(torch.randn(dim, dim, generator=gen, dtype=F64))
        a = q @ torch.diag(torch.linspace(0.5, 5.0, dim, dtype=F64)) @ q.T
        b = torch.randn(dim, generator=gen, dtype=F64)
        x = conjugate_gradient(lambda v: a @ v, b, iters, tol=1e-30)
        assert torch.allclose(x, torch.linalg.solve(a, b), atol=1e-8)
    # 10 iterations on a well-conditioned 40-dim system: close, not exact
    q, _ = torch.linalg.qr(torch.randn(40, 40, generator=gen, dtype=F64))
    a = q @ torch.diag(torch.linspace(1.0, 1.5, 40, dtype=F64)) @ q.T
    b = torch.randn(40, generator=gen, dtype=F64)
    x = conjugate_gradient(lambda v: a @ v, b, 10, tol=1e-30)
    assert torch.linalg.norm(a @ x - b) < 1e-8 * torch.linalg.norm(b)


@pytest.mark.parametrize("first_order", [False, True])
def test_fisher_vector_product_matches_explicit_fisher_and_kl_hessian(first_order):
    theta, problem, ct = tiny_problem(first_order=first_order, steps=2 if not first_order else 1)
    flat0 = flatten(theta)
    fvp = problem.fisher_operator(theta)
    fvp_matrix = torch.stack([flatten(fvp(unflatten(e, theta))) for e in torch.eye(len(flat0), dtype=F64)], 1)

    def logits_of(flat):
        adapted = adapt_tasks(unflatten(flat, theta), ct, problem.tr, problem.lr, problem.steps, first_order)
        return vmap(lambda th, d: mlp(th, ct, d["obs"]))(adapted, problem.val_sub)

    jac = jacrev(logits_of)(flat0)                                  # (I, n, A, P)
    p = torch.softmax(problem.val_sub["logits_old"], -1)           # (I, n, A)
    w = problem.val_sub["kl_weight"] / problem.n_tasks              # (I, n)
    m = torch.diag_embed(p) - p.unsqueeze(-1) * p.unsqueeze(-2)    # (I, n, A, A)
    fisher = torch.einsum("inap,in,inab,inbq->pq", jac, w, m, jac)
    assert torch.allclose(fvp_matrix, fisher, atol=1e-10, rtol=1e-8)
    assert torch.allclose(fvp_matrix, fvp_matrix.T, atol=1e-10)
    if not first_order:  # the Fisher through the inner step is the Hessian of the KL at theta_old
        def kl_of(flat):
            adapted = adapt_tasks(unflatten(flat, theta), ct, problem.tr, problem.lr, problem.steps, False)
            return vmap(lambda th, d: kl_one(th, ct, d))(adapted, problem.val).sum() / problem.n_tasks

        assert torch.allclose(fvp_matrix, hessian(kl_of)(flat0), atol=1e-9, rtol=1e-7)


@pytest.mark.parametrize("max_kl", [1e-4, 1e-2, 1.0])
def test_line_search_keeps_kl_within_the_trust_region(max_kl):
    theta, problem, _ = tiny_problem(seed=3, n=12)
    s_old, kl0 = problem.evaluate(theta)
    assert kl0 == pytest.approx(0.0, abs=1e-12)
    new, info = trpo_meta_step(theta, problem, max_kl=max_kl, cg_iters=10, cg_damping=1e-3, ls_backtracks=15,
                               ls_ratio=0.5)
    s_new, kl = problem.evaluate(new)
    assert kl <= max_kl
    assert kl == pytest.approx(info.kl, rel=1e-9, abs=1e-15)
    assert info.step_fraction > 0 and s_new > s_old


# ----------------------------------------------------------------------------- codec, rollouts, GAE
@pytest.fixture(scope="module")
def n40():
    train = [make_task(TASK, "train", i) for i in range(2)]
    return train, make_task(TASK, "test", 0), train[0].params


def test_codec_is_exact_and_factored_first_layer_equals_plain_mlp(n40):
    train, _, params = n40
    env = AoIVectorEnv(3, layouts=[t.before for t in train] + [train[0].after], params=params)
    obs, _ = env.reset()
    rng = np.random.default_rng(0)
    codec = ObsCodec.paper(obs.shape[1], params)
    theta = init_mlp(obs.shape[1], 16, 4, 1.0, gen=torch.Generator().manual_seed(0))
    ct = _codec_t(codec, torch.float32)
    assert codec.code_dim == 40 + 1 + 2
    for _ in range(30):
        code = codec.encode(obs)
        assert np.allclose(codec.decode(code), obs, atol=1e-6, rtol=0)
        a = mlp(theta, ct, torch.from_numpy(code))
        b = mlp_dense(theta, torch.from_numpy(obs))
        assert torch.allclose(a, b, atol=1e-5)
        ident = ObsCodec.identity(obs.shape[1])
        assert torch.allclose(mlp(theta, _codec_t(ident, torch.float32), torch.from_numpy(ident.encode(obs))), b)
        obs = env.step(rng.integers(0, 4, 3))[0]
    bad = obs.copy()
    bad[:, 40:42] += 0.5
    with pytest.raises(ValueError, match="layout"):
        codec.encode(bad)


def _gae_reference(rew, values, last, length, terminated, gamma, lam):
    t_max, b = rew.shape
    adv = np.zeros((t_max, b))
    for c in range(b):
        run = 0.0
        for t in range(length[c] - 1, -1, -1):
            nxt = (0.0 if terminated[c] else last[c]) if t == length[c] - 1 else values[t + 1, c]
            run = rew[t, c] + gamma * nxt - values[t, c] + gamma * lam * (0.0 if t == length[c] - 1 else run)
            adv[t, c] = run
    return adv


def test_gae_matches_a_per_copy_reference():
    rng = np.random.default_rng(2)
    rew = rng.normal(size=(7, 4)).astype(np.float32)
    values = rng.normal(size=(7, 4)).astype(np.float32)
    last = rng.normal(size=4).astype(np.float32)
    length = np.array([7, 3, 5, 1])
    terminated = np.array([True, True, False, False])
    adv, ret = gae(rew, values, last, length, terminated, 0.9, 0.8)
    ref = _gae_reference(rew, values, last, length, terminated, 0.9, 0.8)
    assert np.allclose(adv, ref, atol=1e-5)
    inside = np.arange(7)[:, None] < length
    assert np.allclose(ret[inside], (adv + values)[inside], atol=1e-6) and (ret[~inside] == 0).all()


def test_rollout_collects_one_episode_per_copy_with_per_task_policies(n40):
    train, _, params = n40
    short = params.with_overrides({"horizon_s": 40.0})
    cfg = MLDRLConfig(I=2, W=3, hidden=8, seed=1)
    env = AoIVectorEnv(6, layouts=[t.before for t in train for _ in range(3)], params=short, autoreset_mode="same_step")
    trainer = MLDRLTrainer(cfg, env.single_observation_space.shape[0], short)
    stacked = {k: torch.stack([v, v + 0.5]) for k, v in trainer.theta.items()}
    policy = trainer._grouped_policy(stacked, 2)
    obs, _ = env.reset()
    x = torch.from_numpy(trainer.codec.encode(obs))
    out = policy(x)
    for i in range(2):
        ref = mlp({k: v[i] for k, v in stacked.items()}, trainer.codec_t, x[3 * i:3 * i + 3])
        assert torch.allclose(out[3 * i:3 * i + 3], ref, atol=1e-5)
    ro = collect(env, trainer.codec, policy, max_steps=max_episode_steps(short), gen=trainer.gen,
                 device=trainer.device, dtype=trainer.dtype)
    assert ro.terminated.all() and np.isfinite(ro.ep_J).all()
    assert ro.env_steps == 6 * ro.length.max() == 6 * len(ro.rew)
    assert (ro.valid == (np.arange(len(ro.rew))[:, None] < ro.length)).all()
    assert np.allclose(ro.ep_return, ro.partial_return, atol=1e-4)


# ----------------------------------------------------------------------------- end to end, budgets
def test_smoke_pretrain_adapt_act_within_budget(n40):
    train, test, params = n40
    agent = MLDRLAgent(tier="smoke")
    hist = agent.pretrain(train, None, 3000)
    used = agent.trainer.total_steps
    assert used <= 3000 and used >= 3000 - 2 * 2 * 2 and hist
    assert all(h["kl"] <= agent.config.max_kl for h in hist)
    curve = agent.adapt(test, 1500)
    assert agent.trainer.adapt_steps_used <= 1500 and curve[0]["env_steps"] == 0
    assert curve[0]["episodes"] == agent.config.adapt_batch and math.isfinite(curve[0]["mean_J"])
    env = AoIVectorEnv(3, layouts=[test.after] * 3, params=params)
    obs, _ = env.reset()
    a = agent.act(obs)
    assert a.shape == (3,) and a.dtype == np.int64 and ((a >= 0) & (a < 4)).all()
    assert agent.act(obs[:, None]).shape == (3, 1)


def test_short_horizon_meta_training_runs_full_iterations_within_budget(n40):
    train, test, _ = n40
    agent = MLDRLAgent(I=2, W=2, hidden=16, param_overrides={"horizon_s": 30.0}, seed=2)
    budget = 1000
    hist = agent.pretrain(train, budget_steps=budget)
    per_copy = max_episode_steps(train[0].params.with_overrides({"horizon_s": 30.0}))
    assert agent.trainer.total_steps <= budget and len(hist) >= 4
    assert all(h["steps_per_copy"] == per_copy for h in hist[:-1])
    assert all(h["kl"] <= 0.01 for h in hist)
    curve = agent.adapt(test, 200)
    assert agent.trainer.adapt_steps_used <= 200 and len(curve) >= 3


def test_under_the_harness_meters_steps_match_and_adaptation_continues_across_chunks(n40):
    budget = pytest.importorskip("uavbench.bench.protocol.budget")
    train, test, _ = n40
    agent = MLDRLAgent(I=2, W=2, hidden=16, seed=4)
    meter = budget.StepMeter("pretrain", 700)
    with budget.metering(meter):
        agent.pretrain(train, budget.EnvFactory(meter), 700)
    assert meter.used == agent.trainer.total_steps <= 700 and meter.violation is None
    import copy

    meta_before = {k: v.clone() for k, v in agent.trainer.theta.items()}
    spare = copy.deepcopy(agent)  # the harness adapts a fresh copy per test task
    agent = copy.deepcopy(agent)
    ameter = budget.StepMeter("adapt", 0)
    env = budget.adaptation_env(test, ameter)
    chunks = []
    for cap in (1400, 2800):  # two chunks, as the harness adapts
        ameter.limit = cap
        before = ameter.used
        with budget.metering(ameter):
            points = agent.adapt(env, cap - ameter.used)
        assert ameter.used <= cap and ameter.violation is None and points
        assert points[0]["env_steps"] == before  # the session's own count agrees with the harness's meter
        chunks.append(points)
    first, points = chunks
    assert points[0]["batch"] == len(first)  # the second chunk continued the first
    assert len(agent.learning_curve) == len(first) + len(points)
    other = agent.adapt(make_task(TASK, "test", 1), 1400)  # another task: a new adaptation from theta
    assert other[0]["batch"] == 0 and other[0]["env_steps"] == 0
    assert all(torch.equal(agent.trainer.theta[k], meta_before[k]) for k in meta_before)  # adapting keeps theta
    assert all(torch.equal(spare.trainer.theta[k], meta_before[k]) for k in meta_before)


# ----------------------------------------------------------------------------- checkpoints, config
@pytest.fixture(scope="module")
def trained(n40, tmp_path_factory):
    train, test, params = n40
    agent = MLDRLAgent(I=2, W=2, hidden=16, act_mode="sample", param_overrides={"horizon_s": 30.0})
    agent.pretrain(train, budget_steps=200)
    agent.adapt(test, 100)
    path = tmp_path_factory.mktemp("ckpt") / "mldrl"
    agent.save(path)
    env = AoIVectorEnv(4, layouts=[test.after] * 4, params=params)
    return agent, path, env.reset()[0]


def test_save_load_round_trip_gives_the_same_actions(trained):
    agent, path, obs = trained
    again = MLDRLAgent.load(path)
    for mode in ("sample", "greedy"):
        agent.config = agent.config.replace(act_mode=mode)
        again.config = again.config.replace(act_mode=mode)
        agent._rng, again._rng = np.random.default_rng(5), np.random.default_rng(5)
        assert np.array_equal(agent.act(obs), again.act(obs))
    assert json.dumps(again.learning_curve, sort_keys=True) == json.dumps(agent.learning_curve, sort_keys=True)
    assert all(torch.equal(again.trainer.theta[k], agent.trainer.theta[k]) for k in agent.trainer.theta)


def _copy(path, tmp_path):
    import shutil

    dst = tmp_path / "copy"
    shutil.copytree(path, dst)
    return dst


def test_corrupted_or_foreign_checkpoints_are_clear_errors(trained, tmp_path):
    _, path, _ = trained
    meta = json.loads((path / "mldrl.json").read_text())
    weights = meta["weights_file"]
    with pytest.raises(CheckpointError, match="missing"):
        MLDRLAgent.load(tmp_path / "nowhere")
    d = _copy(path, tmp_path)
    raw = bytearray((d / weights).read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (d / weights).write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="corrupted"):
        MLDRLAgent.load(d)
    (d / "mldrl.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        MLDRLAgent.load(d)
    (d / "mldrl.json").write_text(json.dumps({"format": "uavbench-sb3-agent", "format_version": 1}))
    with pytest.raises(CheckpointError, match="not an MLDRL checkpoint"):
        MLDRLAgent.load(d)
    with pytest.raises(CheckpointError, match="is a file"):
        MLDRLAgent.load(d / "mldrl.json")


class _Evil:
    marker = ""

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_pickle_in_the_weights_file_is_refused_without_running_it(trained, tmp_path):
    _, path, _ = trained
    d = _copy(path, tmp_path)
    marker = tmp_path / "pwned"
    evil = _Evil()
    evil.marker = str(marker)
    pt = d / "weights.pt"
    with open(pt, "wb") as f:
        pickle.dump({"meta/w1": evil}, f)
    for name in ("weights.safetensors",):
        if (d / name).exists():
            os.remove(d / name)
    meta = json.loads((d / "mldrl.json").read_text())
    import hashlib

    meta.update(weights_file="weights.pt", weights_sha256=hashlib.sha256(pt.read_bytes()).hexdigest())
    (d / "mldrl.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="could not be read as tensors"):
        MLDRLAgent.load(d)
    assert not marker.exists()
    # a valid tensor file with the wrong tensors
    torch.save({"meta/w1": torch.zeros(2, 2)}, pt)
    meta.update(weights_sha256=hashlib.sha256(pt.read_bytes()).hexdigest())
    (d / "mldrl.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="shape|missing"):
        MLDRLAgent.load(d)


def test_config_presets_validation_and_registry():
    assert MLDRLConfig().I == 20 and MLDRLConfig().W == 20 and MLDRLConfig().max_kl == 0.01
    from uavbench.agents.registry import agent_spec

    assert agent_spec("mldrl").tiers == ("paper", "quick", "smoke", "standard")
    for tier in agent_spec("mldrl").tiers:
        MLDRLConfig.for_tier(tier)
    assert MLDRLConfig.for_tier("paper").M == 100 and MLDRLConfig.for_tier(None) == MLDRLConfig()
    with pytest.raises(ValueError, match="unknown tier 'huge' for agent 'mldrl'; its tiers are paper, quick"):
        MLDRLConfig.for_tier("huge")
    with pytest.raises(ValueError, match="fvp_subsample"):
        MLDRLConfig(fvp_subsample=0.0)
    with pytest.raises(TypeError, match="unknown MLDRL hyperparameter"):
        MLDRLAgent(inner_rate=0.1)
    from uavbench.agents.registry import list_agents, make_agent

    assert "mldrl" in list_agents()
    agent = make_agent("mldrl", tier="quick", seed=3)
    assert isinstance(agent, MLDRLAgent) and agent.config.I == 4 and agent.config.seed == 3
    names, _ = agent_spec("mldrl").accepted_keywords()  # the harness passes seed, tier by name
    assert {"seed", "tier"} <= set(names)
    with pytest.raises(RuntimeError, match="no policy"):
        agent.act(np.zeros((1, 841), dtype=np.float32))
