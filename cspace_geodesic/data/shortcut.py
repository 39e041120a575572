"""Random shortcutting of many paths at once: one batched segment check per round for all.

Each round draws ``tries`` pairs of arc-length positions on every path (anywhere along it, not
only at waypoints, as OMPL's ``shortcutPath`` does); the straight segments between the two
points are checked together (``certify_segments`` at the Domain's resolution), and on each path
the free one that saves the most length replaces the part between its two points. A path never
gets longer, and every segment of the result was checked (the kept parts were checked before).
"""

from __future__ import annotations

import numpy as np

from cspace_geodesic.domains.base import Domain
from cspace_geodesic.domains.certification import checked_segments


def _point_at(path: np.ndarray, cum: np.ndarray, s: float) -> tuple[int, np.ndarray]:
    """The segment index i (path[i] → path[i + 1]) holding arc length ``s`` and the point."""
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2))
    seg = cum[i + 1] - cum[i]
    t = 0.0 if seg <= 0 else (s - cum[i]) / seg
    return i, path[i] + t * (path[i + 1] - path[i])


def shortcut_paths(domain: Domain, paths: list[np.ndarray], rng: np.random.Generator,
                   rounds: int = 60, tries: int = 6, min_gain: float = 1e-3,
                   prove: bool = False) -> list[np.ndarray]:
    """Shortcut each path [K_p, dim] (start first, goal last; both kept) for ``rounds``
    rounds of ``tries`` candidate shortcuts per path; a candidate must save at least
    ``min_gain`` rad. With ``prove``, a shortcut is taken only when ``domain.prove_segments``
    also proves it free (the certification of reported paths), so a path whose parts were
    proven stays proven. Returns the new paths."""
    paths = [np.asarray(p, dtype=np.float64) for p in paths]
    for _ in range(rounds):
        cands = []  # (path index, i1, p1, i2, p2, gain)
        for k, path in enumerate(paths):
            if len(path) < 3:
                continue
            cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0),
                                                                  axis=1))])
            for s1, s2 in np.sort(rng.uniform(0.0, cum[-1], size=(tries, 2)), axis=1):
                i1, p1 = _point_at(path, cum, s1)
                i2, p2 = _point_at(path, cum, s2)
                gain = (s2 - s1) - float(np.linalg.norm(p2 - p1))
                if i2 > i1 and gain > min_gain:
                    cands.append((k, i1, p1, i2, p2, gain))
        if not cands:
            continue
        ok = checked_segments(domain, np.array([c[2] for c in cands]),
                              np.array([c[4] for c in cands]))
        best: dict[int, tuple] = {}
        for c, free in zip(cands, ok, strict=True):
            if free and (c[0] not in best or c[5] > best[c[0]][5]):
                best[c[0]] = c
        if prove and best:  # the proof only for the one shortcut per path that would be taken
            chosen = list(best.values())
            proven = domain.prove_segments(np.array([c[2] for c in chosen]),
                                           np.array([c[4] for c in chosen]))
            best = {c[0]: c for c, yes in zip(chosen, proven, strict=True) if yes}
        for k, i1, p1, i2, p2, _ in best.values():
            path = paths[k]
            # path[i1] → p1 and p2 → path[i2 + 1] lie on checked segments of the old path
            paths[k] = np.concatenate([path[:i1 + 1], p1[None], p2[None], path[i2 + 1:]])
    return [_drop_repeats(p) for p in paths]


def _drop_repeats(path: np.ndarray) -> np.ndarray:
    """The path without consecutive duplicate waypoints (a shortcut point on a waypoint)."""
    keep = np.concatenate([np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12, [True]])
    return path[keep]
