"""Batched forward kinematics and point Jacobians with pytorch-kinematics, in float64."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytorch_kinematics as pk
import torch
from pytorch_kinematics.urdf_parser_py.xml_reflection import core as _urdf_xml

from cspace_geodesic.core.errors import InputError, as_points

DTYPE = torch.float64


class Kinematics:
    """Link poses and Jacobians of an arm as functions of its active joints.

    Joints that are not active are held at ``fixed`` values (others at 0).
    """

    def __init__(self, urdf: Path, active: tuple[str, ...], fixed: dict[str, float]) -> None:
        report, _urdf_xml.on_error = _urdf_xml.on_error, lambda message: None  # no chatter
        try:  # about attributes it ignores, e.g. the Panda's <dynamics D= K=>
            self.chain = pk.build_chain_from_urdf(urdf.read_bytes()).to(dtype=DTYPE)
        except Exception as exc:  # the URDF parser raises several types
            raise InputError(f"{urdf}: pytorch-kinematics cannot read it ({exc})") from None
        finally:
            _urdf_xml.on_error = report
        names = self.chain.get_joint_parameter_names()
        for j in (*active, *fixed):
            if j not in names:
                raise InputError(f"{urdf}: unknown joint {j!r}; movable joints are {names}")
        self.urdf = urdf
        self.joint_names = tuple(names)
        """All movable joints of the chain, in its order."""
        self.active = tuple(active)
        self._active_idx = torch.tensor([names.index(j) for j in active])
        self._template = torch.zeros(len(names), dtype=DTYPE)
        for j, v in fixed.items():
            self._template[names.index(j)] = v
        self._serial: dict[str, tuple[pk.SerialChain, torch.Tensor, torch.Tensor]] = {}
        self._frames: dict[tuple[str, ...], list[int]] = {}  # frame indices of link lists

    @property
    def dof(self) -> int:
        """Number of active joints."""
        return len(self.active)

    def full_joints(self, q: np.ndarray) -> torch.Tensor:
        """All chain joint values [N, n_chain] from active values q [N, dof]."""
        q = torch.as_tensor(as_points(q, self.dof, "configurations"), dtype=DTYPE)
        th = self._template.expand(len(q), -1).clone()
        th[:, self._active_idx] = q
        return th

    def frame_index(self, link: str) -> int:
        """Index of a link's frame in the tensor of ``link_poses``."""
        try:
            return int(self.chain.get_frame_indices(link)[0])
        except (KeyError, ValueError, IndexError):
            raise InputError(f"{self.urdf}: unknown link {link!r}") from None

    def link_poses(self, q: np.ndarray, links: list[str] | None = None) -> np.ndarray:
        """World poses of links, [N, L, 4, 4] (all frames in chain order when links is None)."""
        with torch.inference_mode():  # no autograd bookkeeping (~15 % of a small FK call)
            all_t = self.chain.forward_kinematics_tensor(self.full_joints(q))  # [F, N, 4, 4]
        if links is not None:
            key = tuple(links)
            if key not in self._frames:
                self._frames[key] = [self.frame_index(k) for k in links]
            all_t = all_t[self._frames[key]]
        return all_t.permute(1, 0, 2, 3).numpy()

    def point_jacobian(self, q: np.ndarray, link: str, points: np.ndarray) -> np.ndarray:
        """Jacobian d p / d q of points fixed on ``link`` (given in the link frame).

        q: [N, dof], points: [N, 3] -> [N, 3, dof] (world-frame linear velocity per joint).
        """
        q = as_points(q, self.dof, "configurations")
        points = as_points(points, 3, "points")
        chain, cols, active_pos = self._serial_chain(link)
        th = self.full_joints(q)[:, cols]
        with torch.inference_mode():  # no autograd bookkeeping (~15 % of a small FK call)
            jac = chain.jacobian(th, locations=torch.as_tensor(points, dtype=DTYPE))
        out = np.zeros((len(q), 3, self.dof))
        keep = active_pos >= 0
        out[:, :, active_pos[keep].numpy()] = jac[:, :3, keep.numpy()].numpy()
        return out

    def _serial_chain(self, link: str) -> tuple[pk.SerialChain, torch.Tensor, torch.Tensor]:
        if link not in self._serial:
            self.frame_index(link)
            chain = pk.SerialChain(self.chain, link, dtype=DTYPE).to(dtype=DTYPE)
            names = chain.get_joint_parameter_names()
            cols = torch.tensor([self.joint_names.index(j) for j in names], dtype=torch.long)
            active_pos = torch.tensor([self.active.index(j) if j in self.active else -1
                                       for j in names], dtype=torch.long)
            self._serial[link] = (chain, cols, active_pos)
        return self._serial[link]
