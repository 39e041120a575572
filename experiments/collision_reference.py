"""Moved to cspace_geodesic/evaluation/fcl_reference.py; this name stays only for
bench_planning.py (another part of issue 40 moves it): delete it once nothing imports it."""
from cspace_geodesic.evaluation.fcl_reference import fcl_broadphase_in_collision  # noqa: F401
