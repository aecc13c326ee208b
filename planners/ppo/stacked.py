"""Stable-baselines3's PPO update of several seeds as one stacked step.

The seeds of the batched loop have the same network (Table 1's two 2 × 256 MLPs), the same
rollout length and the same minibatch size, so their updates can run together: every parameter
of the S policies is held as one stacked tensor (S, ...), a layer of all seeds is one batched
matrix product (``baddbmm``), the S losses are summed (each seed's gradient is that of its own
loss: the seeds share no parameter) and one backward pass gives every seed's gradient. The
update rule is stable-baselines3's ``PPO.train``, term by term, for each seed:

- per epoch a permutation of the rollout from the seed's own NumPy state (``RolloutBuffer.get``
  draws it from the global state, which the loop keeps per seed), minibatches in that order;
- the advantages normalised over the minibatch, A ← (A − mean A) / (std A + 1e-8);
- the clipped surrogate −mean min(r·A, clip(r, 1 − ε, 1 + ε)·A), r = exp(log π − log π_old);
- the value loss mean (R − V)², the entropy loss −mean H, the loss
  L = L_clip + β·L_H + c_v·L_V with the seed's own β (eq. 5 adapts it per seed);
- the gradient clipped to a global norm of ``max_grad_norm`` over the seed's own parameters;
- the seed's own Adam (its model's optimizer, the fused kernel, its learning rate).

The SB3 policies stay the models: their parameters are views into the stacked tensors while the
stack exists (so the rollouts see every update with no copies), their optimizers hold the Adam
state, and :meth:`StackedUpdate.release` gives every policy its own storage back. The tests
check the step against ``PPO.train`` on the same rollout and parameters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance
from torch import nn
from torch.optim.adam import adam

from trajbench.planners.ppo.policy import (
    StateDependentStdPolicy,
    distinct_states,
    gaussian_entropy,
    gaussian_log_prob,
)

_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))
"""torch's ``Normal.log_prob`` constant (kept in its form, for the same rounding)."""

_ADVANTAGE_EPS = 1e-8
"""stable-baselines3's ε of the advantage normalisation."""

_CLIP_EPS = 1e-6
"""torch's ε in ``clip_grad_norm_``'s coefficient max_norm / (norm + ε)."""


@dataclass(frozen=True)
class UpdateStats:
    """What ``PPO.train`` logs, per seed, for one update.

    Attributes:
        policy_loss: mean clipped-surrogate loss over the update's minibatches.
        value_loss: mean value loss.
        entropy_loss: mean entropy loss (−mean entropy) [nats].
        clip_fraction: mean fraction of interactions whose ratio left [1 − ε, 1 + ε].
        approx_kl: mean of the approximate KL divergence of the last epoch's minibatches.
        loss: the total loss of the last minibatch.
        grad_norm: the gradient norm (before clipping) of the last minibatch.
    """

    policy_loss: float
    value_loss: float
    entropy_loss: float
    clip_fraction: float
    approx_kl: float
    loss: float
    grad_norm: float


class _StackedLinear(th.autograd.Function):
    """y = x·Wᵀ + b for every seed at once, x (S, n, in), W (S, out, in), b (S, out).

    Autograd's own backward of ``baddbmm(b, x, Wᵀ)`` computes the weight's gradient as xᵀ·g in
    the transposed layout and copies it into W's; this one computes gᵀ·x in W's layout, and no
    input gradient where none is needed (the states).
    """

    @staticmethod
    def forward(ctx: Any, x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
        ctx.save_for_backward(x, weight)
        return th.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))

    @staticmethod
    def backward(ctx: Any, grad: th.Tensor) -> tuple[th.Tensor | None, th.Tensor, th.Tensor]:
        x, weight = ctx.saved_tensors
        grad_x = th.bmm(grad, weight) if ctx.needs_input_grad[0] else None
        return grad_x, th.bmm(grad.transpose(1, 2), x), grad.sum(1)


def _layers(sequential: nn.Module) -> tuple[list[nn.Linear], type[nn.Module] | None]:
    """The Linear layers of an SB3 MLP (Linear, activation, ...) and its activation type."""
    linears: list[nn.Linear] = []
    activation: type[nn.Module] | None = None
    for k, module in enumerate(sequential.children()):
        if k % 2 == 0 and isinstance(module, nn.Linear):
            linears.append(module)
        elif k % 2 == 1 and isinstance(module, nn.ReLU | nn.Tanh):
            if activation not in (None, type(module)):
                raise ValueError("mixed activations")
            activation = type(module)
        else:
            raise ValueError(f"unexpected module {module!r}")
    return linears, activation


def stack_key(model: PPO) -> tuple[object, ...] | None:
    """What must agree for models to share a stacked step; None when the model cannot stack.

    A model stacks when its policy is a :class:`StateDependentStdPolicy` with flat states,
    separate actor and critic MLPs of Linear layers and one activation, its optimizer is
    Adam, and ``PPO.train``'s options are the ones this step implements (no value clipping, no
    KL early stop).
    """
    policy = model.policy
    if not isinstance(policy, StateDependentStdPolicy):
        return None
    extractors = (policy.pi_features_extractor, policy.vf_features_extractor)
    if not all(isinstance(e, FlattenExtractor) for e in extractors):
        return None
    if model.clip_range_vf is not None or model.target_kl is not None:
        return None
    optimizer = policy.optimizer
    if not isinstance(optimizer, th.optim.Adam) or len(optimizer.param_groups) != 1:
        return None
    group = optimizer.param_groups[0]
    if group["amsgrad"] or group["differentiable"] or group["capturable"]:
        return None
    if [id(p) for p in group["params"]] != [id(p) for p in policy.parameters()]:
        return None
    try:
        pi, act_pi = _layers(policy.mlp_extractor.policy_net)
        vf, act_vf = _layers(policy.mlp_extractor.value_net)
    except ValueError:
        return None
    shapes = tuple(tuple(p.shape) for p in policy.parameters())
    return (shapes, len(pi), len(vf), act_pi, act_vf, model.n_steps, model.batch_size,
            model.n_epochs, bool(model.normalize_advantage), bool(policy.share_states),
            policy.log_std_bounds)  # fmt: skip


class StackedUpdate:
    """The PPO update of several SB3 models (seeds) as one step over stacked parameters.

    Args:
        models: PPO models with the same :func:`stack_key` (not None).

    Raises:
        ValueError: when the models cannot share a stacked step.
    """

    def __init__(self, models: Sequence[PPO]) -> None:
        keys = {stack_key(m) for m in models}
        if not models or None in keys or len(keys) > 1:
            raise ValueError("the models cannot share a stacked step")
        self.models = list(models)
        self.size = len(self.models)
        self._policies = [cast_policy(m) for m in self.models]
        first = self._policies[0]
        names = [n for n, _ in first.named_parameters()]
        per_seed = [dict(p.named_parameters()) for p in self._policies]
        self.params: dict[str, th.Tensor] = {}
        for name in names:
            stacked = th.stack([ps[name].detach() for ps in per_seed]).requires_grad_(True)
            self.params[name] = stacked
            for s, ps in enumerate(per_seed):
                ps[name].data = stacked.detach()[s]  # the model's parameter: a view of the stack
        self._order = names
        self._seed_params: list[list[th.Tensor]] = [[ps[n] for n in names] for ps in per_seed]
        # Each seed's Adam moments: views of stacked moments, in its own optimizer's state.
        pairs = zip(self._policies, self._seed_params, strict=True)
        self._states = [[_adam_state(p.optimizer, q) for q in params] for p, params in pairs]
        self.moments: dict[str, list[th.Tensor]] = {}
        for i, name in enumerate(names):
            self.moments[name] = []
            for moment in ("exp_avg", "exp_avg_sq"):
                stacked = th.stack([states[i][moment] for states in self._states])
                self.moments[name].append(stacked)
                for s, states in enumerate(self._states):
                    states[i][moment] = stacked[s]
        prefix = {id(m): n for n, m in first.named_modules()}
        pi, activation = _layers(first.mlp_extractor.policy_net)
        vf, _ = _layers(first.mlp_extractor.value_net)
        self._pi = [prefix[id(m)] for m in pi]
        self._vf = [prefix[id(m)] for m in vf]
        self._activation = th.relu if activation in (None, nn.ReLU) else th.tanh
        self._bounds = first.log_std_bounds
        self._share = first.share_states
        self._released = False

    def _linear(self, name: str, x: th.Tensor) -> th.Tensor:
        """All seeds' layer ``name`` on x (S, n, in) -> (S, n, out)."""
        weight, bias = self.params[f"{name}.weight"], self.params[f"{name}.bias"]
        return cast(th.Tensor, _StackedLinear.apply(x, weight, bias))

    def _mlp(self, names: list[str], x: th.Tensor) -> th.Tensor:
        for name in names:
            x = self._activation(self._linear(name, x))
        return x

    def outputs(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Mean action, log σ (eq. 6) and value of every seed's policy.

        Args:
            obs: states, shape (S, n, obs_dim).

        Returns:
            (mean (S, n, action_dim), log σ (S, n, action_dim), value (S, n)).
        """
        latent_pi = self._mlp(self._pi, obs)
        latent_vf = self._mlp(self._vf, obs)
        mean = self._linear("action_net", latent_pi)
        base = self.params["log_std"].unsqueeze(1)
        log_std = th.clamp(base + self._linear("log_std_head", latent_pi), *self._bounds)
        value = self._linear("value_net", latent_vf).squeeze(-1)
        return mean, log_std, value

    def evaluate(
        self, obs: th.Tensor, actions: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Values, log-likelihoods and entropies of ``actions`` at ``obs``, every seed, as the
        policy's ``evaluate_actions``.

        Args:
            obs: states, shape (S, n, obs_dim).
            actions: actions, shape (S, n, action_dim).

        Returns:
            (values (S, n), log π(a|s) (S, n), entropy (S, n)).
        """
        if not self._share:
            mean, log_std, value = self.outputs(obs)
            std = log_std.exp()  # torch's Normal, as DiagGaussianDistribution builds it
            log_prob = -((actions - mean) ** 2) / (2 * std**2) - std.log() - _LOG_SQRT_2PI
            entropy = 0.5 + _LOG_SQRT_2PI + th.log(std)
            return value, log_prob.sum(-1), entropy.sum(-1)
        # Once per distinct state of each seed's minibatch (padded to the largest count).
        parts = [distinct_states(o) for o in obs]
        width = max(d.shape[0] for d, _ in parts)
        rows = th.stack([th.cat([d, d[:1].expand(width - d.shape[0], -1)]) for d, _ in parts])
        index = th.stack([inv for _, inv in parts]) + th.arange(self.size).unsqueeze(1) * width
        mean, log_std, value = self.outputs(rows)
        flat = index.reshape(-1)
        dim = mean.shape[-1]
        mean = mean.reshape(-1, dim)[flat]
        log_std = log_std.reshape(-1, dim)[flat]
        value = value.reshape(-1)[flat].reshape(index.shape)
        log_prob = gaussian_log_prob(mean, log_std, actions.reshape(-1, dim))
        entropy = gaussian_entropy(log_std)
        return value, log_prob.reshape(index.shape), entropy.reshape(index.shape)

    def _clip_gradients(self, max_norm: th.Tensor) -> th.Tensor:
        """Scale each seed's gradient to a global norm of at most ``max_norm`` (S,), as
        ``clip_grad_norm_`` does per model; returns the norms before clipping (S,)."""
        grads = [self.params[n].grad for n in self._order]
        norms = th.stack([g.reshape(self.size, -1).norm(dim=1) for g in grads if g is not None], 1)
        total = th.linalg.vector_norm(norms, dim=1)
        coef = th.clamp(max_norm / (total + _CLIP_EPS), max=1.0)
        for g in grads:
            if g is not None:
                g.mul_(coef.reshape(-1, *([1] * (g.dim() - 1))))
        return total

    def _step(self) -> None:
        """Each seed's Adam step (its optimizer's settings, learning rate and state).

        When the seeds agree on the settings, the learning rate and the step count (the usual
        case), one call of torch's Adam runs on the stacked tensors; else one call per seed."""
        groups = [p.optimizer.param_groups[0] for p in self._policies]
        steps = [states[0]["step"] for states in self._states]
        settings = {tuple(g[k] for k in _ADAM_SETTINGS) for g in groups}
        with th.no_grad():
            if len(settings) == 1 and len({float(t) for t in steps}) == 1:
                names = self._order
                mine = [states["step"] for states in self._states[0]]
                _adam(groups[0], [self.params[n] for n in names],
                      [self._grad(n) for n in names], [self.moments[n][0] for n in names],
                      [self.moments[n][1] for n in names], mine)  # fmt: skip
                for states in self._states[1:]:
                    th._foreach_copy_([st["step"] for st in states], mine)
            else:
                for s, (group, states) in enumerate(zip(groups, self._states, strict=True)):
                    _adam(group, self._seed_params[s], [self._grad(n)[s] for n in self._order],
                          [st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states],
                          [st["step"] for st in states])  # fmt: skip
        for name in self._order:
            self.params[name].grad = None

    def _grad(self, name: str) -> th.Tensor:
        grad = self.params[name].grad
        return th.zeros_like(self.params[name]) if grad is None else grad

    def train(self, permutations: Sequence[Sequence[NDArray]]) -> list[UpdateStats]:
        """One PPO update of every model on its ``rollout_buffer`` (``PPO.train``'s rule).

        The caller updates each model's progress (``_current_progress_remaining``) and its
        ``ent_coef`` before, as for ``PPO.train``; the learning rate and clip range come from
        the model's schedules here, and ``_n_updates`` counts the epochs, as there.

        Args:
            permutations: per model, per epoch, the order of the rollout's interactions, a
                permutation of range(n_steps) (what ``RolloutBuffer.get`` draws).

        Returns:
            Per model, what ``PPO.train`` logs.
        """
        if self._released:
            raise RuntimeError("the stacked update was released")
        fill = th.utils.deterministic.fill_uninitialized_memory  # type: ignore[attr-defined]
        th.utils.deterministic.fill_uninitialized_memory = False  # type: ignore[attr-defined]
        try:
            return self._train(permutations)
        finally:
            th.utils.deterministic.fill_uninitialized_memory = fill  # type: ignore[attr-defined]

    def _train(self, permutations: Sequence[Sequence[NDArray]]) -> list[UpdateStats]:
        models = self.models
        first = models[0]
        buffers = [m.rollout_buffer for m in models]
        n = buffers[0].buffer_size * buffers[0].n_envs

        def stacked(name: str, *shape: int) -> th.Tensor:
            # (n_steps, 1, ...) as collected, or (n_steps, ...) after a RolloutBuffer.get
            return th.as_tensor(np.stack([getattr(b, name).reshape(n, *shape) for b in buffers]))

        obs, actions = stacked("observations", -1), stacked("actions", -1)
        old_log_prob, advantages = stacked("log_probs"), stacked("advantages")
        returns = stacked("returns")
        clip_range = []
        for m in models:
            m.policy.set_training_mode(True)
            m._update_learning_rate(m.policy.optimizer)
            clip_range.append(float(m.clip_range(m._current_progress_remaining)))  # type: ignore[operator]
        clip = th.tensor(clip_range, dtype=th.float32).unsqueeze(1)
        ent_coef = th.tensor([float(m.ent_coef) for m in models], dtype=th.float32)
        vf_coef = th.tensor([float(m.vf_coef) for m in models], dtype=th.float32)
        max_norm = th.tensor([float(m.max_grad_norm) for m in models], dtype=th.float32)
        seeds = th.arange(self.size).unsqueeze(1)
        batch = first.batch_size
        logs: dict[str, list[th.Tensor]] = {k: [] for k in ("pg", "vf", "ent", "clip")}
        kl: list[th.Tensor] = []
        loss = norm = th.zeros(self.size)
        for epoch in range(first.n_epochs):
            order = th.as_tensor(np.stack([np.asarray(p[epoch]) for p in permutations]))
            kl = []
            for start in range(0, n, batch):
                idx = order[:, start : start + batch]
                values, log_prob, entropy = self.evaluate(obs[seeds, idx], actions[seeds, idx])
                adv = advantages[seeds, idx]
                if first.normalize_advantage and adv.shape[1] > 1:
                    adv = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True)
                                                               + _ADVANTAGE_EPS)  # fmt: skip
                log_ratio = log_prob - old_log_prob[seeds, idx]
                ratio = th.exp(log_ratio)
                surrogate = th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip, 1 + clip))
                policy_loss = -surrogate.mean(1)
                value_loss = ((returns[seeds, idx] - values) ** 2).mean(1)
                entropy_loss = -entropy.mean(1)
                loss = policy_loss + ent_coef * entropy_loss + vf_coef * value_loss
                with th.no_grad():
                    logs["pg"].append(policy_loss.detach())
                    logs["vf"].append(value_loss.detach())
                    logs["ent"].append(entropy_loss.detach())
                    logs["clip"].append(((ratio - 1).abs() > clip).float().mean(1))
                    kl.append(((th.exp(log_ratio) - 1) - log_ratio).mean(1))
                loss.sum().backward()
                norm = self._clip_gradients(max_norm)
                self._step()
            for m in models:
                m._n_updates += 1
        means = {k: th.stack(v).double().mean(0).tolist() for k, v in logs.items()}
        kl_mean = th.stack(kl).double().mean(0).tolist()
        last_loss, last_norm = loss.detach().tolist(), norm.tolist()
        out = []
        for s, (m, buf) in enumerate(zip(models, buffers, strict=True)):
            stats = UpdateStats(means["pg"][s], means["vf"][s], means["ent"][s],
                                means["clip"][s], kl_mean[s], last_loss[s],
                                last_norm[s])  # fmt: skip
            _log(m, stats, buf, clip_range[s])
            out.append(stats)
        return out

    def release(self) -> None:
        """Give every model's parameters their own storage again (the stack is unusable after)."""
        if self._released:
            return
        for params, states in zip(self._seed_params, self._states, strict=True):
            for p, state in zip(params, states, strict=True):
                p.data = p.data.clone()
                for key in ("exp_avg", "exp_avg_sq"):
                    state[key] = state[key].clone()
        self._released = True


def cast_policy(model: PPO) -> StateDependentStdPolicy:
    """The model's policy, typed."""
    policy = model.policy
    if not isinstance(policy, StateDependentStdPolicy):
        raise ValueError("not a StateDependentStdPolicy")
    return policy


def _log(model: PPO, stats: UpdateStats, buffer: object, clip_range: float) -> None:
    """Record what ``PPO.train`` records in the model's logger."""
    values = getattr(buffer, "values").flatten()  # noqa: B009 - typed as object
    returns = getattr(buffer, "returns").flatten()  # noqa: B009
    record = model.logger.record
    record("train/entropy_loss", stats.entropy_loss)
    record("train/policy_gradient_loss", stats.policy_loss)
    record("train/value_loss", stats.value_loss)
    record("train/approx_kl", stats.approx_kl)
    record("train/clip_fraction", stats.clip_fraction)
    record("train/loss", stats.loss)
    record("train/explained_variance", float(explained_variance(values, returns)))
    record("train/std", th.exp(model.policy.log_std).mean().item())
    record("train/n_updates", model._n_updates, exclude="tensorboard")
    record("train/clip_range", clip_range)


_ADAM_SETTINGS = ("lr", "betas", "eps", "weight_decay", "maximize", "foreach", "fused",
                  "decoupled_weight_decay")  # fmt: skip
"""The Adam settings of a parameter group that one call must share."""


def _adam_state(optimizer: th.optim.Optimizer, param: th.Tensor) -> dict[str, th.Tensor]:
    """The Adam state of ``param``, created as ``Adam`` creates it on its first step."""
    state = optimizer.state[param]
    if not state:
        fused = optimizer.param_groups[0]["fused"]
        state["step"] = th.zeros((), dtype=th.float32) if fused else th.tensor(0.0)
        state["exp_avg"] = th.zeros_like(param, memory_format=th.preserve_format)
        state["exp_avg_sq"] = th.zeros_like(param, memory_format=th.preserve_format)
    return cast(dict[str, th.Tensor], state)


def _adam(
    group: dict[str, Any],
    params: list[th.Tensor],
    grads: list[th.Tensor],
    exp_avgs: list[th.Tensor],
    exp_avg_sqs: list[th.Tensor],
    steps: list[th.Tensor],
) -> None:
    """One Adam step as ``Adam.step`` takes it (``torch.optim.adam.adam``), with the settings
    of the parameter group ``group``."""
    beta1, beta2 = group["betas"]
    adam(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, has_complex=False,
         beta1=beta1, beta2=beta2, lr=group["lr"], weight_decay=group["weight_decay"],
         eps=group["eps"], maximize=group["maximize"], foreach=group["foreach"],
         capturable=False, differentiable=False, fused=group["fused"],
         decoupled_weight_decay=group["decoupled_weight_decay"])  # fmt: skip
