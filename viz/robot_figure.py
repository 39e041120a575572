"""Figure of a 2-DOF robot field in joint space: learned and FMM contours, OMPL data paths,
and optionally neural plans."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cspace_geodesic.core.atomic_io import write_atomic  # noqa: E402
from cspace_geodesic.evaluation.robot_metrics import fmm_with_gradient  # noqa: E402
from cspace_geodesic.field.field import Field  # noqa: E402
from cspace_geodesic.reference.robot_fmm import robot_fmm_reference  # noqa: E402

from .field_figure import draw_field  # noqa: E402


def robot_field_figure(path: str | Path, field: Field, data_paths: Sequence[np.ndarray] = (),
                       plans: Sequence[np.ndarray] = (), title: str | None = None) -> None:
    """PNG of ``field`` over its 2 joints (obstacles blank), OMPL paths (pink), plans (red)."""
    reference = fmm_with_gradient(robot_fmm_reference(field.domain, field.goal, 128))
    fig, ax = plt.subplots(figsize=(7, 6))
    draw_field(ax, field, None, reference, resolution=121)
    for k, p in enumerate(data_paths):
        ax.plot(p[:, 0], p[:, 1], color="#d9a0ff", linewidth=1.5,
                label="OMPL data paths" if k == 0 else None)
    for k, p in enumerate(plans):
        ax.plot(p[:, 0], p[:, 1], color="red", linewidth=1.2,
                label="neural plans" if k == 0 else None)
    names = field.domain.robot.config.joints
    ax.set_xlabel(f"{names[0]} (rad)")
    ax.set_ylabel(f"{names[1]} (rad)")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title or f"{field.domain.name}: learned d (white), FMM (dashed)", fontsize=10)
    fig.tight_layout()
    write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
