"""Training-step speed: autograd's double backward (the baseline, as the trainer had it: one
``distance_and_gradient(create_graph=True)`` per loss term, kept here verbatim) against the
closed form (field/closed_form.py), eager and (``--compile``) under ``torch.compile``, and two
alternatives tried: forward mode (the input Jacobian carried through the layers) and
``torch.func`` (vmap of grad); beside them the step's matrix products alone (a floor for any
exact float32 implementation). One full step — Eikonal + Soner (weight 100) + data on
256 / 256 / 256 points, ResMLP 5×128, backward and Adam — in 2D and 7D; each variant's loss and
weight gradients are compared with the baseline's. Then ``train_field`` end to end (non-convex
domain, 10 exact data points, 150 iterations), ``training_step`` autograd against closed_form.
The torch.profiler split of a step is in experiments/results/bench_train.md (README.md)."""

from __future__ import annotations

import copy
from collections.abc import Callable
from functools import cache

import numpy as np
import pytest
import torch
from conftest import synced
from torch.nn import functional as F

import cspace_geodesic as cg
from cspace_geodesic.field.closed_form import batch_distance_and_gradient
from cspace_geodesic.field.losses import data_loss, eikonal_loss, soner_loss
from cspace_geodesic.field.model import GeodesicModel

SONER_WEIGHT = 100.0

Batch = tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


def make_batch(dim: int, n: int, device: str, seed: int = 0) -> Batch:
    """Points inside [-1, 1]^dim per term, unit normals, data targets and the goal."""
    g = torch.Generator().manual_seed(seed)
    parts = {k: (torch.rand(n, dim, generator=g) * 2 - 1).to(device)
             for k in ("eikonal", "soner", "data")}
    normals = F.normalize(torch.randn(n, dim, generator=g), dim=1).to(device)
    d_gt = (torch.rand(n, generator=g) * 3).to(device)
    g_gt = F.normalize(torch.randn(n, dim, generator=g), dim=1).to(device)
    return parts, normals, d_gt, g_gt, torch.full((dim,), 0.1, device=device)


def terms_from(fields: dict, normals, d_gt, g_gt) -> dict[str, torch.Tensor]:
    return {"eikonal": eikonal_loss(fields["eikonal"][1]),
            "soner": SONER_WEIGHT * soner_loss(fields["soner"][1], normals),
            "data": data_loss(*fields["data"], d_gt, g_gt)}


def baseline_terms(model: GeodesicModel, batch: Batch) -> dict[str, torch.Tensor]:
    parts, normals, d_gt, g_gt, goal = batch
    x, xb, xd = parts["eikonal"], parts["soner"], parts["data"]
    _, g = model.distance_and_gradient(x, goal.expand_as(x), create_graph=True)
    _, gb = model.distance_and_gradient(xb, goal.expand_as(xb), create_graph=True)
    dd, gd = model.distance_and_gradient(xd, goal.expand_as(xd), create_graph=True)
    return {"eikonal": eikonal_loss(g), "soner": SONER_WEIGHT * soner_loss(gb, normals),
            "data": data_loss(dd, gd, d_gt, g_gt)}


def project_terms(step: str) -> Callable[[GeodesicModel, Batch], dict[str, torch.Tensor]]:
    def terms(model: GeodesicModel, batch: Batch) -> dict[str, torch.Tensor]:
        parts, normals, d_gt, g_gt, goal = batch
        return terms_from(batch_distance_and_gradient(model, goal, parts, step), normals, d_gt,
                          g_gt)
    return terms


def forward_mode(model: GeodesicModel, x: torch.Tensor, y: torch.Tensor):
    """d and ∇ₓd with the input Jacobian J = ∂h/∂x [2N, dim, width] carried forward through the
    layers next to the activations (GELU' analytic); training differentiates it by autograd."""
    dim, n, f = model.dim, len(x), model.f
    xn, yn = (x - model.center) / model.half_extent, (y - model.center) / model.half_extent
    z = torch.cat([torch.cat([xn, yn], 1), torch.cat([yn, xn], 1)], 0)
    one = torch.ones((), dtype=z.dtype, device=z.device)
    w_in = f.input.weight
    a = F.linear(z, w_in, f.input.bias)
    h, s = F.gelu(a), torch.ops.aten.gelu_backward(one.expand_as(a), a)
    j0 = torch.stack([w_in[:, :dim].t(), w_in[:, dim:].t()])  # [2, dim, width]
    jac = (s.view(2, n, 1, -1) * j0[:, None]).reshape(2 * n, dim, -1)
    for layer in f.hidden:
        a = F.linear(h, layer.weight, layer.bias)
        s = torch.ops.aten.gelu_backward(one.expand_as(a), a)
        jac = jac + s[:, None, :] * (jac @ layer.weight.t())
        h = h + F.gelu(a)
    o = F.linear(h, f.head.weight, f.head.bias).squeeze(-1)
    value, grad = F.softplus(o), torch.sigmoid(o)[:, None] * (jac @ f.head.weight[0])
    tau = 0.5 * (value[:n] + value[n:])
    grad_tau = 0.5 * (grad[:n] + grad[n:]) / model.half_extent
    diff = x - y
    r = torch.linalg.vector_norm(diff, dim=1)
    return r * (1 + tau), diff / r[:, None] * (1 + tau)[:, None] + r[:, None] * grad_tau


def one_pass(fn: Callable) -> Callable[[GeodesicModel, Batch], dict[str, torch.Tensor]]:
    def terms(model: GeodesicModel, batch: Batch) -> dict[str, torch.Tensor]:
        parts, normals, d_gt, g_gt, goal = batch
        names = list(parts)
        pts = torch.cat([parts[k] for k in names])
        d, g = fn(model, pts, goal.expand_as(pts))
        sizes = [len(parts[k]) for k in names]
        fields = dict(zip(names, zip(d.split(sizes), g.split(sizes), strict=True), strict=True))
        return terms_from(fields, normals, d_gt, g_gt)
    return terms


def func_grad(model: GeodesicModel, x: torch.Tensor, y: torch.Tensor):
    """torch.func: vmap over points of grad_and_value of the scalar d(x, y)."""
    def d_one(xi: torch.Tensor, yi: torch.Tensor) -> torch.Tensor:
        return model(xi[None], yi[None])[0]
    g, d = torch.func.vmap(torch.func.grad_and_value(d_one))(x, y)
    return d, g


class Runner:
    """One variant: its own copy of the model and an Adam optimiser; ``step`` is a full step."""

    def __init__(self, terms_fn, model: GeodesicModel, batch: Batch) -> None:
        self.terms_fn, self.model, self.batch = terms_fn, copy.deepcopy(model), batch
        self.opt = torch.optim.Adam(self.model.parameters(), lr=1e-3)

    def loss_and_grads(self) -> tuple[dict[str, float], list[torch.Tensor]]:
        self.opt.zero_grad(set_to_none=True)
        terms = self.terms_fn(self.model, self.batch)
        sum(terms.values()).backward()
        return ({k: float(v.detach()) for k, v in terms.items()},
                [p.grad.detach().clone() for p in self.model.parameters()])

    def step(self) -> None:
        self.opt.zero_grad(set_to_none=True)
        sum(self.terms_fn(self.model, self.batch).values()).backward()
        self.opt.step()


def gemm_floor(n_rows: int, width: int, layers: int, device: str) -> Callable[[], None]:
    """The matrix products of one exact step: six [rows, width] × [width, width] per hidden layer
    (forward, input VJP, and three products of the backward of each; one weight-gradient product
    of each layer is shared) — the input and head layers, a few percent, left out."""
    g = torch.Generator().manual_seed(0)
    a = torch.randn(n_rows, width, generator=g).to(device)
    b = torch.randn(width, width, generator=g).to(device)
    c = torch.randn(n_rows, width, generator=g).to(device)

    def run() -> None:
        for _ in range(layers - 1):
            a @ b  # forward
            a @ b.t()  # input VJP
            c @ b.t()  # adjoint: through the VJP's product
            a.t() @ c  # adjoint: weight gradient from the VJP
            c @ b  # adjoint: through the forward's product
            c.t() @ a  # adjoint: weight gradient from the forward
    return run


BASELINE = "baseline (autograd double backward)"
VARIANTS = {BASELINE: baseline_terms, "closed form (project default)": project_terms("closed_form"),
            "forward-mode Jacobian": one_pass(forward_mode),
            "torch.func vmap(grad)": one_pass(func_grad),
            "closed form + torch.compile": project_terms("compiled")}
FLOOR = "matrix products only (floor)"


@cache
def setup(dim: int, device: str) -> tuple[GeodesicModel, Batch]:
    torch.manual_seed(0)
    model = GeodesicModel(np.stack([-np.ones(dim), np.ones(dim)])).to(device)
    return model, make_batch(dim, 256, device)


@pytest.mark.parametrize("dim", [2, 7])
@pytest.mark.parametrize("name", [*VARIANTS, FLOOR])
def bench_training_step(benchmark, request, device: str, dim: int, name: str) -> None:
    """One full step; the variant's losses and weight gradients against the baseline's."""
    if "compile" in name and not request.config.getoption("--compile"):
        pytest.skip("torch.compile: pass --compile (its first call takes tens of seconds)")
    benchmark.group = f"training step, {dim}D (256 / 256 / 256, ResMLP 5x128, Adam)"
    model, batch = setup(dim, device)
    if name == FLOOR:
        benchmark(synced(gemm_floor(2 * 3 * 256, 128, 5, device), device))
        return
    runner = Runner(VARIANTS[name], model, batch)
    base_terms, base_grads = Runner(baseline_terms, model, batch).loss_and_grads()
    terms, grads = runner.loss_and_grads()  # the first call compiles where it compiles
    scale = max(float(g.abs().max()) for g in base_grads)
    diff = max(float((a - b).abs().max()) for a, b in zip(base_grads, grads, strict=True))
    benchmark.extra_info.update({
        "max abs loss diff": max(abs(terms[k] - base_terms[k]) for k in terms),
        "max abs grad diff": diff, "grad scale": scale})
    assert diff <= 1e-4 * scale
    benchmark(runner.step)


@pytest.mark.parametrize("name", ["autograd", "closed_form"])
def bench_train_field(benchmark, device: str, name: str) -> None:
    """``train_field`` end to end: sampling, loss, backward, Adam, bookkeeping."""
    benchmark.group = "train_field, non-convex, 10 data points, 150 iterations"
    dom, goal = cg.load_domain("non_convex"), np.array([-0.5, 0.5])
    data = cg.FixedData(cg.sample_dataset(dom, cg.ExactPolygonReference(dom, goal), 10,
                                          np.random.default_rng(0)))
    cfg = cg.TrainConfig(seed=0, min_iterations=150, max_iterations=150, training_step=name,
                         device=device)
    _, res = benchmark.pedantic(lambda: cg.train_field(dom, goal, data, cfg, progress=False),
                                rounds=3)
    benchmark.extra_info["iterations per second"] = res.iterations_per_second
