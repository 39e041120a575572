"""Proof that joint-space segments are collision-free, from clearance and a motion bound.

For each checked pair (a moving robot object against an obstacle, or a self-collision pair)
take its distance at the segment's ends, d(a) and d(b), and the most the pair can close in
along the segment, B = |b − a| · (R_i + R_j) (robot/motion_bound.py; R_j = 0 for an obstacle). If
d(a) + d(b) > B + 2·margin the pair cannot touch anywhere on the segment (the test of Schwarzer,
Saha and Latombe, "Adaptive dynamic collision checking", 2005). Distances are first bounded
below by the bounding spheres and boxes (numpy, every pair of every configuration at once),
then, for the pairs those do not prove, by the covering spheres against the exact obstacle
primitives (robot/sphere_checker.py; ``collision.two_level``); only the pairs still unproven
get coal's exact distance; a segment still unproven is cut into parts and tried again, down to
``min_length``: into as many parts (2 to ``MAX_SPLIT``) as its worst pair would need if the new
points were as far from the obstacle as its nearer end, so a segment near an obstacle takes a
few rounds rather than one per halving. Unlike checking points ``resolution`` apart, this
cannot miss a contact between two checks: what it accepts is free, up to coal's distance
accuracy, which the margins cover (``DISTANCE_MARGIN``, ``CYLINDER_MARGIN``: ten times the worst
overstatement experiments/trust/distance_margins.py measures on every pair of shape kinds against an
independent bracket of the true distance, at least 1 µm). The motion bound uses the configured joint
ranges (robot/motion_bound.py); that the segment stays within them is not this proof's business
(the box of limits is convex: the check of the endpoints covers it). A segment with an end at
which a shape lies wholly inside a closed non-convex mesh (robot/containment.py) is not proven
(the covering spheres cover such a mesh's surface, not its inside, so their bounds do not see
it); between free ends no motion enters a closed surface without crossing it, which the test
above rules out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cspace_geodesic.core.chunking import ragged_ranges
from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.collision import RobotCollision

DISTANCE_MARGIN = 1e-6
"""The margin (m) of pairs without a cylinder, from experiments/results/distance_margins.md:
coal overstates a distance by at most 0.07 µm there (200 placed pairs per shape class against a
rigorous bracket of the true distance), × 10, and the rule's floor of 1 µm decides (it was
0.1 mm before the measurement). tests/robot/test_distance_margins.py pins it to that file."""
CYLINDER_MARGIN = 1e-6
"""The margin (m) of pairs with a cylinder, from the same file and rule: coal's GJK on the
curved surface overstates by at most 0.014 µm (python-fcl, before issue 25, overstated
cylinder–box distances by 79 µm and more, hence the 1 mm this replaced)."""
MAX_SPLIT = 8
"""The most parts an unproven piece is cut into in one round (2: halving)."""


@dataclass(frozen=True)
class Proof:
    """The outcome of ``prove_segments_free``."""

    free: np.ndarray
    """bool [S]: segment s is proven collision-free."""
    configurations: int
    """Configurations evaluated (segment ends and the points that cut unproven pieces)."""
    distances: int
    """Exact (coal) pair distances computed."""
    sphere_bounds: int = 0
    """Pair bounds computed from the covering spheres (``collision.two_level``)."""


def prove_segments_free(collision: RobotCollision, a: np.ndarray, b: np.ndarray,
                        margin: float = DISTANCE_MARGIN,
                        cylinder_margin: float = CYLINDER_MARGIN,
                        min_length: float = 1e-6, max_halvings: int = 4096,
                        exact: bool = True) -> Proof:
    """Which segments a[s] → b[s] (both [S, dof]) are proven collision-free (see the module).
    ``margin`` (m; ``cylinder_margin`` for pairs with a cylinder) is subtracted from every
    distance; a segment whose pieces get shorter than ``min_length`` (rad) or that needs more
    than ``max_halvings`` points cutting it stays unproven (the others are not affected). Without
    ``exact`` no coal distance is computed: only the spheres prove (a subset of what the full
    proof accepts: its bounds are never lower), and a segment whose spheres touch stays
    unproven."""
    if not (margin >= 0 and cylinder_margin >= 0 and min_length > 0 and max_halvings > 0):
        raise InputError(f"proof margin {margin} and cylinder_margin {cylinder_margin} must be "
                         f">= 0, min_length {min_length} and max_halvings {max_halvings} > 0")
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    n_seg = len(a)
    first, other = collision.checked_pairs()
    rates = collision.motion_radii[first] + np.where(
        other[:, None] >= 0, collision.motion_radii[np.maximum(other, 0)], 0.0)  # [P, dof]
    n_pair = len(first)
    pair_margin = np.where(collision.pair_has_cylinder(), max(margin, cylinder_margin), margin)
    free = np.ones(n_seg, dtype=bool)
    halvings = np.zeros(n_seg, dtype=np.int64)
    if n_seg == 0 or n_pair == 0:
        return Proof(free, 0, 0, 0)
    # a path's consecutive segments share their ends (b[s] = a[s + 1]): one row of q for both
    shared = np.zeros(n_seg, dtype=bool)
    shared[:-1] = np.all(b[:-1] == a[1:], axis=1)
    end_row = np.where(shared, np.arange(n_seg) + 1, n_seg + np.cumsum(~shared) - 1)
    q = np.concatenate([a, b[~shared]])
    poses = collision.object_poses(q)
    bound = collision.pair_lower_bounds(poses)
    inside = collision.pinocchio.ends_inside(q)  # [len(q)] a shape inside a closed mesh
    if inside.any():  # the spheres cover such a mesh's surface, not its inside
        free &= ~(inside[:n_seg] | inside[end_row])
        bound[inside] = 0.0
    done = np.zeros_like(bound, dtype=bool)  # exact distance known
    refined = np.zeros_like(bound, dtype=bool)
    seg = np.repeat(np.arange(n_seg), n_pair)
    pair = np.tile(np.arange(n_pair), n_seg)
    ia, ib = seg.copy(), end_row[seg]
    n_dist = n_sphere = 0

    # the most each pair's distance closes in along its piece (m), per entry; filtered along
    # with seg, pair, ia, ib (a piece's |Δq| @ rates for all pairs at once)
    closing = (np.abs(b - a) @ rates.T)[seg, pair]

    def proven() -> np.ndarray:
        da, db, m = bound[ia, pair], bound[ib, pair], pair_margin[pair]
        return (da > m) & (db > m) & (da + db > closing + 2 * m)

    def keep_rows(keep: np.ndarray) -> None:
        """Filter the parallel per-entry arrays (seg, pair, ia, ib, closing) together."""
        nonlocal seg, pair, ia, ib, closing
        seg, pair, ia, ib, closing = seg[keep], pair[keep], ia[keep], ib[keep], closing[keep]

    def open_ends() -> np.ndarray:
        """The distinct (configuration row, pair) ends of the entries left, [E, 2], in
        (row, pair) order (one integer key per end: a 1-D sort, not ``unique(axis=0)``'s)."""
        key = np.unique(np.concatenate([ia, ib]) * n_pair + np.concatenate([pair, pair]))
        return np.stack([key // n_pair, key % n_pair], 1)

    while len(seg):
        keep_rows(~proven())
        ends = open_ends()
        if collision.two_level:  # covering spheres where the bounding volumes did not decide
            # (pairs with a triangle hierarchy, or all without ``exact``; coal's distances of
            # primitives and convex meshes cost less)
            wanted = collision.pair_has_hierarchy[ends[:, 1]] | (not exact)
            fine = ends[~refined[ends[:, 0], ends[:, 1]] & wanted]
            if len(fine):
                d = collision.sphere_lower_bounds(poses, fine[:, 0], fine[:, 1])
                bound[fine[:, 0], fine[:, 1]] = np.maximum(bound[fine[:, 0], fine[:, 1]], d)
                refined[fine[:, 0], fine[:, 1]] = True
                n_sphere += len(fine)
                keep_rows(~proven())
                ends = open_ends()
        # exact distances where the spheres did not decide
        ends = ends[~done[ends[:, 0], ends[:, 1]]]
        if exact and len(ends):
            d = collision.pair_distances(q, ends[:, 0], ends[:, 1])
            bound[ends[:, 0], ends[:, 1]] = np.maximum(bound[ends[:, 0], ends[:, 1]], d)
            done[ends[:, 0], ends[:, 1]] = True
            n_dist += len(ends)
            keep_rows(~proven())
        # contact at an end, or too short to cut, or out of budget: unproven
        short = np.linalg.norm(q[ib] - q[ia], axis=1) < min_length
        m = pair_margin[pair]
        touching = (bound[ia, pair] <= m) | (bound[ib, pair] <= m)
        free[np.unique(seg[short | touching])] = False
        free[halvings > max_halvings] = False
        keep_rows(free[seg])
        if not len(seg):
            break
        # cut the unproven pieces: each into k equal parts, k enough for its worst pair if
        # the new points were as far from the obstacle as its nearer end (2 to MAX_SPLIT)
        key, one, where = np.unique(ia * len(q) + ib, return_index=True, return_inverse=True)
        piece_a, piece_b = key // len(q), key % len(q)
        where = where.reshape(-1)
        room = np.minimum(bound[ia, pair], bound[ib, pair]) - pair_margin[pair]  # > 0 here
        want = np.ceil(closing / (2.0 * np.maximum(room, 1e-12)))
        k = np.full(len(key), 2, dtype=np.int64)
        np.maximum.at(k, where, np.clip(want, 2, MAX_SPLIT).astype(np.int64))
        # a segment whose parts would overrun ``max_halvings`` is halved, as its budget allows
        over = halvings + np.bincount(seg[one], weights=k - 1, minlength=n_seg) > max_halvings
        k[over[seg[one]]] = 2
        np.add.at(halvings, seg[one], k - 1)
        inner = k - 1  # new points per piece
        first_new = np.cumsum(inner) - inner  # its first new point, among the new ones
        of_piece, before = ragged_ranges(inner)  # new point ``before + 1`` of its piece
        t = (before + 1) / k[of_piece]
        mid = q[piece_a[of_piece]] + t[:, None] * (q[piece_b[of_piece]] - q[piece_a[of_piece]])
        n_old = len(q)
        mid_poses = collision.object_poses(mid)
        q = np.concatenate([q, mid])
        poses = np.concatenate([poses, mid_poses])
        bound = np.concatenate([bound, collision.pair_lower_bounds(mid_poses)])
        done = np.concatenate([done, np.zeros((len(mid), n_pair), dtype=bool)])
        refined = np.concatenate([refined, np.zeros((len(mid), n_pair), dtype=bool)])

        # the parts: part s of piece j runs from its point s to s + 1 (0: piece_a, k_j: piece_b)
        sub_first = np.cumsum(k) - k  # its first part, among all parts
        part_piece, part_step = ragged_ranges(k)
        row = n_old + first_new[part_piece] + part_step - 1  # row of point part_step (inner)
        part_a = np.where(part_step == 0, piece_a[part_piece], row)
        part_b = np.where(part_step + 1 == k[part_piece], piece_b[part_piece], row + 1)
        part_closing = np.abs(q[part_b] - q[part_a]) @ rates.T  # [parts, P]
        entry, its_part = ragged_ranges(k[where])  # each entry once per part of its piece
        part = sub_first[where[entry]] + its_part
        seg, pair = seg[entry], pair[entry]
        ia, ib, closing = part_a[part], part_b[part], part_closing[part, pair]
    return Proof(free, len(q), n_dist, n_sphere)
