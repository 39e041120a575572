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
        self._rot_t = torch.as_tensor(rot.transpose(1, 2, 0), **t)  # [3, 3, O]: R_o[j, i]
        self._rot = torch.as_tensor(rot, **t)  # [O, 3, 3]
        self._offset = torch.as_tensor(np.einsum("oj,oji->oi", poses[:, :3, 3], rot), **t)
        kinds = np.array([ob.shape for ob in scene], dtype=object)
        self._box = torch.as_tensor(np.flatnonzero(kinds == "box"), device=self.device)
        self._sphere = torch.as_tensor(np.flatnonzero(kinds == "sphere"), device=self.device)
        self._cyl = torch.as_tensor(np.flatnonzero(kinds == "cylinder"), device=self.device)
        self._half = torch.as_tensor(np.array([0.5 * np.asarray(ob.params) for ob in scene
                                               if ob.shape == "box"]).reshape(-1, 3), **t)
        self._sph_r = torch.as_tensor([ob.params[0] for ob in scene if ob.shape == "sphere"],
                                      **t)
        size = np.zeros((len(scene), 3))  # box: half sizes; sphere: (r, ·, ·); cylinder: (r, l/2)
        code = np.zeros(len(scene), dtype=np.int64)  # 0 box, 1 sphere, 2 cylinder
        for o, ob in enumerate(scene):
            code[o] = ("box", "sphere", "cylinder").index(ob.shape)
            size[o] = (0.5 * np.asarray(ob.params) if ob.shape == "box" else
                       (ob.params[0], 0.0, 0.0) if ob.shape == "sphere" else
                       (ob.params[0], 0.5 * ob.params[1], 0.0))
        self._size = torch.as_tensor(size, **t)
        self._kind = torch.as_tensor(code, device=self.device)
        self._cyl_rl = torch.as_tensor(np.array([(ob.params[0], 0.5 * ob.params[1])
                                                 for ob in scene if ob.shape == "cylinder"]
                                                ).reshape(-1, 2), **t)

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
        if len(self._box):
            q = local.abs() - size
            sd[0] = q.clamp_min(0).square().sum(2).sqrt() + q.amax(2).clamp_max(0)
        if len(self._sphere):
            sd[1] = local.square().sum(2).sqrt() - size[..., 0]
        if len(self._cyl):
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
        # coordinates kept apart ([N, M, S] each): reductions over a trailing axis of 3 are slow
        n = len(poses)
        c = self._c
        x, y, z = (poses[:, :, i, 0, None] * c[:, :, 0] + poses[:, :, i, 1, None] * c[:, :, 1]
                   + poses[:, :, i, 2, None] * c[:, :, 2] + poses[:, :, i, 3, None]
                   for i in range(3))
        if len(self.pairs):
            pi, pj = self._pi, self._pj
            d2 = sum((u[:, pi, :, None] - u[:, pj, None, :]) ** 2 for u in (x, y, z))
            reach = self._r[pi][:, :, None] + self._r[pj][:, None, :]  # [P, S, S]
            self_gap = (d2.sqrt() - reach).flatten(2).amin(dim=2)
        else:
            self_gap = x.new_zeros((n, 0))
        k, n_obs = len(self.moving), self.n_obstacles
        if not (k and n_obs):
            return self_gap, x.new_zeros((n, k, n_obs))
        mv = self._moving
        radius = self._r[mv][None, :, :, None]  # [1, K, S, 1]
        gaps, cols = [], []
        for kind, idx in (("box", self._box), ("sphere", self._sphere), ("cylinder", self._cyl)):
            if not len(idx):
                continue
            rot, off = self._rot_t[:, :, idx], self._offset[idx]  # [3, 3, O_k], [O_k, 3]
            wx, wy, wz = x[:, mv, :, None], y[:, mv, :, None], z[:, mv, :, None]
            lx, ly, lz = (wx * rot[0, i] + wy * rot[1, i] + wz * rot[2, i] - off[:, i]
                          for i in range(3))  # [N, K, S, O_k] in the obstacle frames
            if kind == "box":
                h = self._half
                qx, qy, qz = lx.abs() - h[:, 0], ly.abs() - h[:, 1], lz.abs() - h[:, 2]
                out = (qx.clamp_min(0) ** 2 + qy.clamp_min(0) ** 2 + qz.clamp_min(0) ** 2).sqrt()
                sd = out + torch.maximum(torch.maximum(qx, qy), qz).clamp_max(0)
            elif kind == "sphere":
                sd = (lx ** 2 + ly ** 2 + lz ** 2).sqrt() - self._sph_r
            else:
                qr = (lx ** 2 + ly ** 2).sqrt() - self._cyl_rl[:, 0]
                qa = lz.abs() - self._cyl_rl[:, 1]
                sd = (qr.clamp_min(0) ** 2 + qa.clamp_min(0) ** 2).sqrt() \
                    + torch.maximum(qr, qa).clamp_max(0)
            gaps.append((sd - radius).amin(dim=2))
            cols.append(idx)
        order = torch.argsort(torch.cat(cols))
        return self_gap, torch.cat(gaps, dim=2)[:, :, order]
