"""Stage 0, used by every stage: errors, atomic writes and file locks, the process pool / Ray
runner, typed TOML (and YAML) reading, TOML writing, the cache folder and lazy re-exports.
Imports nothing else of the package."""

from cspace_geodesic.core.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "InputError": "errors", "as_points": "errors",
    "write_atomic": "atomic_io", "write_json": "atomic_io", "file_lock": "atomic_io",
    "run_parallel": "parallel", "Outcome": "parallel",
    "read_toml": "toml_fields", "read_yaml": "toml_fields",
    "dataclass_from_mapping": "toml_fields",
    "default_cache_dir": "cache",
})
