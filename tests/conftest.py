import numpy as np
import pytest

import cspace_geodesic as cg


@pytest.fixture(scope="session")
def domains() -> dict[str, cg.PolygonDomain]:
    return {name: cg.load_domain(name) for name in
            ("convex", "non_convex", "non_simply_connected")}


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
