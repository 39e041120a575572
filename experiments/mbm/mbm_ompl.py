"""OMPL on the MotionBenchMaker problems, on the per-configuration backend: found / certified /
refused per motion validator, no training.

The queries are ``mbm_benchmark.py``'s: per problem (``../shared/mbm/panda``, imported as
``cspace-geodesic import-moveit`` imports them) the request's start and ``--queries`` random free
starts (seed rule of mbm_benchmark.py), all to the request's goal. Each query is planned by
RRTConnect (``--budget`` s, first solution, simplified 0.5 s) twice, the two validators taking
turns query by query: ``proof`` (the motion validator proves each motion, so an exact path is
certified by construction: reference/ompl.py) and ``points`` (motions checked at points the
resolution apart, as before issue 25); with ``--validators mplib`` also mplib's RRTConnect
(``--budget`` s, its own simplification and time parameterisation; its trajectory certified
the same way: evaluation/mplib_baseline.py). Every exact path is then certified as neural paths are
(``baseline_record``: ``first_invalid_segment`` at subdivision 4 with the proof); found = exact,
certified = exact and certified, refused = exact but not certified. Also counted: state and
motion checks per query, and their time.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/mbm_ompl.py --queries 10

Writes experiments/results/mbm_ompl.json and .md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.domains.cspace import CSpaceDomain
from cspace_geodesic.evaluation.bench_report import machine, md_table, median, save_results
from cspace_geodesic.evaluation.comparison import baseline_record
from cspace_geodesic.evaluation.mplib_baseline import MplibConfig, plan_with_mplib
from cspace_geodesic.planning.results import DescentConfig
from cspace_geodesic.reference.ompl import OmplConfig, OmplPlanner
from cspace_geodesic.robot.moveit_import import import_moveit

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT.parent / "shared" / "mbm" / "panda"
OUT = ROOT / "experiments" / "results" / "mbm_ompl.json"
VALIDATORS = ("proof", "points", "mplib")


class CountingDomain(CSpaceDomain):
    """A C-space that counts the state and motion checks OMPL asks of it, and their time."""

    states = motions = 0
    state_seconds = motion_seconds = 0.0

    def contains(self, x: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        out = super().contains(x)
        self.states += len(x)
        self.state_seconds += time.perf_counter() - t0
        return out


def problems(folder: Path) -> list[tuple[str, Path, Path]]:
    """(name, scene, request) of every sceneK.yaml with its requestK.yaml, sorted."""
    out = []
    for scene in sorted(folder.rglob("scene*.yaml")):
        k = scene.stem.removeprefix("scene")
        request = scene.with_name(f"request{k}.yaml")
        if request.is_file():
            out.append((f"{scene.parent.name.removesuffix('_panda')}-{k}", scene, request))
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--problems", type=Path, default=PROBLEMS)
    p.add_argument("--limit", type=int, default=None, help="only the first N problems")
    p.add_argument("--queries", type=int, default=10)
    p.add_argument("--budget", type=float, default=5.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--validators", nargs="+", default=["proof", "points"], choices=VALIDATORS,
                   help="proof, points (OMPL here) and mplib (C++ OMPL RRTConnect + FCL in its "
                        "own environment, evaluation/mplib_baseline.py)")
    p.add_argument("--out", type=Path, default=OUT)
    args = p.parse_args(argv)
    rows = []
    found = problems(args.problems)[:args.limit]
    with tempfile.TemporaryDirectory() as tmp:
        for name, scene, request in tqdm(found, desc="problems"):
            toml = Path(tmp) / f"{name}.toml"
            try:
                import_moveit(scene, request, ROOT / "robots" / "panda_mbm.toml", toml)
            except InputError:
                rows.append({"problem": name, "status": "infeasible"})
                continue
            domain = CountingDomain.from_toml(toml)
            start = np.array(domain.robot.config.named("start"))
            rng = np.random.default_rng(np.random.SeedSequence([args.seed, 14]))
            starts = np.concatenate([start[None], domain.sample_interior(args.queries, rng)])
            goal = domain.robot.goal
            planner = OmplPlanner(domain)
            if "mplib" in args.validators:
                answers = plan_with_mplib(domain, starts, goal, MplibConfig(
                    planning_time=args.budget, seed=args.seed))
                rows += [{"problem": name, "status": "ok", "query": k, "request": k == 0,
                          "validator": "mplib", "found": a.found, "certified": a.certified,
                          "refused": a.refused, "seconds": a.seconds, "length": None,
                          "states": 0, "state_seconds": 0.0} for k, a in enumerate(answers)]
            for k, s in enumerate(tqdm(starts, desc=name, leave=False)):
                for v in [v for v in args.validators if v != "mplib"]:
                    domain.states, domain.state_seconds = 0, 0.0
                    config = OmplConfig(planner="RRTConnect", budget=args.budget, simplify=0.5,
                                        first_solution=True, seed=args.seed * 7919 + k,
                                        prove_motions=v == "proof")
                    result = planner.plan(s, goal, config)
                    rec = baseline_record(domain, result, DescentConfig())
                    rows.append({"problem": name, "status": "ok", "query": k,
                                 "request": k == 0, "validator": v, "found": bool(result.exact),
                                 "certified": bool(rec["success"]),
                                 "refused": bool(rec["uncertified"]),
                                 "seconds": result.seconds,
                                 "length": rec["length"] if rec["success"] else None,
                                 "states": domain.states,
                                 "state_seconds": domain.state_seconds})
    result = {"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
              "command": "OMP_NUM_THREADS=1 .venv/bin/python experiments/mbm_ompl.py "
                         + " ".join(sys.argv[1:] if argv is None else argv),
              "machine": machine(), "rows": rows}
    save_results(args.out, result, markdown(result))


def markdown(r: dict) -> str:
    rows = [x for x in r["rows"] if x["status"] == "ok"]
    table = []
    for v in r["args"]["validators"]:
        mine = [x for x in rows if x["validator"] == v]
        n = len(mine)
        ok = [x for x in mine if x["certified"]]
        states = sum(x["states"] for x in mine)
        table.append([
            v, n, sum(x["found"] for x in mine), len(ok), sum(x["refused"] for x in mine),
            f"{100 * len(ok) / max(n, 1):.1f}%",
            f"{median([x['seconds'] for x in ok]):.3f}",
            f"{median([x['seconds'] for x in mine]):.3f}",
            f"{states / max(sum(x['seconds'] for x in mine), 1e-9):.0f}",
            f"{1e6 * sum(x['state_seconds'] for x in mine) / max(states, 1):.1f}"])
    infeasible = [x["problem"] for x in r["rows"] if x["status"] != "ok"]
    return "\n\n".join([
        "# OMPL RRTConnect on the MotionBenchMaker problems: found / certified / refused",
        f"`{r['command']}` (seed {r['args']['seed']}, {r['args']['budget']} s, first solution, "
        f"simplified 0.5 s; machine: {r['machine']['cpu']}, {r['machine']['cores']} cores)",
        md_table(["motion validator", "queries", "found (exact)", "certified",
                  "refused (exact, not certified)", "certified share",
                  "median s (certified)", "median s (all)", "state checks / s of planning",
                  "µs per state check (incl. Python)"], table),
        "Found: OMPL reported an exact path; certified: it passes the certification of neural "
        "paths (proof included); refused: found but not certified (counted as failures). "
        f"Infeasible problems: {infeasible or 'none'}."])


if __name__ == "__main__":
    main()
