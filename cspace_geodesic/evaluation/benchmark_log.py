"""OMPL benchmark logs: the text format that OMPL's ``ompl_benchmark_statistics`` (shipped by
the pip ``ompl`` package) turns into the SQLite database Planner Arena plots, so this project's
comparisons open beside a user's own OMPL benchmarks.

One ``Experiment`` per problem (one log file each: the format holds one experiment a file),
one ``PlannerRuns`` block per planner, one run per query. The run properties use OMPL's names
where OMPL has one: ``time REAL`` (s), ``solved BOOLEAN`` (the planner returned what it calls a
solution), ``approximate solution BOOLEAN``, ``solution length REAL`` (rad), ``solution
clearance REAL`` (m); and this project's: ``certified BOOLEAN`` (the path passed the segment
proof, domains/certification.py) and ``trajectory duration REAL`` (s, planning/trajectory.py).
A run value that does not apply or was not measured is written ``nan`` (NULL in the
database); an experiment property without a value is left out.

``write_log(path, experiment)`` writes one; ``make_database(db, logs)`` runs the venv's
``ompl_benchmark_statistics`` on them.
"""

from __future__ import annotations

import math
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError

RUN_PROPERTIES: tuple[tuple[str, str], ...] = (
    ("time", "REAL"), ("solved", "BOOLEAN"), ("approximate solution", "BOOLEAN"),
    ("solution length", "REAL"), ("solution clearance", "REAL"), ("certified", "BOOLEAN"),
    ("trajectory duration", "REAL"))
"""The per-run properties every planner block has, in order (name, SQL type)."""

Value = float | int | bool | str | None


@dataclass(frozen=True)
class PlannerRuns:
    """One planner's block: its name (OMPL style, e.g. ``geometric_RRTConnect``), its settings
    (common properties) and one mapping per run from ``RUN_PROPERTIES`` names to values."""

    name: str
    runs: Sequence[Mapping[str, Value]]
    settings: Mapping[str, Value] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """One benchmark experiment: a problem and its planners' runs."""

    name: str
    planners: Sequence[PlannerRuns]
    time_limit: float
    """Seconds per run (the OMPL planners' budget)."""
    seed: int
    total_seconds: float
    """Time it took to collect the data (s)."""
    properties: Mapping[str, tuple[Value, str]] = field(default_factory=dict)
    """Experiment properties: name -> (value, SQL type), e.g. the field's training time."""
    setup: str = ""
    """Free text: the command and settings."""
    date: str = ""
    host: str = field(default_factory=platform.node)
    version: str = "cspace-geodesic version 0.1.0"


def _value(v: Value) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "nan"
    if isinstance(v, bool):
        return str(int(v))
    return repr(float(v)) if isinstance(v, float) else str(v)


def _name(text: str, what: str) -> str:
    """A name OMPL's parser reads back whole: one token, no ';', '|' or '='."""
    if not text or len(text.split()) != 1 or text != text.strip() or any(c in text
                                                                         for c in ";|="):
        raise InputError(f"benchmark log: {what} {text!r} must be one word without ';', '|' "
                         f"or '='")
    return text


def log_name(text: str) -> str:
    """``text`` as a benchmark-log name: whitespace, ';', '|' and '=' become '_'."""
    out = "_".join(text.split())
    for c in ";|=":
        out = out.replace(c, "_")
    return out or "_"


def log_text(exp: Experiment) -> str:
    """The experiment as an OMPL benchmark log."""
    lines = [exp.version, f"Experiment {_name(exp.name, 'experiment name')}",
             f"{len(exp.properties)} experiment properties"]
    known = {k: v for k, v in exp.properties.items() if v[0] is not None}  # unknown: left out
    lines[-1] = f"{len(known)} experiment properties"
    for key, (value, kind) in known.items():
        text = _value(value)
        if "\n" in text or " = " in text:
            raise InputError(f"benchmark log: experiment property {key!r} = {text!r} must be one "
                             f"line without ' = '")
        lines.append(f"{_name(key, 'property')} {kind} = {text}")
    lines += [f"Running on {exp.host or 'unknown'}", f"Starting at {exp.date or 'unknown'}",
              "<<<|", *exp.setup.splitlines(), "|>>>", f"{exp.seed} is the random seed",
              f"{exp.time_limit} seconds per run", "0 MB per run"]
    counts = {len(p.runs) for p in exp.planners}
    if len(counts) == 1:
        lines.append(f"{counts.pop()} runs per planner")
    lines += [f"{exp.total_seconds} seconds spent to collect the data", "0 enum types",
              f"{len(exp.planners)} planners"]
    for planner in exp.planners:
        lines += [_name(planner.name, "planner name"), f"{len(planner.settings)} common properties"]
        lines += [f"{k} = {_value(v)}" for k, v in planner.settings.items()]
        lines.append(f"{len(RUN_PROPERTIES)} properties for each run")
        lines += [f"{n} {t}" for n, t in RUN_PROPERTIES]
        lines.append(f"{len(planner.runs)} runs")
        for run in planner.runs:
            unknown = set(run) - {n for n, _ in RUN_PROPERTIES}
            if unknown:
                raise InputError(f"benchmark log: planner {planner.name!r}: unknown run "
                                 f"properties {sorted(unknown)}; known: "
                                 f"{[n for n, _ in RUN_PROPERTIES]}")
            lines.append("".join(f"{_value(run.get(n))}; " for n, _ in RUN_PROPERTIES))
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_log(path: str | Path, exp: Experiment) -> Path:
    """Write the experiment's log (atomically); its path."""
    path = Path(path)
    text = log_text(exp)
    write_atomic(path, lambda tmp: tmp.write_text(text))
    return path


def make_database(db: str | Path, logs: Sequence[str | Path]) -> Path:
    """Run ``ompl_benchmark_statistics`` (this interpreter's ``ompl`` package) on ``logs``,
    writing the SQLite database ``db`` afresh (atomically); its path."""
    db = Path(db)
    if not logs:
        raise InputError(f"{db}: no benchmark logs to read")
    missing = [str(p) for p in logs if not Path(p).is_file()]
    if missing:
        raise InputError(f"benchmark logs not found: {missing}")

    def run(tmp: Path) -> None:
        done = subprocess.run([sys.executable, "-m", "ompl.ompl_benchmark_statistics", "-d",
                               str(tmp), *map(str, logs)], capture_output=True, text=True)
        if done.returncode != 0 or not tmp.is_file():
            raise RuntimeError(f"ompl_benchmark_statistics failed on {list(map(str, logs))}:\n"
                               f"{done.stdout[-2000:]}{done.stderr[-2000:]}")

    write_atomic(db, run)
    return db
