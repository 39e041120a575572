"""What the command groups share: parsing points, configurations, data sizes and point files,
the TrainConfig a command line asks for, argv fixes for negative numbers, and removing a
finished run's checkpoint."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.field.config import TrainConfig, load_train_config


def parse_point(text: str, what: str) -> np.ndarray:
    """'x1,...,xn' -> float array [n]."""
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=np.float64)
    except ValueError:
        raise InputError(f"{what}: expected comma-separated numbers like 0.5,-0.2, got "
                         f"{text!r}") from None
    if not np.all(np.isfinite(values)):
        raise InputError(f"{what}: values must be finite, got {text!r}")
    return values


def parse_data_size(text: str) -> int | None:
    """A non-negative integer, or 'inf' for the infinite-data mode (returned as None)."""
    if text.lower() in ("inf", "infinite", "∞"):
        return None
    try:
        n = int(text)
    except ValueError:
        raise InputError(f"--data: expected a non-negative integer or 'inf', "
                         f"got {text!r}") from None
    if n < 0:
        raise InputError(f"--data: expected a non-negative integer or 'inf', got {n}")
    return n


def parse_configuration(text: str, robot, what: str = "configuration") -> np.ndarray:
    """'q1,...,qn' or a configuration name of ``robot`` -> [dof], or an InputError."""
    text = text.strip()
    if re.fullmatch(r"[A-Za-z_][\w-]*", text):
        q = np.array(robot.config.named(text))
    else:
        q = parse_point(text, what)
    if q.shape != (robot.dof,):
        raise InputError(f"{what}: expected {robot.dof} values (one per joint "
                         f"{list(robot.config.joints)}), got {len(q)}")
    return q


def load_points(path: Path, dim: int) -> np.ndarray:
    """Read an .npy of shape [N, dim] (N >= 1) with a float dtype, or say what is wrong with
    it. Never unpickles; memory-maps first, so a header that promises more data than the file
    holds is an error rather than a huge allocation."""
    try:
        arr = np.load(path, allow_pickle=False, mmap_mode="r")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected an .npy file") from None
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"{path}: not a readable .npy array ({exc})") from None
    if not isinstance(arr, np.ndarray):  # an .npz archive
        arr.close()
        raise InputError(f"{path}: expected one .npy array, got an .npz archive")
    if arr.dtype.kind != "f":
        raise InputError(f"{path}: expected a float array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InputError(f"{path}: expected shape [N, {dim}], got {list(arr.shape)}")
    if len(arr) == 0:
        raise InputError(f"{path}: expected at least one point, got shape {list(arr.shape)}")
    out = np.array(arr, dtype=np.float64)
    del arr  # close the memory map
    if not np.all(np.isfinite(out)):
        raise InputError(f"{path}: contains NaN or infinite values")
    return out


def train_config_from_args(args: argparse.Namespace,
                           default: TrainConfig | None = None) -> TrainConfig:
    """The [train] table of --config (or ``default``) with the command-line overrides."""
    config = load_train_config(args.config) if args.config else (default or TrainConfig())
    overrides = {k: v for k, v in (("seed", args.seed), ("max_iterations", args.max_iterations),
                                   ("device", args.device),
                                   ("method", getattr(args, "method", None)),
                                   ("convergence", getattr(args, "convergence", None)),
                                   ("checkpoint_every", getattr(args, "checkpoint_every", None)),
                                   ("all_pairs", getattr(args, "all_pairs", None) or None),
                                   ("fourier_features", getattr(args, "fourier_features", None)),
                                   ("fourier_scale", getattr(args, "fourier_scale", None)))
                 if v is not None}
    if "max_iterations" in overrides:
        overrides["min_iterations"] = min(config.min_iterations, overrides["max_iterations"])
    if overrides.get("all_pairs"):  # the descent selection plans toward one goal
        overrides["select_every"] = 0
    return config.replace(**overrides)


def remove_checkpoint(directory: Path) -> None:
    """Delete a finished run's checkpoint: its outputs are written, nothing to resume."""
    from cspace_geodesic.training.checkpoint import CHECKPOINT_FILE, Checkpointer

    if (directory / CHECKPOINT_FILE).exists():
        Checkpointer(directory, {}).remove()


NUMBER_LIST = re.compile(r"-[\d.]+(e[-+]?\d+)?(,[-+]?[\d.]+(e[-+]?\d+)?)*", re.IGNORECASE)


def protect_negative_positionals(argv: list[str]) -> list[str]:
    """Let ``check ROBOT -0.5,0.3`` through: argparse would read '-0.5,0.3' as an option.

    A comma-separated number list that starts with '-' is moved after a '--'.
    """
    if not argv or argv[0] != "check" or "--" in argv:
        return argv
    numbers = [a for a in argv[1:] if NUMBER_LIST.fullmatch(a)]
    if not numbers:
        return argv
    return [a for a in argv if a not in numbers] + ["--", *numbers]


POINT_OPTIONS = ("--goal", "--start")


def join_point_options(argv: list[str]) -> list[str]:
    """Let ``--goal -0.5,0.5`` through: argparse would read '-0.5,0.5' as an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in POINT_OPTIONS and i + 1 < len(argv):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out
