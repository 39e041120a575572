"""Closed-form ∇ₓd of the ResMLP fields: a training step with a first-order backward only.

For f = SoftPlus(ResMLP_GELU) the input gradient ∂f/∂z is an explicit expression — the
vector-Jacobian product written out layer by layer, GELU' analytic. ``_ValueAndInputGradient``
computes f(z) and ∂f/∂z in one pass and differentiates both with respect to the weights by a
hand-written adjoint (GELU'' analytic), so no autograd graph is built inside the network and
training needs one ordinary ``loss.backward()``. Both symmetric passes, f([x̂, ŷ]) and
f([ŷ, x̂]), and the points of every loss term run as one batch.

``step`` selects the implementation (``TrainConfig.training_step``; a field method's
``from_tau`` in field/methods.py gives d and ∇ₓd from τ and ∇ₓτ, and a method without one
trains with ``"autograd"`` only — asking it for another step is an InputError):

- ``"closed_form"`` (default): the above, eager;
- ``"compiled"``: the same expression under ``torch.compile`` (fuses the elementwise work;
  the first call compiles, 5–45 s on this project's 2-core machine, once per process, so it
  pays only for long runs);
- ``"autograd"``: the baseline — autograd's double backward, one call per loss term.

All three give the same losses and weight gradients up to float rounding (tests/
field/test_fast_gradient.py); the work is the same six matrix products per hidden layer in each
(forward, input VJP, and the VJP's adjoint), so what the closed form saves is the elementwise
and graph overhead around them (experiments/speed/bench_train.py measures it). Without grad mode
(``Field`` queries) the same closed form runs with nothing kept for an adjoint.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Mapping

import torch
from torch.nn import functional as F

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.methods import FromTau, method_of
from cspace_geodesic.field.model import GeodesicModel, ResMLP

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_gelu_backward = torch.ops.aten.gelu_backward


def mlp_parameters(mlp: ResMLP) -> list[torch.Tensor]:
    """[W₀, b₀, W₁, b₁, …, w_head, b_head]: the order ``_ValueAndInputGradient`` expects."""
    params = [mlp.input.weight, mlp.input.bias]
    for layer in mlp.hidden:
        params += [layer.weight, layer.bias]
    return params + [mlp.head.weight, mlp.head.bias]


def _forward(z: torch.Tensor, params: tuple[torch.Tensor, ...], keep: bool
             ) -> tuple[torch.Tensor, torch.Tensor, tuple | None]:
    """f(z) [M], ∂f/∂z [M, in_dim] and, when ``keep``, what the adjoint needs."""
    value, u, saved = _from_first_layer(torch.addmm(params[1], z, params[0].t()), params, keep)
    grad_z = u @ params[0]
    return value, grad_z, (z, *saved) if keep else None


def _from_first_layer(a: torch.Tensor, params: tuple[torch.Tensor, ...], keep: bool
                      ) -> tuple[torch.Tensor, torch.Tensor, tuple]:
    """From the first layer's pre-activation a₀ [M, width]: f [M], the input VJP at a₀
    (u₀ = ∂f/∂a₀ [M, width], so ∂f/∂z = u₀ W₀) and, when ``keep``, what the adjoint needs."""
    weights, biases, w, c = params[0:-2:2], params[1:-2:2], params[-2], params[-1]
    n = len(weights)
    ones = torch.ones_like(a) if keep else None
    pre, hidden = [a], []  # a_k, h_k
    slope = [_gelu_backward(ones, a)] if keep else []  # GELU'(a_k), for the adjoint
    h = F.gelu(a)
    for k in range(1, n):
        if keep:
            hidden.append(h)
        a = torch.addmm(biases[k], h, weights[k].t())
        pre.append(a)
        if keep:
            slope.append(_gelu_backward(ones, a))
        h = F.gelu(a).add_(h)  # residual block h ← h + GELU(W h + b)
    hidden.append(h)
    o = torch.addmm(c, h, w.t()).squeeze(1)
    value = F.softplus(o)
    p = torch.sigmoid(o)
    e = p[:, None] * w  # ∂f/∂h after the last block
    outer: list[torch.Tensor | None] = [None] * n  # e_{k+1}: ∂f/∂(output of block k)
    vjp: list[torch.Tensor | None] = [None] * n  # u_k = e_{k+1} ⊙ GELU'(a_k)
    for k in range(n - 1, -1, -1):
        u = e * slope[k] if keep else _gelu_backward(e, pre[k])
        if keep:
            outer[k], vjp[k] = e, u
        if k:
            e = torch.addmm(e, u, weights[k])
    saved = (p, *pre, *slope, *hidden, *outer, *vjp) if keep else ()
    return value, u, saved


def _gelu_second(a: torch.Tensor) -> torch.Tensor:
    """GELU''(a) = φ(a)(2 − a²), a new tensor."""
    a2 = a * a
    return torch.mul(a2, -0.5).exp_().mul_(a2.neg_().add_(2.0)).mul_(_INV_SQRT_2PI)


class _ValueAndInputGradient(torch.autograd.Function):
    """(f(z), ∂f/∂z) of a SoftPlus ResMLP, differentiable with respect to its weights."""

    @staticmethod
    def forward(ctx, z: torch.Tensor, *params: torch.Tensor):  # noqa: ANN205
        value, grad_z, saved = _forward(z, params, keep=True)
        ctx.save_for_backward(*params, *saved)
        ctx.n = len(params[0:-2:2])
        return value, grad_z

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, g_value: torch.Tensor | None, g_grad: torch.Tensor | None):  # noqa: ANN205
        n = ctx.n
        saved = ctx.saved_tensors
        params, rest = saved[:2 * n + 2], saved[2 * n + 2:]
        weights, w = params[0:-2:2], params[-2]
        z, p = rest[0], rest[1]
        pre, slope, hidden, outer, vjp = (rest[2 + i * n:2 + (i + 1) * n] for i in range(5))
        if g_value is None:
            g_value = torch.zeros_like(p)
        if g_grad is None:
            g_grad = torch.zeros_like(z)
        d_w: list[torch.Tensor] = [torch.empty(0)] * n
        d_b: list[torch.Tensor] = [torch.empty(0)] * n
        # adjoint of the input VJP, from the input layer up: ∂f/∂z = u₀ W₀
        g_u = g_grad @ weights[0].t()
        d_w[0] = vjp[0].t() @ g_grad
        g_e = g_u * slope[0]
        g_pre = [_gelu_second(pre[0]).mul_(g_u).mul_(outer[0])]  # via GELU'(a_k)
        for k in range(1, n):
            g_u = g_e @ weights[k].t()
            d_w[k] = vjp[k].t() @ g_e
            g_pre.append(_gelu_second(pre[k]).mul_(g_u).mul_(outer[k]))
            g_e.addcmul_(g_u, slope[k])
        # e = σ(o) w and f = softplus(o)
        g_p = g_e @ w[0]
        d_head = p[None] @ g_e
        g_o = g_value * p + g_p * p * (1.0 - p)
        d_head.addmm_(g_o[None], hidden[-1])
        d_c = g_o.sum().reshape(1)
        # adjoint of the forward pass, from the head down
        g_h = g_o[:, None] * w
        for k in range(n - 1, 0, -1):
            g_a = g_pre[k].addcmul_(g_h, slope[k])
            d_w[k].addmm_(g_a.t(), hidden[k - 1])
            d_b[k] = g_a.sum(0)
            g_h.addmm_(g_a, weights[k])
        g_a = g_pre[0].addcmul_(g_h, slope[0])
        d_w[0].addmm_(g_a.t(), z)
        d_b[0] = g_a.sum(0)
        grads: list[torch.Tensor | None] = [None]
        for k in range(n):
            grads += [d_w[k], d_b[k]]
        return (*grads, d_head, d_c)


def mlp_value_and_gradient(mlp: ResMLP, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """f(z) [M] and ∂f/∂z [M, in_dim] for z [M, in_dim]; differentiable w.r.t. the weights
    when grad mode is on (not w.r.t. z). Without grad, the weights are used in z's dtype
    (float32 weights evaluated in float64 for float64 z)."""
    params = mlp_parameters(mlp)
    if torch.is_grad_enabled() and any(q.requires_grad for q in params):
        return _ValueAndInputGradient.apply(z.detach(), *params)
    value, grad_z, _ = _forward(z.detach(), inference_parameters(mlp, params, z.dtype),
                                keep=False)
    return value, grad_z


_INFERENCE: weakref.WeakKeyDictionary[ResMLP, tuple[tuple, tuple[torch.Tensor, ...]]] = (
    weakref.WeakKeyDictionary())


def inference_parameters(mlp: ResMLP, params: list[torch.Tensor], dtype: torch.dtype
                         ) -> tuple[torch.Tensor, ...]:
    """``params`` (``mlp_parameters(mlp)``) detached and converted to ``dtype``, cached per
    module: a planner's descent asks a small batch ~100 times a query and the conversion was a
    tenth of each call. The cache is keyed on every parameter's identity, storage and version
    counter (``_version``, bumped by every in-place change: an optimiser step, ``copy_``,
    ``load_state_dict``), so weights changed in place since are converted again."""
    key = (dtype, *((id(q), q.data_ptr(), q._version) for q in params))
    hit = _INFERENCE.get(mlp)
    if hit is not None and hit[0] == key:
        return hit[1]
    converted = tuple(q.detach().to(dtype) for q in params)  # views when already ``dtype``
    _INFERENCE[mlp] = (key, converted)
    return converted


def symmetric_f_and_gradient(model: GeodesicModel, x: torch.Tensor, y: torch.Tensor
                             ) -> tuple[torch.Tensor, torch.Tensor]:
    """τ = ½(f([x̂, ŷ]) + f([ŷ, x̂])) [N] and ∇ₓτ [N, dim] (x̂ = bound-normalised x), one
    batch of 2N rows for both passes."""
    n = len(x)
    xn, yn = model.encode(x), model.encode(y)
    width_in = xn.shape[1]
    z = torch.cat([torch.cat([xn, yn], 1), torch.cat([yn, xn], 1)], 0)
    value, grad_z = mlp_value_and_gradient(model.f, z)
    f_xy, f_yx = value.chunk(2)
    grad = 0.5 * (grad_z[:n, :width_in] + grad_z[n:, width_in:])
    if model.encoding is not None:  # chain rule through the fixed encoding
        grad = model.encoding.vjp((x - model.center) / model.half_extent, grad)
    return 0.5 * (f_xy + f_yx), grad / model.half_extent


_GOAL_FOLDS: weakref.WeakKeyDictionary[GeodesicModel, tuple[tuple, tuple[torch.Tensor, ...]]] = (
    weakref.WeakKeyDictionary())


def _goal_fold(model: GeodesicModel, goal: torch.Tensor, dtype: torch.dtype
               ) -> tuple[torch.Tensor, ...]:
    """The parameters in ``dtype`` with the goal and the bound normalisation folded into the
    symmetric first layer and the input gradient, for ``frozen_goal_distance_and_gradient``:
    (M [dim, 2·width], k [2·width], G [2·width, dim], *the other parameters*). With
    W₀ = [W_a | W_b] (columns on x̂ and on ŷ), h the half extent, c the centre and
    ŷ = (y − c)/h, the pre-activations of f([x̂, ŷ]) and f([ŷ, x̂]) side by side are x M + k,
    M = [(W_a/h)ᵀ | (W_b/h)ᵀ], k = [b₀ + W_b ŷ − W_a c/h | b₀ + W_a ŷ − W_b c/h], and
    ∇ₓτ = [u_a | u_b] G, G = ½[W_a; W_b]/h. Cached per model for the last goal and dtype; the
    key holds every parameter's identity, storage and version counter, as
    ``inference_parameters``."""
    raw = [*mlp_parameters(model.f), model.center, model.half_extent]
    key = (dtype, tuple(goal.tolist()), *((id(q), q.data_ptr(), q._version) for q in raw))
    hit = _GOAL_FOLDS.get(model)
    if hit is not None and hit[0] == key:
        return hit[1]
    params = inference_parameters(model.f, raw[:-2], dtype)
    center, half = model.center.to(dtype), model.half_extent.to(dtype)
    dim = model.dim
    w0, b0 = params[0], params[1]
    w_a, w_b = w0[:, :dim], w0[:, dim:]
    y_hat, c_hat = (goal.to(dtype) - center) / half, center / half
    first = torch.cat([w_a / half, w_b / half], 0).t().contiguous()
    bias = torch.cat([b0 + w_b @ y_hat - w_a @ c_hat, b0 + w_a @ y_hat - w_b @ c_hat])
    back = (0.5 * torch.cat([w_a, w_b], 0) / half).contiguous()
    fold = (first, bias, back, *params)
    _GOAL_FOLDS[model] = (key, fold)
    return fold


def frozen_goal_distance_and_gradient(model: GeodesicModel, goal: torch.Tensor,
                                      dtype: torch.dtype
                                      ) -> Callable[[torch.Tensor], tuple[torch.Tensor,
                                                                           torch.Tensor]]:
    """d(x, goal) [N] and ∇ₓd [N, dim] as a function of x [N, dim] in ``dtype``, for one goal
    [dim] and a model whose field method has a closed form (else InputError), without grad,
    with the weights as they are now: the goal and the normalisation are folded into the first
    layer and the input gradient once (``_goal_fold``), so both symmetric passes take one
    product in and one out, their rows interleaved (f([x̂ᵢ, ŷ]) at row 2i, f([ŷ, x̂ᵢ]) at
    2i + 1), then the method's ``from_tau``. The numbers of ``distance_and_gradient`` up to
    float rounding, in fewer tensor operations; a caller that holds the weights still (a
    descent's steps) pays no cache check per call."""
    from_tau = method_of(model).from_tau
    if from_tau is None:
        raise InputError(f"field method {method_of(model).name!r} has no closed form")
    if model.encoding is not None:  # the fold is linear in x̂: the closed form unfolded
        def unfolded(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            y = goal.to(dtype).expand_as(x)
            with torch.no_grad():
                return from_tau(x, y, *symmetric_f_and_gradient(model, x, y))

        return unfolded
    first, bias, back, *rest = _goal_fold(model, goal, dtype)
    params, y = tuple(rest), goal.to(dtype)

    def evaluate(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = len(x)
        value, u, _ = _from_first_layer(torch.addmm(bias, x, first).view(2 * n, -1), params,
                                        keep=False)
        return from_tau(x, y.expand_as(x), value.view(n, 2).sum(1).mul_(0.5),
                        u.view(n, -1) @ back)

    return evaluate


def goal_distance_and_gradient(model: GeodesicModel, x: torch.Tensor, goal: torch.Tensor
                               ) -> tuple[torch.Tensor, torch.Tensor]:
    """``frozen_goal_distance_and_gradient`` for one call: d(x, goal) [N] and ∇ₓd [N, dim]
    for x [N, dim] in its dtype."""
    return frozen_goal_distance_and_gradient(model, goal, x.dtype)(x)


def _closed_form(model: GeodesicModel, x: torch.Tensor, y: torch.Tensor, from_tau: FromTau
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    tau, grad_tau = symmetric_f_and_gradient(model, x, y)
    return from_tau(x, y, tau, grad_tau)


_compiled: Callable[..., tuple[torch.Tensor, torch.Tensor]] | None = None


def _compiled_closed_form(model: GeodesicModel, x: torch.Tensor, y: torch.Tensor,
                          from_tau: FromTau) -> tuple[torch.Tensor, torch.Tensor]:
    global _compiled
    if _compiled is None:
        _compiled = torch.compile(_closed_form, dynamic=False)
    return _compiled(model, x, y, from_tau)


def distance_and_gradient(model: GeodesicModel, x: torch.Tensor, y: torch.Tensor,
                          step: str = "closed_form") -> tuple[torch.Tensor, torch.Tensor]:
    """d(x, y) [N] and ∇ₓd [N, dim] for x, y [N, dim], differentiable w.r.t. the weights when
    grad mode is on; the same numbers as ``model.distance_and_gradient`` up to float rounding.
    ``step`` must be one the model's field method implements (field/methods.py), else
    InputError; an ``x`` that requires grad goes through autograd (∇ₓ of the result exists)."""
    method = method_of(model)
    method.check_step(step)
    if step == "autograd" or x.requires_grad:
        return model.distance_and_gradient(x, y, create_graph=torch.is_grad_enabled())
    assert method.from_tau is not None  # check_step admits no closed form step without it
    if step == "compiled" and torch.is_grad_enabled():
        return _compiled_closed_form(model, x, y, method.from_tau)
    return _closed_form(model, x, y, method.from_tau)


def batch_distance_and_gradient(model: GeodesicModel,
                                goal: torch.Tensor | Mapping[str, torch.Tensor],
                                parts: Mapping[str, torch.Tensor], step: str = "closed_form"
                                ) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """d(·, y) and its gradient ∇ₓ for several named point sets [N_i, dim] (a training step's
    interior, boundary and data points): one pass over all of them, or with ``"autograd"``
    one double-backward call per set (the baseline). ``goal`` is one y [dim] for every point,
    or per set name a y [dim] or one y per point [N_i, dim] (all-pairs training). Returns
    name -> (d [N_i], ∇d [N_i, dim]). InputError when the model's method lacks ``step``."""
    method_of(model).check_step(step)
    names = [k for k, v in parts.items() if len(v)]
    if not names:
        return {}
    goals = {k: _part_goal(goal, k, parts[k]) for k in names}
    if step == "autograd":
        return {k: model.distance_and_gradient(parts[k], goals[k], create_graph=True)
                for k in names}
    points = torch.cat([parts[k] for k in names])
    d, g = distance_and_gradient(model, points, torch.cat([goals[k] for k in names]), step)
    sizes = [len(parts[k]) for k in names]
    return dict(zip(names, zip(d.split(sizes), g.split(sizes), strict=True), strict=True))


def _part_goal(goal: torch.Tensor | Mapping[str, torch.Tensor], name: str,
               points: torch.Tensor) -> torch.Tensor:
    """The y [N_i, dim] of part ``name``: a [dim] goal expanded, or its own [N_i, dim]."""
    y = goal[name] if isinstance(goal, Mapping) else goal
    if y.dim() == 1:
        y = y.expand_as(points)
    if y.shape != points.shape:
        raise ValueError(f"goal of {name!r}: expected [{points.shape[1]}] or "
                         f"{list(points.shape)}, got {list(y.shape)}")
    return y
