"""The 2D inspection figure of a field and a plan (PNG): a polygon domain or a 2-joint robot.

Panels: (1) learned distance (colour, white contours), the reference's contours (dashed),
learned gradient arrows, boundary samples with their inward normals, data points (polygon) or
data paths (robot), the goal and the planned paths; (2) the absolute error against the
reference; (3, robots) the workspace from above with the arm along the neural path.
References: exact (visibility graph) for polygons, fast marching on the C-space grid for
robots.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.core.errors import InputError  # noqa: E402
from cspace_geodesic.data.dataset import Dataset, Reference  # noqa: E402
from cspace_geodesic.domains.cspace import CSpaceDomain  # noqa: E402
from cspace_geodesic.domains.polygon import PolygonDomain  # noqa: E402
from cspace_geodesic.field.field import Field  # noqa: E402
from cspace_geodesic.robot.arm import Robot  # noqa: E402

from .field_figure import draw_boundary_samples, draw_error_map, draw_field, draw_path  # noqa: E402
from .workspace_figure import draw_workspace  # noqa: E402


@dataclass(frozen=True)
class FigurePaths:
    """What the figure draws on top of the field."""

    neural: np.ndarray | None = None
    """The planned path [K, 2] (red)."""
    neural_label: str = "neural plan"
    ompl: np.ndarray | None = None
    """An OMPL path [K, 2] (blue, dashed)."""
    ompl_label: str = "OMPL path"
    data_paths: Sequence[np.ndarray] = ()
    """Robot fields: the OMPL data paths (pink)."""


def reference_for(field: Field, cells: int = 128) -> Reference:
    """Ground truth for ``field``'s goal: exact for polygons, FMM for a <= 2-joint robot."""
    domain = field.domain
    if isinstance(domain, PolygonDomain):
        from cspace_geodesic.reference.exact_polygon import ExactPolygonReference

        return ExactPolygonReference(domain, field.goal)
    if isinstance(domain, CSpaceDomain) and domain.dim == 2:
        from cspace_geodesic.evaluation.robot_metrics import fmm_with_gradient
        from cspace_geodesic.reference.robot_fmm import robot_fmm_reference

        return fmm_with_gradient(robot_fmm_reference(domain, field.goal, cells))
    raise InputError(f"{domain.name}: 2D figures need a polygon domain or a robot with 2 joints, "
                     f"this one has {domain.dim}")


def save_cspace_figure(out: str | Path, field: Field, paths: FigurePaths = FigurePaths(),
                       data: Dataset | None = None, boundary_samples: int = 150, seed: int = 0,
                       title: str | None = None, reference: Reference | None = None,
                       robot: Robot | None = None) -> None:
    """Write the figure (see the module docstring) to ``out`` (PNG), atomically. ``robot``
    replaces the field's robot in the workspace panel (e.g. the config file's, with colours)."""
    domain = field.domain
    reference = reference or reference_for(field)
    robot = (robot or domain.robot) if isinstance(domain, CSpaceDomain) else None
    fig, axes = plt.subplots(1, 3 if robot is not None else 2,
                             figsize=(19, 6.2) if robot is not None else (13, 6.2))
    ax = axes[0]
    draw_field(ax, field, data, reference, resolution=121)
    low, high = domain.bounds
    if boundary_samples:
        pts, normals = domain.sample_boundary(boundary_samples, np.random.default_rng(seed))
        draw_boundary_samples(ax, pts, normals, 0.04 * float(np.max(high - low)))
    for k, p in enumerate(paths.data_paths):
        ax.plot(p[:, 0], p[:, 1], color="#d9a0ff", linewidth=1.2, zorder=3,
                label="OMPL data paths" if k == 0 else None)
    for a in axes[:2]:
        if paths.ompl is not None:
            draw_path(a, paths.ompl, "#2060ff", paths.ompl_label, "--")
        if paths.neural is not None:
            draw_path(a, paths.neural, "red", paths.neural_label)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    ax.set_title("learned d (colour, white), reference (dashed), ∇d (arrows)", fontsize=10)
    image = draw_error_map(axes[1], field, reference)
    fig.colorbar(image, ax=axes[1], fraction=0.046, pad=0.03, label="|d − d_ref|")
    axes[1].set_title("absolute error against the "
                      + ("exact distance" if robot is None else "fast-marching distance"),
                      fontsize=10)
    if robot is not None:
        names = robot.config.joints
        for a in axes[:2]:
            a.set_xlabel(f"{names[0]} (rad)")
            a.set_ylabel(f"{names[1]} (rad)")
        shown = paths.neural if paths.neural is not None else field.goal[None]
        draw_workspace(axes[2], robot, shown, paths.ompl)
        axes[2].legend(loc="lower left", fontsize=7)
        axes[2].set_title("workspace from above: the arm along the neural path", fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    write_atomic(out, lambda tmp: fig.savefig(tmp, dpi=80, format="png"))
    plt.close(fig)
