"""A robot's kinematic tree, read from its URDF (joints only: geometry and inertia are left out).

Standard library only: the description is read at run time from the file a package ships (for
the Panda, ``pybullet_data``'s ``franka_panda/panda.urdf``), never copied into this repository.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path

__all__ = ["JOINT_TYPES", "CollisionMesh", "URDFJoint", "URDFTree", "read_urdf"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
"""The joint types read; a URDF with another (floating, planar) is refused."""


@dataclass(frozen=True)
class URDFJoint:
    """One ``<joint>``: the child's frame is ``parent * origin * motion(q)`` along ``axis``."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float

    @property
    def movable(self) -> bool:
        return self.type != "fixed"


@dataclass(frozen=True)
class CollisionMesh:
    """A ``<collision>`` mesh of a link: the file (``package://`` resolved against the URDF's
    folder), its pose in the link frame and its scale."""

    path: Path
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    scale: tuple[float, float, float]


@dataclass(frozen=True)
class URDFTree:
    """The joints of a URDF in topological order (every joint after the one that moves its parent),
    and each link's collision meshes."""

    name: str
    root: str
    joints: tuple[URDFJoint, ...]
    collision_meshes: dict[str, tuple[CollisionMesh, ...]]

    @property
    def links(self) -> tuple[str, ...]:
        """The root, then every child link in joint order."""
        return (self.root, *(joint.child for joint in self.joints))

    def joint(self, name: str) -> URDFJoint:
        for joint in self.joints:
            if joint.name == name:
                return joint
        raise KeyError(f"the URDF {self.name!r} has no joint {name!r}; its joints: {[j.name for j in self.joints]}")


def _floats(text: str | None, default: tuple[float, ...], what: str) -> tuple[float, ...]:
    if text is None:
        return default
    values = tuple(float(value) for value in text.split())
    if len(values) != len(default):
        raise ValueError(f"{what} must hold {len(default)} numbers, got {text!r}")
    return values


def read_urdf(path: str | Path) -> URDFTree:
    """Parse the joint tree of the URDF at ``path``.

    :raises ValueError: no single root link, a cycle, a link with two parents, or an unknown joint type.
    """
    root_element = ElementTree.parse(path).getroot()
    links = [link.get("name") for link in root_element.findall("link")]
    folder = Path(path).parent
    collision_meshes = {}
    for link in root_element.findall("link"):
        meshes = []
        for collision in link.findall("collision"):
            mesh, origin = collision.find("geometry/mesh"), collision.find("origin")
            if mesh is None:
                continue
            filename = mesh.get("filename")
            file = folder / filename.removeprefix("package://")
            meshes.append(
                CollisionMesh(
                    path=file,
                    xyz=_floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0), f"{filename} origin xyz"),
                    rpy=_floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0), f"{filename} origin rpy"),
                    scale=_floats(mesh.get("scale"), (1.0, 1.0, 1.0), f"{filename} scale"),
                )
            )
        collision_meshes[link.get("name")] = tuple(meshes)
    joints = []
    for element in root_element.findall("joint"):
        name, kind = element.get("name"), element.get("type")
        if kind not in JOINT_TYPES:
            raise ValueError(f"joint {name!r} has type {kind!r}; read_urdf supports {JOINT_TYPES}")
        origin = element.find("origin")
        limit = element.find("limit")
        axis = element.find("axis")
        unbounded = kind == "continuous" or limit is None
        joints.append(
            URDFJoint(
                name=name,
                type=kind,
                parent=element.find("parent").get("link"),
                child=element.find("child").get("link"),
                xyz=_floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0), f"joint {name!r} origin xyz"),
                rpy=_floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0), f"joint {name!r} origin rpy"),
                axis=_floats(None if axis is None else axis.get("xyz"), (1.0, 0.0, 0.0), f"joint {name!r} axis"),
                lower=-math.inf if unbounded else float(limit.get("lower", "0")),
                upper=math.inf if unbounded else float(limit.get("upper", "0")),
                velocity=math.inf if limit is None else float(limit.get("velocity", "inf")),
            )
        )
    children = [joint.child for joint in joints]
    if len(set(children)) != len(children):
        raise ValueError("a link of the URDF has two parent joints: not a tree")
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise ValueError(f"the URDF must have exactly one root link, got {roots}")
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
    return URDFTree(root_element.get("name", str(path)), roots[0], tuple(ordered), collision_meshes)
