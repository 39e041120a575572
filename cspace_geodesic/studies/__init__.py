"""Stage 10, the study runners (they may import every stage before them, viz included; the
CLI's ``study`` command runs them). A study is a small TOML file (``runner = "NAME"``, an
``out`` folder and the runner's configuration) that ``cspace-geodesic study FILE`` runs. One
runner per kind of question; each is a module here with a frozen ``Config`` dataclass and
``run(config, out, workers, ray_address) -> int`` (study_file.py reads the file, RUNNERS names
the modules)."""

RUNNERS: dict[str, str] = {
    "robot-queries": "robot_queries",
    "paired-runs": "paired_runs",
    "levers": "lever_queries",
    "pipeline": "pipeline",
    "soak": "soak",
    "sweep-2d": "sweep_2d",
}
"""Runner name (the study file's ``runner``) -> its module in this package."""
