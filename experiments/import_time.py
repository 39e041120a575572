"""Import cost of ``cspace_geodesic`` now against an earlier commit, side by side in one run.

Each measurement is a fresh interpreter: ``import cspace_geodesic`` alone, and the 2D start
(``cg.load_domain("non_convex")``), interleaved rounds, median; also which heavy libraries each
loaded. The earlier commit is checked out into a temporary git worktree (default: 03235c6,
the last commit before the stage subpackages).

    .venv/bin/python experiments/import_time.py [--ref 03235c6] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "ompl", "pinocchio", "coal", "pytorch_kinematics", "matplotlib", "shapely")
CASES = {"import cspace_geodesic": "import cspace_geodesic as cg",
         "2D start (load_domain)": "import cspace_geodesic as cg; cg.load_domain('non_convex')"}


def measure(cwd: Path, code: str) -> tuple[float, str]:
    """Seconds of ``code`` in a fresh interpreter run in ``cwd``, and the heavy modules it
    loaded."""
    probe = (f"import sys, time; t = time.perf_counter(); {code}; "
             "print(time.perf_counter() - t); "
             f"print(','.join(m for m in {HEAVY!r} if m in sys.modules) or '-')")
    out = subprocess.run([sys.executable, "-c", probe], cwd=cwd, capture_output=True,
                         text=True, check=True).stdout.split()
    return float(out[0]), out[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ref", default="03235c6", help="earlier commit to compare with")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(old), args.ref],
                       cwd=ROOT, check=True)
        try:
            rows = []
            for label, code in CASES.items():
                times: dict[str, list[float]] = {"then": [], "now": []}
                loaded = {}
                for _ in range(args.rounds):
                    for which, cwd in (("then", old), ("now", ROOT)):
                        seconds, loaded[which] = measure(cwd, code)
                        times[which].append(seconds)
                then, now = (statistics.median(times[k]) for k in ("then", "now"))
                rows.append(f"| {label} | {then:.3f} s ({loaded['then']}) | {now:.3f} s "
                            f"({loaded['now']}) | {then / now:.0f}x |")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT,
                           check=True)
    print(f"| what | {args.ref} (heavy modules loaded) | now | ratio |\n|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
