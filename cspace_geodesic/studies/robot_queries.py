"""The ``robot-queries`` runner: per problem of a MoveIt problem folder (``sceneK.yaml`` /
``requestK.yaml`` pairs, searched recursively; a problem is named ``<folder>-<K>``, its scenario
is the folder less a trailing ``_panda``), a field trained with ``train``'s defaults and its
queries planned against OMPL (evaluation/problem_queries.py). One JSON per problem in
``OUT/problems/`` is written as it finishes and reused while its key (the problem's files and
the ``plan`` settings) is unchanged (a stored row without the sliding descent's records gets
them where its field is still in WORK: ``add_slide``); ``OUT/summary.{md,json}``,
``OUT/success.png`` and the OMPL benchmark logs ``OUT/ompl/`` sum every row in OUT
(evaluation/query_summary.py)."""

from __future__ import annotations

import hashlib
import io
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.provenance import capture, cli_rerun_command, stamped
from cspace_geodesic.data.clearance_cost import ClearanceCostConfig
from cspace_geodesic.data.goal_graph import GoalGraphConfig
from cspace_geodesic.evaluation.installed_command import run_command
from cspace_geodesic.evaluation.problem_queries import (
    QueryConfig,
    add_mplib,
    add_slide,
    run_problem,
)
from cspace_geodesic.evaluation.query_summary import (
    figure,
    markdown,
    pct,
    rate,
    summarise,
    write_benchmark,
)
from cspace_geodesic.robot.moveit_import import find_problems
from cspace_geodesic.training.robot import ROBOT_TRAIN_CONFIG

ROOT = Path(__file__).resolve().parents[2]
"""The checkout (an editable install); row keys name files inside it relative to it."""


@dataclass(frozen=True)
class Config:
    """A problem set, where its files go, and what decides each problem's records."""

    problems: str = "benchmarks/mbm/panda"
    """Folder of MoveIt sceneK.yaml / requestK.yaml pairs (searched recursively)."""
    scenarios: tuple[str, ...] = ()
    """Only these scenarios (folder names, with or without _panda; empty: all)."""
    limit: int | None = None
    """At most this many problems per scenario (in file order)."""
    numbers: tuple[str, ...] = ()
    """Only the problems of these numbers (the K of sceneK.yaml, e.g. "0004"; empty: all): a
    held-out row of one number per scenario."""
    work: str = "runs/mbm"
    """Fields and imported configs (not committed)."""
    cache_dir: str | None = None
    """Banks and data paths cache (None: WORK/cache, so data + training is timed from empty)."""
    screenshots: bool = False
    """Meshcat replay of each scenario's first request to docs/images/mbm_<scenario>.png."""
    summary_only: bool = False
    """Run nothing: write the summary over the problem rows in OUT."""
    threads: int = 1
    """Torch threads (and pinocchio's collision threads) of each problem's data and training;
    2 with ``--workers 1`` gives one problem both cores. Not in a row's key (like the
    machine): the row records it."""
    plan: QueryConfig = field(default_factory=QueryConfig)
    """What decides a problem's row (robot, queries, planners, training)."""


KEYED_WHEN_SET = {"refine_rounds", "goal_graph", "graph_space_nodes", "convergence",
                  "max_iterations", "select_every", "select_patience", "warm_start"}
"""Settings added after rows were recorded: in the key only when set, so that the rows made
without them stay valid."""
NOT_KEYED = {"mplib"}
"""A setting that does not decide a row: mplib is an external planner on the row's own starts
(``plan.mplib = true`` adds its records to a stored row)."""
LEGACY_BUDGET = {"max_iterations": 10_000, "select_every": 0}
"""The training budget of every row made before issue 42 (no key names it): a row keys its
effective budget (set, or train's default) only when it differs from this."""
DEFAULT_CONVERGENCE_TAG = "default:fit-with-goal-graph"
"""What the key says of ``train``'s stopping rule when ``convergence`` is not set
(``default_convergence``: the fit rule where the goal graph is trained on, else the paper's)."""


def checkout_relative(path: Path) -> str:
    """``path`` relative to the checkout when inside it, so that a row's key does not depend on
    where the repository lies (a worktree, a clean clone); otherwise as given."""
    resolved = path.resolve()
    return str(resolved.relative_to(ROOT)) if resolved.is_relative_to(ROOT) else str(path)


def problem_key(plan: QueryConfig, problem: dict) -> str:
    """A hash of what decides a problem's row: its files' bytes and the plan settings (the same
    keys as the rows that experiments/mbm_benchmark.py made before this runner)."""
    settings = {k: v for k, v in asdict(plan).items()
                if k not in NOT_KEYED and not (k in KEYED_WHEN_SET and v is None)}
    settings["robot"] = checkout_relative(Path(plan.robot))
    if plan.goal_graph is None:  # train's default since the goal graph became one
        settings["goal_graph"] = f"default:{GoalGraphConfig().nodes}"
    if plan.convergence is None:  # train's default since the fit rule became the graph's
        settings["convergence"] = DEFAULT_CONVERGENCE_TAG
    budget = {k: getattr(ROBOT_TRAIN_CONFIG if getattr(plan, k) is None else plan, k)
              for k in LEGACY_BUDGET}
    for k in (*LEGACY_BUDGET, "select_patience"):
        settings.pop(k, None)
    if budget != LEGACY_BUDGET:  # the training budget, keyed once it is not every old row's
        settings.update(budget)
    settings.pop("clearance_cost", None)  # off (None or False): the rows made before it
    if plan.clearance_cost:  # on: the cost's settings, so that new defaults re-key its rows
        settings["clearance_cost"] = asdict(ClearanceCostConfig())
    patience = (ROBOT_TRAIN_CONFIG if plan.select_patience is None else plan).select_patience
    if patience:  # keyed only when on: the rows made before it existed stay valid
        settings["select_patience"] = patience
    text = json.dumps({"settings": settings, "scene": problem["scene"].read_text(),
                       "request": problem["request"].read_text(),
                       "robot": Path(plan.robot).read_text()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def screenshot(field_dir: Path, png: Path) -> None:
    """The request query (hybrid, with an OMPL path beside it) in the meshcat replay."""
    from PIL import Image

    from cspace_geodesic.viz.browser import capture as browser_capture

    html = field_dir / "replay.html"
    run_command(["view", str(field_dir), "--start", "start", "--hybrid", "--compare-ompl",
                 "--html", str(html)])
    shot = browser_capture(html.resolve().as_uri(), width=900, height=600, seek=3.0)
    if shot.errors:
        raise RuntimeError(f"{html}: the page logged errors: {shot.errors}")
    with Image.open(io.BytesIO(shot.png)) as im:
        im.convert("RGB").save(png, optimize=True)
    print(f"{png} ({png.stat().st_size // 1024} KB)")


def run_rows(config: Config, out: Path, command: str, workers: int,
             ray_address: str | None) -> None:
    """Plan every problem whose stored row is missing or keyed otherwise (adding mplib's
    records to a stored row that lacks them); a screenshot per scenario."""
    problems_dir = Path(config.problems)
    if not problems_dir.is_dir():
        raise InputError(f"problems {problems_dir}: not a folder")
    if not Path(config.plan.robot).is_file():
        raise InputError(f"plan.robot {config.plan.robot}: file not found")
    work = Path(config.work)
    cache = Path(config.cache_dir) if config.cache_dir else work / "cache"
    folder = out / "problems"
    folder.mkdir(parents=True, exist_ok=True)
    shots: set[str] = set()
    for problem in find_problems(problems_dir, list(config.scenarios) or None, config.limit):
        if config.numbers and not problem["name"].endswith(tuple(f"-{n}" for n in
                                                                 config.numbers)):
            continue
        file = folder / f"{problem['name']}.json"
        key = problem_key(config.plan, problem)
        stored = json.loads(file.read_text()) if file.is_file() else {}
        if stored.get("key") == key:
            row = stored
            if config.plan.mplib and row["status"] == "ok" and any(
                    q.get("mplib") is None for q in row["queries"]):
                print(f"[mbm] {problem['name']}: adding mplib ...", flush=True)
                row = add_mplib(config.plan, problem, row, command, work / problem["name"])
                write_json(file, row)
            if row["status"] == "ok" and not any("slide" in q for q in row["queries"]) \
                    and "slide_unavailable" not in row:
                print(f"[mbm] {problem['name']}: adding the sliding descent ...", flush=True)
                row = add_slide(row, ROOT / row["field"])
                write_json(file, row)
        else:
            print(f"[mbm] {problem['name']} ...", flush=True)
            row = run_problem(config.plan, problem, command, work / problem["name"], cache,
                              workers, ray_address)
            row = stamped({**row, "key": key, "threads": config.threads}, asdict(config))
            write_json(file, row)
        if row["status"] == "ok":
            q = row["queries"]
            print(f"[mbm] {problem['name']}: request raw {q[0]['raw']['ok']}, random raw "
                  f"{pct(rate(q[1:], 'raw'))}, hybrid {pct(rate(q[1:], 'hybrid'))}, "
                  f"RRTConnect {pct(rate(q[1:], 'rrtconnect'))}", flush=True)
        else:
            print(f"[mbm] {problem['name']}: {row['status']}: {row['message']}", flush=True)
        if (config.screenshots and row["status"] == "ok" and problem["scenario"] not in shots
                and (ROOT / row["field"]).is_dir()):
            shots.add(problem["scenario"])
            screenshot(ROOT / row["field"], ROOT / "docs" / "images"
                       / f"mbm_{problem['scenario']}.png")


def write_summary(out: Path, queries: int) -> str:
    """summary.{md,json}, success.png and the OMPL benchmark logs over every row in
    OUT/problems; the markdown."""
    files = sorted((out / "problems").glob("*.json"))
    rows = [json.loads(f.read_text()) for f in files]
    summary = summarise(rows)
    commands = list(dict.fromkeys([r["command"] for r in rows]
                                  + [r["mplib_command"] for r in rows if "mplib_command" in r]))
    text = markdown(summary, commands, queries)
    write_atomic(out / "summary.md", lambda tmp: tmp.write_text(text))
    # the rows it sums, so cspace-geodesic results check judges the summary by them too
    sources = [checkout_relative(f) for f in files]
    write_json(out / "summary.json", stamped({"scenarios": summary, "sources": sources},
                                             {"problems": len(rows)}))
    figure(out / "success.png", summary)
    db = write_benchmark(out, rows)
    if db is not None:
        print(f"OMPL benchmark logs and database (Planner Arena) -> {db.parent}")
    return text


def run(config: Config, out: Path, workers: int = 1, ray_address: str | None = None) -> int:
    """Plan the problems (unless ``summary_only``) and write the summary; exit status 0."""
    capture()
    if config.threads < 1:
        raise InputError(f"threads: expected a count >= 1, got {config.threads}")
    torch.set_num_threads(config.threads)
    command = cli_rerun_command()
    if not config.summary_only:
        run_rows(config, out, command, workers, ray_address)
    print(write_summary(out, config.plan.queries))
    return 0
