"""Batched, differentiable forward kinematics of a URDF joint tree, in torch.

Every link's frame is computed once, from its parent's, so the end effector and every collision
point on every link share the kinematics (the task map is a DAG, as RMP² wants).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn

from sb3_rmp2.robots.urdf import URDFTree

__all__ = ["KinematicTree", "rotation_about_axis", "rpy_matrix"]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> torch.Tensor:
    """URDF's fixed-axis roll-pitch-yaw rotation ``Rz(yaw) Ry(pitch) Rx(roll)``, ``(3, 3)`` float64."""
    r, p, y = (torch.tensor(angle, dtype=torch.float64) for angle in (roll, pitch, yaw))
    one, zero = torch.ones((), dtype=torch.float64), torch.zeros((), dtype=torch.float64)
    rx = torch.stack([one, zero, zero, zero, r.cos(), -r.sin(), zero, r.sin(), r.cos()]).view(3, 3)
    ry = torch.stack([p.cos(), zero, p.sin(), zero, one, zero, -p.sin(), zero, p.cos()]).view(3, 3)
    rz = torch.stack([y.cos(), -y.sin(), zero, y.sin(), y.cos(), zero, zero, zero, one]).view(3, 3)
    return rz @ ry @ rx


def rotation_about_axis(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: rotations by ``angle (B,)`` about the unit ``axis (3,)``, ``(B, 3, 3)``."""
    x, y, z = axis
    zero = torch.zeros((), dtype=axis.dtype, device=axis.device)
    cross = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero]).view(3, 3)  # K v = axis x v
    sine, cosine = angle.sin()[:, None, None], angle.cos()[:, None, None]
    eye = torch.eye(3, dtype=axis.dtype, device=axis.device)
    return eye + sine * cross + (1 - cosine) * (cross @ cross)


class KinematicTree(nn.Module):
    """``q (B, n) -> positions (B, L, 3), rotations (B, L, 3, 3)`` of every link of a URDF tree.

    :param tree: from :func:`sb3_rmp2.robots.urdf.read_urdf`.
    :param actuated: the movable joints that ``q`` drives, in ``q``'s order.
    :param held: positions of the other movable joints (default 0), e.g. the Panda's fingers.
    Links are in :attr:`URDFTree.links` order (the root first, at the identity); :meth:`link_index`
    finds one by name. The base is the root link's frame.
    """

    def __init__(self, tree: URDFTree, actuated: Sequence[str], held: Mapping[str, float] | None = None) -> None:
        super().__init__()
        held = dict(held or {})
        movable = [joint.name for joint in tree.joints if joint.movable]
        for name in [*actuated, *held]:
            if name not in movable:
                raise ValueError(f"{name!r} is not a movable joint of {tree.name!r}; movable joints: {movable}")
        if set(actuated) & set(held):
            raise ValueError(f"joints {sorted(set(actuated) & set(held))} are both actuated and held")
        self.tree = tree
        self.actuated = tuple(actuated)
        self.links = tree.links
        parent_index = {tree.root: 0}
        parents, sources, offsets = [], [], []
        for index, joint in enumerate(tree.joints, start=1):
            parents.append(parent_index[joint.parent])
            parent_index[joint.child] = index
            # Where the joint's coordinate comes from: q[:, k], or a held constant.
            sources.append(self.actuated.index(joint.name) if joint.name in self.actuated else -1)
            offsets.append(held.get(joint.name, 0.0))
        self.parents = tuple(parents)
        self.sources = tuple(sources)
        self.offsets = tuple(offsets)
        self.types = tuple(joint.type for joint in tree.joints)
        # Float64 buffers: the kinematics run in the dtype of q (float64 in RMPGraph's solve).
        self.register_buffer("origin_rotations", torch.stack([rpy_matrix(*j.rpy) for j in tree.joints]), persistent=False)
        self.register_buffer(
            "origin_translations", torch.tensor([j.xyz for j in tree.joints], dtype=torch.float64), persistent=False
        )
        axes = torch.tensor([j.axis for j in tree.joints], dtype=torch.float64)
        norms = axes.norm(dim=1, keepdim=True)
        self.register_buffer("axes", torch.where(norms > 0, axes / norms.clamp(min=1e-300), axes), persistent=False)
        actuated_joints = [tree.joint(name) for name in self.actuated]
        self.register_buffer("lower", torch.tensor([j.lower for j in actuated_joints], dtype=torch.float64), persistent=False)
        self.register_buffer("upper", torch.tensor([j.upper for j in actuated_joints], dtype=torch.float64), persistent=False)
        self.register_buffer(
            "max_velocity", torch.tensor([j.velocity for j in actuated_joints], dtype=torch.float64), persistent=False
        )

    def link_index(self, name: str) -> int:
        if name not in self.links:
            raise KeyError(f"{self.tree.name!r} has no link {name!r}; links: {list(self.links)}")
        return self.links.index(name)

    def forward(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if q.dim() != 2 or q.shape[1] != len(self.actuated):
            raise ValueError(f"q must have shape (B, {len(self.actuated)}), got {tuple(q.shape)}")
        batch, dtype = q.shape[0], q.dtype
        eye = torch.eye(3, dtype=dtype, device=q.device).expand(batch, 3, 3)
        positions = [torch.zeros(batch, 3, dtype=dtype, device=q.device)]
        rotations = [eye]
        origin_rotations = self.origin_rotations.to(dtype)
        origin_translations = self.origin_translations.to(dtype)
        axes = self.axes.to(dtype)
        joints = zip(self.parents, self.sources, self.offsets, self.types, strict=True)
        for index, (parent, source, offset, kind) in enumerate(joints):
            parent_position, parent_rotation = positions[parent], rotations[parent]
            position = parent_position + parent_rotation @ origin_translations[index]
            rotation = parent_rotation @ origin_rotations[index]
            if kind != "fixed":
                coordinate = q[:, source] if source >= 0 else torch.full((batch,), offset, dtype=dtype, device=q.device)
                if kind == "prismatic":
                    position = position + (rotation @ axes[index]) * coordinate[:, None]
                else:
                    rotation = rotation @ rotation_about_axis(axes[index], coordinate)
            positions.append(position)
            rotations.append(rotation)
        return torch.stack(positions, dim=1), torch.stack(rotations, dim=1)
