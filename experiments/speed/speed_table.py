"""A pytest-benchmark JSON as markdown: a table per group, each row's median and its ratio to
the group's fastest (the variant: its extra_info "variant", else the bench's ``name``
parameter), and the rows' extra_info (the benches' non-timing checks).

    .venv/bin/python experiments/speed/speed_table.py experiments/results/speed/FILE.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def _cell(v: object) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _time(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.4g} s"
    return f"{1e3 * seconds:.4g} ms" if seconds >= 1e-3 else f"{1e6 * seconds:.4g} µs"


def markdown(result: dict) -> str:
    """The tables of one run, after a line naming its machine and command."""
    m = result["machine_info"]
    prov = result.get("provenance", {})
    lines = [f"# python -m pytest {' '.join(prov.get('command', []))}", "",
             f"{m.get('cpu_model', m.get('cpu', {}).get('brand_raw'))}, {m.get('cores')} cores, "
             f"load {m.get('load_average', [float('nan')])[0]:.1f}, torch {m.get('torch')} "
             f"({m.get('torch_capability')}), {m.get('torch_threads')} thread(s); commit "
             f"{prov.get('git_commit', result.get('commit_info', {}).get('id'))}.", ""]
    groups: dict[str, list[dict]] = {}
    for b in result["benchmarks"]:
        groups.setdefault(b["group"] or b["name"], []).append(b)
    for group, rows in groups.items():
        best = min(b["stats"]["median"] for b in rows)
        extra = [k for k in dict.fromkeys(k for b in rows for k in b["extra_info"])
                 if k != "variant"]
        lines += [f"## {group}", "",
                  "| " + " | ".join(["variant", "median", "× fastest", "rounds", *extra])
                  + " |", "|" + "---|" * (4 + len(extra))]
        for b in sorted(rows, key=lambda b: b["stats"]["median"]):
            s = b["stats"]
            variant = b["extra_info"].get("variant") or (b.get("params") or {}).get(
                "name", b["name"])
            lines.append("| " + " | ".join([
                str(variant), _time(s['median']), f"{s['median'] / best:.2f}",
                str(s["rounds"]), *(_cell(b["extra_info"].get(k, "–")) for k in extra)]) + " |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    path = Path(sys.argv[1])
    path.with_suffix(".md").write_text(markdown(json.loads(path.read_text())))
