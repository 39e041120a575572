"""Regenerate the README's viewer images from the pipeline's trained fields.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/viz_screenshots.py

- ``docs/images/panda_replay.png``: ``cspace-geodesic view runs/panda-pipeline --start ready
  --compare-ompl --html ...`` opened in headless Chromium, paused at ``--seek`` seconds;
- ``docs/images/planar2_field.png``: ``cspace-geodesic view runs/planar2-pipeline --start
  straight_right --compare-ompl --figure ...``;
- ``docs/images/planar2_replay.png``: the planar2 replay in Chromium.

The HTML replays are written next to the fields (``runs/*-pipeline/replay.html``, not committed).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from cspace_geodesic.viz.browser import capture
from PIL import Image

from cspace_geodesic.evaluation.installed_command import run_command

ROOT = Path(__file__).resolve().parents[2]


def shoot(html: Path, png: Path, seek: float, width: int, height: int) -> None:
    shot = capture(html.resolve().as_uri(), width=width, height=height, seek=seek)
    if shot.errors:
        sys.exit(f"{html}: the page logged errors: {shot.errors}")
    with Image.open(io.BytesIO(shot.png)) as im:
        im.convert("RGB").save(png, optimize=True)
    print(f"{png} ({png.stat().st_size // 1024} KB, {shot.objects} objects drawn)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--panda", type=Path, default=ROOT / "runs" / "panda-pipeline")
    parser.add_argument("--planar2", type=Path, default=ROOT / "runs" / "planar2-pipeline")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    parser.add_argument("--seek", type=float, default=2.0, help="replay time of the shots (s)")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    panda_html = args.panda / "replay.html"
    run_command(["view", str(args.panda), "--start", "ready", "--compare-ompl", "--ompl-budget",
                 "15", "--html", str(panda_html)])
    shoot(panda_html, args.out / "panda_replay.png", args.seek, 960, 620)
    planar_html = args.planar2 / "replay.html"
    run_command(["view", str(args.planar2), "--start", "straight_right", "--compare-ompl",
                 "--html", str(planar_html), "--figure", str(args.out / "planar2_field.png")])
    figure = args.out / "planar2_field.png"
    with Image.open(figure) as im:  # a 256-colour palette: the same picture at a third the size
        im.convert("RGB").quantize(256).save(figure, optimize=True)
    print(f"{figure} ({figure.stat().st_size // 1024} KB)")
    shoot(planar_html, args.out / "planar2_replay.png", args.seek, 760, 520)


if __name__ == "__main__":
    main()
