"""2D polygon-with-holes domains read from GeoJSON (shapely geometry)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon, mapping, shape
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

from cspace_geodesic.core.chunking import check_chunk, map_rows
from cspace_geodesic.core.errors import InputError, as_points
from cspace_geodesic.core.toml_fields import read_document
from cspace_geodesic.domains.base import Domain, rejection_sample


class PolygonDomain(Domain):
    """A polygon with holes. Boundary normals point into the free space."""

    def __init__(self, polygon: Polygon, name: str = "polygon") -> None:
        self.name = name
        self.polygon = orient(polygon, sign=1.0)  # exterior CCW, holes CW: free space on the left
        shapely.prepare(self.polygon)
        starts, ends = [], []
        for ring in [self.polygon.exterior, *self.polygon.interiors]:
            xy = np.asarray(ring.coords, dtype=np.float64)
            starts.append(xy[:-1])
            ends.append(xy[1:])
        self._edge_start = np.concatenate(starts)
        edge = np.concatenate(ends) - self._edge_start
        self._edge_length = np.linalg.norm(edge, axis=1)
        keep = self._edge_length > 0
        self._edge_start, edge, self._edge_length = (
            self._edge_start[keep], edge[keep], self._edge_length[keep])
        self._edge_dir = edge / self._edge_length[:, None]
        self._edge_normal = np.stack([-self._edge_dir[:, 1], self._edge_dir[:, 0]], axis=1)
        self._cum_length = np.concatenate([[0.0], np.cumsum(self._edge_length)])
        minx, miny, maxx, maxy = self.polygon.bounds
        self._bounds = np.array([[minx, miny], [maxx, maxy]], dtype=np.float64)

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_geojson(cls, path: str | Path) -> PolygonDomain:
        """Read a GeoJSON ``Polygon`` or a ``Feature`` whose geometry is one."""
        path = Path(path)
        obj = read_document(path, "GeoJSON", json.loads, (json.JSONDecodeError,))
        name = path.stem
        if isinstance(obj, dict) and isinstance(obj.get("properties"), dict):
            name = str(obj["properties"].get("name", name))
        return cls(polygon_from_geojson(obj, str(path)), name=name)

    @classmethod
    def from_metadata(cls, meta: dict[str, Any]) -> PolygonDomain:
        """Rebuild from ``to_metadata()`` output."""
        return cls(polygon_from_geojson(meta["geometry"], "checkpoint metadata"), meta["name"])

    def to_metadata(self, folder: Path | None = None) -> dict[str, Any]:
        return {"kind": "polygon", "name": self.name, "geometry": mapping(self.polygon)}

    # --- Domain interface ---------------------------------------------------------------
    @property
    def dim(self) -> int:
        return 2

    @property
    def resolution(self) -> None:
        """None: ``segment_valid`` is exact (shapely)."""
        return None

    def prove_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """All True: the exact ``segment_valid`` has decided, there is nothing to prove."""
        return np.ones(len(a), dtype=bool)

    @property
    def bounds(self) -> np.ndarray:
        return self._bounds.copy()

    @property
    def perimeter(self) -> float:
        """Total length of all boundary rings."""
        return float(self._cum_length[-1])

    def contains(self, x: np.ndarray) -> np.ndarray:
        """``chunk_size`` points at a time."""
        return map_rows(lambda p: shapely.intersects_xy(self.polygon, p[:, 0], p[:, 1]),
                        check_chunk(self.chunk_size), as_points(x, 2))

    def sample_interior(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rejection_sample(self, n, rng)

    def boundary_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points and inward normals at arc-length fractions s in [0, 1) of the whole boundary."""
        arc = np.asarray(s, dtype=np.float64) * self.perimeter
        idx = np.clip(np.searchsorted(self._cum_length, arc, side="right") - 1,
                      0, len(self._edge_length) - 1)
        local = arc - self._cum_length[idx]
        points = self._edge_start[idx] + local[:, None] * self._edge_dir[idx]
        return points, self._edge_normal[idx].copy()

    def sample_boundary(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return self.boundary_at(rng.uniform(0.0, 1.0, size=n))

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a, b = as_points(a, 2, "segment starts"), as_points(b, 2, "segment ends")
        if a.shape != b.shape:
            raise InputError(f"segment starts {list(a.shape)} and ends {list(b.shape)} differ")
        valid = map_rows(self._covers, check_chunk(self.chunk_size), a, b)
        degenerate = np.all(a == b, axis=1)  # zero-length: a point
        if degenerate.any():
            valid[degenerate] = self.contains(a[degenerate])
        return valid

    def _covers(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Whether the polygon covers each segment a[i] → b[i] (shapely line strings), [N]."""
        return shapely.covers(self.polygon, shapely.linestrings(np.stack([a, b], axis=1)))

    def vertices(self) -> np.ndarray:
        """All ring vertices (no repeated closing vertex), shape [V, 2]."""
        return self._edge_start.copy()

    def distance_to_boundary(self, x: np.ndarray) -> np.ndarray:
        """Euclidean distance of each point to the boundary, [N, 2] -> [N]."""
        x = as_points(x, 2)
        return shapely.distance(self.polygon.boundary, shapely.points(x))

    def obstacle_distance(self, x: np.ndarray) -> np.ndarray:
        """The distance to the boundary (outer ring and holes), [N, 2] -> [N]."""
        return self.distance_to_boundary(x)


def polygon_from_geojson(obj: Any, source: str) -> Polygon:
    """Validate a GeoJSON object (Polygon, or Feature with a Polygon geometry) into a Polygon."""
    if not isinstance(obj, dict) or "type" not in obj:
        raise InputError(f"{source}: expected a GeoJSON object with a 'type' field")
    kind = obj["type"]
    if kind == "Feature":
        geom = obj.get("geometry")
        if not isinstance(geom, dict):
            raise InputError(f"{source}: field 'geometry' of the Feature must be a Polygon object")
        return polygon_from_geojson(geom, f"{source}: geometry")
    if kind != "Polygon":
        raise InputError(f"{source}: field 'type' is {kind!r}; expected 'Polygon' or 'Feature'")
    coords = obj.get("coordinates")
    if not isinstance(coords, list) or not coords:
        raise InputError(f"{source}: field 'coordinates' must be a non-empty list of rings")
    for i, ring in enumerate(coords):
        where = f"{source}: coordinates[{i}]"
        try:
            arr = np.asarray(ring, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"{where}: expected a list of [x, y] positions of finite "
                             f"numbers") from None
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise InputError(f"{where}: expected a list of [x, y] positions, got shape "
                             f"{list(arr.shape)}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{where}: positions must be finite numbers")
        if len(np.unique(arr, axis=0)) < 3:
            raise InputError(f"{where}: a ring needs at least 3 distinct positions, got "
                             f"{len(np.unique(arr, axis=0))}")
    try:
        poly = shape(obj)
    except Exception as exc:  # shapely raises several types for malformed input
        raise InputError(f"{source}: cannot build a polygon ({exc})") from None
    if poly.is_empty:
        raise InputError(f"{source}: the polygon is empty")
    if not poly.is_valid:
        raise InputError(f"{source}: invalid polygon: {explain_validity(poly)}")
    if poly.area <= 0:
        raise InputError(f"{source}: the polygon is empty (zero area)")
    return poly
