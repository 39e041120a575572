"""``study FILE``: run a study file (a runner and its configuration, studies/), as
OMPL's benchmark executable runs one configuration per experiment."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_study_parser(sub: argparse._SubParsersAction) -> None:
    """The ``study`` subcommand."""
    p = sub.add_parser("study", help="run a study file (experiments/*/*.toml): a runner and its "
                                     "configuration", description=__doc__.split(":")[0])
    p.add_argument("file", type=Path, help="the study's TOML file")
    p.add_argument("--out", type=Path, default=None, help="results folder (default: the file's)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a field of the file's [config] (a TOML value; repeatable)")
    p.add_argument("--workers", type=int, default=1, help="processes for independent jobs")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="spread the jobs over a Ray cluster ('local', 'auto' or an address)")


def command_study(args: argparse.Namespace) -> int:
    """Read the study file and run it; its runner's exit status."""
    from cspace_geodesic.core.errors import InputError
    from cspace_geodesic.studies.study_file import read_study, run_study

    if args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    study = read_study(args.file, args.overrides)
    return run_study(study, args.out, args.workers, args.ray)
