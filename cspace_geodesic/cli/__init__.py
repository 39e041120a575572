"""Stage 11, the ``cspace-geodesic`` command: one module per command group and the argument
helpers they share. May import everything, including ``cspace_geodesic.viz`` (stage 9) and the
study runners (stage 10)."""


def main(argv: list[str] | None = None) -> int:
    """The console script's entry point (``cspace-geodesic``)."""
    from cspace_geodesic.cli.app import main as run

    return run(argv)
