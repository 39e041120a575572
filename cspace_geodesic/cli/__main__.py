"""``python -m cspace_geodesic.cli``."""

import sys

from cspace_geodesic.cli.app import main

sys.exit(main())
