"""A planar 3-link arm whose task map is a DAG, written twice: as plain torch code for rmp2 and
as an explicit RMP-tree (with a meta node for the shared kinematics) for message-passing RMPflow."""

from __future__ import annotations

import torch
from torch import nn

from sb3_rmp2 import CollisionBarrier, Damping, GoalAttractor, LearnedGoalRMP, RMPNode
from sb3_rmp2.rmp.taskmaps import distance_to_circles
from sb3_rmp2.robots.planar_arm import planar_arm_joint_positions, planar_arm_link_points

N_LINKS = 3
FRACTIONS = (0.5, 1.0)


class ArmProblem(nn.Module):
    """Leaves: end-effector goal, barriers of 6 control points x 2 obstacles, a self-distance
    between link 1 and link 3 (a leaf fed by two links), a learned RMP at the elbow, joint damping."""

    def __init__(self, dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        self.link_lengths = nn.Parameter(torch.tensor([0.6, 0.5, 0.4], dtype=dtype))
        self.fractions = torch.tensor(FRACTIONS, dtype=dtype)
        self.goal = torch.tensor([[0.3, 0.9]], dtype=dtype)
        self.centers = torch.tensor([[[1.45, -0.1], [-0.6, 1.0]]], dtype=dtype)
        self.radii = torch.tensor([[0.15, 0.2]], dtype=dtype)
        self.attractor = GoalAttractor()
        self.barrier = CollisionBarrier()
        self.self_barrier = CollisionBarrier(epsilon=0.5)
        self.learned = LearnedGoalRMP(dim=2, context_dim=0).to(dtype)
        self.damping = Damping(mass=0.05)

    # --- the DAG task map, as plain code -------------------------------------------------------
    def task_map(self, q: torch.Tensor) -> list[torch.Tensor]:
        batch = q.shape[0]
        joints = planar_arm_joint_positions(q, self.link_lengths)
        points = planar_arm_link_points(joints, self.fractions)
        distances = distance_to_circles(points, self.centers.expand(batch, -1, -1), self.radii.expand(batch, -1))
        self_distance = ((points[:, 1] - points[:, 5]) ** 2).sum(dim=1, keepdim=True).sqrt() - 0.1
        return [joints[:, -1] - self.goal, distances.reshape(batch, -1), self_distance, joints[:, 1], q]

    def leaf_rmps(self) -> list:
        return [self.attractor, self.barrier, self.self_barrier, self.learned, self.damping]

    # --- the same policy as an RMP-tree --------------------------------------------------------
    def tree(self, batch: int) -> RMPNode:
        lengths = self.link_lengths.detach()
        centers = self.centers.expand(batch, -1, -1)
        radii = self.radii.expand(batch, -1)
        root = RMPNode("q")
        # Meta node: all joint positions stacked, shared by every leaf below it.
        joints = root.add_child("joints", lambda q: planar_arm_joint_positions(q, lengths).reshape(q.shape[0], -1))
        unstack = lambda flat: flat.reshape(flat.shape[0], -1, 2)  # noqa: E731
        joints.add_child("end_effector", lambda flat: unstack(flat)[:, -1] - self.goal, self.attractor)
        points = joints.add_child(
            "points", lambda flat: planar_arm_link_points(unstack(flat), self.fractions).reshape(flat.shape[0], -1)
        )
        points.add_child(
            "obstacles",
            lambda flat: distance_to_circles(unstack(flat), centers, radii).reshape(flat.shape[0], -1),
            self.barrier,
        )
        points.add_child(
            "self",
            lambda flat: ((unstack(flat)[:, 1] - unstack(flat)[:, 5]) ** 2).sum(1, keepdim=True).sqrt() - 0.1,
            self.self_barrier,
        )
        joints.add_child("elbow", lambda flat: unstack(flat)[:, 1], self.learned)
        root.add_child("joint_space", lambda q: q, self.damping)
        return root


def arm_state(batch: int, dtype: torch.dtype = torch.float64, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    q = (torch.rand(batch, N_LINKS, generator=generator, dtype=dtype) - 0.5) * 1.0 + torch.tensor([0.3, 0.6, 0.4])
    qd = torch.randn(batch, N_LINKS, generator=generator, dtype=dtype)
    return q.to(dtype), qd
