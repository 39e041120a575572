"""``results check|rerun``: the committed results of this checkout (experiments/results/):
whether the code at hand reproduces them (evaluation/results_check.py) and the re-run of the
headline tables (evaluation/headline_rerun.py). Each action keeps its own options
(``cspace-geodesic results check --help``)."""

from __future__ import annotations

import argparse


def add_results_parser(sub: argparse._SubParsersAction) -> None:
    """The ``results`` subcommand."""
    rs = sub.add_parser("results", help="the committed results: check that the code reproduces "
                                        "them, re-run the headline tables (in a checkout)",
                        description=__doc__.split(":")[0])
    rs.add_argument("action", choices=("check", "rerun"),
                    help="check: which results are current (--headline: the README's tables); "
                         "rerun: the headline tables' commands, resuming")
    rs.add_argument("options", nargs=argparse.REMAINDER,
                    help="the action's own options (ACTION --help lists them)")


def command_results(args: argparse.Namespace) -> int:
    """Run the action's own command line on ``args.options``; its exit status."""
    if args.action == "check":
        from cspace_geodesic.evaluation.results_check import main
    else:
        from cspace_geodesic.evaluation.headline_rerun import main
    return main(list(args.options))
