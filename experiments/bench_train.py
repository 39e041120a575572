"""Training-step speed: autograd's double backward (the baseline) against the closed form.

One full step — Eikonal + Soner (weight 100) + data on 256 / 256 / 256 points, ResMLP 5×128,
backward and Adam — in 2D and in 7D, for every implementation side by side (interleaved rounds,
median): the baseline as the trainer had it (``model.distance_and_gradient(create_graph=True)``
once per loss term, kept here verbatim), the project's closed form (field/closed_form.py) eager and
under ``torch.compile``, and two alternatives tried: forward-mode (the input Jacobian carried
through the layers alongside the activations) and ``torch.func`` (vmap of grad). Also: the time
of the step's matrix products alone (a floor for any exact float32 implementation), each
variant's largest loss and weight-gradient difference from the baseline, a torch.profiler split
of where a step's time goes, and ``train_field`` end to end (sampling included) with
``training_step`` autograd against closed_form. Writes experiments/results/bench_train.json
and .md.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_train.py [--device cuda] [--no-compile]
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from bench_common import interleaved, machine, md_table, median, save_results, sync
from torch.nn import functional as F

import cspace_geodesic as cg
from cspace_geodesic.core.provenance import capture
from cspace_geodesic.field.closed_form import batch_distance_and_gradient
from cspace_geodesic.field.losses import data_loss, eikonal_loss, soner_loss
from cspace_geodesic.field.model import GeodesicModel

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
COMMAND = "OMP_NUM_THREADS=1 .venv/bin/python experiments/bench_train.py"
SONER_WEIGHT = 100.0

Batch = tuple[dict[str, torch.Tensor], torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


def make_batch(dim: int, n: int, device: str, seed: int = 0) -> Batch:
    """Points inside [-1, 1]^dim per term, unit normals, data targets and the goal."""
    g = torch.Generator().manual_seed(seed)
    pts = lambda: torch.rand(n, dim, generator=g) * 2 - 1  # noqa: E731
    unit = lambda: F.normalize(torch.randn(n, dim, generator=g), dim=1)  # noqa: E731
    parts = {"eikonal": pts(), "soner": pts(), "data": pts()}
    normals, d_gt, g_gt = unit(), torch.rand(n, generator=g) * 3, unit()
    goal = torch.full((dim,), 0.1)
    move = lambda t: t.to(device)  # noqa: E731
    return ({k: move(v) for k, v in parts.items()}, move(normals), move(d_gt), move(g_gt),
            move(goal))


def terms_from(fields: dict, normals, d_gt, g_gt) -> dict[str, torch.Tensor]:
    return {"eikonal": eikonal_loss(fields["eikonal"][1]),
            "soner": SONER_WEIGHT * soner_loss(fields["soner"][1], normals),
            "data": data_loss(*fields["data"], d_gt, g_gt)}


# --- the baseline, as train_field computed its terms before field/closed_form.py ---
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


# --- alternatives tried -----------------------------------------------------------------------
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


# --- measurement --------------------------------------------------------------------------------
class Runner:
    """One variant: its own copy of the model and an Adam optimiser; ``step`` is a full step."""

    def __init__(self, terms_fn, model: GeodesicModel, batch: Batch) -> None:
        self.terms_fn, self.model, self.batch = terms_fn, copy.deepcopy(model), batch
        self.opt = torch.optim.Adam(self.model.parameters(), lr=1e-3)

    def loss_and_grads(self) -> tuple[dict[str, float], list[torch.Tensor]]:
        self.model.zero_grad(set_to_none=True)
        terms = self.terms_fn(self.model, self.batch)
        sum(terms.values()).backward()
        return ({k: float(v.detach()) for k, v in terms.items()},
                [p.grad.detach().clone() for p in self.model.parameters()])

    def step(self) -> float:
        self.opt.zero_grad(set_to_none=True)
        terms = self.terms_fn(self.model, self.batch)
        loss = sum(terms.values())
        loss.backward()
        self.opt.step()
        return float(loss.detach())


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


PROFILE_GROUPS = {
    "matrix products": ("aten::mm", "aten::addmm", "aten::addmm_", "aten::bmm", "aten::matmul"),
    "GELU, GELU', GELU''": ("aten::gelu", "aten::gelu_backward", "aten::erf", "aten::exp",
                            "aten::exp_"),
    "other elementwise": ("aten::mul", "aten::mul_", "aten::add", "aten::add_", "aten::sub",
                          "aten::rsub", "aten::div", "aten::addcmul", "aten::addcmul_",
                          "aten::neg", "aten::neg_", "aten::pow", "aten::sigmoid",
                          "aten::softplus", "aten::relu", "aten::threshold_backward",
                          "aten::where", "aten::sqrt", "aten::linalg_vector_norm",
                          "aten::softplus_backward", "aten::sigmoid_backward", "aten::sgn",
                          "aten::abs", "aten::clamp_min"),
    "copies and allocation": ("aten::copy_", "aten::_to_copy", "aten::empty",
                              "aten::empty_strided", "aten::zeros", "aten::zero_",
                              "aten::fill_", "aten::cat", "aten::clone", "aten::ones_like",
                              "aten::empty_like", "aten::zeros_like"),
    "optimiser (Adam)": ("Optimizer.step#Adam.step",),
}


def profile_step(runner: Runner, steps: int) -> dict:
    """Self time of a step's ops, grouped; 'other' is the autograd engine, views, reductions
    and the Python between ops."""
    from torch.profiler import ProfilerActivity, profile

    for _ in range(3):
        runner.step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(steps):
            runner.step()
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    adam = sum(e.cpu_time_total for e in events if e.key == "Optimizer.step#Adam.step")
    groups = {k: 0.0 for k in PROFILE_GROUPS}
    for e in events:
        for name, keys in PROFILE_GROUPS.items():
            if e.key in keys and name != "optimiser (Adam)":
                groups[name] += e.self_cpu_time_total
    groups = {k: v / total for k, v in groups.items()}
    groups["optimiser (Adam)"] = adam / total  # includes its own ops (counted there too)
    groups["other"] = max(0.0, 1.0 - sum(v for k, v in groups.items()
                                          if k != "optimiser (Adam)"))
    top = sorted(events, key=lambda e: -e.self_cpu_time_total)[:8]
    return {"ms_per_step": total / 1e3 / steps, "shares": groups,
            "top_ops": [{"op": e.key, "share": e.self_cpu_time_total / total,
                         "calls_per_step": e.count / steps} for e in top]}


def bench_dim(dim: int, args: argparse.Namespace) -> dict:
    torch.manual_seed(0)
    bounds = np.stack([-np.ones(dim), np.ones(dim)])
    model = GeodesicModel(bounds).to(args.device)
    batch = make_batch(dim, 256, args.device)
    variants: dict[str, Callable] = {
        "baseline (autograd double backward)": baseline_terms,
        "closed form (project default)": project_terms("closed_form"),
        "forward-mode Jacobian": one_pass(forward_mode),
        "torch.func vmap(grad)": one_pass(func_grad),
    }
    if args.compile:
        variants["closed form + torch.compile"] = project_terms("compiled")
    runners, notes, compile_s = {}, {}, None
    for name, fn in variants.items():
        try:
            r = Runner(fn, model, batch)
            t0 = time.perf_counter()
            r.loss_and_grads()  # first call: compiles where it compiles
            sync(args.device)
            if "compile" in name:
                compile_s = time.perf_counter() - t0
            runners[name] = r
        except Exception as exc:  # record what does not run (e.g. a torch.func limitation)
            notes[name] = f"{type(exc).__name__}: {str(exc)[:200]}"
    base_name = "baseline (autograd double backward)"
    base_terms, base_grads = runners[base_name].loss_and_grads()
    equal = {}
    for name, r in runners.items():
        t, gr = r.loss_and_grads()
        equal[name] = {
            "max_abs_loss_diff": max(abs(t[k] - base_terms[k]) for k in t),
            "max_abs_grad_diff": max(float((a - b).abs().max()) for a, b in
                                     zip(base_grads, gr, strict=True)),
            "grad_scale": max(float(a.abs().max()) for a in base_grads)}
    floor = gemm_floor(2 * 3 * 256, 128, 5, args.device)
    steps = args.steps

    def repeat(fn: Callable[[], object]) -> Callable[[], None]:
        def run() -> None:
            for _ in range(steps):
                fn()
        return run

    timed = {name: repeat(r.step) for name, r in runners.items()}
    timed["matrix products only (floor)"] = repeat(floor)
    times = interleaved(timed, args.rounds, args.device)
    per_step = {k: median(v) / steps for k, v in times.items()}
    base = per_step[base_name]
    rows = {k: {"seconds_per_step": v, "iterations_per_second": 1 / v, "speedup": base / v,
                **equal.get(k, {})} for k, v in per_step.items()}
    profiles = {}
    if args.device == "cpu":
        profiles = {name: profile_step(runners[name], 10) for name in
                    (base_name, "closed form (project default)")}
    return {"dim": dim, "batch": [256, 256, 256], "rows": rows, "compile_seconds": compile_s,
            "not_run": notes, "profiles": profiles}


def bench_trainer(args: argparse.Namespace) -> dict:
    """train_field end to end (sampling, loss, backward, Adam, bookkeeping) on the non-convex
    domain with 10 exact data points: it/s of training_step autograd and closed_form."""
    dom = cg.load_domain("non_convex")
    goal = np.array([-0.5, 0.5])
    data = cg.FixedData(cg.sample_dataset(dom, cg.ExactPolygonReference(dom, goal), 10,
                                          np.random.default_rng(0)))
    rates: dict[str, list[float]] = {"autograd": [], "closed_form": []}
    it = args.trainer_iterations
    for _ in range(args.trainer_rounds):
        for step in rates:
            cfg = cg.TrainConfig(seed=0, min_iterations=it, max_iterations=it,
                                 training_step=step, device=args.device)
            _, res = cg.train_field(dom, goal, data, cfg, progress=False)
            rates[step].append(res.iterations_per_second)
    a, c = median(rates["autograd"]), median(rates["closed_form"])
    return {"domain": "non_convex", "data_points": 10, "iterations": it,
            "iterations_per_second": {"autograd": a, "closed_form": c}, "speedup": c / a,
            "rounds": rates}


def markdown(result: dict) -> str:
    out = [f"# Training step: {result['machine']['cpu']}, {result['machine']['torch_threads']} "
           f"thread(s), torch {result['machine']['torch']}, device {result['args']['device']}",
           "", f"Re-run: `{COMMAND}`", ""]
    for r in result["dims"]:
        out += [f"## {r['dim']}D (batches 256 / 256 / 256, ResMLP 5×128, full step with Adam)",
                "", md_table(["implementation", "it/s", "× baseline", "max |Δ loss|",
                              "max |Δ grad| (scale)"],
                             [[k, f"{v['iterations_per_second']:.1f}", f"{v['speedup']:.2f}",
                               f"{v['max_abs_loss_diff']:.1e}" if "max_abs_loss_diff" in v
                               else "–",
                               f"{v['max_abs_grad_diff']:.1e} ({v['grad_scale']:.0f})"
                               if "max_abs_grad_diff" in v else "–"]
                              for k, v in r["rows"].items()]), ""]
        if r["compile_seconds"] is not None:
            out.append(f"torch.compile's first call: {r['compile_seconds']:.0f} s.")
        for k, v in r["not_run"].items():
            out.append(f"Not run: {k}: {v}")
        for name, p in r["profiles"].items():
            shares = ", ".join(f"{k} {100 * s:.0f}%" for k, s in p["shares"].items())
            out += ["", f"Profile of {name} ({p['ms_per_step']:.1f} ms/step under the "
                    f"profiler): {shares}"]
        out.append("")
    t = result["trainer"]
    out += ["## train_field end to end (non-convex, 10 data points)", "",
            f"{t['iterations']} iterations: autograd {t['iterations_per_second']['autograd']:.1f}"
            f" it/s, closed form {t['iterations_per_second']['closed_form']:.1f} it/s: "
            f"{t['speedup']:.2f}×.", ""]
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    p.add_argument("--dims", type=int, nargs="+", default=[2, 7])
    p.add_argument("--rounds", type=int, default=9, help="interleaved rounds per variant")
    p.add_argument("--steps", type=int, default=5, help="steps per round")
    p.add_argument("--no-compile", dest="compile", action="store_false",
                   help="skip torch.compile (its first call takes tens of seconds)")
    p.add_argument("--trainer-iterations", type=int, default=150)
    p.add_argument("--trainer-rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=OUT / "bench_train.json")
    args = p.parse_args()
    capture()
    torch.set_num_threads(1)
    dims = []
    for dim in args.dims:
        dims.append(bench_dim(dim, args))
        for k, v in dims[-1]["rows"].items():
            print(f"{dim}D {k:40s} {v['iterations_per_second']:7.1f} it/s "
                  f"{v['speedup']:5.2f}×", flush=True)
    trainer = bench_trainer(args)
    print(f"train_field: {trainer['speedup']:.2f}× ({trainer['iterations_per_second']})")
    result = {"machine": machine(args.device), "command": COMMAND,
              "args": {k: str(v) for k, v in vars(args).items()}, "dims": dims,
              "trainer": trainer}
    save_results(args.out, result, markdown(result))


if __name__ == "__main__":
    main()
