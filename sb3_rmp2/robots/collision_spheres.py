"""Collision spheres fitted to a link's collision geometry, so barrier RMPs can protect the link.

For each link, points on the surface of its collision geometry (in the link frame: the vertices and
a barycentric grid on every triangle) are split into ``count`` groups, and each group's sphere is
just large enough to contain every point of its group, plus ``margin`` (for the surface between
the grid points). Two ways to place the centres (a robot file's ``[collision] sphere_fit``):
``"cover"`` by k-means on points inside the link, each surface point going to the nearest centre;
``"axis"`` evenly along the points' principal axis (the first fit, which on the Panda's bulky links
reaches twice as far outside the mesh). Meshes in any format trimesh reads
(OBJ, STL, DAE, ...) and the URDF's primitives (box, cylinder, sphere, triangulated by trimesh) are
treated alike. ``tests/test_kinematic_tree.py`` measures the coverage on a finer grid.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from sb3_rmp2.envs.robot_file import SPHERE_FITS
from sb3_rmp2.robots.urdf import CollisionGeometry, URDFTree

__all__ = [
    "fit_spheres",
    "fit_spheres_cover",
    "geometry_triangles",
    "interior_points",
    "link_spheres",
    "mesh_surface_points",
]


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


def interior_points(geometries: Sequence[CollisionGeometry], per_axis: int = 16) -> np.ndarray:
    """Points inside a link's collision geometry ``(P, 3)``, link frame: the centres of a
    ``per_axis``-cell grid over each geometry's bounding box that lie inside the geometry (its
    convex hull where the mesh is not closed). No random sampling: the same link gives the same points."""
    import trimesh

    chunks = []
    for geometry in geometries:
        mesh = trimesh.Trimesh(*geometry_triangles(geometry), process=False)
        if not mesh.is_watertight:  # inside/outside is not defined on an open mesh
            mesh = mesh.convex_hull
        low, high = mesh.bounds
        fractions = (np.arange(per_axis) + 0.5) / per_axis
        cells = [start + fractions * (stop - start) for start, stop in zip(low, high, strict=True)]
        grid = np.stack(np.meshgrid(*cells, indexing="ij"), axis=-1).reshape(-1, 3)
        inside = grid[mesh.contains(grid)]
        chunks.append(inside if len(inside) else mesh.vertices.mean(axis=0, keepdims=True))
    return np.concatenate(chunks)


def fit_spheres_cover(
    surface: np.ndarray, interior: np.ndarray, count: int, margin: float, iterations: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` spheres whose union contains every ``surface (P, 3)`` point (plus ``margin``),
    centred by k-means on the ``interior (Q, 3)`` points: centres ``(count, 3)``, radii ``(count,)``.

    Each centre sits in the middle of a part of the link's volume, and each surface point belongs
    to the sphere of its nearest centre. For the Panda's links (not long along one axis) this
    reaches about half as far outside the mesh as :func:`fit_spheres` with the same count
    (docs/envs.md). The start is deterministic: the interior point nearest the mean, then each
    next the point farthest from the centres so far. With fewer than ``count`` interior points
    (a geometry too thin for the grid of :func:`interior_points`) there are that many spheres."""
    if count < 1 or margin < 0:
        raise ValueError(f"fit_spheres_cover needs count >= 1 and margin >= 0, got count={count}, margin={margin}")
    centers = [interior[np.linalg.norm(interior - interior.mean(axis=0), axis=1).argmin()]]
    while len(centers) < min(count, len(interior)):
        gaps = np.linalg.norm(interior[:, None] - np.asarray(centers)[None], axis=2).min(axis=1)
        centers.append(interior[gaps.argmax()])
    centers = np.asarray(centers, dtype=np.float64)
    for _ in range(iterations):  # Lloyd's iterations
        nearest = np.linalg.norm(interior[:, None] - centers[None], axis=2).argmin(axis=1)
        moved = centers.copy()
        for k in np.unique(nearest):
            moved[k] = interior[nearest == k].mean(axis=0)
        if np.allclose(moved, centers, atol=1e-9, rtol=0.0):
            break
        centers = moved
    owner = np.linalg.norm(surface[:, None] - centers[None], axis=2).argmin(axis=1)
    radii = np.array([np.linalg.norm(surface[owner == k] - centers[k], axis=1).max(initial=0.0) for k in range(len(centers))])
    return centers, radii + margin


def link_spheres(
    tree: URDFTree, counts: Mapping[str, int], margin: float = 0.005, subdivisions: int = 4, fit: str = "axis"
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Spheres for each link named in ``counts`` (all its collision geometry together), in the link
    frame, placed by ``fit``: ``"axis"`` (:func:`fit_spheres`) or ``"cover"`` (:func:`fit_spheres_cover`)."""
    if fit not in SPHERE_FITS:
        raise ValueError(f"fit must be one of {SPHERE_FITS}, got {fit!r}")
    spheres = {}
    for link, count in counts.items():
        geometries = tree.collisions.get(link, ())
        if not geometries:
            raise ValueError(f"link {link!r} of {tree.name!r} has no collision geometry to fit spheres to")
        points = np.concatenate([mesh_surface_points(geometry, subdivisions) for geometry in geometries])
        if fit == "cover":
            spheres[link] = fit_spheres_cover(points, interior_points(geometries), count, margin)
        else:
            spheres[link] = fit_spheres(points, count, margin)
    return spheres
