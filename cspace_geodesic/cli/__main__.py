"""``python -m cspace_geodesic.cli``."""

import sys

from cspace_geodesic.cli.main import main

sys.exit(main())
