"""The ``cspace-geodesic`` command line: train and query fields, sample and check robots, plan,
compare with OMPL, refine from failures, view plans, import MoveIt scenes, check the
committed results and run study files. One module per command group (field_commands.py,
robot_commands.py, learn_commands.py, view_commands.py, moveit_commands.py,
results_commands.py, study_commands.py); what they share is in common.py."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable

from cspace_geodesic.cli import (
    field_commands,
    learn_commands,
    moveit_commands,
    results_commands,
    robot_commands,
    study_commands,
    view_commands,
)
from cspace_geodesic.cli.common import join_point_options, protect_negative_positionals
from cspace_geodesic.core.errors import InputError

COMMANDS: dict[str, Callable[[argparse.Namespace], int | None]] = {
    "train": field_commands.command_train, "query": field_commands.command_query,
    "sample": robot_commands.command_sample, "check": robot_commands.command_check,
    "plan": robot_commands.command_plan, "compare": robot_commands.command_compare,
    "refine": learn_commands.command_refine,
    "view": view_commands.command_view, "import-moveit": moveit_commands.command_import_moveit,
    "results": results_commands.command_results, "study": study_commands.command_study,
}
"""Subcommand -> the function that runs it (its exit status; None means 0)."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="cspace-geodesic", description=__doc__.split(".")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    field_commands.add_train_parser(sub)
    field_commands.add_query_parser(sub)
    robot_commands.add_sample_parser(sub)
    robot_commands.add_plan_parser(sub)
    learn_commands.add_refine_parser(sub)
    robot_commands.add_compare_parser(sub)
    robot_commands.add_check_parser(sub)
    view_commands.add_view_parser(sub)
    moveit_commands.add_import_moveit_parser(sub)
    results_commands.add_results_parser(sub)
    study_commands.add_study_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; bad input prints one line and returns 2."""
    argv = join_point_options(sys.argv[1:] if argv is None else list(argv))
    args = build_parser().parse_args(protect_negative_positionals(argv))
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        rc = COMMANDS[args.command](args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
