"""Stable-baselines3's PPO update of several seeds as one stacked step.

The seeds of the batched loop have the same network (Table 1's two 2 × 256 MLPs), the same
rollout length and the same minibatch size, so their updates can run together: every parameter
of the S policies is held as one stacked tensor (S, ...), a layer of all seeds is one batched
matrix product (``baddbmm``; the hidden layers' products go to oneDNN, one call a seed, see
:class:`_Products`), and the gradient is written out by hand rather than taped by autograd:
the loss's derivative with respect to each seed's log π, entropy and value (:func:`_head`, as
autograd takes it, ties and clamp edges included), then back through the heads and the MLPs
(∂L/∂W = gᵀ·h, ∂L/∂b = Σ g, ∂L/∂h = g·W, the activation's derivative from its output). The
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
state, and :meth:`StackedUpdate.release` gives every policy its own storage back. A rollout
evaluated by :meth:`StackedUpdate.rollout_outputs` serves the next update's first minibatch
when its states and the parameters are unchanged (``PPO.train`` would run the networks again
on the same states and parameters). The tests check the step against ``PPO.train`` on the same
rollout and parameters.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Iterator, Sequence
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


def _flat_rows(idx: th.Tensor, n: int) -> th.Tensor:
    """Rows ``idx`` (S, b) of each seed's n rows as indices into the seeds' rows one after the
    other (S · n rows): s · n + idx[s, k], shape (S, b)."""
    return idx + n * th.arange(idx.shape[0]).unsqueeze(1)


def _take(t: th.Tensor, flat: th.Tensor) -> th.Tensor:
    """``t[s, idx[s, k]]`` for every seed s and k (``flat`` from :func:`_flat_rows`), of t of
    shape (S, n, ...): one ``index_select`` of whole rows (several times faster on the CPU than
    the equivalent advanced indexing)."""
    rows = t.reshape(-1, *t.shape[2:]).index_select(0, flat.reshape(-1))
    return rows.reshape(*flat.shape, *t.shape[2:])


@dataclass(frozen=True)
class _Pass:
    """One forward pass of every seed's networks: what the hand-written backward needs.

    Attributes:
        obs: the states, shape (S, n, obs_dim).
        pi: the actor's hidden layers after their activation, each (S, n, width).
        vf: the critic's hidden layers after their activation, each (S, n, width).
        mean: mean actions, shape (S, n, action_dim).
        log_std_raw: log σ before the clamp, shape (S, n, action_dim).
        log_std: log σ, clamped to the policy's bounds, shape (S, n, action_dim).
        value: values, shape (S, n).
    """

    obs: th.Tensor
    pi: list[th.Tensor]
    vf: list[th.Tensor]
    mean: th.Tensor
    log_std_raw: th.Tensor
    log_std: th.Tensor
    value: th.Tensor

    def rows(self, flat: th.Tensor) -> _Pass:
        """The pass at the interactions ``flat`` (:func:`_flat_rows`) of each seed."""
        return _Pass(_take(self.obs, flat), [_take(h, flat) for h in self.pi],
                     [_take(h, flat) for h in self.vf], _take(self.mean, flat),
                     _take(self.log_std_raw, flat), _take(self.log_std, flat),
                     _take(self.value, flat))  # fmt: skip


@dataclass(frozen=True)
class _Coefficients:
    """The seeds' clip ε (S, 1), entropy coefficient β (S,) and value coefficient c_v (S,)."""

    clip: th.Tensor
    ent_coef: th.Tensor
    vf_coef: th.Tensor


@dataclass(frozen=True)
class _Losses:
    """One minibatch's losses per seed, each shape (S,): ``PPO.train``'s terms and logs."""

    policy: th.Tensor
    value: th.Tensor
    entropy: th.Tensor
    clip_fraction: th.Tensor
    approx_kl: th.Tensor
    total: th.Tensor


def _head(
    log_prob: th.Tensor,
    entropy: th.Tensor,
    value: th.Tensor,
    old_log_prob: th.Tensor,
    adv: th.Tensor,
    returns: th.Tensor,
    coefs: _Coefficients,
) -> tuple[_Losses, th.Tensor, th.Tensor, th.Tensor]:
    """``PPO.train``'s loss of one minibatch, per seed, and its gradient with respect to
    log π, the entropy and the value, taken as autograd takes it (a tie of the minimum sends
    half the gradient each way; the clamps pass it inside their bounds, edges included).

    Args:
        log_prob: log π(a|s), shape (S, b).
        entropy: entropies, shape (S, b).
        value: values, shape (S, b).
        old_log_prob: the rollout's log π, shape (S, b).
        adv: advantages (normalised as ``PPO.train`` does), shape (S, b).
        returns: the returns R, shape (S, b).
        coefs: the seeds' ε, β and c_v.

    Returns:
        (losses, ∂L/∂log π, ∂L/∂H, ∂L/∂V), the gradients of shape (S, b).
    """
    b = log_prob.shape[1]
    log_ratio = log_prob - old_log_prob
    ratio = th.exp(log_ratio)
    low, high = 1 - coefs.clip, 1 + coefs.clip
    unclipped, clipped = adv * ratio, adv * th.clamp(ratio, low, high)
    policy_loss = -th.min(unclipped, clipped).mean(1)
    error = returns - value
    value_loss = (error**2).mean(1)
    entropy_loss = -entropy.mean(1)
    total = policy_loss + coefs.ent_coef * entropy_loss + coefs.vf_coef * value_loss
    losses = _Losses(policy_loss, value_loss, entropy_loss,
                     ((ratio - 1).abs() > coefs.clip).float().mean(1),
                     ((ratio - 1) - log_ratio).mean(1), total)  # fmt: skip
    share = th.where(unclipped == clipped, -0.5 / b, -1.0 / b)
    g_unclipped = share.masked_fill(unclipped > clipped, 0.0)
    g_clipped = share.masked_fill(unclipped < clipped, 0.0) * ((ratio >= low) & (ratio <= high))
    g_log_prob = (g_unclipped + g_clipped) * adv * ratio
    g_entropy = (-coefs.ent_coef / b).unsqueeze(1).expand_as(entropy)
    g_value = (coefs.vf_coef * (-2.0 / b)).unsqueeze(1) * error
    return losses, g_log_prob, g_entropy, g_value


_ONEDNN_MIN = 64
"""A product goes to oneDNN when both dimensions of its weight are at least this (the hidden
layers; the narrow first layer and heads stay batched, where ``bmm`` is the faster)."""


@functools.cache
def onednn_available() -> bool:
    """Whether torch's oneDNN linear (``torch.ops.mkldnn._linear_pointwise``) runs here and
    agrees with ``addmm`` on a test product (to float32 rounding)."""
    try:
        if not th.backends.mkldnn.is_available():
            return False
        gen = th.Generator().manual_seed(0)
        x, w = th.rand(8, 96, generator=gen), th.rand(80, 96, generator=gen)
        b = th.rand(80, generator=gen)
        with th.no_grad():
            got = th.ops.mkldnn._linear_pointwise(x, w, b, "relu", [None], "")
            want = th.relu(th.addmm(b, x, w.t()))
        return bool(th.allclose(got, want, rtol=1e-5, atol=1e-5))
    except (RuntimeError, AttributeError, NotImplementedError):
        return False


@dataclass(frozen=True)
class _Layer:
    """One Linear layer of every seed: its stacked parameters, detached, W (S, out, in) and
    b (S, out), and each seed's W, Wᵀ and b as views (made once: the stack's storage does not
    move, and Adam writes in place)."""

    weight: th.Tensor
    bias: th.Tensor
    weights: tuple[th.Tensor, ...]
    transposed: tuple[th.Tensor, ...]
    biases: tuple[th.Tensor, ...]

    @classmethod
    def of(cls, weight: th.Tensor, bias: th.Tensor) -> _Layer:
        """The layer of the detached stacked parameters ``weight`` (S, out, in) and ``bias``
        (S, out)."""
        weights = weight.unbind(0)
        return cls(weight, bias, weights, tuple(w.t() for w in weights), bias.unbind(0))

    def seed(self, s: int) -> _Layer:
        """The layer of seed ``s`` alone, as a stack of one."""
        return _Layer(self.weight[s : s + 1], self.bias[s : s + 1], self.weights[s : s + 1],
                      self.transposed[s : s + 1], self.biases[s : s + 1])  # fmt: skip


class _Products:
    """The step's matrix products for every seed at once: y = act(x·Wᵀ + b), g·W and gᵀ·x.

    x (S, n, in), W (S, out, in), g (S, n, out). The hidden layers' products (both dimensions
    of W at least :data:`_ONEDNN_MIN`) go to torch's oneDNN linear, one call a seed, when
    ``onednn``: torch's float32 ``bmm`` calls MKL, whose generic path on this AMD CPU runs at
    about 90 GFLOP/s, and oneDNN's AVX-512 kernels at about 150 (§8.1.1 of docs/ppo.md). The
    others are batched (``baddbmm``, ``bmm``). Either way in float32, the same products to
    rounding. The seeds' results of a oneDNN product are stacked into a buffer kept for the
    next call with the same ``key`` when ``reuse`` is set (the caller no longer needs the
    previous result then).

    Args:
        onednn: use oneDNN for the large products.
    """

    def __init__(self, onednn: bool) -> None:
        self.onednn = onednn
        self.reuse = False
        self._buffers: dict[str, th.Tensor] = {}

    def _large(self, layer: _Layer) -> bool:
        return self.onednn and min(layer.weight.shape[1:]) >= _ONEDNN_MIN

    def _stack(self, parts: list[th.Tensor], key: str) -> th.Tensor:
        if not self.reuse:
            return th.stack(parts)
        shape = (len(parts), *parts[0].shape)
        buffer = self._buffers.get(key)
        if buffer is None or buffer.shape != shape:
            buffer = self._buffers[key] = th.empty(shape, dtype=parts[0].dtype)
        return th.stack(parts, out=buffer)

    def linear(self, x: th.Tensor, layer: _Layer, activation: str | None, key: str) -> th.Tensor:
        """act(x·Wᵀ + b), activation ``"relu"``, ``"tanh"`` or None, (S, n, in) -> (S, n, out)."""
        if self._large(layer):
            attr = activation or "none"
            return self._stack([_onednn_linear(xs, w, b, attr) for xs, w, b
                                in zip(x.unbind(0), layer.weights, layer.biases, strict=True)],
                               f"y:{key}")  # fmt: skip
        if layer.weight.shape[1] == 1:  # the value: a batched product's bits would depend on S
            y = self._stack([th.addmm(b, xs, w) for xs, w, b
                             in zip(x.unbind(0), layer.transposed, layer.biases, strict=True)],
                            f"y:{key}")  # fmt: skip
        else:
            y = th.baddbmm(layer.bias.unsqueeze(1), x, layer.weight.transpose(1, 2))
        if activation == "relu":
            return y.relu_()
        return y.tanh_() if activation == "tanh" else y

    def input_grad(self, g: th.Tensor, layer: _Layer, key: str) -> th.Tensor:
        """∂L/∂x = g·W, (S, n, out) -> (S, n, in)."""
        if self._large(layer):
            return self._stack([_onednn_linear(gs, wt, None, "none") for gs, wt
                                in zip(g.unbind(0), layer.transposed, strict=True)],
                               f"gx:{key}")  # fmt: skip
        return th.bmm(g, layer.weight)

    def weight_grad(self, g: th.Tensor, x: th.Tensor, layer: _Layer, key: str) -> th.Tensor:
        """∂L/∂W = gᵀ·x in W's layout, (S, out, in), from g (S, n, out), x (S, n, in)."""
        out, width = g.shape[2], x.shape[2]
        if self._large(layer):
            return self._stack([_onednn_linear(gs.t(), xs.t(), None, "none") for gs, xs
                                in zip(g.unbind(0), x.unbind(0), strict=True)],
                               f"gw:{key}")  # fmt: skip
        if width < out:  # a narrow input (the states): (xᵀ·g)ᵀ is the faster product
            return th.bmm(x.transpose(1, 2), g).transpose(1, 2).contiguous()
        return th.bmm(g.transpose(1, 2), x)


def _onednn_linear(x: th.Tensor, weight: th.Tensor, bias: th.Tensor | None, attr: str) -> th.Tensor:
    """attr(x·Wᵀ + b) by oneDNN, x (n, in), W (out, in)."""
    return cast(th.Tensor, th.ops.mkldnn._linear_pointwise(x, weight, bias, attr, [None], ""))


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
        onednn: the large products through oneDNN (:class:`_Products`); None: when
            :func:`onednn_available`.

    Raises:
        ValueError: when the models cannot share a stacked step.
    """

    def __init__(self, models: Sequence[PPO], *, onednn: bool | None = None) -> None:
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
        relu = activation in (None, nn.ReLU)
        self._activation = "relu" if relu else "tanh"
        self._detached = {name: p.detach() for name, p in self.params.items()}
        self._layers = {name: _Layer.of(self._detached[f"{name}.weight"],
                                        self._detached[f"{name}.bias"])
                        for name in [*self._pi, *self._vf, "action_net", "log_std_head",
                                     "value_net"]}  # fmt: skip
        self._activation_backward = (_relu_backward if relu
                                     else th.ops.aten.tanh_backward)  # fmt: skip
        self._products = _Products(onednn_available() if onednn is None else onednn)
        self._bounds = first.log_std_bounds
        self._share = first.share_states
        self._released = False
        self._rollout: tuple[_Pass, tuple[tuple[int, int], ...]] | None = None
        self._steps: list[th.Tensor] | None = None  # the shared step counts (see _step)
        self._whole = [i for i, name in enumerate(names)  # Adam on the stacked tensors
                       if self.params[name][0].numel() % _WHOLE_LANES == 0]  # fmt: skip
        self.reused_passes = 0  # first minibatches that took the rollout's own pass

    def _linear(self, name: str, x: th.Tensor) -> th.Tensor:
        """All seeds' layer ``name``: y = x·Wᵀ + b, x (S, n, in) -> (S, n, out)."""
        return self._products.linear(x, self._layers[name], None, name)

    def _mlp(self, names: list[str], obs: th.Tensor) -> list[th.Tensor]:
        """Every seed's hidden layers ``names`` on ``obs`` (S, n, obs_dim), each after its
        activation."""
        hidden: list[th.Tensor] = []
        h = obs
        for name in names:
            h = self._products.linear(h, self._layers[name], self._activation, name)
            hidden.append(h)
        return hidden

    def _forward(self, obs: th.Tensor) -> _Pass:
        """Every seed's networks on ``obs`` (S, n, obs_dim), keeping what the backward needs."""
        with th.no_grad():
            pi, vf = self._mlp(self._pi, obs), self._mlp(self._vf, obs)
            mean = self._linear("action_net", pi[-1])
            base = self._detached["log_std"].unsqueeze(1)
            raw = base + self._linear("log_std_head", pi[-1])
            log_std = th.clamp(raw, *self._bounds)
            value = self._linear("value_net", vf[-1]).squeeze(-1)
        return _Pass(obs, pi, vf, mean, raw, log_std, value)

    def values(self, obs: Sequence[th.Tensor]) -> list[th.Tensor]:
        """Each seed's values V(s) at its own states ``obs[s]`` (n_s, obs_dim), shape (n_s,):
        the critic alone, without gradients, one seed at a time (no padding to the others'
        counts, so a seed's values do not depend on the other seeds)."""
        out = []
        with th.no_grad(), _unfilled():
            for s, states in enumerate(obs):
                h = states.unsqueeze(0)
                for name in [*self._vf, "value_net"]:
                    activation = None if name == "value_net" else self._activation
                    h = self._products.linear(h, self._layers[name].seed(s), activation, name)
                out.append(h[0, :, 0])
        return out

    def outputs(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Mean action, log σ (eq. 6) and value of every seed's policy, without gradients.

        Args:
            obs: states, shape (S, n, obs_dim).

        Returns:
            (mean (S, n, action_dim), log σ (S, n, action_dim), value (S, n)).
        """
        out = self._forward(obs)
        return out.mean, out.log_std, out.value

    def rollout_outputs(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """:meth:`outputs` at a rollout's states, kept for the update's first minibatch.

        When the next :meth:`train` finds the same states in the rollout buffers and the
        parameters unchanged since (no step, no write), its first minibatch takes the rows of
        this pass instead of running the networks again (stable-baselines3 runs them again on
        the same states and parameters: the same values, to rounding).

        Args:
            obs: the rollout's states in interaction order, shape (S, n_steps, obs_dim).

        Returns:
            As :meth:`outputs`.
        """
        with _unfilled():
            out = self._forward(obs)
        self._rollout = (out, self._versions())
        return out.mean, out.log_std, out.value

    def _versions(self) -> tuple[tuple[int, int], ...]:
        """The version counters (every in-place write moves them) and storage of the stacked
        parameters and of every model's own parameter objects (Adam writes through these)."""
        tensors = [*self.params.values(), *(p for seed in self._seed_params for p in seed)]
        return tuple((p._version, p.data_ptr()) for p in tensors)

    def _backward(
        self, out: _Pass, g_mean: th.Tensor, g_log_std: th.Tensor, g_value: th.Tensor
    ) -> dict[str, th.Tensor]:
        """The gradient of every parameter (in ``self._order``), stacked over the seeds
        (S, ...) as the parameters are, from those of the outputs.

        Args:
            out: the forward pass.
            g_mean: ∂L/∂mean, shape (S, n, action_dim).
            g_log_std: ∂L/∂(log σ before the clamp), shape (S, n, action_dim).
            g_value: ∂L/∂V, shape (S, n).
        """
        grads: dict[str, th.Tensor] = {"log_std": g_log_std.sum(1)}
        latent = out.pi[-1]
        self._linear_grads("action_net", g_mean, latent, grads)
        self._linear_grads("log_std_head", g_log_std, latent, grads)
        mean_w, log_std_w = self._layers["action_net"].weight, self._layers["log_std_head"].weight
        g = th.baddbmm(th.bmm(g_mean, mean_w), g_log_std, log_std_w)
        self._mlp_grads(self._pi, out.obs, out.pi, g, grads)
        g_v = g_value.unsqueeze(-1)
        self._linear_grads("value_net", g_v, out.vf[-1], grads)
        g = self._products.input_grad(g_v, self._layers["value_net"], "value_net")
        self._mlp_grads(self._vf, out.obs, out.vf, g, grads)
        return {name: grads[name] for name in self._order}

    def _linear_grads(
        self, name: str, g: th.Tensor, x: th.Tensor, grads: dict[str, th.Tensor]
    ) -> None:
        """∂L/∂W = gᵀ·x (in W's layout) and ∂L/∂b = Σ g of layer ``name``, g (S, n, out)."""
        grads[f"{name}.weight"] = self._products.weight_grad(g, x, self._layers[name], name)
        grads[f"{name}.bias"] = g.sum(1)

    def _mlp_grads(
        self,
        names: list[str],
        obs: th.Tensor,
        hidden: list[th.Tensor],
        g: th.Tensor,
        grads: dict[str, th.Tensor],
    ) -> None:
        """Back through an MLP from ∂L/∂(its output) ``g``; no gradient of the states."""
        for k in reversed(range(len(names))):
            g = self._activation_backward(g, hidden[k])
            self._linear_grads(names[k], g, obs if k == 0 else hidden[k - 1], grads)
            if k:
                g = self._products.input_grad(g, self._layers[names[k]], names[k])

    def _rows(self, obs: th.Tensor, flat: th.Tensor, first: bool) -> _Pass:
        """The forward pass at the minibatch ``flat`` (:func:`_flat_rows`) of the rollout states
        ``obs``: the rollout's own pass when it still holds (``first`` minibatch of the update),
        else a new one."""
        kept, self._rollout = self._rollout, None
        if (first and kept is not None and kept[1] == self._versions()
                and kept[0].obs.shape == obs.shape and th.equal(kept[0].obs, obs)):  # fmt: skip
            self.reused_passes += 1
            return kept[0].rows(flat)
        return self._forward(_take(obs, flat))

    def _minibatch(
        self,
        obs: th.Tensor,
        flat: th.Tensor,
        first: bool,
        actions: th.Tensor,
        old_log_prob: th.Tensor,
        adv: th.Tensor,
        returns: th.Tensor,
        coefs: _Coefficients,
    ) -> tuple[_Losses, dict[str, th.Tensor]]:
        """The losses of one minibatch and its gradient (:meth:`_backward`).

        Args:
            obs: the rollout's states, shape (S, n_steps, obs_dim).
            flat: the minibatch's interactions (:func:`_flat_rows`), shape (S, b).
            first: the update's first minibatch (the rollout's pass may serve).
            actions: the minibatch's actions, shape (S, b, action_dim).
            old_log_prob: their log π at the rollout, shape (S, b).
            adv: their advantages, normalised, shape (S, b).
            returns: their returns, shape (S, b).
            coefs: the seeds' clip ε, β, c_v.
        """
        if not self._share:
            out = self._rows(obs, flat, first)
            mean, log_std, value = out.mean, out.log_std, out.value
            std = log_std.exp()  # torch's Normal, as DiagGaussianDistribution builds it
            diff = actions - mean
            var = std**2
            log_prob = (-(diff**2) / (2 * var) - std.log() - _LOG_SQRT_2PI).sum(-1)
            entropy = (0.5 + _LOG_SQRT_2PI + th.log(std)).sum(-1)
            losses, g_log_prob, g_entropy, g_value = _head(
                log_prob, entropy, value, old_log_prob, adv, returns, coefs
            )
            g_log_prob = g_log_prob.unsqueeze(-1)
            g_mean = g_log_prob * diff / var
            g_log_std = g_log_prob * (diff * diff / var - 1) + g_entropy.unsqueeze(-1)
            return losses, self._backward(
                out, g_mean, self._clamp_grad(g_log_std, out.log_std_raw), g_value
            )
        # Once per distinct state of each seed's minibatch, padded to the minibatch's size: a
        # width that depends on the seed alone (padding to the stack's largest count changed
        # the products' and sums' lengths, and with them a seed's bits, with the other seeds).
        self._rollout = None
        seeds = th.arange(self.size).unsqueeze(1)
        parts = [distinct_states(o) for o in _take(obs, flat)]
        width = flat.shape[1]
        rows = th.stack([th.cat([d, d[:1].expand(width - d.shape[0], -1)]) for d, _ in parts])
        where = (th.stack([inv for _, inv in parts]) + seeds * width).reshape(-1)
        out = self._forward(rows)
        dim = out.mean.shape[-1]
        mean = out.mean.reshape(-1, dim)[where]
        log_std = out.log_std.reshape(-1, dim)[where]
        value = out.value.reshape(-1)[where].reshape(old_log_prob.shape)
        flat_actions = actions.reshape(-1, dim)
        log_prob = gaussian_log_prob(mean, log_std, flat_actions).reshape(old_log_prob.shape)
        entropy = gaussian_entropy(log_std).reshape(old_log_prob.shape)
        losses, g_log_prob, g_entropy, g_value = _head(log_prob, entropy, value, old_log_prob,
                                                       adv, returns, coefs)  # fmt: skip
        g_log_prob = g_log_prob.reshape(-1, 1)
        z = (flat_actions - mean) * th.exp(-log_std)
        g_mean = g_log_prob * z * th.exp(-log_std)
        g_log_std = g_log_prob * (z * z - 1) + g_entropy.reshape(-1, 1)

        def scatter(g: th.Tensor) -> th.Tensor:  # the gathered rows' gradient, back to rows
            total = th.zeros(self.size * width, *g.shape[1:], dtype=g.dtype)
            return total.index_add_(0, where, g)

        g_mean_rows = scatter(g_mean).reshape(out.mean.shape)
        g_log_std_rows = scatter(g_log_std).reshape(out.mean.shape)
        g_log_std_rows = self._clamp_grad(g_log_std_rows, out.log_std_raw)
        g_value_rows = scatter(g_value.reshape(-1)).reshape(out.value.shape)
        return losses, self._backward(out, g_mean_rows, g_log_std_rows, g_value_rows)

    def _clamp_grad(self, g: th.Tensor, raw: th.Tensor) -> th.Tensor:
        """The gradient ``g`` of the clamped log σ as the gradient of ``raw`` (before it)."""
        low, high = self._bounds
        return th.where((raw >= low) & (raw <= high), g, 0.0)

    def _clip_gradients(self, grads: dict[str, th.Tensor], max_norm: th.Tensor) -> th.Tensor:
        """Scale each seed's gradient (its rows of the stacked ``grads``) to a global norm of
        at most ``max_norm[s]``, as ``clip_grad_norm_`` does per model (the norm of the
        per-tensor norms); returns the norms before clipping (S,)."""
        flat = [g.reshape(self.size, -1) for g in grads.values()]
        norms = th.stack([th.linalg.vector_norm(g, dim=1) for g in flat], dim=1)  # (S, P)
        total = th.linalg.vector_norm(norms, dim=1)
        coef = th.clamp(max_norm / (total + _CLIP_EPS), max=1.0).unsqueeze(1)
        for g in flat:
            g.mul_(coef)
        return total

    def _step(self, grads: dict[str, th.Tensor]) -> None:
        """Each seed's Adam step (its optimizer's settings, learning rate and state).

        When the seeds agree on the settings and the learning rate (the usual case) and on
        their step counts, one call of torch's Adam runs on the stacked tensors of every
        parameter whose size per seed is a multiple of :data:`_WHOLE_LANES`, and one on the
        seeds' own tensors of the others; else one call per seed on its own tensors. Either
        way every element takes the same arithmetic (see :data:`_WHOLE_LANES`)."""
        groups = [p.optimizer.param_groups[0] for p in self._policies]
        if self._steps is not None:
            names = [self._order[i] for i in self._whole]
            _adam(groups[0], [self._detached[n] for n in names], [grads[n] for n in names],
                  [self.moments[n][0] for n in names], [self.moments[n][1] for n in names],
                  self._steps)  # fmt: skip
            rest = [i for i in range(len(self._order)) if i not in self._whole]
            calls = [(list(range(self.size)), rest)]
        else:
            calls = [([s], list(range(len(self._order)))) for s in range(self.size)]
        for seeds, items in calls:
            if not items:
                continue
            states = [self._states[s][i] for s in seeds for i in items]
            _adam(groups[seeds[0]], [self._seed_params[s][i] for s in seeds for i in items],
                  [grads[self._order[i]][s] for s in seeds for i in items],
                  [st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states],
                  [st["step"] for st in states])  # fmt: skip

    def _shared_steps(self) -> list[th.Tensor] | None:
        """The Adam step counts of the stacked calls of :meth:`_step` (a copy of the seeds'
        counts of each parameter in ``_whole``), when the seeds' optimizers agree on their
        settings and learning rate and have taken the same number of steps; else None."""
        groups = [p.optimizer.param_groups[0] for p in self._policies]
        if len({tuple(g[k] for k in _ADAM_SETTINGS) for g in groups}) > 1:
            return None
        steps = th.stack([st["step"] for states in self._states for st in states])
        steps = steps.reshape(self.size, -1)
        if not bool((steps == steps[0]).all()):
            return None
        return [steps[0, i].clone() for i in self._whole]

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
        self._products.reuse = True  # one minibatch's products at a time
        try:
            with th.no_grad(), _unfilled():
                return self._train(permutations)
        finally:
            self._products.reuse = False
            self._rollout = None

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
        coefs = _Coefficients(
            clip=th.tensor(clip_range, dtype=th.float32).unsqueeze(1),
            ent_coef=th.tensor([float(m.ent_coef) for m in models], dtype=th.float32),
            vf_coef=th.tensor([float(m.vf_coef) for m in models], dtype=th.float32),
        )
        max_norm = th.tensor([float(m.max_grad_norm) for m in models], dtype=th.float32)
        batch = first.batch_size
        logs: list[_Losses] = []
        kl: list[th.Tensor] = []
        norm = th.zeros(self.size)
        self._steps = _shared = self._shared_steps()
        for epoch in range(first.n_epochs):
            order = th.as_tensor(np.stack([np.asarray(p[epoch]) for p in permutations]))
            kl = []
            for start in range(0, n, batch):
                idx = order[:, start : start + batch]
                flat = _flat_rows(idx, n)
                adv = _take(advantages, flat)
                if first.normalize_advantage and adv.shape[1] > 1:
                    adv = (adv - adv.mean(1, keepdim=True)) / (adv.std(1, keepdim=True)
                                                               + _ADVANTAGE_EPS)  # fmt: skip
                losses, grads = self._minibatch(
                    obs, flat, epoch == start == 0, _take(actions, flat),
                    _take(old_log_prob, flat), adv, _take(returns, flat), coefs,
                )  # fmt: skip
                logs.append(losses)
                kl.append(losses.approx_kl)
                norm = self._clip_gradients(grads, max_norm)
                self._step(grads)
            for m in models:
                m._n_updates += 1
        if _shared is not None:  # the shared counts back into every seed's optimizer state
            for states in self._states:
                for i, step in zip(self._whole, _shared, strict=True):
                    states[i]["step"].copy_(step)
        self._steps = None

        def mean_of(key: str) -> list[float]:
            return th.stack([getattr(x, key) for x in logs]).double().mean(0).tolist()

        means = {k: mean_of(k) for k in ("policy", "value", "entropy", "clip_fraction")}
        kl_mean = th.stack(kl).double().mean(0).tolist()
        last_loss, last_norm = logs[-1].total.tolist(), norm.tolist()
        out = []
        for s, (m, buf) in enumerate(zip(models, buffers, strict=True)):
            stats = UpdateStats(means["policy"][s], means["value"][s], means["entropy"][s],
                                means["clip_fraction"][s], kl_mean[s], last_loss[s],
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


@contextlib.contextmanager
def _unfilled() -> Iterator[None]:
    """Switches off torch's filling of uninitialised memory (``use_deterministic_algorithms``
    turns it on; a debugging aid, about 18 % of the step): every tensor the step and the
    passes read is written first."""
    fill = th.utils.deterministic.fill_uninitialized_memory  # type: ignore[attr-defined]
    th.utils.deterministic.fill_uninitialized_memory = False  # type: ignore[attr-defined]
    try:
        yield
    finally:
        th.utils.deterministic.fill_uninitialized_memory = fill  # type: ignore[attr-defined]


def _relu_backward(grad: th.Tensor, out: th.Tensor) -> th.Tensor:
    """ReLU's backward from its output (as autograd's)."""
    return cast(th.Tensor, th.ops.aten.threshold_backward(grad, out, 0))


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


_WHOLE_LANES = 64
"""A parameter whose size per seed is a multiple of this takes Adam on the stacked tensor: each
seed's part then starts and ends on a whole vector of any CPU's width (up to 64 floats), so
torch's kernel treats every element as in the seed's own tensor (its scalar tail, which may
round differently, never holds a seed's element in one call and not in the other)."""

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
