"""Stage 4, the sparse data (x, d, ∇d): datasets and the paper's noise models, the data
sources a trainer draws from, OMPL shortest paths to the goal and between pairs, labelled and
cached. Imports ``core`` to ``samples`` and ``reference``."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "Dataset": "dataset", "sample_dataset": "dataset", "add_noise": "dataset",
    "DataSource": "sources", "FixedData": "sources", "FreshExactData": "sources",
    "PathDataConfig": "goal_paths", "PathData": "goal_paths", "ompl_path_data": "goal_paths",
    "ompl_pair_data": "pair_paths",
})
