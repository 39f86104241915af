"""Collision spheres fitted to a link's collision meshes, so barrier RMPs can protect the link.

For each link, points on the mesh surface (in the link frame: the vertices and a barycentric grid
on every triangle) are split along their principal axis into ``count`` groups; each group's
sphere is centred on the axis and is just large enough to contain every point of its group, plus
``margin`` (for the surface between the grid points). ``tests/test_kinematic_tree.py`` measures
the coverage on a finer grid.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sb3_rmp2.robots.kinematic_tree import rpy_matrix
from sb3_rmp2.robots.urdf import CollisionMesh, URDFTree

__all__ = ["fit_spheres", "link_spheres", "mesh_surface_points", "mesh_vertices", "read_obj_triangles", "read_obj_vertices"]


def read_obj_vertices(path: Path) -> np.ndarray:
    """The ``v x y z`` lines of a Wavefront ``.obj`` file, ``(V, 3)``."""
    rows = [line.split()[1:4] for line in Path(path).read_text().splitlines() if line.startswith("v ")]
    if not rows:
        raise ValueError(f"{path} holds no vertices")
    return np.asarray(rows, dtype=np.float64)


def read_obj_triangles(path: Path) -> np.ndarray:
    """The faces of an ``.obj`` file as vertex-index triangles ``(F, 3)`` (polygons fanned)."""
    triangles = []
    for line in Path(path).read_text().splitlines():
        if line.startswith("f "):
            indices = [int(token.split("/")[0]) - 1 for token in line.split()[1:]]
            triangles += [(indices[0], indices[k], indices[k + 1]) for k in range(1, len(indices) - 1)]
    return np.asarray(triangles, dtype=np.int64).reshape(-1, 3)


def mesh_vertices(mesh: CollisionMesh) -> np.ndarray:
    """The mesh's vertices in its link's frame (scaled, then posed by the collision origin), ``(V, 3)``."""
    return (read_obj_vertices(mesh.path) * np.asarray(mesh.scale)) @ rpy_matrix(*mesh.rpy).numpy().T + np.asarray(mesh.xyz)


def mesh_surface_points(mesh: CollisionMesh, subdivisions: int) -> np.ndarray:
    """Points on the mesh surface in its link's frame: on every triangle, the barycentric grid with
    ``subdivisions`` steps per edge (1: the corners only), ``(P, 3)``."""
    vertices = mesh_vertices(mesh)
    corners = vertices[read_obj_triangles(mesh.path)]  # (F, 3, 3)
    steps = np.arange(subdivisions + 1) / subdivisions
    weights = np.array([(a, b, 1 - a - b) for a in steps for b in steps if a + b <= 1 + 1e-12])  # (G, 3)
    return np.concatenate([vertices, np.einsum("gk,fkd->fgd", weights, corners).reshape(-1, 3)])


def fit_spheres(vertices: np.ndarray, count: int, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """``count`` spheres containing every vertex (plus ``margin``): centres ``(count, 3)``, radii ``(count,)``."""
    if count < 1 or margin < 0:
        raise ValueError(f"fit_spheres needs count >= 1 and margin >= 0, got count={count}, margin={margin}")
    mean = vertices.mean(axis=0)
    axis = np.linalg.svd(vertices - mean, full_matrices=False)[2][0]
    along = (vertices - mean) @ axis
    edges = np.linspace(along.min(), along.max(), count + 1)
    centers = mean + np.outer((edges[:-1] + edges[1:]) / 2, axis)
    nearest = np.linalg.norm(vertices[:, None] - centers[None], axis=2).argmin(axis=1)
    radii = np.array([np.linalg.norm(vertices[nearest == k] - centers[k], axis=1).max(initial=0.0) for k in range(count)])
    return centers, radii + margin


def link_spheres(
    tree: URDFTree, counts: Mapping[str, int], margin: float = 0.005, subdivisions: int = 4
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Spheres for each link named in ``counts`` (all its collision meshes together), in the link frame."""
    spheres = {}
    for link, count in counts.items():
        meshes = tree.collision_meshes.get(link, ())
        if not meshes:
            raise ValueError(f"link {link!r} of {tree.name!r} has no collision mesh to fit spheres to")
        points = np.concatenate([mesh_surface_points(mesh, subdivisions) for mesh in meshes])
        spheres[link] = fit_spheres(points, count, margin)
    return spheres
