"""The two levels of MLDRL as pure torch.func functions: the inner update and the TRPO meta step.

Inner level (task learner, eqs. 18-19), for task i with training trajectories D_i^tr:

    L1_i(theta) = -(1 / (W m_i)) * sum_{w, z} log pi(a | s; theta) * A_hat(s)      m_i = max_w m_{i,w}
    theta_i     = theta - alpha_1 * grad L1_i(theta)                               (n_inner_steps times)

The paper writes L1 without the minus sign and then *descends* it, which would lower the return;
the sign is fixed here (gradient ascent on the return), see docs/mldrl.md.

Meta level (meta learner, eqs. 20-21): TRPO on the validation trajectories D_i^vd of the adapted
policies, averaged over the I tasks (the sign fixed the same way: the surrogate is *maximised*):

    S(theta)  = (1/I) sum_i (1 / (W m_i)) sum ratio_i(theta) * A_hat,    ratio_i = pi(a|s; theta_i(theta)) / pi_old
    KL(theta) = (1/I) sum_i mean_s KL[pi(.|s; theta_i(theta_old)) || pi(.|s; theta_i(theta))]  <= max_kl

The step direction is F^-1 g (g = grad S, F = Hessian of KL at theta_old, through the inner
update unless first-order), by conjugate gradient on Fisher-vector products in the Gauss-Newton
form F v = J^T H J v, where J is the Jacobian of theta -> logits(theta_i(theta), s) and H the
Hessian of the KL in the logits (diag(p) - p p^T per state): one `jvp` and one `vjp`, no double
backward through the KL. Then a backtracking line search that enforces KL <= max_kl and S > S_old.

Data of a phase is a dict of tensors with a leading task axis (I, n, ...); padded entries have
weight 0. Tasks are vmapped, in chunks of `task_chunk` tasks to bound memory.

The policy (`model`) is either the codec tensors of the paper's MLP or the CNN (`nets.forward`
over the codes `data["obs"]`), or any function `(theta, data) -> logits` that torch.func can
transform (e.g. `torch.func.functional_call` of a module over its own input keys): the same
algorithm then meta-trains other networks (`cell.py`, MLDRL over the cell picker).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import torch
from torch import Tensor
from torch.func import grad, jvp, vjp, vmap

from .policy_kinds import forward
from .mlp_policy import Params, categorical_kl, log_probs
from .timing import clock

__all__ = ["Model", "policy_logits", "inner_loss", "adapt_one", "adapt_tasks", "inner_path", "surrogate_one", "kl_one", "MetaProblem",
           "conjugate_gradient", "flatten", "unflatten", "MetaStepInfo", "trpo_meta_step"]

Batch = dict[str, Tensor]
#: The policy: codec tensors of the MLP/CNN (see `nets.forward`), or a function (theta, data) -> logits.
Model = dict[str, Tensor] | Callable[[Params, Batch], Tensor]


def policy_logits(theta: Params, model: Model, data: Batch) -> Tensor:
    """Logits of the policy `model` with parameters `theta` on the states of `data`."""
    if callable(model):
        return model(theta, data)
    return forward(theta, model, data["obs"])


# --------------------------------------------------------------------------- helpers
def _slice(batch: Batch, a: int, b: int) -> Batch:
    return {k: v[a:b] for k, v in batch.items()}


def _hvp_one(theta_k: Params, model: Model, tr: Batch, v: Params) -> Params:
    """Hessian of one task's inner loss at theta_k times v (forward-over-reverse)."""
    g_fn = lambda t: grad(inner_loss)(t, model, tr)  # noqa: E731
    return jvp(g_fn, (theta_k,), (v,))[1]


def _stack(theta: Params, n: int) -> Params:
    return {k: v.unsqueeze(0).expand(n, *v.shape).contiguous() for k, v in theta.items()}


def _add(a: Params, b: Params, scale: float = 1.0) -> Params:
    return {k: a[k] + scale * b[k] for k in a}


# --------------------------------------------------------------------------- inner level
def inner_loss(theta: Params, model: Model, tr: Batch) -> Tensor:
    """L1 of one task (eq. 18, sign fixed): -sum log pi(a|s) * A_hat * weight, weight = mask / (W m_i)."""
    logits = policy_logits(theta, model, tr)
    return -(log_probs(logits, tr["act"]) * tr["adv"] * tr["weight"]).sum()


def adapt_one(theta: Params, model: Model, tr: Batch, lr: float, steps: int,
              first_order: bool = False) -> Params:
    """theta_i: `steps` gradient steps of eq. 19 on one task's training data, differentiable in theta.

    With `first_order` the inner gradients are constants (detached): d theta_i / d theta = identity.
    """
    g_fn = grad(inner_loss)
    for _ in range(steps):
        g = g_fn(theta, model, tr)
        if first_order:
            g = {k: v.detach() for k, v in g.items()}
        theta = {k: theta[k] - lr * g[k] for k in theta}
    return theta


def adapt_tasks(theta: Params, model: Model, tr: Batch, lr: float, steps: int,
                first_order: bool = False) -> Params:
    """Adapted parameters of every task in `tr` (leading task axis), stacked: {name: (I, ...)}."""
    fn = lambda th, d: adapt_one(th, model, d, lr, steps, first_order)  # noqa: E731
    return vmap(fn, in_dims=(None, 0))(theta, tr)


def inner_path(theta: Params, model: Model, tr: Batch, lr: float, steps: int) -> list[Params]:
    """The inner iterates [theta, theta^(1), ..., theta_i] of every task in `tr`, stacked, values only."""
    cur = _stack(theta, int(tr["act"].shape[0]))
    out = [cur]
    step = vmap(lambda th, d: adapt_one(th, model, d, lr, 1, True))
    with torch.no_grad():
        for _ in range(steps):
            cur = step(cur, tr)
            out.append(cur)
    return out


# --------------------------------------------------------------------------- meta level
def surrogate_one(theta_i: Params, model: Model, val: Batch) -> Tensor:
    """TRPO surrogate of one task (eq. 20, sign fixed): sum ratio * A_hat * weight."""
    logits = policy_logits(theta_i, model, val)
    ratio = torch.exp(log_probs(logits, val["act"]) - val["logp_old"])
    return (ratio * val["adv"] * val["weight"]).sum()


def kl_one(theta_i: Params, model: Model, val: Batch) -> Tensor:
    """Mean over the task's valid validation states of KL(pi_old || pi_theta_i)."""
    logits = policy_logits(theta_i, model, val)
    return (categorical_kl(val["logits_old"], logits) * val["kl_weight"]).sum()


def flatten(tree: Params) -> Tensor:
    return torch.cat([v.reshape(-1) for v in tree.values()])


def unflatten(flat: Tensor, like: Params) -> Params:
    out, i = {}, 0
    for k, v in like.items():
        out[k] = flat[i:i + v.numel()].view_as(v)
        i += v.numel()
    return out


@dataclass
class MetaProblem:
    """The meta-objective of one meta-iteration: fixed training and validation data of I tasks.

    `tr` holds obs (codes), act, adv, weight (mask / (W m_i)); `val` holds those plus logp_old,
    logits_old (at theta_i(theta_old)) and kl_weight (mask / valid count). `tr_sub` and `val_sub`
    are the subsamples of their states the Fisher-vector products use (weights rescaled so that
    sums stay unbiased). All have a leading task axis.

    The Jacobian of the inner update theta -> theta_i is J = prod_k (I - lr H_k), H_k the Hessian
    of L1_i at the k-th inner iterate (symmetric), applied to vectors by Hessian-vector products;
    `first_order` replaces it by the identity.
    """

    model: Model
    tr: Batch
    val: Batch
    tr_sub: Batch
    val_sub: Batch
    lr: float
    steps: int
    first_order: bool = False
    task_chunk: int = 0
    _cache: tuple[Any, dict] | None = field(default=None, repr=False)
    """(theta, {chunk: path}): the inner iterates of the last theta asked for (theta_old during a step)."""

    @property
    def n_tasks(self) -> int:
        return int(self.tr["act"].shape[0])

    def chunks(self) -> list[tuple[int, int]]:
        i, c = self.n_tasks, self.task_chunk or self.n_tasks
        return [(a, min(a + c, i)) for a in range(0, i, c)]

    def path(self, theta: Params, a: int, b: int) -> list[Params]:
        """The inner iterates theta^(0) = theta, ..., theta^(steps) = theta_i of tasks a..b-1, stacked
        (values only: the meta-gradient and the Fisher products apply d theta_i / d theta by HVPs).
        Cached for the last `theta` object, so that theta_old's inner update runs once per step."""
        if self._cache is None or self._cache[0] is not theta:
            self._cache = (theta, {})
        paths = self._cache[1]
        if (a, b) not in paths:
            paths[(a, b)] = inner_path(theta, self.model, _slice(self.tr, a, b), self.lr, self.steps)
        return paths[(a, b)]

    def seed_path(self, theta: Params, path: list[Params]) -> None:
        """Give the iterates of all tasks at `theta` computed elsewhere (the trainer's inner step)."""
        self._cache = (theta, {(a, b): [{k: v[a:b] for k, v in it.items()} for it in path] for a, b in self.chunks()})

    def _jac(self, path: list[Params], tr: Batch, v: Params, transpose: bool) -> Params:
        """J v (or J^T v) for stacked per-task vectors v; identity when first_order."""
        if self.first_order:
            return v
        hvp = vmap(lambda th, d, u: _hvp_one(th, self.model, d, u))
        order = range(self.steps - 1, -1, -1) if transpose else range(self.steps)
        for k in order:
            v = _add(v, hvp(path[k], tr, v), -self.lr)
        return v

    # S(theta), KL(theta) ------------------------------------------------------------------
    def evaluate(self, theta: Params) -> tuple[float, float]:
        """(S(theta), KL(theta)) on all validation states, without gradients."""
        s_tot, kl_tot = 0.0, 0.0
        with torch.no_grad():
            for a, b in self.chunks():
                adapted = self.path(theta, a, b)[-1]
                val = _slice(self.val, a, b)
                s_tot += float(vmap(lambda th, d: surrogate_one(th, self.model, d))(adapted, val).sum())
                kl_tot += float(vmap(lambda th, d: kl_one(th, self.model, d))(adapted, val).sum())
        return s_tot / self.n_tasks, kl_tot / self.n_tasks

    def meta_gradient(self, theta: Params) -> Params:
        """grad S(theta) = (1/I) sum_i J_i^T grad_theta_i S_i(theta_i) (J_i = identity if first_order)."""
        total = None
        for a, b in self.chunks():
            path = self.path(theta, a, b)
            u = vmap(grad(lambda th, d: surrogate_one(th, self.model, d)))(path[-1], _slice(self.val, a, b))
            g = self._jac(path, _slice(self.tr, a, b), u, transpose=True)
            g = {k: v.sum(0) / self.n_tasks for k, v in g.items()}
            total = g if total is None else _add(total, g)
        return total

    # F v -------------------------------------------------------------------------------------
    def fisher_operator(self, theta: Params) -> Callable[[Params], Params]:
        """v -> F v at `theta`, F = (1/I) sum_i J_i^T G_i J_i, G_i = Jn^T H Jn the Fisher of the adapted
        policy on the validation subsample (Jn: Jacobian of its logits); J_i by HVPs on the training
        subsample at the exact inner iterates. No damping."""
        pieces = []
        for a, b in self.chunks():
            path = self.path(theta, a, b)
            sub = _slice(self.val_sub, a, b)
            p = torch.softmax(sub["logits_old"], dim=-1)
            w = (sub["kl_weight"] / self.n_tasks).unsqueeze(-1)
            logits_fn = lambda th, sub=sub: vmap(  # noqa: E731
                lambda t, d: policy_logits(t, self.model, d))(th, sub)
            _, vjp_fn = vjp(logits_fn, path[-1])
            pieces.append((a, b, path, logits_fn, vjp_fn, p, w))

        def fvp(v: Params) -> Params:
            total = None
            for a, b, path, logits_fn, vjp_fn, p, w in pieces:
                tr_sub = _slice(self.tr_sub, a, b)
                u = self._jac(path, tr_sub, _stack(v, b - a), transpose=False)
                _, jv = jvp(logits_fn, (path[-1],), (u,))
                (gu,) = vjp_fn(w * (p * jv - p * (p * jv).sum(-1, keepdim=True)))
                out = self._jac(path, tr_sub, gu, transpose=True)
                out = {k: x.sum(0) for k, x in out.items()}
                total = out if total is None else _add(total, out)
            return total

        return fvp


# --------------------------------------------------------------------------- TRPO
def conjugate_gradient(matvec: Callable[[Tensor], Tensor], b: Tensor, iters: int, tol: float = 1e-10) -> Tensor:
    """Approximate solution x of A x = b for a symmetric positive-definite A given as `matvec`."""
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    rr = r @ r
    for _ in range(iters):
        if rr <= tol:
            break
        ap = matvec(p)
        alpha = rr / (p @ ap)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = r @ r
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


@dataclass
class MetaStepInfo:
    """What one meta step did, and where its time went."""

    surrogate_before: float = math.nan
    surrogate_after: float = math.nan
    kl: float = 0.0
    step_fraction: float = 0.0
    """Accepted fraction of the full natural-gradient step (0: rejected, parameters unchanged)."""
    backtracks: int = 0
    grad_norm: float = 0.0
    times: dict[str, float] = field(default_factory=dict)
    """Seconds spent in: meta_gradient, cg_fvp, line_search."""


def trpo_meta_step(theta: Params, problem: MetaProblem, *, max_kl: float, cg_iters: int, cg_damping: float,
                   ls_backtracks: int, ls_ratio: float) -> tuple[Params, MetaStepInfo]:
    """One TRPO step on the meta-objective; returns the new meta-parameters and a report."""
    info = MetaStepInfo()
    if any(v.requires_grad for v in theta.values()):
        theta = {k: v.detach() for k, v in theta.items()}
    t0 = clock()
    g = flatten(problem.meta_gradient(theta)).detach()
    info.grad_norm = float(g.norm())
    t1 = clock()
    info.times["meta_gradient"] = t1 - t0
    fisher = problem.fisher_operator(theta)

    def matvec(v: Tensor) -> Tensor:
        return flatten(fisher(unflatten(v, theta))).detach() + cg_damping * v

    direction = conjugate_gradient(matvec, g, cg_iters)
    shs = float(direction @ matvec(direction))
    t2 = clock()
    info.times["cg_fvp"] = t2 - t1
    del fisher
    s_old, _ = problem.evaluate(theta)
    info.surrogate_before = s_old
    new = theta
    if shs > 0 and math.isfinite(shs) and info.grad_norm > 0:
        full_step = direction * math.sqrt(2.0 * max_kl / shs)
        flat = flatten(theta)
        frac = 1.0
        for k in range(ls_backtracks):
            cand = unflatten(flat + frac * full_step, theta)
            s_new, kl = problem.evaluate(cand)
            if math.isfinite(s_new) and math.isfinite(kl) and kl <= max_kl and s_new > s_old:
                new = {n: v.clone() for n, v in cand.items()}
                info.surrogate_after, info.kl, info.step_fraction, info.backtracks = s_new, kl, frac, k
                break
            frac *= ls_ratio
        else:
            info.backtracks = ls_backtracks
    if info.step_fraction == 0.0:
        info.surrogate_after = s_old
    info.times["line_search"] = clock() - t2
    return new, info
