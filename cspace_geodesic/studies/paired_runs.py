"""The ``paired-runs`` runner: two robot-queries runs side by side, problem by problem (the
same problems, seeds and starts; e.g. the paper's stopping rule against the fit rule); only
the problems present in both are compared. Its ``out`` is the markdown file it writes."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.core.provenance import cli_rerun_command
from cspace_geodesic.evaluation.query_summary import rate


@dataclass(frozen=True)
class Config:
    """The two runs (robot-queries ``out`` folders)."""

    before: str
    """The first run's folder."""
    after: str
    """The second run's folder."""


def load_rows(folder: Path) -> dict[str, dict]:
    """The ok rows of one run, by problem name."""
    files = sorted((folder / "problems").glob("*.json"))
    if not files:
        raise InputError(f"{folder}: no problems/*.json (expected a robot-queries "
                         f"study's out folder)")
    rows = {f.stem: json.loads(f.read_text()) for f in files}
    return {name: row for name, row in rows.items() if row.get("status") == "ok"}


def _pct(queries: list[dict], method: str) -> str:
    """``method``'s success share over ``queries`` in %, '–' where it did not run."""
    share = rate(queries, method)
    return "–" if share is None else f"{100 * share:.0f}"


def _minutes(row: dict) -> float:
    """Banks + data + training, minutes (every stage the row timed)."""
    return sum(row["seconds"].values()) / 60


def compare(before: dict[str, dict], after: dict[str, dict]) -> tuple[dict, str]:
    """Per problem and in all: random starts raw, request raw, hybrid, iterations, banks + data
    + train minutes, before → after; the summary dict and a markdown table."""
    names = sorted(set(before) & set(after))
    if not names:
        raise InputError("the two runs have no ok problem in common")
    lines = ["| problem | random raw, before → after | request raw | hybrid (random) | "
             "iterations | banks + data + train (min) |", "|" + "---|" * 6]
    for name in names:
        b, a = before[name], after[name]
        lines.append(
            f"| {name} | {_pct(b['queries'][1:], 'raw')} → {_pct(a['queries'][1:], 'raw')} % | "
            f"{'yes' if b['queries'][0]['raw']['ok'] else 'no'} → "
            f"{'yes' if a['queries'][0]['raw']['ok'] else 'no'} | "
            f"{_pct(b['queries'][1:], 'hybrid')} → {_pct(a['queries'][1:], 'hybrid')} % | "
            f"{b['iterations']} → {a['iterations']} | {_minutes(b):.1f} → {_minutes(a):.1f} |")
    summary = {"problems": len(names)}
    for side, rows in (("before", before), ("after", after)):
        rs = [rows[n] for n in names]
        random = [q for r in rs for q in r["queries"][1:]]
        summary[side] = {
            "random_raw": rate(random, "raw"),
            "request_raw": int(sum(r["queries"][0]["raw"]["ok"] for r in rs)),
            "random_hybrid": rate(random, "hybrid"),
            "median_minutes": float(np.median([_minutes(r) for r in rs])),
            "max_minutes": float(max(_minutes(r) for r in rs))}
    b, a = summary["before"], summary["after"]
    lines.append(f"| **all {len(names)}** | **{100 * b['random_raw']:.1f} → "
                 f"{100 * a['random_raw']:.1f} %** | {b['request_raw']}/{len(names)} → "
                 f"{a['request_raw']}/{len(names)} | {_share(b['random_hybrid'])} → "
                 f"{_share(a['random_hybrid'])} % | – | median {b['median_minutes']:.1f} → "
                 f"{a['median_minutes']:.1f}, max {b['max_minutes']:.1f} → "
                 f"{a['max_minutes']:.1f} |")
    return summary, "\n".join(lines) + "\n"


def _share(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f}"


def run(config: Config, out: Path, workers: int = 1, ray_address: str | None = None) -> int:
    """Write the comparison table to ``out`` (a .md file) and print it; exit status 0."""
    _, table = compare(load_rows(Path(config.before)), load_rows(Path(config.after)))
    text = (f"# {config.before} → {config.after}\n\nRe-run: `{cli_rerun_command()}`\n\n"
            + table)
    write_atomic(out, lambda tmp: tmp.write_text(text))
    print(table)
    return 0
