"""``import-moveit``: a MoveIt planning scene (and motion-plan request) as a robot TOML that
``train``, ``plan``, ``compare`` and ``view`` read unchanged."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_import_moveit_parser(sub: argparse._SubParsersAction) -> None:
    """The ``import-moveit`` subcommand."""
    im = sub.add_parser("import-moveit",
                        help="a MoveIt scene (+ request) as a self-contained robot TOML")
    im.add_argument("scene", type=Path, help="MoveIt planning scene YAML (world.collision_objects)")
    im.add_argument("--request", type=Path, default=None,
                    help="MoveIt motion-plan request YAML: its start and goal become the "
                         "configurations 'start' and 'goal', and the robot's goal")
    im.add_argument("--robot", type=Path, required=True,
                    help="the robot config to start from (no scene of its own), e.g. "
                         "robots/panda_mbm.toml")
    im.add_argument("--out", type=Path, required=True, help="robot TOML to write")
    im.add_argument("--name", default=None, help="robot name (default: OUT's file stem)")


def command_import_moveit(args: argparse.Namespace) -> None:
    """``cspace-geodesic import-moveit SCENE.yaml [--request R.yaml] --robot ROBOT.toml --out
    OUT.toml [--name NAME]``: ``import_moveit`` (robot/moveit_import.py), its report printed."""
    from cspace_geodesic.robot.moveit_import import import_moveit

    print(import_moveit(args.scene, args.request, args.robot, args.out, args.name))
