"""Collision spheres fitted to a link's collision geometry, so barrier RMPs can protect the link.

For each link, points on the surface of its collision geometry (in the link frame: the vertices and
a barycentric grid on every triangle) are split along their principal axis into ``count`` groups;
each group's sphere is centred on the axis and is just large enough to contain every point of its
group, plus ``margin`` (for the surface between the grid points). Meshes in any format trimesh reads
(OBJ, STL, DAE, ...) and the URDF's primitives (box, cylinder, sphere, triangulated by trimesh) are
treated alike. ``tests/test_kinematic_tree.py`` measures the coverage on a finer grid.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from sb3_rmp2.robots.urdf import CollisionGeometry, URDFTree

__all__ = ["fit_spheres", "geometry_triangles", "link_spheres", "mesh_surface_points"]


@functools.cache
def _mesh_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Distinct vertices ``(V, 3)`` and triangles ``(F, 3)`` of a mesh file. trimesh loads without
    processing (nothing moved or dropped), which splits a vertex per normal or texture coordinate;
    those copies are merged again, exactly equal positions only, so the fit sees each point once."""
    import trimesh

    mesh = trimesh.load(str(path), force="mesh", process=False)
    if len(mesh.vertices) == 0:
        raise ValueError(f"{path} holds no vertices")
    vertices, inverse = np.unique(np.asarray(mesh.vertices, dtype=np.float64), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1)[np.asarray(mesh.faces, dtype=np.int64)].reshape(-1, 3)


def geometry_triangles(geometry: CollisionGeometry) -> tuple[np.ndarray, np.ndarray]:
    """A collision geometry as vertices ``(V, 3)`` in its link's frame and triangles ``(F, 3)``."""
    import trimesh

    if geometry.kind == "mesh":
        vertices, faces = _mesh_file(geometry.path)
        vertices = vertices * np.asarray(geometry.scale)
    else:
        shape = {
            "box": lambda size: trimesh.creation.box(extents=size),
            "cylinder": lambda size: trimesh.creation.cylinder(radius=size[0], height=size[1], sections=32),
            "sphere": lambda size: trimesh.creation.icosphere(subdivisions=2, radius=size[0]),
        }[geometry.kind](geometry.size)
        vertices, faces = np.asarray(shape.vertices, dtype=np.float64), np.asarray(shape.faces, dtype=np.int64)
    origin = np.asarray(geometry.origin)
    return vertices @ origin[:3, :3].T + origin[:3, 3], faces


def mesh_surface_points(geometry: CollisionGeometry, subdivisions: int) -> np.ndarray:
    """Points on the geometry's surface in its link's frame: on every triangle, the barycentric grid
    with ``subdivisions`` steps per edge (1: the corners only), ``(P, 3)``."""
    vertices, faces = geometry_triangles(geometry)
    corners = vertices[faces]  # (F, 3, 3)
    steps = np.arange(subdivisions + 1) / subdivisions
    weights = np.array([(a, b, 1 - a - b) for a in steps for b in steps if a + b <= 1 + 1e-12])  # (G, 3)
    return np.concatenate([vertices, np.einsum("gk,fkd->fgd", weights, corners).reshape(-1, 3)])


def fit_spheres(vertices: np.ndarray, count: int, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """``count`` spheres containing every vertex (plus ``margin``): centres ``(count, 3)``, radii ``(count,)``."""
    if count < 1 or margin < 0:
        raise ValueError(f"fit_spheres needs count >= 1 and margin >= 0, got count={count}, margin={margin}")
    mean = vertices.mean(axis=0)
    axis = np.linalg.svd(vertices - mean, full_matrices=False)[2][0]
    axis = axis * np.sign(axis[np.abs(axis).argmax()])  # a fixed sign: the spheres keep their order
    along = (vertices - mean) @ axis
    edges = np.linspace(along.min(), along.max(), count + 1)
    centers = mean + np.outer((edges[:-1] + edges[1:]) / 2, axis)
    nearest = np.linalg.norm(vertices[:, None] - centers[None], axis=2).argmin(axis=1)
    radii = np.array([np.linalg.norm(vertices[nearest == k] - centers[k], axis=1).max(initial=0.0) for k in range(count)])
    return centers, radii + margin


def link_spheres(
    tree: URDFTree, counts: Mapping[str, int], margin: float = 0.005, subdivisions: int = 4
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Spheres for each link named in ``counts`` (all its collision geometry together), in the link frame."""
    spheres = {}
    for link, count in counts.items():
        geometries = tree.collisions.get(link, ())
        if not geometries:
            raise ValueError(f"link {link!r} of {tree.name!r} has no collision geometry to fit spheres to")
        points = np.concatenate([mesh_surface_points(geometry, subdivisions) for geometry in geometries])
        spheres[link] = fit_spheres(points, count, margin)
    return spheres
