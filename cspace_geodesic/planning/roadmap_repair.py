"""The hybrid's first repair: through a lazy roadmap rooted at the goal, built once, reused.

The roadmap is the data paths' kind (data/roadmap.py): built on the first repair toward a goal,
its checked edges kept for every later repair toward it, so a batch of repairs pays for the
nodes once and shares what earlier searches checked. A repair adds the descent's last certified
configuration as a node, takes its shortest roadmap path to the goal, shortcuts it (every
shortcut proven, data/shortcut.py) and certifies it with the proof of reported paths; None when
the roadmap cannot connect it (the planner then tries OMPL).
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.data.roadmap import LazyRoadmap, RoadmapConfig
from cspace_geodesic.data.shortcut import shortcut_paths
from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import first_invalid_segment


class RoadmapRepair:
    """Repairs toward one goal through one lazy roadmap."""

    def __init__(self, domain: Domain, goal: np.ndarray, seed: int = 0,
                 config: RoadmapConfig | None = None, shortcut_rounds: int = 30,
                 subdivision: int = 4, prove: bool = True) -> None:
        self.domain, self.goal = domain, np.asarray(goal, dtype=np.float64)
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 21]))
        self._config, self._rounds = config or RoadmapConfig(), shortcut_rounds
        self._subdivision, self._prove = subdivision, prove
        self._roadmap: LazyRoadmap | None = None

    def repair(self, start: np.ndarray) -> np.ndarray | None:
        """A certified path [K, dim] from the free configuration ``start`` [dim] to the goal,
        or None."""
        if self._roadmap is None:
            self._roadmap = LazyRoadmap(self.domain, self.goal, self._rng,  # type: ignore[arg-type]
                                        self._config)
        node = self._roadmap.add_nodes(np.asarray(start, dtype=np.float64)[None])
        route = self._roadmap.paths_to_goal(node)[0]
        if route is None:
            return None
        path = shortcut_paths(self.domain, [route], self._rng, rounds=self._rounds,
                              prove=self._prove)[0]
        if first_invalid_segment(self.domain, path, self._subdivision, self._prove) is not None:
            return None
        return path
