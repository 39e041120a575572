"""A vectorised collision checker in torch: covering spheres against exact scene primitives.

Every robot collision object carries a few spheres that contain it (robot/link_spheres.py).
For object poses [N, M, 4, 4] (or joint values, through the chain's batched FK) the checker
places every sphere and computes, for all N configurations in a few tensor operations:

- each moving object against each obstacle: min over its spheres of the exact signed distance
  from the sphere's centre to the obstacle's solid (box, sphere or cylinder; a mesh obstacle by
  its bounding box) minus the radius;
- each checked self pair: min over the two objects' spheres of centre distance minus radii.

Because the spheres contain the geometry, each value is a **lower bound of the true distance**
of the pair (negative when the spheres overlap). float64, on any ``device`` (CPU default).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from cspace_geodesic.core.errors import InputError
from cspace_geodesic.robot.link_spheres import ShapeSpheres

DTYPE = torch.float64


@dataclass(frozen=True)
class ScenePrimitive:
    """An obstacle as the checker sees it: a solid primitive at a world pose."""

    shape: str
    """box | sphere | cylinder."""
    params: tuple[float, ...]
    """box: full sizes; sphere: (radius,); cylinder: (radius, length; axis z)."""
    pose: np.ndarray
    """World pose [4, 4] of the primitive's centre."""


class SphereChecker:
    """Lower bounds of every checked pair's distance from covering spheres, batched in torch."""

    def __init__(self, spheres: list[ShapeSpheres], moving: np.ndarray, pairs: np.ndarray,
                 scene: list[ScenePrimitive], device: str | torch.device = "cpu",
                 chunk: int = 512) -> None:
        """spheres: per robot object [M] (object frame); moving: indices [K] of the objects
        checked against the scene; pairs [P, 2]: object index pairs checked for self-collision;
        scene: the obstacles [O]; ``chunk`` configurations per tensor pass."""
        if chunk < 1:
            raise InputError(f"sphere checker chunk {chunk}: expected >= 1")
        self.device = torch.device(device)
        self.chunk = chunk
        self.counts = np.array([len(s.radii) for s in spheres], dtype=np.int64)
        """Spheres per object [M]."""
        s_max = int(self.counts.max()) if len(spheres) else 1
        c = np.zeros((len(spheres), s_max, 3))
        r = np.zeros((len(spheres), s_max))
        for m, s in enumerate(spheres):  # pad with copies of the first sphere (min unchanged)
            pad = np.r_[np.arange(len(s.radii)), np.zeros(s_max - len(s.radii), dtype=np.int64)]
            c[m], r[m] = s.centers[pad], s.radii[pad]
        t = {"dtype": DTYPE, "device": self.device}
        self._c, self._r = torch.as_tensor(c, **t), torch.as_tensor(r, **t)
        self.moving = np.asarray(moving, dtype=np.int64).reshape(-1)
        self.pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        self._moving = torch.as_tensor(self.moving, device=self.device)
        self._pi = torch.as_tensor(self.pairs[:, 0], device=self.device)
        self._pj = torch.as_tensor(self.pairs[:, 1], device=self.device)
        for ob in scene:
            if ob.shape not in ("box", "sphere", "cylinder"):
                raise InputError(f"scene primitive {ob.shape!r}: expected box, sphere or "
                                 f"cylinder")
        self.n_obstacles = len(scene)
        poses = np.array([ob.pose for ob in scene]).reshape(-1, 4, 4)
        rot = poses[:, :3, :3]  # a world point p in frame o: p @ R_o − t_o @ R_o
        self._rot = torch.as_tensor(rot, **t)  # [O, 3, 3]
        self._offset = torch.as_tensor(np.einsum("oj,oji->oi", poses[:, :3, 3], rot), **t)
        size = np.zeros((len(scene), 3))  # box: half sizes; sphere: (r, ·, ·); cylinder: (r, l/2)
        code = np.zeros(len(scene), dtype=np.int64)  # 0 box, 1 sphere, 2 cylinder
        for o, ob in enumerate(scene):
            code[o] = ("box", "sphere", "cylinder").index(ob.shape)
            size[o] = (0.5 * np.asarray(ob.params) if ob.shape == "box" else
                       (ob.params[0], 0.0, 0.0) if ob.shape == "sphere" else
                       (ob.params[0], 0.5 * ob.params[1], 0.0))
        self._size = torch.as_tensor(size, **t)
        self._kind = torch.as_tensor(code, device=self.device)
        self._kinds = frozenset(code.tolist())  # the kinds the scene holds

    def gaps(self, poses: np.ndarray | torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Lower bounds of the distance (m, negative when spheres overlap) of every self pair,
        [N, P], and of every moving object to every obstacle, [N, K, O], from object poses
        [N, M, 4, 4] (numpy or a tensor); tensors on ``device``."""
        poses = torch.as_tensor(poses, dtype=DTYPE, device=self.device)
        if poses.ndim != 4 or poses.shape[1:] != (len(self._c), 4, 4):
            raise InputError(f"object poses: expected shape [N, {len(self._c)}, 4, 4], got "
                             f"{list(poses.shape)}")
        parts = [self._gaps(poses[s:s + self.chunk]) for s in range(0, len(poses), self.chunk)]
        if not parts:
            return (torch.zeros((0, len(self.pairs)), dtype=DTYPE, device=self.device),
                    torch.zeros((0, len(self.moving), self.n_obstacles), dtype=DTYPE,
                                device=self.device))
        return torch.cat([p for p, _ in parts]), torch.cat([o for _, o in parts])

    def lower_bounds(self, poses: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Every checked pair's lower bound, clamped at 0, [N, P + K·O]: the self pairs, then
        each moving object against each obstacle (``RobotCollision.checked_pairs`` order)."""
        self_gap, scene_gap = self.gaps(poses)
        return torch.cat([self_gap, scene_gap.reshape(len(scene_gap), -1)], 1).clamp_min(0.0)

    def pair_gaps(self, poses: np.ndarray | torch.Tensor, config: np.ndarray, first: np.ndarray,
                  other: np.ndarray) -> torch.Tensor:
        """The lower bound (m, negative when spheres overlap) of robot object ``first[i]``
        against object ``other[i]`` (>= 0) or obstacle ``~other[i]`` (< 0), both placed at
        configuration ``config[i]`` of the object poses [N, M, 4, 4]; [I] on ``device``. The
        sparse form of ``gaps``, for the few pairs a coarser test left undecided: a few
        batched products per call (the sphere centres placed, and moved into the obstacle
        frames, by one ``baddbmm`` each), since such calls are small and pay per operation."""
        poses = torch.as_tensor(poses, dtype=DTYPE, device=self.device)
        cfg = torch.as_tensor(np.asarray(config, dtype=np.int64), device=self.device)
        a = torch.as_tensor(np.asarray(first, dtype=np.int64), device=self.device)
        b = torch.as_tensor(np.asarray(other, dtype=np.int64), device=self.device)
        out = torch.empty(len(cfg), dtype=DTYPE, device=self.device)
        if not len(cfg):
            return out
        xa = self._place(poses[cfg, a], a)  # [I, S, 3]
        is_self = b >= 0
        n_self = int(is_self.sum())
        if n_self:
            e = is_self.nonzero()[:, 0] if n_self < len(cfg) else slice(None)
            j = b[e]
            xb = self._place(poses[cfg[e], j], j)
            gap = torch.cdist(xa[e], xb, compute_mode="donot_use_mm_for_euclid_dist")
            gap -= self._r[a[e]][:, :, None] + self._r[j][:, None, :]
            out[e] = gap.flatten(1).amin(dim=1)
        if n_self < len(cfg):
            e = (~is_self).nonzero()[:, 0] if n_self else slice(None)
            o = ~b[e]
            local = torch.baddbmm(self._offset[o][:, None, :], xa[e], self._rot[o], alpha=1.0,
                                  beta=-1.0)  # [E, S, 3] in the obstacle frames
            out[e] = (self._signed_distance(local, o) - self._r[a[e]]).amin(dim=1)
        return out

    def _signed_distance(self, local: torch.Tensor, o: torch.Tensor) -> torch.Tensor:
        """Signed distance [E, S] of points ``local`` [E, S, 3] (each in its obstacle's frame)
        to obstacle ``o[e]``'s solid; only the kinds the scene holds are computed."""
        size = self._size[o][:, None, :]  # box: half sizes; sphere: (r, ·, ·); cylinder: (r, l/2)
        sd = {}
        if 0 in self._kinds:
            q = local.abs() - size
            sd[0] = q.clamp_min(0).square().sum(2).sqrt() + q.amax(2).clamp_max(0)
        if 1 in self._kinds:
            sd[1] = local.square().sum(2).sqrt() - size[..., 0]
        if 2 in self._kinds:
            qr = local[..., :2].square().sum(2).sqrt() - size[..., 0]
            qa = local[..., 2].abs() - size[..., 1]
            sd[2] = torch.stack([qr, qa], 2).clamp_min(0).square().sum(2).sqrt() \
                + torch.maximum(qr, qa).clamp_max(0)
        if len(sd) == 1:
            return next(iter(sd.values()))
        kind = self._kind[o][:, None]
        out = sd.pop(max(sd))
        for k, v in sd.items():
            out = torch.where(kind == k, v, out)
        return out

    def _place(self, pose: torch.Tensor, obj: torch.Tensor) -> torch.Tensor:
        """World centres [I, S, 3] of the spheres of objects ``obj`` [I] at poses [I, 4, 4]."""
        return torch.baddbmm(pose[:, None, :3, 3], self._c[obj], pose[:, :3, :3].transpose(1, 2))

    def _gaps(self, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``gaps`` of one chunk: the spheres placed (``_place``) and measured as ``pair_gaps``
        measures them (``cdist``, ``_signed_distance``), for every pair of every configuration."""
        n, m = poses.shape[:2]
        objects = torch.arange(m, device=self.device).repeat(n)
        world = self._place(poses.reshape(n * m, 4, 4), objects).reshape(n, m, -1, 3)
        if len(self.pairs):
            pi, pj = self._pi, self._pj
            gap = torch.cdist(world[:, pi], world[:, pj],
                              compute_mode="donot_use_mm_for_euclid_dist")  # [N, P, S, S]
            gap -= self._r[pi][:, :, None] + self._r[pj][:, None, :]
            self_gap = gap.flatten(2).amin(dim=2)
        else:
            self_gap = world.new_zeros((n, 0))
        k, n_obs = len(self.moving), self.n_obstacles
        if not (k and n_obs):
            return self_gap, world.new_zeros((n, k, n_obs))
        # every moving object's spheres in every obstacle's frame: p @ R_o − t_o @ R_o
        local = torch.einsum("nksi,oij->nkosj", world[:, self._moving], self._rot) \
            - self._offset[:, None, :]  # [N, K, O, S, 3]
        s_max = local.shape[3]
        o = torch.arange(n_obs, device=self.device).repeat(n * k)
        sd = self._signed_distance(local.reshape(-1, s_max, 3), o).reshape(n, k, n_obs, s_max)
        return self_gap, (sd - self._r[self._moving][None, :, None, :]).amin(dim=3)
