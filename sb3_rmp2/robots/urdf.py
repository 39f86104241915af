"""A robot's kinematic tree and collision geometry, read from its URDF by yourdfpy.

yourdfpy (the ``[urdf]`` extra) parses the XML: ``package://`` and relative paths, every joint type,
mimic joints, ``rpy`` origins as matrices, box / cylinder / sphere / mesh collisions. This module keeps
what the task map needs of it as plain frozen data (:class:`URDFTree`): the joints in topological
order and each link's collision geometry. The description is read at run time from the file a
package ships (for the Panda, ``pybullet_data``'s ``franka_panda/panda.urdf``), never copied here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["JOINT_TYPES", "CollisionGeometry", "URDFJoint", "URDFTree", "read_urdf", "resolve_mesh_path"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
"""The joint types a reaching arm can have; a URDF with another (floating, planar) is refused."""

Matrix = tuple[tuple[float, ...], ...]
"""A 4 x 4 homogeneous transform as nested tuples (frozen, hashable)."""


def _matrix(array) -> Matrix:
    return tuple(tuple(float(value) for value in row) for row in np.asarray(array, dtype=np.float64))


@dataclass(frozen=True)
class URDFJoint:
    """One ``<joint>``: the child's frame is ``parent * origin * motion(q)`` along ``axis``.

    ``mimic``: ``(joint, multiplier, offset)`` where the joint follows another,
    ``q = multiplier * q_joint + offset``; None otherwise.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: Matrix
    axis: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    mimic: tuple[str, float, float] | None = None

    @property
    def movable(self) -> bool:
        return self.type != "fixed"


@dataclass(frozen=True)
class CollisionGeometry:
    """A ``<collision>`` element of a link: its shape in the link frame.

    ``kind``: ``"mesh"`` (``path``, any format trimesh reads: OBJ, STL, DAE, ...; ``scale``),
    ``"box"`` (``size``: the three edge lengths), ``"cylinder"`` (``size``: radius, length along z)
    or ``"sphere"`` (``size``: radius). ``origin``: its pose in the link frame.
    """

    kind: str
    origin: Matrix
    path: Path | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    size: tuple[float, ...] = ()


@dataclass(frozen=True)
class URDFTree:
    """The joints of a URDF in topological order (every joint after the one that moves its parent),
    and each link's collision geometry."""

    name: str
    root: str
    joints: tuple[URDFJoint, ...]
    collisions: dict[str, tuple[CollisionGeometry, ...]]

    @property
    def links(self) -> tuple[str, ...]:
        """The root, then every child link in joint order."""
        return (self.root, *(joint.child for joint in self.joints))

    def joint(self, name: str) -> URDFJoint:
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f"the URDF {self.name!r} has no joint {name!r}; its joints: {[j.name for j in self.joints]}")


def resolve_mesh_path(filename: str, urdf_path: Path) -> Path:
    """A mesh's file from its URDF ``filename``: ``file://`` and absolute paths as they are;
    ``package://pkg/rest`` and relative paths against the URDF's folder and its parents (the layout
    of descriptions shipped outside ROS: pybullet_data's Panda says ``package://meshes/...``, its xArm
    ``package://xarm_description/...`` beside the URDF), then an importable Python package ``pkg``.

    :raises FileNotFoundError: naming the filename and the places looked in.
    """
    name = filename.removeprefix("file://")
    if Path(name).is_absolute():
        return Path(name)
    relative = name.removeprefix("package://")
    tried = []
    for folder in (urdf_path.parent, *urdf_path.parent.parents):
        candidate = folder / relative
        tried.append(str(candidate))
        if candidate.is_file():
            return candidate
    if name.startswith("package://") and "/" in relative:
        import importlib.util

        package, rest = relative.split("/", 1)
        found = importlib.util.find_spec(package) if package.isidentifier() else None
        if found is not None and found.submodule_search_locations:
            candidate = Path(next(iter(found.submodule_search_locations))) / rest
            if candidate.is_file():
                return candidate
    raise FileNotFoundError(f"mesh {filename!r} of {urdf_path} not found; looked in {tried[:3]} and above")


def _collision(collision, urdf_path: Path) -> CollisionGeometry | None:
    origin = _matrix(np.eye(4) if collision.origin is None else collision.origin)
    geometry = collision.geometry
    if geometry.mesh is not None:
        scale = geometry.mesh.scale
        scale = (1.0, 1.0, 1.0) if scale is None else tuple(float(s) for s in np.broadcast_to(scale, (3,)))
        return CollisionGeometry("mesh", origin, resolve_mesh_path(geometry.mesh.filename, urdf_path), scale=scale)
    if geometry.box is not None:
        return CollisionGeometry("box", origin, size=tuple(float(s) for s in geometry.box.size))
    if geometry.cylinder is not None:
        return CollisionGeometry("cylinder", origin, size=(float(geometry.cylinder.radius), float(geometry.cylinder.length)))
    if geometry.sphere is not None:
        return CollisionGeometry("sphere", origin, size=(float(geometry.sphere.radius),))
    return None


def read_urdf(path: str | Path) -> URDFTree:
    """Parse the joint tree and collision geometry of the URDF at ``path``.

    :raises ImportError: yourdfpy is not installed (the ``[urdf]`` extra).
    :raises ValueError: no single root link, a cycle, a link with two parents, or an unknown joint type.
    """
    try:
        import yourdfpy
    except ImportError as error:
        raise ImportError("reading a URDF needs yourdfpy and trimesh: pip install 'sb3_rmp2[urdf]'") from error
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF file {str(path)!r} not found")
    robot = yourdfpy.URDF.load(
        str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False, filename_handler=str
    ).robot
    collisions = {}
    for link in robot.links:
        geometries = (_collision(collision, path) for collision in link.collisions)
        collisions[link.name] = tuple(geometry for geometry in geometries if geometry is not None)
    joints = []
    for joint in robot.joints:
        if joint.type not in JOINT_TYPES:
            raise ValueError(f"joint {joint.name!r} has type {joint.type!r}; read_urdf supports {JOINT_TYPES}")
        limit = joint.limit
        unbounded = joint.type == "continuous" or limit is None or limit.lower is None or limit.upper is None
        mimic = joint.mimic
        joints.append(
            URDFJoint(
                name=joint.name,
                type=joint.type,
                parent=joint.parent,
                child=joint.child,
                origin=_matrix(np.eye(4) if joint.origin is None else joint.origin),
                axis=tuple(float(a) for a in (np.array([1.0, 0.0, 0.0]) if joint.axis is None else joint.axis)),
                lower=-math.inf if unbounded else float(limit.lower),
                upper=math.inf if unbounded else float(limit.upper),
                velocity=math.inf if limit is None or limit.velocity is None else float(limit.velocity),
                mimic=None
                if mimic is None
                else (mimic.joint, float(1.0 if mimic.multiplier is None else mimic.multiplier), float(mimic.offset or 0.0)),
            )
        )
    children = [joint.child for joint in joints]
    if len(set(children)) != len(children):
        raise ValueError(f"a link of the URDF {str(path)!r} has two parent joints: not a tree")
    roots = [link.name for link in robot.links if link.name not in children]
    if len(roots) != 1:
        raise ValueError(f"the URDF {str(path)!r} must have exactly one root link, got {roots}")
    ordered, placed = [], {roots[0]}
    remaining = list(joints)
    while remaining:
        ready = [joint for joint in remaining if joint.parent in placed]
        if not ready:
            raise ValueError(f"joints {[j.name for j in remaining]} hang from links no joint reaches (a cycle?)")
        for joint in ready:
            ordered.append(joint)
            placed.add(joint.child)
            remaining.remove(joint)
    return URDFTree(robot.name or str(path), roots[0], tuple(ordered), collisions)
