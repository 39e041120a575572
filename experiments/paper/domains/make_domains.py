"""Write the robustness sweep's narrow-passage polygons (maze, comb, spiral) as GeoJSON.

Run: .venv/bin/python experiments/paper/domains/make_domains.py (shapely; deterministic). Each
is the square [-1, 1]² minus walls; the sweep's goals are in cspace_geodesic/evaluation/
robustness.py (GOALS).
"""

from __future__ import annotations

import json
from pathlib import Path

from shapely.geometry import LineString, Polygon, box, mapping
from shapely.ops import unary_union

SQUARE = box(-1, -1, 1, 1)


def wall(points: list[tuple[float, float]], thickness: float) -> Polygon:
    """A polyline wall of the given thickness (flat ends, mitred corners)."""
    return LineString(points).buffer(thickness / 2, cap_style="flat", join_style="mitre")


DOMAINS: dict[str, tuple[str, Polygon]] = {
    "maze": ("Two long walls with gaps at alternate ends and a hole in the corridor between "
             "them.",
             SQUARE.difference(unary_union([box(-0.45, -1, -0.35, 0.6), box(0.35, -0.6, 0.45, 1),
                                            box(-0.12, -0.12, 0.12, 0.12)]))),
    "comb": ("Five teeth hanging from the top; the slots between them are 0.22 wide and open at "
             "the bottom.",
             SQUARE.difference(unary_union([box(x - 0.04, -0.55, x + 0.04, 1)
                                            for x in (-0.6, -0.3, 0.0, 0.3, 0.6)]))),
    "spiral": ("A square spiral wall of two turns from the left side inward; corridors about "
               "0.3 wide.",
               SQUARE.difference(wall([(-1.0, 0.6), (0.6, 0.6), (0.6, -0.6), (-0.3, -0.6),
                                       (-0.3, 0.25), (0.25, 0.25), (0.25, -0.1)], 0.05))),
}


def main() -> None:
    for name, (description, polygon) in DOMAINS.items():
        if polygon.geom_type != "Polygon":
            raise SystemExit(f"{name}: expected one polygon, got a {polygon.geom_type}")
        feature = {"type": "Feature", "properties": {"name": name, "description": description},
                   "geometry": mapping(polygon)}
        path = Path(__file__).parent / f"{name}.geojson"
        path.write_text(json.dumps(feature, indent=1) + "\n")
        print(f"{path}: area {polygon.area:.3f}, {len(polygon.interiors)} holes")


if __name__ == "__main__":
    main()
