"""A frozen field's d(x, goal) and ∇ₓd in numpy, for one configuration at a time without
torch's per-call overhead (issue 42's inference path; not yet used by the planner).

``numpy_goal_evaluator(model, goal)`` takes the weights as they are once, folds the goal and
the bound normalisation into the first layer exactly as ``frozen_goal_distance_and_gradient``
(field/closed_form.py) does, and returns ``evaluate(x [N, dim]) -> (d [N], ∇d [N, dim])`` in
float64: the ResMLP's forward pass over the two symmetric rows per point (residual GELU blocks,
SoftPlus head), its input VJP, then the paper's d = ‖x − y‖(1 + τ). Only the paper's model
(``GeodesicModel`` without Fourier features); anything else returns None, and the caller keeps
torch.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.special import erf

from cspace_geodesic.field.model import GeodesicModel

_INV_SQRT2 = 1.0 / np.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)

Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _gelu_and_slope(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GELU(a) = a Φ(a) and GELU'(a) = Φ(a) + a φ(a) (exact, erf), elementwise."""
    cdf = 0.5 * (1.0 + erf(a * _INV_SQRT2))
    return a * cdf, cdf + a * _INV_SQRT_2PI * np.exp(-0.5 * a * a)


def numpy_goal_evaluator(model: GeodesicModel, goal: np.ndarray) -> Evaluator | None:
    """d(x, goal) [N] and ∇ₓd [N, dim] (float64) as a function of x [N, dim], with the weights
    frozen as they are now; None for a model this does not cover (module docstring)."""
    if type(model) is not GeodesicModel or model.encoding is not None:
        return None
    mlp = model.f
    layers = [mlp.input, *mlp.hidden]
    weights = [layer.weight.detach().cpu().double().numpy() for layer in layers]
    biases = [layer.bias.detach().cpu().double().numpy() for layer in layers]
    head_w = mlp.head.weight.detach().cpu().double().numpy()[0]
    head_b = float(mlp.head.bias.detach().cpu().double().numpy()[0])
    center = model.center.detach().cpu().double().numpy()
    half = model.half_extent.detach().cpu().double().numpy()
    dim = model.dim
    y = np.asarray(goal, dtype=np.float64)
    w_a, w_b = weights[0][:, :dim], weights[0][:, dim:]
    y_hat, c_hat = (y - center) / half, center / half
    # pre-activations of f([x̂, ŷ]) and f([ŷ, x̂]) side by side: x @ first + bias
    first = np.concatenate([w_a / half, w_b / half], 0).T.copy()  # [dim, 2·width]
    bias = np.concatenate([biases[0] + w_b @ y_hat - w_a @ c_hat,
                           biases[0] + w_a @ y_hat - w_b @ c_hat])
    back = 0.5 * np.concatenate([w_a, w_b], 0) / half  # [2·width, dim]
    hidden_t = [w.T.copy() for w in weights[1:]]
    width = weights[0].shape[0]

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(x)
        a = (x @ first + bias).reshape(2 * n, width)
        h, slope = _gelu_and_slope(a)
        slopes = [slope]
        for w_t, b in zip(hidden_t, biases[1:], strict=True):
            g, s = _gelu_and_slope(h @ w_t + b)
            h = h + g
            slopes.append(s)
        o = h @ head_w + head_b
        value = np.logaddexp(0.0, o)  # SoftPlus
        e = (1.0 / (1.0 + np.exp(-o)))[:, None] * head_w  # ∂f/∂h after the last block
        for k in range(len(slopes) - 1, 0, -1):
            e = e + (e * slopes[k]) @ weights[k]
        u = e * slopes[0]  # ∂f/∂a₀ [2n, width]
        tau = 0.5 * value.reshape(n, 2).sum(1)
        grad_tau = u.reshape(n, 2 * width) @ back
        diff = x - y
        r = np.linalg.norm(diff, axis=1)
        unit = diff / np.where(r > 0, r, 1.0)[:, None]
        return r * (1.0 + tau), unit * (1.0 + tau)[:, None] + r[:, None] * grad_tau

    return evaluate
