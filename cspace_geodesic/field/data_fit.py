"""How well a field fits data tuples (x, d, ∇d): the distance and gradient-angle residuals, and
the fit of a model during training (the fit-aware convergence rule of training/convergence.py).

The residuals are measured against the labels as given (noisy labels included): they say
whether the field follows its data, not whether it is right (field/metrics.py does that
against a reference)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from cspace_geodesic.data.dataset import Dataset
from cspace_geodesic.field.closed_form import distance_and_gradient
from cspace_geodesic.field.methods import method_of
from cspace_geodesic.field.model import GeodesicModel

LABEL_FLOOR = 1e-3
"""Labels below this (a tuple at the goal) are measured against this, not divided by ~0."""


@dataclass(frozen=True)
class DataFit:
    """Residuals of a field on a set of data tuples."""

    tuples: int
    mean_distance: float
    """mean |d − d_label|."""
    max_distance: float
    """max |d − d_label|."""
    mean_relative: float
    """mean |d − d_label| / max(d_label, LABEL_FLOOR)."""
    mean_angle_deg: float
    """mean angle between ∇d and ∇d_label, degrees (over the tuples with a gradient label;
    NaN when none has one)."""
    max_angle_deg: float
    """max angle between ∇d and ∇d_label, degrees (likewise)."""
    label_mean: float
    """mean d_label (the labels' scale)."""

    def to_json(self) -> dict[str, float]:
        return asdict(self)


def fit_of(distance: np.ndarray, gradient: np.ndarray, labels: Dataset) -> DataFit:
    """The residuals of d [N] and ∇d [N, dim] against ``labels`` (N tuples, N >= 1)."""
    if len(labels) == 0:
        raise ValueError("no data tuples to measure a fit on")
    err = np.abs(np.asarray(distance, dtype=np.float64) - labels.distance)
    g = np.asarray(gradient, dtype=np.float64)
    norms = np.linalg.norm(g, axis=1) * np.linalg.norm(labels.gradient, axis=1)
    cos = np.clip((g * labels.gradient).sum(axis=1) / np.maximum(norms, 1e-12), -1.0, 1.0)
    angle = np.degrees(np.arccos(cos))[np.isfinite(labels.gradient).all(axis=1)]
    return DataFit(
        tuples=len(labels), mean_distance=float(err.mean()), max_distance=float(err.max()),
        mean_relative=float((err / np.maximum(labels.distance, LABEL_FLOOR)).mean()),
        mean_angle_deg=float(angle.mean()) if len(angle) else float("nan"),
        max_angle_deg=float(angle.max()) if len(angle) else float("nan"),
        label_mean=float(labels.distance.mean()))


def model_fit(model: GeodesicModel, labels: Dataset, goal: np.ndarray,
              chunk: int = 8192) -> DataFit:
    """The fit of ``model``'s d(·, y) on ``labels``: y = each tuple's own goal when it has one
    (all pairs), else ``goal`` [dim]. Evaluated without grad in chunks, in the model's mode
    (training mode stays on)."""
    param = next(model.parameters())
    device, dtype = param.device, param.dtype
    d_out, g_out = np.empty(len(labels)), np.empty(labels.points.shape)
    y_all = (np.broadcast_to(np.asarray(goal, dtype=np.float64), labels.points.shape)
             if labels.goals is None else labels.goals)
    step = method_of(model).training_steps[0]  # the closed form where the method has one
    with torch.no_grad():
        for s in range(0, len(labels), chunk):
            x = torch.as_tensor(labels.points[s:s + chunk], dtype=dtype, device=device)
            y = torch.as_tensor(np.ascontiguousarray(y_all[s:s + chunk]), dtype=dtype,
                                device=device)
            d, g = distance_and_gradient(model, x, y, step)
            d_out[s:s + chunk] = d.cpu().numpy()
            g_out[s:s + chunk] = g.cpu().numpy()
    return fit_of(d_out, g_out, labels)


DOUBT_FACTOR = 2.5
"""A field is doubtful when its held-out tuples' mean relative residual exceeds this many times
the fit the rule accepts (``TrainConfig.fit_tolerance`` plus the noise level); unless its
descents were measured (``DESCENT_DOUBT``)."""
DESCENT_DOUBT = 0.3
"""A field whose descents were measured (the descent selection, training/descent_selection.py)
is doubtful when fewer than this share of its validation descents reach the goal certified:
the held-out residual tells less (issue 42: on 13 MotionBenchMaker fields it was 4-11 % on all
but one, below its limit also where descents reached the goal from 10 %; its correlation with
raw success -0.66, the validation descents' +0.84; docs/speed.md#time-to-first-plan-issue-42)."""


@dataclass(frozen=True)
class FitReport:
    """The data fit a ``train`` reports: on the tuples trained on, and on held-out tuples drawn
    the same way and never trained on."""

    train: DataFit | None
    """None: no data tuples."""
    held_out: DataFit | None
    """None: none held out."""
    limit: float
    """The mean relative residual the 'fit' rule accepts for these labels."""
    descents: tuple[float, int] | None = None
    """The kept state's validation descents: (share reaching the goal certified, starts); None:
    not measured (no descent selection)."""

    @property
    def doubtful(self) -> bool:
        if self.descents is not None:
            return self.descents[0] < DESCENT_DOUBT
        return self.held_out is not None and self.held_out.mean_relative > DOUBT_FACTOR * self.limit

    def warning(self) -> str | None:
        """A sentence for the user when the field is doubtful, else None."""
        if not self.doubtful:
            return None
        if self.descents is not None:
            share, starts = self.descents
            return (f"the field is doubtful: {100 * share:.0f} % of its {starts} validation "
                    f"descents reach the goal certified, below the {100 * DESCENT_DOUBT:.0f} % "
                    f"that means a usable field: plan with --hybrid (OMPL repairs a failed "
                    f"descent), or train longer (--max-iterations), with another --seed or more "
                    f"data")
        h = self.held_out
        return (f"the field is doubtful: on {h.tuples} held-out data tuples its distance is off "
                f"by {100 * h.mean_relative:.1f} % on average (max {h.max_distance:.3g} against "
                f"labels of mean {h.label_mean:.3g}), above {DOUBT_FACTOR:g} x the "
                f"{100 * self.limit:.1f} % the stopping rule accepts: it may ignore walls its "
                f"data describe; train longer (--max-iterations), with another --seed or more "
                f"data")

    def to_json(self) -> dict:
        return {"train": None if self.train is None else self.train.to_json(),
                "held_out": None if self.held_out is None else self.held_out.to_json(),
                "limit": self.limit, "doubtful": self.doubtful,
                "descents": None if self.descents is None else list(self.descents)}

    def summary(self) -> str:
        """One line for the command line."""
        def part(name: str, f: DataFit | None) -> str:
            return (f"{name}: none" if f is None else
                    f"{name} ({f.tuples}): mean |Δd| {f.mean_distance:.4f} "
                    f"({100 * f.mean_relative:.1f} %), max {f.max_distance:.4f}, angle "
                    f"{f.mean_angle_deg:.1f}° mean / {f.max_angle_deg:.0f}° max")
        line = f"data fit — {part('trained on', self.train)}; {part('held out', self.held_out)}"
        if self.descents is not None:
            line += (f"; validation descents: {100 * self.descents[0]:.0f} % of "
                     f"{self.descents[1]} reach the goal")
        return line


def fit_report(model: GeodesicModel, goal: np.ndarray, train: Dataset | None,
               held_out: Dataset | None, limit: float,
               descents: tuple[float, int] | None = None) -> FitReport:
    """``model``'s ``FitReport`` on ``train`` and ``held_out`` (either None or empty: not
    measured) toward ``goal`` [dim] (or each tuple's own goal); ``descents``: as
    ``FitReport.descents``."""
    def measure(d: Dataset | None) -> DataFit | None:
        return None if d is None or len(d) == 0 else model_fit(model, d, goal)
    return FitReport(measure(train), measure(held_out), limit, descents)
