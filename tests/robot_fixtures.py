"""Shared, cached robot domains for the robot tests (building the Panda takes ~0.2 s)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import torch

from cspace_geodesic.cspace_domain import CSpaceDomain

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"
ROBOT_NAMES = ("planar2", "panda", "ur5")
torch.set_num_threads(1)


@cache
def robot_domain(name: str) -> CSpaceDomain:
    return CSpaceDomain.from_toml(ROBOTS_DIR / f"{name}.toml")
