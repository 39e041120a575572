"""Two MotionBenchMaker benchmark runs side by side, problem by problem (the same problems, seeds
and starts; e.g. the paper's stopping rule against the fit rule).

Run: .venv/bin/python experiments/mbm_compare.py BEFORE_DIR AFTER_DIR [--out FILE.md]
(each DIR is an ``mbm_benchmark.py --out`` folder; only problems present in both are compared).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from mbm_benchmark import _rate

from cspace_geodesic.core.atomic_io import write_atomic
from cspace_geodesic.core.errors import InputError


def load_rows(folder: Path) -> dict[str, dict]:
    """The ok rows of one run, by problem name."""
    files = sorted((folder / "problems").glob("*.json"))
    if not files:
        raise InputError(f"{folder}: no problems/*.json (expected an mbm_benchmark.py --out "
                         f"folder)")
    rows = {f.stem: json.loads(f.read_text()) for f in files}
    return {name: row for name, row in rows.items() if row.get("status") == "ok"}


def _pct(queries: list[dict], method: str) -> str:
    """``method``'s success share over ``queries`` in %, '–' where it did not run."""
    rate = _rate(queries, method)
    return "–" if rate is None else f"{100 * rate:.0f}"


def _minutes(row: dict) -> float:
    return sum(row["seconds"].values()) / 60


def compare(before: dict[str, dict], after: dict[str, dict]) -> tuple[dict, str]:
    """Per problem and in all: random starts raw, request raw, hybrid, iterations, data + train
    minutes, before → after; the summary dict and a markdown table."""
    names = sorted(set(before) & set(after))
    if not names:
        raise InputError("the two runs have no ok problem in common")
    lines = ["| problem | random raw, before → after | request raw | hybrid (random) | "
             "iterations | data + train (min) |", "|" + "---|" * 6]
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
            "random_raw": _rate(random, "raw"),
            "request_raw": int(sum(r["queries"][0]["raw"]["ok"] for r in rs)),
            "random_hybrid": _rate(random, "hybrid"),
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


def _share(rate: float | None) -> str:
    return "–" if rate is None else f"{100 * rate:.1f}"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p.add_argument("--out", type=Path, default=None, help="write the table here too (.md)")
    args = p.parse_args(argv)
    try:
        _, table = compare(load_rows(args.before), load_rows(args.after))
    except InputError as exc:
        raise SystemExit(f"mbm_compare: {exc}") from None
    if args.out is not None:
        text = (f"# {args.before} → {args.after}\n\nRe-run: `.venv/bin/python "
                f"experiments/mbm_compare.py {args.before} {args.after} --out {args.out}`\n\n"
                + table)
        write_atomic(args.out, lambda tmp: tmp.write_text(text))
    print(table)


if __name__ == "__main__":
    main()
