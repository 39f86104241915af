"""Numpy rasteriser for the reaching scenes: obstacles, goal, robot (a point and its trail, or an arm)."""

from __future__ import annotations

import numpy as np

from .planar_arm_core import ArmTasks, joint_positions, segment_distances

__all__ = ["render_arm", "render_scene"]

BACKGROUND = (255, 255, 255)
OBSTACLE = (150, 150, 160)
GOAL = (40, 170, 60)
TRAIL = (120, 160, 230)
ROBOT = (30, 70, 200)


def render_scene(
    position: np.ndarray,
    goal: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    trail: list[np.ndarray],
    view: float,
    size: int = 256,
) -> np.ndarray:
    """Draw one scene of the square ``[-view, view]^2`` as a ``(size, size, 3)`` uint8 image.

    :param position: ``(2,)``. :param goal: ``(2,)``. :param centers: ``(K, 2)``.
    :param radii: ``(K,)``, placeholders (negative) are skipped. :param trail: past positions.
    """
    pixel = 2.0 * view / size
    coordinates = (np.arange(size) + 0.5) * pixel - view
    xs, ys = np.meshgrid(coordinates, coordinates[::-1])  # image row 0 is the top (largest y)
    image = np.empty((size, size, 3), dtype=np.uint8)
    image[:] = BACKGROUND

    def disc(center: np.ndarray, radius: float, color: tuple[int, int, int]) -> None:
        image[(xs - center[0]) ** 2 + (ys - center[1]) ** 2 <= radius**2] = color

    for center, radius in zip(centers, radii, strict=True):
        if radius > 0:
            disc(center, radius, OBSTACLE)
    for point in trail:
        disc(point, 1.2 * pixel, TRAIL)
    disc(goal, 4 * pixel, GOAL)
    disc(position, 3 * pixel, ROBOT)
    return image


def render_arm(tasks: ArmTasks, index: int, link_length: float, size: int = 256) -> np.ndarray:
    """Draw arm ``index`` of :class:`sb3_rmp2.envs.planar_arm_core.ArmTasks` on the square ``[-1, 1]^2``
    around the base: obstacles, goal, the links as 3-pixel-wide segments, base and end effector."""
    view = 1.0
    links = joint_positions(tasks.q[index], link_length)
    image = render_scene(links[-1], tasks.goal[index], tasks.centers[index], tasks.radii[index], [], view, size)
    pixel = 2.0 * view / size
    coordinates = (np.arange(size) + 0.5) * pixel - view
    xs, ys = np.meshgrid(coordinates, coordinates[::-1])
    points = np.stack((xs, ys), axis=-1).reshape(-1, 2)
    distances = segment_distances(links, points).min(axis=0).reshape(size, size)  # to the nearest link
    image[distances <= 1.5 * pixel] = TRAIL
    for point, radius in ((links[0], 3), (links[-1], 4)):  # base, then the end effector on top
        image[(xs - point[0]) ** 2 + (ys - point[1]) ** 2 <= (radius * pixel) ** 2] = ROBOT
    return image
