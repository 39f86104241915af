"""Batched, differentiable forward kinematics of a URDF joint tree, in torch.

Every link's frame is computed once, from its parent's, so the end effector and every collision
point on every link share the kinematics (the task map is a DAG, as RMP² wants).

Why the kinematics are laid out as they are (issue 30): the RMP² solve differentiates the task map
to second order, and on one sample every torch op costs the same few microseconds whatever its
size, so the solve's time is the number of ops in the map times the passes over it. Fixed joints
and held joints (the Panda's fingers) are therefore folded into constant transforms at
construction, the actuated joints' motions are computed for all joints in one batched op, and the
only sequential part left is one 4 x 4 product per actuated joint. The Panda's map went from ~300
ops (a loop over its 12 URDF joints with a Rodrigues formula each) to ~30.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from torch import nn

from sb3_rmp2.rmp.taskmaps import fusable_matmul, traced_constant
from sb3_rmp2.robots.urdf import URDFTree

__all__ = ["AttachedPoints", "KinematicTree", "rotation_about_axis", "rpy_matrix"]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> torch.Tensor:
    """URDF's fixed-axis roll-pitch-yaw rotation ``Rz(yaw) Ry(pitch) Rx(roll)``, ``(3, 3)`` float64."""
    r, p, y = (torch.tensor(angle, dtype=torch.float64) for angle in (roll, pitch, yaw))
    one, zero = torch.ones((), dtype=torch.float64), torch.zeros((), dtype=torch.float64)
    rx = torch.stack([one, zero, zero, zero, r.cos(), -r.sin(), zero, r.sin(), r.cos()]).view(3, 3)
    ry = torch.stack([p.cos(), zero, p.sin(), zero, one, zero, -p.sin(), zero, p.cos()]).view(3, 3)
    rz = torch.stack([y.cos(), -y.sin(), zero, y.sin(), y.cos(), zero, zero, zero, one]).view(3, 3)
    return rz @ ry @ rx


def cross_matrix(axis: torch.Tensor) -> torch.Tensor:
    """``K (..., 3, 3)`` with ``K v = axis x v`` for axes ``(..., 3)``."""
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).unflatten(-1, (3, 3))


def rotation_about_axis(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula: rotations by ``angle (B,)`` about the unit ``axis (3,)``, ``(B, 3, 3)``."""
    cross = cross_matrix(axis)
    sine, cosine = angle.sin()[:, None, None], angle.cos()[:, None, None]
    eye = torch.eye(3, dtype=axis.dtype, device=axis.device)
    return eye + sine * cross + (1 - cosine) * (cross @ cross)


def _motion(kind: str, axis: np.ndarray, coordinate: float) -> np.ndarray:
    """The constant 4 x 4 motion of a joint held at ``coordinate``."""
    motion = np.eye(4)
    if kind == "prismatic":
        motion[:3, 3] = axis * coordinate
    elif kind != "fixed":
        motion[:3, :3] = rotation_about_axis(torch.as_tensor(axis), torch.tensor([coordinate], dtype=torch.float64))[0].numpy()
    return motion


def _origin(joint) -> np.ndarray:
    return np.asarray(joint.origin, dtype=np.float64)


class KinematicTree(nn.Module):
    """``q (B, n) -> positions (B, L, 3), rotations (B, L, 3, 3)`` of every link of a URDF tree.

    :param tree: from :func:`sb3_rmp2.robots.urdf.read_urdf`.
    :param actuated: the movable joints that ``q`` drives, in ``q``'s order.
    :param held: positions of the other movable joints (default 0), e.g. the Panda's fingers.
    A mimic joint follows its joint: ``multiplier * q_joint + offset``, driven by ``q`` where that
    joint is actuated, held where it is held (unless held itself).
    Links are in :attr:`URDFTree.links` order (the root first, at the identity); :meth:`link_index`
    finds one by name. The base is the root link's frame.

    Inside, each link hangs at a constant transform from an *anchor*: the base (anchor 0) or the
    child frame of an actuated joint (anchor ``k + 1`` for the ``k``-th actuated joint in tree
    order). :meth:`anchor_frames` computes the anchors, :class:`AttachedPoints` places points fixed
    on links from them.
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
        if len(set(actuated)) != len(actuated):
            raise ValueError(f"actuated joints must be distinct, got {list(actuated)}")
        self.tree = tree
        self.actuated = tuple(actuated)
        self.links = tree.links
        # Each link: (anchor, constant 4 x 4 transform from the anchor's frame).
        placement = {tree.root: (0, np.eye(4))}
        anchor_parents, pre_motions, axes, kinds, columns, multipliers, offsets = [], [], [], [], [], [], []
        for joint in tree.joints:
            parent_anchor, parent_offset = placement[joint.parent]
            before_motion = parent_offset @ _origin(joint)
            axis = np.asarray(joint.axis, dtype=np.float64)
            axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else axis
            driver, multiplier, offset = joint.name, 1.0, 0.0
            if joint.mimic is not None and joint.name not in held and joint.name not in self.actuated:
                driver, multiplier, offset = joint.mimic
            if joint.movable and driver in self.actuated:
                anchor_parents.append(parent_anchor)
                pre_motions.append(before_motion)
                axes.append(axis)
                kinds.append(joint.type)
                columns.append(self.actuated.index(driver))
                multipliers.append(multiplier)
                offsets.append(offset)
                placement[joint.child] = (len(anchor_parents), np.eye(4))
            else:
                coordinate = multiplier * held.get(driver, 0.0) + offset
                placement[joint.child] = (parent_anchor, before_motion @ _motion(joint.type, axis, coordinate))
        self.anchor_parents = tuple(anchor_parents)
        self.link_anchors = tuple(placement[link][0] for link in self.links)
        self.register_buffer("columns", torch.tensor(columns, dtype=torch.long), persistent=False)
        self.identity_columns = columns == list(range(len(self.actuated)))
        self.mimics = any(m != 1.0 for m in multipliers) or any(o != 0.0 for o in offsets)
        self.register_buffer("multipliers", torch.tensor(multipliers, dtype=torch.float64), persistent=False)
        self.register_buffer("mimic_offsets", torch.tensor(offsets, dtype=torch.float64), persistent=False)
        pre = torch.as_tensor(np.stack(pre_motions)) if pre_motions else torch.zeros(0, 4, 4, dtype=torch.float64)
        axes_tensor = torch.as_tensor(np.stack(axes)) if axes else torch.zeros(0, 3, dtype=torch.float64)
        revolute = torch.tensor([kind != "prismatic" for kind in kinds], dtype=torch.float64)
        cross = cross_matrix(axes_tensor) * revolute[:, None, None]  # prismatic joints do not rotate
        # The motion's rotation is I + sin K + (1 - cos) K^2; premultiplied by the pre-motion
        # rotation P: P + sin (P K) + (1 - cos) (P K^2), three constants per joint, (n, 3, 3, 3).
        rotation = pre[:, :3, :3]
        self.register_buffer(
            "rotation_terms", torch.stack((rotation, rotation @ cross, rotation @ cross @ cross), dim=1), persistent=False
        )
        self.register_buffer("pre_translations", pre[:, :3, 3].clone(), persistent=False)
        slides = (pre[:, :3, :3] @ axes_tensor.unsqueeze(-1)).squeeze(-1) * (1 - revolute)[:, None]
        self.has_prismatic = bool((revolute == 0).any())
        self.register_buffer("slide_directions", slides, persistent=False)
        self.register_buffer(
            "link_offsets", torch.as_tensor(np.stack([placement[link][1] for link in self.links])), persistent=False
        )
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

    def anchor_frames(self, q: torch.Tensor) -> torch.Tensor:
        """``q (B, n) -> (B, n + 1, 4, 4)``: the homogeneous transforms of the base and of every
        actuated joint's child frame (tree order)."""
        if q.dim() != 2 or q.shape[1] != len(self.actuated):
            raise ValueError(f"q must have shape (B, {len(self.actuated)}), got {tuple(q.shape)}")
        dtype = q.dtype
        coordinates = q if self.identity_columns else q[:, self.columns]  # (B, n'), tree order (mimics repeat a column)
        if self.mimics:
            coordinates = coordinates * self.multipliers.to(dtype) + self.mimic_offsets.to(dtype)
        # The rotation of each joint's child frame in its parent anchor's frame, (B, n, 3, 3):
        # P + sin(q) (P K) + (1 - cos(q)) (P K^2), as one contraction with the constants.
        weights = torch.stack((torch.ones_like(coordinates), coordinates.sin(), 1 - coordinates.cos()), dim=-1)
        terms = traced_constant(self.rotation_terms.to(dtype), q)  # (n, 3, 3, 3)
        rotations = fusable_matmul(weights.unsqueeze(-2), terms.flatten(-2)).unflatten(-1, (3, 3)).squeeze(-3)
        translations = self.pre_translations.to(dtype).expand(q.shape[0], -1, -1)  # (B, n, 3)
        if self.has_prismatic:
            translations = translations + self.slide_directions.to(dtype) * coordinates[..., None]
        local = torch.cat((rotations, translations.unsqueeze(-1)), dim=-1)  # (B, n, 3, 4)
        bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=dtype, device=q.device).expand(q.shape[0], local.shape[1], 1, 4)
        local = torch.cat((local, bottom), dim=-2)  # (B, n, 4, 4) homogeneous: one product per joint below
        frames = [torch.eye(4, dtype=dtype, device=q.device).expand(q.shape[0], 4, 4)]
        for index, parent in enumerate(self.anchor_parents):
            frames.append(local[:, index] if parent == 0 else fusable_matmul(frames[parent], local[:, index]))
        return torch.stack(frames, dim=1)

    def forward(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        frames = self.anchor_frames(q)[:, list(self.link_anchors), :3]  # (B, L, 3, 4)
        links = frames @ self.link_offsets.to(q.dtype)  # (B, L, 3, 4)
        return links[..., 3], links[..., :3]


class AttachedPoints(nn.Module):
    """Points fixed on links of a :class:`KinematicTree`: ``anchor frames (B, n + 1, 4, 4) -> (B, P, 3)``.

    :param kinematics: the tree.
    :param links: the link of each point, ``P`` names.
    :param offsets: each point in its link's frame, ``(P, 3)``.
    """

    def __init__(self, kinematics: KinematicTree, links: Sequence[str], offsets: torch.Tensor) -> None:
        super().__init__()
        offsets = torch.as_tensor(offsets, dtype=torch.float64)
        if offsets.shape != (len(links), 3):
            raise ValueError(f"offsets must have shape ({len(links)}, 3), one point per link name, got {tuple(offsets.shape)}")
        indices = [kinematics.link_index(link) for link in links]
        self.anchors = tuple(kinematics.link_anchors[index] for index in indices)
        homogeneous = torch.cat((offsets, torch.ones(len(links), 1, dtype=torch.float64)), dim=1)
        in_anchor = (kinematics.link_offsets[indices] @ homogeneous.unsqueeze(-1)).squeeze(-1)  # (P, 4)
        self.register_buffer("in_anchor", in_anchor, persistent=False)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        offsets = traced_constant(self.in_anchor.to(frames.dtype), frames)  # (P, 4)
        return fusable_matmul(frames[:, list(self.anchors), :3], offsets.unsqueeze(-1)).squeeze(-1)
