"""List every committed result under experiments/results/ and say whether the current code
would reproduce it (``cspace-geodesic results check``; it works in a checkout of the
repository, whose package this module is, as ``make install`` makes it).

A result is **current** when its provenance (core/provenance.py) names a commit, no code it
depends on has changed since that commit (the modules its script imports, followed through
the package, the robot and domain files they read; a change that only touches docstrings or
comments does not count), none of those files was dirty when it ran, and (ablation trials) its
recorded configuration hash is the one today's code gives the trial, and (summaries that list
the rows they sum as ``"sources"``) every such row is current and, where the rows fill a folder
of their own, the summary sums every row in it. It is **stale** otherwise,
with the reason. A result without provenance is reported as such, with the commit that last
wrote it (``git log``) and whether its code changed since; ``--mark`` records that commit in
such JSON files (``"provenance": {"git_commit": ..., "recorded_after_the_fact": true}``).
A .md or .png result takes the provenance of the .json beside it (same stem, else the
folder's train.json). "quoted" names the READMEs that cite the result's file.

Report (CI; always exit 0):  .venv/bin/cspace-geodesic results check
Strict (exit 1 when a result is not current; ``--quoted`` only those the READMEs quote):
                             .venv/bin/cspace-geodesic results check --strict
Headline (exit 1 when a result a README's headline table quotes is not current and the table
does not say so; a table is marked headline by ``<!-- headline: experiments/results/PATH ...
-->`` just above it, and says so by a stale notice between the mark and the table, naming the
commits its numbers come from, written by ``--stamp``; ``--fresh``: no notice excuses a stale
result, every headline result must be current, the check of a round's final code):
                             .venv/bin/cspace-geodesic results check --headline [--fresh]
Stamp (write, refresh or remove the headline tables' stale notices):
                             .venv/bin/cspace-geodesic results check --stamp
Portable (rewrite absolute machine paths in the results relative to the checkout):
                             .venv/bin/cspace-geodesic results check --portable
"""

from __future__ import annotations

import argparse
import ast
import fnmatch
import functools
import json
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cspace_geodesic.core.atomic_io import write_atomic, write_json
from cspace_geodesic.core.portable_paths import TEXT_SUFFIXES, portable_text
from cspace_geodesic.core.provenance import config_hash

ROOT = Path(__file__).resolve().parents[2]
"""The checkout this module lives in (an editable install: ``make install``)."""
RESULTS = "experiments/results"
READMES = ("README.md", "docs/results.md", "docs/paper-reproduction.md", "experiments/README.md")
"""The files whose result citations and headline tables are judged."""
PRODUCERS: list[tuple[str, str]] = [
    ("trials/*.json", "cspace_geodesic/evaluation/ablation.py"),
    ("quantity_*", "experiments/ablation_quantity.py"),
    ("noise_faithful.*", "experiments/ablation_noise.py"),
    ("one_point_matters.png", "experiments/ablation_figures.py"),
    ("noise_robustness.png", "experiments/ablation_figures.py"),
    ("ablation_recheck.*", "experiments/ablation_recheck.py"),
    ("physics_only_options.json", "experiments/physics_only_options.py"),
    ("bench_collision.*", "experiments/bench_collision.py"),
    ("bench_train.*", "experiments/bench_train.py"),
    ("bench_planning.*", "experiments/bench_planning.py"),
    ("bench_ompl.*", "experiments/bench_ompl.py"),
    ("bench_memory.*", "experiments/bench_memory.py"),
    ("validation_contours.png", "experiments/paper/figures.py"),
    ("validation_*", "experiments/validation_square.py"),
    ("*/speed_vs_soner.*", "experiments/speed_vs_soner_robots.py"),
    ("soak/*", "experiments/soak_panda.py"),
    ("planar2/soner_weight.json", "experiments/soner_weight_planar2.py"),
    ("planar2/all_pairs.*", "experiments/all_pairs_planar2.py"),
    ("cost_growth.*", "experiments/cost_growth.py"),
    ("foundation_metrics.json", "experiments/foundation_metrics.py"),
    ("import_time.md", "experiments/import_time.py"),
    ("mbm/ompl/*", "experiments/mbm_benchmark.py"),
    ("cross_capability.*", "cspace_geodesic/studies/sweep_2d.py"),
    ("robustness/*", "cspace_geodesic/studies/sweep_2d.py"),
    ("error_map/*", "cspace_geodesic/studies/sweep_2d.py"),
    ("bellman/*", "experiments/paper/bellman_backup.py"),
    ("demo_field.*", "experiments/paper/demo_field.py"),
    ("*/*", "experiments/robot_pipeline.py"),
]
"""Result (relative to experiments/results, first match wins) -> the script that writes it,
for results without provenance."""
MOVED: dict[str, str] = {
    "experiments/mbm_benchmark.py": "cspace_geodesic/studies/robot_queries.py",
    "experiments/mbm_compare.py": "cspace_geodesic/studies/paired_runs.py",
    "experiments/raw_success.py": "cspace_geodesic/studies/lever_queries.py",
    "experiments/raw_success_seeds.py": "cspace_geodesic/studies/lever_queries.py",
    "experiments/robot_pipeline.py": "cspace_geodesic/studies/pipeline.py",
    "experiments/approach_accuracy.py": "experiments/robots/approach_accuracy.py",
    "experiments/learn_from_repairs.py": "experiments/robots/learn_from_repairs.py",
    "experiments/data_paths.py": "experiments/robots/data_paths.py",
    "experiments/viz_screenshots.py": "experiments/robots/viz_screenshots.py",
    "experiments/mbm_ompl.py": "experiments/mbm/mbm_ompl.py",
    "experiments/distance_margins.py": "experiments/trust/distance_margins.py",
    "experiments/bench_backends.py": "experiments/trust/bench_backends.py",
    "experiments/bench_memory.py": "experiments/speed/memory.py",
    "experiments/soak_panda.py": "cspace_geodesic/studies/soak.py",
    "experiments/soner_weight_planar2.py": "experiments/robots/soner_weight_planar2.py",
    "experiments/all_pairs_planar2.py": "experiments/robots/all_pairs_planar2.py",
    "experiments/speed_vs_soner_robots.py": "experiments/robots/speed_vs_soner_robots.py",
    "experiments/ablation_quantity.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/ablation_noise.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/ablation_recheck.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/cross_capability.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/physics_only_options.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/validation_square.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/robustness_sweep.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/error_map.py": "cspace_geodesic/studies/sweep_2d.py",
    "experiments/ablation_figures.py": "experiments/paper/figures.py",
    "experiments/demo_field.py": "experiments/paper/demo_field.py",
    "experiments/foundation_metrics.py": "experiments/paper/foundation_metrics.py",
    "experiments/bellman_backup.py": "experiments/paper/bellman_backup.py",
}
"""A script that recorded results before experiments/ became study files and folders (issue
40) -> what writes those results now (a study runner or the moved script): a result recorded
by the old path is judged by the new producer's code."""
RETIRED: dict[str, str] = {
    **{f"experiments/{name}.py": "a023391" for name in (
        "bench_inference", "bench_train", "bench_planning", "bench_ompl", "bench_containment",
        "speed_floors", "descent_stride", "cost_growth", "import_time")},
    "experiments/bench_collision.py": "5f5627c",
}
"""A script retired with its results kept (the hand-timed benchmarks that experiments/speed/'s
pytest-benchmark files replaced in issue 40) -> the commit where it still is: its results are
history, re-made only there, so never current."""
DATA_FILES = {
    "cspace_geodesic/evaluation/robustness.py": ["experiments/paper/domains"],
    "cspace_geodesic/studies/sweep_2d.py": ["experiments/paper/paper_tables.json"],
    "cspace_geodesic/domains/builtin.py": ["cspace_geodesic/domains/geojson"],
    "cspace_geodesic/robot/description.py": ["robots"],
}
"""A module in a result's dependencies -> the data folders it reads."""
RECORDS_ONLY = frozenset({"cspace_geodesic/core/provenance.py",
                          "cspace_geodesic/core/portable_paths.py"})
"""Modules that only record what produced a result (its provenance; how the machine paths in
its text are written): a change to them cannot change its numbers, so it does not make a result
stale."""


def git(*args: str) -> str:
    done = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"git {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout


# --- what a script depends on -----------------------------------------------------------
def module_file(name: str, experiments: Path | None) -> Path | None:
    """The file of module ``name`` in this checkout (package, or beside a script of
    experiments/: ``experiments`` is that script's folder), or None."""
    parts = name.split(".")
    if parts[0] == "cspace_geodesic":
        base = ROOT.joinpath(*parts)
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.is_file():
                return cand
        if parts[:2] == ["cspace_geodesic", "viz"]:
            return module_file(".".join(["viz", *parts[2:]]), None)
        return None
    if parts[0] == "viz":
        base = ROOT.joinpath(*parts)
        for cand in (base.with_suffix(".py"), base / "__init__.py"):
            if cand.is_file():
                return cand
    if experiments is not None and len(parts) == 1:  # a sibling, else experiments/NAME.py
        for folder in (experiments, ROOT / "experiments"):
            if (folder / f"{name}.py").is_file():
                return folder / f"{name}.py"
    return None


def lazy_map(init: Path) -> dict[str, str]:
    """The ``lazy_exports`` table of a package ``__init__.py``: public name -> module."""
    tree = ast.parse(init.read_text())
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_exports"
                and len(node.args) == 2 and isinstance(node.args[1], ast.Dict)):
            return {k.value: v.value for k, v in zip(node.args[1].keys, node.args[1].values,
                                                     strict=True)
                    if isinstance(k, ast.Constant) and isinstance(v, ast.Constant)}
    return {}


def package_of(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
    return ".".join(["cspace_geodesic", *parts[1:]] if parts[0] == "viz" else parts)


def imports_of(path: Path) -> set[Path]:
    """Files the module at ``path`` imports (anywhere in it, function bodies included),
    with the lazily exported modules of the names it takes from a package."""
    tree = ast.parse(path.read_text())
    experiments = (path.parent if path.resolve().is_relative_to((ROOT / "experiments").resolve())
                   else None)
    found: set[Path] = set()
    aliases: dict[str, Path] = {}

    def add(name: str, names: list[str] = ()) -> None:
        parts = name.split(".")
        for k in range(1, len(parts) + 1):  # parent packages run their __init__
            f = module_file(".".join(parts[:k]), experiments)
            if f is not None:
                found.add(f)
        f = module_file(name, experiments)
        if f is None or f.name != "__init__.py":
            return
        table = lazy_map(f)
        for n in names:
            sub = module_file(f"{name}.{n}", experiments)
            if sub is not None:
                found.add(sub)
            elif n in table:
                add(f"{name}.{table[n]}")

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                add(a.name)
                f = module_file(a.name, experiments)
                if f is not None and a.asname:
                    aliases[a.asname] = f
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            add(node.module, [a.name for a in node.names])
    for node in ast.walk(tree):  # cg.name on an imported package: its lazy export
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and aliases[node.value.id].name == "__init__.py"):
            init = aliases[node.value.id]
            target = lazy_map(init).get(node.attr)
            if target:
                add(f"{package_of(init)}.{target}")
    return found


def study_producer(command: list[str]) -> tuple[str, str] | None:
    """(the runner's module, the study file) of a ``cspace-geodesic study FILE ...`` command
    line, or None for another command (or a study file that no longer reads)."""
    if "study" not in command[1:2] or len(command) < 3:
        return None
    study = command[2]
    try:
        runner = tomllib.loads((ROOT / study).read_text()).get("runner")
    except (OSError, ValueError):
        return None
    runners = study_runners()
    if runner not in runners:
        return None
    return f"cspace_geodesic/studies/{runners[runner]}.py", study


def study_runners() -> dict[str, str]:
    """studies/__init__.py's RUNNERS (runner name -> module), read from its source: this stage
    (evaluation) may not import the study runners (stage 10)."""
    tree = ast.parse((ROOT / "cspace_geodesic" / "studies" / "__init__.py").read_text())
    for node in ast.walk(tree):
        if (isinstance(node, ast.AnnAssign | ast.Assign) and isinstance(node.value, ast.Dict)
                and "RUNNERS" in ast.unparse(node)):
            return {k.value: v.value for k, v in zip(node.value.keys, node.value.values,
                                                     strict=True)
                    if isinstance(k, ast.Constant) and isinstance(v, ast.Constant)}
    return {}


def script_of(command: list[str] | None) -> str | None:
    """The file whose code produced a result recorded by ``command`` (a study file's runner,
    a moved script's new home, the script itself), when it is in this checkout."""
    if not command:
        return None
    study = study_producer(command)
    script = study[0] if study else MOVED.get(command[0], command[0])
    return script if (ROOT / script).is_file() else None


@functools.cache
def dependencies(script: str, study: str | None = None) -> frozenset[str]:
    """Repository paths (files and data folders) the script depends on, itself included (and
    the study file that configured it)."""
    todo, seen = [ROOT / script], set()
    if (ROOT / script).parent.joinpath("conftest.py").is_file() and script.startswith(
            "experiments/"):  # a pytest-benchmark file runs under its folder's conftest
        todo.append((ROOT / script).parent / "conftest.py")
    while todo:
        f = todo.pop()
        if f in seen or not f.is_file():
            continue
        seen.add(f)
        todo.extend(imports_of(f) - seen)
    paths = {str(f.relative_to(ROOT)) for f in seen} - RECORDS_ONLY
    if study:
        paths.add(study)
    for module, folders in DATA_FILES.items():
        if module in paths:
            paths.update(folders)
    return frozenset(paths)


# --- what changed since a commit --------------------------------------------------------
def code_of(text: str | None, path: str) -> str | None:
    """The file's code without docstrings and comments (its AST), for Python; else the
    text itself."""
    if text is None or not path.endswith(".py"):
        return text
    try:
        tree = ast.parse(text)
    except SyntaxError:
        return text
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(body, list) and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
        if isinstance(node, ast.stmt | ast.Module):
            for field in ("body", "orelse", "finalbody"):  # attribute docstrings
                stmts = getattr(node, field, None)
                if isinstance(stmts, list):
                    setattr(node, field, [s for s in stmts if not (
                        isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant)
                        and isinstance(s.value.value, str))] or [ast.Pass()])
    return ast.dump(tree)


@functools.cache
def commit_known(commit: str) -> bool:
    """Whether ``commit`` is an object of this clone (a clean clone of main lacks commits
    that were only ever on other branches)."""
    done = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{commit}^{{commit}}"],
                          capture_output=True, check=False)
    return done.returncode == 0


@functools.cache
def touched_since(commit: str) -> frozenset[str]:
    """Tracked files whose content differs between ``commit`` and the working tree."""
    return frozenset(line for line in git("diff", "--name-only", commit).splitlines() if line)


class Blobs:
    """Reads many ``COMMIT:PATH`` blobs through one ``git cat-file --batch`` process."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen[bytes] | None = None

    def read(self, commit: str, path: str) -> str | None:
        if self._proc is None:
            self._proc = subprocess.Popen(["git", "-C", str(ROOT), "cat-file", "--batch"],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.write(f"{commit}:{path}\n".encode())
        self._proc.stdin.flush()
        header = self._proc.stdout.readline().decode().split()
        if len(header) != 3:  # "<spec> missing"
            return None
        data = self._proc.stdout.read(int(header[2]))
        self._proc.stdout.read(1)  # the newline after the blob
        return data.decode(errors="replace")


BLOBS = Blobs()


def now_text(path: str) -> str | None:
    f = ROOT / path
    return f.read_text(errors="replace") if f.is_file() else None


@functools.cache
def now_code(path: str) -> str | None:
    return code_of(now_text(path), path)


@functools.cache
def code_changed(commit: str, path: str) -> bool:
    return code_of(BLOBS.read(commit, path), path) != now_code(path)


def reset(root: Path) -> None:
    """Check another checkout (tests): a new root, cleared caches."""
    global ROOT, BLOBS
    ROOT, BLOBS = root, Blobs()
    for f in (dependencies, commit_known, touched_since, now_code, code_changed, last_commits):
        f.cache_clear()


def changed_dependencies(commit: str, deps: frozenset[str]) -> list[str]:
    """The dependencies whose code differs between ``commit`` and the working tree."""
    touched = touched_since(commit)
    out = set()
    for path in touched:
        if (any(path == d or path.startswith(d.rstrip("/") + "/") for d in deps)
                and code_changed(commit, path)):
            out.add(path)
    return sorted(out, key=lambda p: (p.endswith("__init__.py"), p))


# --- results ----------------------------------------------------------------------------
@dataclass
class Report:
    path: str
    status: str
    """'current', 'stale', 'no provenance' (never recorded), 'no producer' or 'unknown commit'
    (the recorded commit is not in this clone)."""
    commit: str | None
    reason: str
    quoted: list[str]
    """READMEs that quote it without naming its commit."""
    labelled: list[str]
    """READMEs that quote it as of its commit."""


def listed_producer(rel: str) -> str | None:
    """The script PRODUCERS names for the result ``rel`` (first match), as it was named."""
    return next((script for pattern, script in PRODUCERS if fnmatch.fnmatch(rel, pattern)),
                None)


def producer(rel: str) -> str | None:
    """The script that writes the result ``rel`` (PRODUCERS, through MOVED), when it is in this
    checkout."""
    script = listed_producer(rel)
    if script is None:
        return None
    script = MOVED.get(script, script)
    return script if (ROOT / script).is_file() else None


def read_json(path: str) -> dict[str, Any] | None:
    try:
        obj = json.loads((ROOT / path).read_text())
    except (OSError, ValueError):
        return None
    return obj if isinstance(obj, dict) else None


def provenance_of(path: str, tracked: set[str]) -> tuple[dict[str, Any] | None, str]:
    """The provenance that covers ``path`` and the file it was read from."""
    p = Path(path)
    cands = [p] if p.suffix == ".json" else [p.with_suffix(".json"), p.parent / "train.json"]
    if p.parent.name == "ompl":  # OMPL benchmark logs and their database: the summary above
        cands.append(p.parent.parent / "summary.json")
    for c in cands:
        if str(c) in tracked or (ROOT / c).is_file():
            obj = read_json(str(c))
            if obj is not None and isinstance(obj.get("provenance"), dict):
                return obj["provenance"], str(c)
    return None, path


@functools.cache
def last_commits() -> dict[str, str]:
    """The last commit that wrote each file under experiments/results (one ``git log``)."""
    out: dict[str, str] = {}
    commit = None
    for line in git("log", "--format=commit %H", "--name-only", "--", RESULTS).splitlines():
        if line.startswith("commit "):
            commit = line.split()[1]
        elif line and commit:
            out.setdefault(line, commit)
    return out


def last_commit(path: str) -> str | None:
    return last_commits().get(path)


def trial_config_differs(record: dict[str, Any], prov: dict[str, Any]) -> bool:
    """An ablation trial whose recorded configuration hash is not today's for that trial."""
    from cspace_geodesic.evaluation.ablation import Trial, trial_config

    try:
        trial = Trial(**record["trial"])
    except (KeyError, TypeError):
        return True
    return prov.get("config_hash") != config_hash(trial_config(trial))


def check(path: str, tracked: set[str], readme_text: dict[str, str]) -> Report:
    report = judge(path, tracked)
    rel = path[len(RESULTS) + 1:]
    for name, text in readme_text.items():
        state = quote_state(text, rel, report.commit)
        if state == "quoted":
            report.quoted.append(name)
        elif state == "labelled":
            report.labelled.append(name)
    return report


def judge(path: str, tracked: set[str], seen: frozenset[str] = frozenset()) -> Report:
    """The status of one result (without the README quotes); ``seen``: the aggregates that
    led here (a source cycle is not followed)."""
    rel = path[len(RESULTS) + 1:]
    quoted: list[str] = []
    prov, source = provenance_of(path, tracked)
    command = prov.get("command") if prov else None
    recorded = script_of(command)
    retired = RETIRED.get(command[0] if command else "") or RETIRED.get(
        listed_producer(rel) or "")
    if retired and recorded is None:
        return Report(path, "stale", prov.get("git_commit") if prov else last_commit(path),
                      f"its script was retired (issue 40), its result kept as history: re-made "
                      f"only at commit {retired}, where the script is", quoted, [])
    script = recorded or producer(rel)
    if script is None:
        return Report(path, "no producer", last_commit(path), "no script is known to write it",
                      quoted, [])
    study = study_producer(command) if command else None
    deps = dependencies(script, study[1] if study else None)
    if rel.startswith("trials/"):  # run_trial writes it; the sweep only picks the Trial
        script = "cspace_geodesic/evaluation/ablation.py"
        deps = dependencies(script)
    if prov is None or not prov.get("git_commit"):
        commit = last_commit(path)
        changed = changed_dependencies(commit, deps) if commit else []
        why = (f"code changed since: {first_few(changed, 4)}" if changed
               else "its code is unchanged since")
        return Report(path, "no provenance", commit, f"last written by {script} here; {why}",
                      quoted, [])
    commit = prov["git_commit"]
    if not commit_known(commit):
        return Report(path, "unknown commit", commit,
                      f"its provenance commit {commit[:7]} is not in this clone's history "
                      "(made on a branch that was not merged?)", quoted, [])
    reasons = []
    changed = changed_dependencies(commit, deps)
    if changed:
        reasons.append(f"code changed since: {first_few(changed, 4)}")
    dirty = sorted(set(prov.get("git_dirty_files") or []) & set(deps))
    if dirty:
        reasons.append(f"ran with uncommitted changes to {', '.join(dirty[:4])}")
    record = read_json(source) or {}
    if rel.startswith("trials/") and "trial" in record and trial_config_differs(record, prov):
        reasons.append("its configuration differs from today's for this trial")
    reasons += stale_sources(record, tracked, seen | {path}, str(Path(source).parent))
    after = " (provenance recorded after the fact)" if prov.get("recorded_after_the_fact") else ""
    if reasons:
        return Report(path, "stale", commit, "; ".join(reasons) + after, quoted, [])
    return Report(path, "current", commit, f"produced by {script}{after}", quoted, [])


def stale_sources(record: dict[str, Any], tracked: set[str], seen: frozenset[str],
                  home: str) -> list[str]:
    """Why a result that aggregates others (``"sources"``: their paths from the checkout's
    root, e.g. a summary over per-problem rows) is not current: each source missing or not
    current, or rows beside them left out (``rows_left_out``; ``home``: the summary's folder).
    Its own provenance says only when it was *summed*, not when its rows were made."""
    sources = record.get("sources")
    if not isinstance(sources, list):
        return []
    bad = []
    for src in sources:
        if not isinstance(src, str) or src in seen:
            continue
        if not (ROOT / src).is_file():
            bad.append(f"{src} (missing)")
            continue
        r = judge(src, tracked, seen | {src})
        if r.status != "current":
            bad.append(f"{src} ({r.status})")
    reasons = [f"aggregates {len(bad)} result(s) not current: {first_few(bad, 3)}"] * bool(bad)
    left_out = rows_left_out(sources, home)
    if left_out:
        reasons.append(f"leaves out {len(left_out)} row(s) beside its sources: "
                       f"{first_few(left_out, 3)}")
    return reasons


def first_few(items: list[str], n: int) -> str:
    """The first ``n`` items, comma-separated, and how many more: ``a, b (+3)``."""
    return ", ".join(items[:n]) + (f" (+{len(items) - n})" if len(items) > n else "")


def rows_left_out(sources: list[Any], home: str) -> list[str]:
    """The rows a summary leaves out: where its ``sources`` all lie in one folder of rows (not
    ``home``, the summary's own folder; e.g. mbm/problems/), the .json files there that it does
    not list (rows made after it was summed, e.g. a scenario re-run while the summary was
    written over the others)."""
    if not sources or not all(isinstance(s, str) for s in sources):
        return []
    folders = {str(Path(s).parent) for s in sources}
    if len(folders) != 1:
        return []
    folder = folders.pop()
    if Path(folder) == Path(home):
        return []
    return sorted(f"{folder}/{f.name}" for f in (ROOT / folder).glob("*.json")
                  if f"{folder}/{f.name}" not in sources)


def blocks(text: str) -> list[str]:
    """A README cut into table rows and paragraphs (blank-line separated)."""
    out, para = [], []
    for line in text.splitlines():
        if line.lstrip().startswith("|"):
            out.append(line)
        elif line.strip():
            para.append(line)
            continue
        if para:
            out.append("\n".join(para))
            para = []
    if para:
        out.append("\n".join(para))
    return out


def expand(token: str) -> list[str]:
    """A path with ``{a,b}`` alternatives as every path it stands for."""
    m = re.search(r"\{([^{}]*)\}", token)
    if m is None:
        return [token]
    return [p for alt in m.group(1).split(",")
            for p in expand(token[:m.start()] + alt + token[m.end():])]


def cites(block: str, rel: str) -> bool:
    """Whether the text cites the result file by its path under results/ (``{a,b}``
    alternatives and ``<robot>`` placeholders understood; naming a folder cites nothing)."""
    for token in re.findall(r"results/[^\s`()\[\]\"'*,:;{}]*(?:\{[^}]*\}[^\s`()\[\]\"'*:;{}]*)*",
                            block):
        for path in expand(token):
            pattern = re.sub(r"<[^>]*>", "*", path[len("results/"):]).rstrip(".")
            if pattern and not pattern.endswith("/") and fnmatch.fnmatch(rel, pattern):
                return True
    return False


def quote_state(text: str, rel: str, commit: str | None) -> str | None:
    """None when the README does not cite the result; 'labelled' when every paragraph or
    table row that cites it names the commit it came from (its first 7 hex digits), which is
    how a README quotes a result as of that commit; else 'quoted'."""
    citing = [b for b in blocks(text) if cites(b, rel)]
    if not citing:
        return None
    return "labelled" if commit and all(commit[:7] in b for b in citing) else "quoted"


def mark(reports: list[Report]) -> int:
    """Record the commit that last wrote each JSON result without provenance; count."""
    n = 0
    for r in reports:
        if r.status != "no provenance" or not r.path.endswith(".json") or r.commit is None:
            continue
        obj = read_json(r.path)
        if obj is None:
            continue
        obj["provenance"] = {"git_commit": r.commit, "recorded_after_the_fact": True,
                             "source": "git log: the last commit that wrote this file",
                             "package_version": None, "command": None, "config_hash": None}
        write_json(ROOT / r.path, obj)
        n += 1
    return n


HEADLINE = re.compile(r"<!--\s*headline:\s*(.*?)\s*-->", re.S)
"""A README's mark of a headline table: ``<!-- headline: experiments/results/A.md B.json -->``
just above it, naming the results the table quotes (``{a,b}`` alternatives allowed)."""


def headline_results(text: str) -> list[str]:
    """The result files (paths from the checkout's root) that ``text``'s headline marks name."""
    return [path for mark in HEADLINE.findall(text) for token in mark.split()
            for path in expand(token)]


NOTICE = re.compile(r"^> \*\*Measured at ([0-9a-f]{7}(?:, [0-9a-f]{7})*); the code it depends "
                    r"on has changed since\*\*.*$", re.M)
"""The stale notice of a headline table: one line between its headline mark and the table,
written by ``--stamp`` (``notice_line``). It says the table's numbers are those of the named
commits and that the code has changed since; ``--headline`` accepts a stale result under it,
``--headline --fresh`` does not."""
NOTICE_START = "> **Measured at "


def headline_marks(text: str) -> list[tuple[re.Match[str], str, bool]]:
    """Each headline mark, the text between it and its table (where a notice goes; up to the
    next mark or the end when no table comes first) and whether a table follows."""
    marks = list(HEADLINE.finditer(text))
    out = []
    for k, m in enumerate(marks):
        end = marks[k + 1].start() if k + 1 < len(marks) else len(text)
        rest = text[m.end():end]
        table = re.search(r"^\s*\|", rest, re.M)
        out.append((m, rest[:table.start()] if table else rest, table is not None))
    return out


def _without_notice(between: str) -> str:
    """The text between a mark and its table without its notice (the notice line and the
    blockquote lines that continue it)."""
    kept, in_notice = [], False
    for line in between.splitlines(keepends=True):
        if line.startswith(NOTICE_START):
            in_notice = True
            continue
        if in_notice and line.startswith(">"):
            continue
        in_notice = False
        kept.append(line)
    return "".join(kept)


def notice_line(stale: list[Report]) -> str:
    """The notice for a table whose results ``stale`` are not current (their commits, the
    code changed since, how to re-run them)."""
    commits = sorted({(r.commit or "")[:7] for r in stale if r.commit})
    reasons = "; ".join(f"{r.path[len(RESULTS) + 1:]}: {r.reason}" for r in stale)
    return (f"{NOTICE_START}{', '.join(commits)}; the code it depends on has changed since** "
            f"({reasons}). These numbers are those commits'; re-run at this code with "
            "`.venv/bin/cspace-geodesic results rerun --workers 2`.")


def headline_failures(reports: dict[str, Report], readme_text: dict[str, str],
                      fresh: bool = False) -> list[str]:
    """One line per headline table that misstates its results: a result it quotes that is not
    a committed result, or is not current while the table has no stale notice naming its
    commit (``fresh``: not current at all), or a notice over a table whose results are all
    current."""
    out = []
    for name, text in readme_text.items():
        for m, between, has_table in headline_marks(text):
            if not has_table:
                out.append(f"{name}: the headline mark {m.group(0)!r} has no table under it")
            notice = NOTICE.search(between)
            noticed = set(notice.group(1).split(", ")) if notice else set()
            stale = []
            for token in m.group(1).split():
                for path in expand(token):
                    r = reports.get(path)
                    if r is None:
                        out.append(f"{name}: headline result {path} is not a committed result")
                    elif r.status != "current":
                        stale.append(r)
                        if fresh or (r.commit or "")[:7] not in noticed:
                            out.append(f"{name}: headline result {path} is {r.status}: "
                                       f"{r.reason}")
            if notice and not stale:
                out.append(f"{name}: the headline table under {m.group(0)!r} says its results "
                           "are stale, but they are current: remove the notice (--stamp)")
    return out


def stamp(reports: dict[str, Report], readme_text: dict[str, str]) -> int:
    """Write, refresh or remove each headline table's stale notice so that it says which of
    its results are not current; the number of READMEs changed."""
    n = 0
    for name, text in readme_text.items():
        pieces, last = [], 0
        for m, between, has_table in headline_marks(text):
            if not has_table:  # nothing to stamp: the check names the mark
                continue
            stale = [reports[p] for t in m.group(1).split() for p in expand(t)
                     if p in reports and reports[p].status != "current" and reports[p].commit]
            other = _without_notice(between).strip("\n")
            new = ("\n" + notice_line(stale) + "\n" if stale else "") + (
                "\n" + other + "\n" if other else "")
            pieces += [text[last:m.end()], new]
            last = m.end() + len(between)
        new_text = "".join(pieces) + text[last:]
        if new_text != text:
            write_atomic(ROOT / name, lambda tmp, t=new_text: tmp.write_text(t))
            n += 1
    return n


def make_portable(files: list[str]) -> int:
    """Rewrite the absolute paths in these result files (the text ones, ``TEXT_SUFFIXES``)
    relative to the checkout (core/portable_paths.py); the number of files changed."""
    n = 0
    for rel in files:
        path = ROOT / rel
        if path.suffix not in TEXT_SUFFIXES or not path.is_file():
            continue
        text = path.read_text()
        new = portable_text(text)
        if new != text:
            write_atomic(path, lambda tmp, new=new: tmp.write_text(new))
            n += 1
    return n


def build_parser() -> argparse.ArgumentParser:
    """The options of ``cspace-geodesic results check``."""
    p = argparse.ArgumentParser(prog="cspace-geodesic results check",
                                description=__doc__.splitlines()[0])
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when a result is not current (default: report, exit 0)")
    p.add_argument("--quoted", action="store_true",
                   help="with --strict: only the results the READMEs quote count")
    p.add_argument("--mark", action="store_true",
                   help="write the last commit into JSON results without provenance")
    p.add_argument("--headline", action="store_true",
                   help="exit 1 when a result a README's headline table quotes (marked "
                        "<!-- headline: PATHS -->) is not current; alone, only those results "
                        "are listed (with another option: every result, as that option says)")
    p.add_argument("--fresh", action="store_true",
                   help="with --headline: a stale notice does not excuse a result (every "
                        "headline result must be current: the round's final check)")
    p.add_argument("--stamp", action="store_true",
                   help="write or remove the headline tables' stale notices to match the "
                        "results (then --headline passes while the tables say so)")
    p.add_argument("--portable", action="store_true",
                   help="rewrite absolute paths in the results relative to the checkout")
    p.add_argument("--json", action="store_true", help="print the reports as JSON")
    p.add_argument("--only", default=None, metavar="GLOB",
                   help="only results matching GLOB (relative to experiments/results)")
    return p


def main(argv: list[str] | None = None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    if not (ROOT / RESULTS).is_dir():
        print(f"error: {ROOT} has no {RESULTS}/: results check works in a checkout of the "
              f"repository (installed with make install)", file=sys.stderr)
        return 2
    try:
        tracked = set(git("ls-files", RESULTS).split())
    except (RuntimeError, OSError) as exc:
        print(f"results check: no git checkout here ({exc}); nothing to check")
        return 0
    readme_text = {name: (ROOT / name).read_text() for name in READMES if (ROOT / name).is_file()}
    if (args.headline or args.stamp) and not (args.strict or args.mark or args.portable
                                              or args.json or args.only):
        # the headline results alone (each summary's rows are judged through it): seconds,
        # where the full report judges every result
        files = sorted({f for t in readme_text.values() for f in headline_results(t)} & tracked)
    else:
        files = sorted(t for t in tracked if not args.only
                       or fnmatch.fnmatch(t[len(RESULTS) + 1:], args.only))
    if args.portable:
        print(f"made {make_portable(files)} result files portable (no absolute paths)")
    reports = [check(f, tracked, readme_text) for f in files]
    if args.mark:
        print(f"marked {mark(reports)} JSON results with the commit that last wrote them")
        reports = [check(f, tracked, readme_text) for f in files]
    if args.json:
        print(json.dumps([r.__dict__ for r in reports], indent=1))
    else:
        for r in reports:
            q = (f" [quoted: {', '.join(r.quoted)}]" if r.quoted else "") + (
                f" [quoted as of its commit: {', '.join(r.labelled)}]" if r.labelled else "")
            print(f"{r.status:14s} {r.path[len(RESULTS) + 1:]}  "
                  f"{(r.commit or '-')[:10]}  {r.reason}{q}")
    counts: dict[str, int] = {}
    for r in reports:
        counts[r.status] = counts.get(r.status, 0) + 1
    bad_quoted = [r for r in reports if r.quoted and r.status != "current"]
    print(f"{len(reports)} results: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
          + f"; quoted by the READMEs and not current: {len(bad_quoted)}",
          file=sys.stderr if args.json else sys.stdout)
    head = {f for t in readme_text.values() for f in headline_results(t)} & tracked
    judged = {r.path: r for r in reports}
    if args.headline or args.stamp:  # every headline result, whatever --only selects
        judged |= {f: check(f, tracked, readme_text) for f in sorted(head - set(judged))}
    if args.stamp:
        changed = stamp(judged, readme_text)
        print(f"stale notices written or removed in {changed} README(s)")
        readme_text = {name: (ROOT / name).read_text() for name in readme_text}
    if args.headline:
        failures = headline_failures(judged, readme_text, args.fresh)
        for line in failures:
            print(line)
        n_marked = sum(len(headline_results(t)) for t in readme_text.values())
        print(f"headline results: {n_marked} marked, {len(failures)} misstated"
              + (" (stale notices do not count: --fresh)" if args.fresh else ""))
        if failures:
            return 1
    if args.strict:
        failing = bad_quoted if args.quoted else [r for r in reports if r.status != "current"]
        return 1 if failing else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
