"""Matplotlib figure of a 2D field: learned contours, gradient arrows, boundary, data, goal."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.data.dataset import Dataset, Reference  # noqa: E402
from cspace_geodesic.domains.base import Domain  # noqa: E402
from cspace_geodesic.domains.polygon import PolygonDomain  # noqa: E402
from cspace_geodesic.field.field import Field  # noqa: E402


def domain_grid(domain: Domain, resolution: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A resolution × resolution grid over a 2D domain's bounds: the mesh gx, gy [R, R], its
    points [R², 2] and which of them lie in the domain (bool [R²])."""
    low, high = domain.bounds
    xs, ys = np.linspace(low[0], high[0], resolution), np.linspace(low[1], high[1], resolution)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    return gx, gy, pts, domain.contains(pts)


def draw_field(ax: plt.Axes, field: Field, data: Dataset | None = None,
               reference: Reference | None = None, resolution: int = 161,
               arrows: int = 17, levels: int = 20) -> None:
    """Draw one field on ``ax``: filled learned distance, its contours (solid), the reference's
    contours (dashed, when given), gradient arrows, the boundary, data points and the goal."""
    domain = field.domain
    low, high = domain.bounds
    gx, gy, pts, inside = domain_grid(domain, resolution)
    dist = np.full(len(pts), np.nan)
    dist[inside] = field.distance(pts[inside])
    dist = dist.reshape(gx.shape)
    top = np.nanmax(dist)
    lv = np.linspace(0, top, levels)
    ax.contourf(gx, gy, dist, levels=lv, cmap="viridis", alpha=0.85)
    ax.contour(gx, gy, dist, levels=lv, colors="white", linewidths=0.6)
    if reference is not None:
        ref = np.full(len(pts), np.nan)
        ref[inside] = reference(pts[inside])[0]
        ax.contour(gx, gy, ref.reshape(gx.shape), levels=lv, colors="black", linewidths=0.5,
                   linestyles="dashed")
    ax_x, ax_y = np.linspace(low[0], high[0], arrows), np.linspace(low[1], high[1], arrows)
    qx, qy = np.meshgrid(ax_x, ax_y)
    q = np.stack([qx.ravel(), qy.ravel()], axis=1)
    q = q[domain.contains(q)]
    if len(q):
        g = field.gradient(q)
        ax.quiver(q[:, 0], q[:, 1], g[:, 0], g[:, 1], color="white", scale=30, width=0.003)
    if isinstance(domain, PolygonDomain):
        for ring in [domain.polygon.exterior, *domain.polygon.interiors]:
            xy = np.asarray(ring.coords)
            ax.plot(xy[:, 0], xy[:, 1], color="black", linewidth=2)
    if data is not None and len(data):
        ax.scatter(data.points[:, 0], data.points[:, 1], s=22, color="#d9a0ff",
                   edgecolors="black", linewidths=0.5, zorder=4, label=f"data ({len(data)})")
    ax.scatter([field.goal[0]], [field.goal[1]], s=80, marker="*", color="red",
               edgecolors="black", zorder=5, label="goal")
    ax.set_aspect("equal")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])


def save_field_figure(path: str | Path, field: Field, data: Dataset | None = None,
                      reference: Reference | None = None, title: str | None = None) -> None:
    """Write a PNG of the field (see ``draw_field``), atomically."""
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_field(ax, field, data, reference)
    ax.legend(loc="lower left", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)


def draw_error_map(ax: plt.Axes, field: Field, reference: Reference, resolution: int = 121,
                   vmax: float | None = None) -> matplotlib.cm.ScalarMappable:
    """|d_learned − d_reference| over the domain's bounds (blank outside the domain and where
    the reference is undefined); returns the image for a colour bar."""
    domain = field.domain
    low, high = domain.bounds
    gx, gy, pts, inside = domain_grid(domain, resolution)
    err = np.full(len(pts), np.nan)
    if inside.any():
        err[inside] = np.abs(field.distance(pts[inside]) - reference(pts[inside])[0])
    err = np.ma.masked_invalid(err.reshape(gx.shape))
    image = ax.pcolormesh(gx, gy, err, cmap="magma", shading="auto", vmin=0,
                          vmax=vmax if vmax is not None else float(err.max() or 1.0))
    if isinstance(domain, PolygonDomain):
        for ring in [domain.polygon.exterior, *domain.polygon.interiors]:
            xy = np.asarray(ring.coords)
            ax.plot(xy[:, 0], xy[:, 1], color="black", linewidth=2)
    ax.scatter([field.goal[0]], [field.goal[1]], s=80, marker="*", color="red",
               edgecolors="black", zorder=5)
    ax.set_aspect("equal")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    return image


def draw_boundary_samples(ax: plt.Axes, points: np.ndarray, normals: np.ndarray,
                          length: float) -> None:
    """Boundary samples [N, 2] as dots with their inward normals [N, 2] as short arrows."""
    if not len(points):
        return
    ax.scatter(points[:, 0], points[:, 1], s=6, color="#ff8c00", zorder=4,
               label=f"boundary samples ({len(points)}) + normals")
    ax.quiver(points[:, 0], points[:, 1], length * normals[:, 0], length * normals[:, 1],
              color="#ff8c00", angles="xy", scale_units="xy", scale=1, width=0.0025, zorder=4)


def draw_path(ax: plt.Axes, path: np.ndarray, color: str, label: str,
              linestyle: str = "-") -> None:
    """A planned path [K, 2] with its start as a circle."""
    if not len(path):
        return
    ax.plot(path[:, 0], path[:, 1], color=color, linewidth=2, linestyle=linestyle, zorder=6,
            label=label)
    ax.scatter([path[0, 0]], [path[0, 1]], s=50, color=color, edgecolors="black", zorder=7)
