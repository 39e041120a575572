"""Where a certified panda query's time goes, and the floor its components set (issue 16).

The planner of bench_planning.py (``runs/panda-pipeline``, ``robots/panda.toml``, random free
starts, seed 0) plans ``--sequential`` starts one by one and ``--batch`` starts as one batch,
with the calls it is built from timed where they are made: the field (the calls of the
descent's ``Field.evaluator``: the network's d and ∇d), forward kinematics
(``Kinematics.link_poses``: pytorch-kinematics), the covering-sphere bounds
(``SphereChecker.pair_gaps``, torch) and FCL's exact distances
(``RobotCollision.pair_distances``). Per query: calls, rows, milliseconds, and the rest (our
numpy bookkeeping, the bounding volumes, FCL's collision tests).

Then each component's cost alone, on this machine: a field call at one point, split into what
a wrapper can save and the network's own tensor operations (``_from_first_layer``: the forward
pass and its input gradient, the matrix products alone beside it), eager and under
``torch.compile``; FK at 1, 16, 128 and 1024 configurations, eager and under ``torch.compile``
(``--no-compile`` skips both compilations, 5-20 s each). The floor: a query's milliseconds
in the components alone, as they are called today, against the targets (sequential ≤ 20 ms;
≥ 300 certified queries/s at batch 100, i.e. ≤ 3.3 ms a query; batch 100 ≥ 10× sequential).
Writes experiments/results/speed_floors.{json,md}.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/speed_floors.py
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections import defaultdict
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from bench_common import interleaved, machine, md_table, median, save_results

from cspace_geodesic.core.provenance import capture, rerun_command
from cspace_geodesic.field import closed_form
from cspace_geodesic.field.field import Field
from cspace_geodesic.planning.planner import NeuralPlanner
from cspace_geodesic.robot.collision import RobotCollision
from cspace_geodesic.robot.kinematics import Kinematics
from cspace_geodesic.robot.sphere_checker import SphereChecker
from cspace_geodesic.training.robot import load_robot_field

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "results"
# (class, method, its row argument's position; None: the method returns the function timed, whose
# first argument holds the rows): the components timed where they are called
COMPONENTS = {"field": (Field, "evaluator", None), "FK": (Kinematics, "link_poses", 1),
              "sphere bounds": (SphereChecker, "pair_gaps", 2),
              "FCL distances": (RobotCollision, "pair_distances", 2)}
SEQUENTIAL_TARGET_MS, BATCH_TARGET_MS, RATIO_TARGET = 20.0, 1000.0 / 300.0, 10.0


@contextmanager
def timed_components():
    """Wrap each component's method with a timer; yields {name: [calls, rows, seconds]}."""
    tally: dict[str, list[float]] = defaultdict(lambda: [0, 0, 0.0])
    saved = {}
    for name, (cls, attr, row_arg) in COMPONENTS.items():
        original = getattr(cls, attr)
        saved[name] = original

        def timed(*args, _f=original, _n=name, _r=row_arg, **kwargs):
            t0 = time.perf_counter()
            out = _f(*args, **kwargs)
            entry = tally[_n]
            entry[0] += 1
            entry[1] += len(args[_r]) if len(args) > _r else 0
            entry[2] += time.perf_counter() - t0
            return out

        def timed_evaluator(*args, _f=original, _n=name, **kwargs):
            """The evaluator's calls timed (one row argument: x)."""
            evaluate = _f(*args, **kwargs)
            return lambda x: timed(x, _f=evaluate, _n=_n, _r=0)

        setattr(cls, attr, timed if row_arg is not None else timed_evaluator)
    try:
        yield tally
    finally:
        for name, (cls, attr, _) in COMPONENTS.items():
            setattr(cls, attr, saved[name])


def split_run(run: Callable[[], object], queries: int) -> dict:
    """Per query: each component's calls, rows and ms, the total and the rest."""
    with timed_components() as tally:
        t0 = time.perf_counter()
        run()
        total = time.perf_counter() - t0
    parts = {k: {"calls": v[0] / queries, "rows": v[1] / queries, "ms": 1e3 * v[2] / queries}
             for k, v in tally.items()}
    inside = sum(p["ms"] for p in parts.values())
    return {"total_ms": 1e3 * total / queries, "components": parts, "components_ms": inside,
            "rest_ms": 1e3 * total / queries - inside}


def per_call_us(fn: Callable[[], object], calls: int, rounds: int = 5) -> float:
    """Median µs per call over ``rounds`` rounds of ``calls`` calls (``interleaved``; after a
    warm-up)."""
    for _ in range(10):
        fn()
    seconds = interleaved({"fn": lambda: [fn() for _ in range(calls)]}, rounds)["fn"]
    return 1e6 * median(seconds) / calls


def compiled(fn: Callable, example: tuple) -> tuple[Callable, float]:
    """``torch.compile(fn, dynamic=True)`` and the seconds its first call took."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = torch.compile(fn, dynamic=True)
        t0 = time.perf_counter()
        with torch.inference_mode():
            c(*example)
    return c, time.perf_counter() - t0


def field_costs(field: Field, compile_: bool) -> dict:
    """One field call at one point: the whole call, the network's tensor operations alone
    (eager and compiled) and its ten matrix products alone (µs)."""
    model = field.model
    x = field.domain.sample_interior(1, np.random.default_rng(1))
    xt, goal = torch.as_tensor(x), torch.as_tensor(field.goal)
    first, bias, back, *params = closed_form._goal_fold(model, goal, torch.float64)
    a = torch.addmm(bias, xt, first).view(2, -1)
    weights = params[0:-2:2]
    hidden = torch.zeros(2, model.width, dtype=torch.float64)

    def products() -> None:
        torch.addmm(bias, xt, first)
        for w in weights[1:]:
            torch.addmm(hidden[0], hidden, w.t())
        torch.addmm(params[-1], hidden, params[-2].t())
        for w in weights[1:]:
            torch.addmm(hidden, hidden, w)
        hidden.reshape(1, -1) @ back

    def network() -> None:
        closed_form._from_first_layer(a, tuple(params), keep=False)

    with torch.inference_mode():
        out = {"field call, 1 point": per_call_us(lambda: field(x, float64=True), 500),
               "network's tensor operations": per_call_us(network, 500),
               "its 11 matrix products": per_call_us(products, 500)}
        if compile_:
            c, seconds = compiled(lambda a_: closed_form._from_first_layer(a_, tuple(params),
                                                                           keep=False), (a,))
            out["network's tensor operations, compiled"] = per_call_us(lambda: c(a), 500)
            out["compile s"] = seconds
    return out


def fk_costs(kin: Kinematics, compile_: bool, sizes=(1, 16, 128, 1024)) -> dict:
    """pytorch-kinematics' batched FK (``forward_kinematics_tensor``), µs per call."""
    chain = kin.chain
    rng = np.random.default_rng(2)
    th = {b: kin.full_joints(rng.uniform(-1, 1, (b, kin.dof))) for b in sizes}
    out: dict[str, dict | float] = {"eager": {}}
    with torch.inference_mode():
        for b in sizes:
            out["eager"][b] = per_call_us(lambda b=b: chain.forward_kinematics_tensor(th[b]),
                                          max(20, 2000 // b))
    if compile_:
        c, seconds = compiled(chain.forward_kinematics_tensor, (th[sizes[1]],))
        out["compiled"], out["compile s"] = {}, seconds
        with torch.inference_mode():
            for b in sizes:
                out["compiled"][b] = per_call_us(lambda b=b: c(th[b]), max(20, 2000 // b))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, default=ROOT / "runs" / "panda-pipeline")
    p.add_argument("--robot", type=Path, default=ROOT / "robots" / "panda.toml")
    p.add_argument("--sequential", type=int, default=50, help="starts planned one by one")
    p.add_argument("--batch", type=int, default=100, help="starts planned as one batch")
    p.add_argument("--no-compile", dest="compile", action="store_false",
                   help="skip the torch.compile timings")
    p.add_argument("--out", type=Path, default=OUT / "speed_floors.json")
    args = p.parse_args()
    capture()
    torch.set_num_threads(1)
    field = load_robot_field(args.run, robot=args.robot)
    planner = NeuralPlanner(field)
    starts = field.domain.sample_interior(max(args.sequential, args.batch),
                                          np.random.default_rng(0))
    for s in starts[:3]:
        planner.plan(s)  # warm-up
    seq = split_run(lambda: [planner.plan(s) for s in starts[:args.sequential]],
                    args.sequential)
    batch = split_run(lambda: planner.plan_batch(starts[:args.batch]), args.batch)
    result = {"machine": machine(), "args": {k: str(v) for k, v in vars(args).items()},
              "rerun": rerun_command(__file__), "sequential": seq, "batch": batch,
              "field_us": field_costs(field, args.compile),
              "fk_us": fk_costs(field.domain.robot.kinematics, args.compile)}
    save_results(args.out, result, markdown(result))


def markdown(r: dict) -> str:
    seq, batch = r["sequential"], r["batch"]
    m = r["machine"]
    lines = [f"# Where a certified panda query's time goes (issue 16): {m['cpu']}, "
             f"{m['torch_threads']} thread(s), load {m['load_average'][0]:.2f}", "",
             f"Re-run: `{r['rerun']}`", ""]
    rows = []
    for name in COMPONENTS:
        s, b = seq["components"].get(name), batch["components"].get(name)
        rows.append([name] + [f"{x['calls']:.1f} / {x['rows']:.0f} / {x['ms']:.2f}" if x
                              else "–" for x in (s, b)])
    rows.append(["**the components**", f"**{seq['components_ms']:.2f} ms**",
                 f"**{batch['components_ms']:.2f} ms**"])
    rows.append(["the rest (numpy bookkeeping, bounding volumes, FCL collision tests)",
                 f"{seq['rest_ms']:.2f} ms", f"{batch['rest_ms']:.2f} ms"])
    rows.append(["**a query**", f"**{seq['total_ms']:.2f} ms**", f"**{batch['total_ms']:.2f} ms**"])
    lines += [f"Per query, calls / rows / ms (sequential: {r['args']['sequential']} starts; "
              f"batch of {r['args']['batch']}):", "",
              md_table(["component", "sequential", "batch"], rows), ""]
    f = r["field_us"]
    lines += ["One field call at one point (µs): " + "; ".join(
        f"{k} {v:.1f}" if k != "compile s" else f"first compiled call {v:.1f} s"
        for k, v in f.items()) + ".", ""]
    fk = r["fk_us"]
    fk_rows = [[b, f"{fk['eager'][b]:.0f}"] + ([f"{fk['compiled'][b]:.0f}"] if "compiled" in fk
                                                else []) for b in fk["eager"]]
    head = ["configurations", "FK eager µs"] + (["FK compiled µs"] if "compiled" in fk else [])
    lines += ["pytorch-kinematics FK per call" + (f" (first compiled call {fk['compile s']:.1f} s)"
                                                  if "compiled" in fk else "") + ":", "",
              md_table(head, fk_rows), ""]
    ratio = seq["total_ms"] / batch["total_ms"]
    lines += ["Against the targets, with the components alone (everything else free):", "",
              md_table(["target", "measured", "the components alone"], [
                  [f"sequential ≤ {SEQUENTIAL_TARGET_MS:.0f} ms", f"{seq['total_ms']:.1f} ms",
                   f"{seq['components_ms']:.1f} ms"],
                  [f"batch {r['args']['batch']} ≤ {BATCH_TARGET_MS:.1f} ms a query (≥ 300 /s)",
                   f"{batch['total_ms']:.2f} ms", f"{batch['components_ms']:.2f} ms"],
                  [f"batch {r['args']['batch']} ≥ {RATIO_TARGET:.0f}× sequential", f"{ratio:.1f}×",
                   f"needs ≤ {seq['total_ms'] / RATIO_TARGET:.2f} ms a query"]]), ""]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
