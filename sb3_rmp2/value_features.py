"""Inputs of the value function (critic) that make the return easy to fit.

The return of a reaching episode is mostly a function of where the robot is relative to its goal
and to its obstacles; the raw observation gives absolute positions, from which a tanh MLP has to
learn differences and norms. :class:`RelativeValueFeatures` hands it those directly. The actor
(the RMP² graph) is untouched: these features only change the value fit and through it the
advantage estimates (docs/learning.md, section 3: the fit and the return improved, the measured
gradient signal-to-noise did not change).
"""

from __future__ import annotations

import torch
from torch import nn

from sb3_rmp2.envs.spec import PointReachSpec, ReachingSpec

__all__ = ["VALUE_FEATURES", "RelativeValueFeatures", "value_features_module"]

VALUE_FEATURES = ("observation", "relative")
"""What the critic reads: the raw observation, or :class:`RelativeValueFeatures`."""


class RelativeValueFeatures(nn.Module):
    """Goal- and obstacle-relative features of a point robot's observation.

    Per sample: ``e = x - g`` (w), ``|e|``, ``xd`` (w), the speed towards the goal
    ``-xd . e / |e|``, and per obstacle slot ``o_k - x`` (w), the distance to its surface
    ``|o_k - x| - r_k`` and a presence flag (all zero for an empty slot).

    :param spec: the point robot's observation layout.
    """

    def __init__(self, spec: PointReachSpec) -> None:
        super().__init__()
        if not isinstance(spec, PointReachSpec):
            raise ValueError(
                f"value_features='relative' needs a point robot (PointReachSpec), got {type(spec).__name__}: "
                "an arm's goal is in the workspace, its configuration in joint space"
            )
        self.spec = spec
        w, k = spec.workspace_dim, spec.max_obstacles
        self.size = 2 * w + 2 + k * (w + 2)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """:param observation: ``(B, spec.size)``. :return: ``(B, self.size)``."""
        spec = self.spec
        position, velocity, goal = (observation[:, part] for part in (spec.configuration, spec.velocity, spec.goal))
        offset = position - goal
        distance = offset.norm(dim=1, keepdim=True)
        approach = -(velocity * offset).sum(dim=1, keepdim=True) / distance.clamp(min=1e-3)
        present = (spec.obstacle_radii(observation) > 0).to(observation.dtype).unsqueeze(-1)  # (B, K, 1)
        to_obstacle = spec.obstacle_centers(observation) - position.unsqueeze(1)  # (B, K, w)
        clearance = to_obstacle.norm(dim=-1, keepdim=True) - spec.obstacle_radii(observation).unsqueeze(-1)
        per_obstacle = torch.cat([to_obstacle * present, clearance * present, present], dim=-1).flatten(1)
        return torch.cat([offset, distance, velocity, approach, per_obstacle], dim=1)


def value_features_module(kind: str, spec: ReachingSpec | None) -> nn.Module | None:
    """The critic's input module for ``kind`` (one of :data:`VALUE_FEATURES`); None: the raw observation."""
    if kind not in VALUE_FEATURES:
        raise ValueError(f"value_features must be one of {VALUE_FEATURES}, got {kind!r}")
    if kind == "observation":
        return None
    return RelativeValueFeatures(spec)
