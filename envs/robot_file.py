"""A URDF arm as data: the robot file (TOML) that both its simulated env and its RMP² graph read.

Standard library only (``tomllib``): the env side (PyBullet) and the policy side (torch) read the
same :class:`RobotDescription`, and a saved model carries it inside its spec
(:class:`~sb3_rmp2.envs.spec.URDFReachSpec`). The format, with the Panda's values as the example
(``envs/robots/panda.toml``; every key but ``name``, ``urdf``, ``actuated_joints`` and
``end_effector`` has a default)::

    name = "panda"                                   # the robot's name (the ids' default namespace)
    urdf = "franka_panda/panda.urdf"                 # a path: absolute, relative to this file, or in `package`
    package = "pybullet_data"                        # optional: an installed Python package holding `urdf`
    actuated_joints = ["panda_joint1", ...]          # the configuration q, in its order
    end_effector = "panda_grasptarget"               # the link the goal is for
    held_joints = { panda_finger_joint1 = 0.04 }     # movable joints held at a position
    action_scale = 10.0                              # rad/s^2 per unit of action
    max_joint_speed = 2.175                          # rad/s, every joint (default: the URDF's limits)
    soft_joint_speed = 1.5                           # rad/s where the velocity cap starts braking

    [collision]
    spheres = { panda_link0 = 3, ... }               # spheres fitted per link (the links protected)
    sphere_margin = 0.005                            # m added to every fitted sphere
    sphere_fit = "cover"                             # how they are placed: "cover" (k-means) or "axis"
    floor_free_links = ["panda_link0", "panda_link1"]  # links that may touch the floor (the base)
    self_collision_pairs = [["panda_link0", "panda_link5"], ...]  # written by sb3_rmp2.robots.self_collision
    joint_lower_limits = { panda_joint6 = 0.75 }     # raised lower limits (clearance the spheres cannot give)
    joint_upper_limits = {}                          # lowered upper limits

    [prior]                                          # the tuned attractor (GoalAttractor arguments)
    gain = 5.0 ...

    [posture]                                        # optional: a joint-space attractor to a rest pose
    target = { panda_joint1 = 0.0, ... }             # every actuated joint's angle
    weight = 3.0                                     # its metric, weight * I (0: no posture leaf)
    gain = 3.0                                       # and GoalAttractor's gain, alpha, eta (defaults 1, 1, 2)

    [task]                                           # PyBullet reaching task (URDFReachConfig fields)
    horizon = 100 ...

    [envs.PandaReach-v0]                             # one Gymnasium id per table: its task arguments
    label = "train"                                  # the evaluation suite's label for it

Every error names the file and the key.
"""

from __future__ import annotations

import importlib.util
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["SHIPPED_ROBOTS", "SPHERE_FITS", "RobotDescription", "RobotFileError", "read_robot_file", "shipped_robot_file"]

SHIPPED_ROBOTS = Path(__file__).parent / "robots"
"""The folder of the robot files this package ships (``panda.toml``, ``iiwa.toml``)."""

TASK_KEYS = {
    "horizon": int,
    "dt": float,
    "obstacles": list,
    "radius_range": list,
    "goal_tolerance": float,
    "collision_penalty": float,
    "terminate_on_collision": bool,
    "count_self_collisions": bool,
    "obstacle_region": list,
    "start_margin": float,
    "floor_clearance": float,
}
"""The ``[task]`` keys (and an ``[envs.<id>]`` table's) and their TOML types; see
:class:`sb3_rmp2.envs.urdf_reach.URDFReachConfig`."""

PRIOR_KEYS = ("gain", "alpha", "eta", "w_u", "w_l", "sigma")
"""The ``[prior]`` keys: :class:`sb3_rmp2.rmp.rmps.GoalAttractor` arguments."""

POSTURE_KEYS = ("target", "weight", "gain", "alpha", "eta")
"""The ``[posture]`` keys: :class:`sb3_rmp2.robots.posture.PostureRMP` arguments."""

_TOP_KEYS = {
    "name",
    "urdf",
    "package",
    "actuated_joints",
    "end_effector",
    "held_joints",
    "action_scale",
    "max_joint_speed",
    "soft_joint_speed",
    "collision",
    "prior",
    "posture",
    "task",
    "envs",
}
_COLLISION_KEYS = {
    "spheres",
    "sphere_margin",
    "sphere_fit",
    "floor_free_links",
    "self_collision_pairs",
    "joint_lower_limits",
    "joint_upper_limits",
}


SPHERE_FITS = ("cover", "axis")
"""``[collision] sphere_fit``: how a link's spheres are placed (``sb3_rmp2.robots.collision_spheres``):
``"cover"`` (the default: centres by k-means on the link's volume) or ``"axis"`` (centres on its
principal axis: the first fit, which saved models from before the key still use)."""


class RobotFileError(ValueError):
    """A robot file that cannot be read: the message names the file and the key."""


Pairs = tuple[tuple[str, Any], ...]
"""A mapping kept as ``((key, value), ...)`` so that the description stays frozen and hashable."""


@dataclass(frozen=True)
class RobotDescription:
    """A robot file's content, checked (see the module docstring for the keys)."""

    name: str
    urdf: str
    package: str | None
    folder: str
    """Where a relative ``urdf`` starts: the robot file's folder."""
    actuated_joints: tuple[str, ...]
    end_effector: str
    held_joints: Pairs = ()
    action_scale: float = 10.0
    max_joint_speed: float | None = None
    soft_joint_speed: float = 1.5
    spheres: Pairs = ()
    sphere_margin: float = 0.005
    sphere_fit: str = "axis"
    """One of :data:`SPHERE_FITS`. A file without the key reads ``"cover"``; the dataclass default
    ``"axis"`` is what a description saved before the key existed reads, so its model reloads with
    the spheres it was trained with."""
    floor_free_links: tuple[str, ...] = ()
    self_collision_pairs: tuple[tuple[str, str], ...] = ()
    joint_lower_limits: Pairs = ()
    joint_upper_limits: Pairs = ()
    prior: Pairs = ()
    posture: Pairs = ()
    """``[posture]``: ``target`` as a tuple in ``actuated_joints`` order, then the numbers; empty:
    none (also a description saved before the key existed, so its model reloads as trained)."""
    task: Pairs = ()
    envs: tuple[tuple[str, Pairs], ...] = ()
    source: str = ""
    """The file it was read from."""

    @property
    def configuration_dim(self) -> int:
        return len(self.actuated_joints)

    def urdf_path(self) -> Path:
        """The URDF on this machine (resolved now: a saved model's robot in ``package`` moves with it)."""
        return resolve_urdf(self.urdf, self.package, Path(self.folder), self.source)

    def env_arguments(self, env_name: str) -> dict[str, Any]:
        """The task arguments of one of the file's envs (its ``[envs.<name>]`` table over ``[task]``)."""
        for name, arguments in self.envs:
            if name == env_name:
                return {**dict(self.task), **{k: v for k, v in arguments if k != "label"}}
        raise KeyError(f"{self.source}: no env {env_name!r}; its envs: {[name for name, _ in self.envs]}")

    def env_labels(self) -> dict[str, str]:
        """Env name -> its evaluation label (``label``, default the name)."""
        return {name: dict(arguments).get("label", name) for name, arguments in self.envs}


def _error(source: str, key: str, message: str) -> RobotFileError:
    return RobotFileError(f"{source}: {key}: {message}")


def _expect(value: Any, kind: type | tuple[type, ...], source: str, key: str, what: str) -> Any:
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind in (int, float) and isinstance(value, bool)):
        raise _error(source, key, f"expected {what}, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise _error(source, key, f"expected a finite number, got {value!r}")
    return value


def _names(value: Any, source: str, key: str) -> tuple[str, ...]:
    _expect(value, list, source, key, "a list of names")
    for item in value:
        _expect(item, str, source, key, "a list of names")
    if len(set(value)) != len(value):
        raise _error(source, key, f"names must be distinct, got {value!r}")
    return tuple(value)


def _table(value: Any, kind: type, source: str, key: str, what: str) -> Pairs:
    _expect(value, dict, source, key, f"a table of {what}")
    return tuple((name, _expect(item, kind, source, f"{key}.{name}", what)) for name, item in value.items())


def _limits(collision: Mapping, key: str, source: str) -> Pairs:
    return _table(collision.get(key, {}), float, source, f"collision.{key}", "angles")


def _unknown(table: Mapping, known: set[str] | Mapping, source: str, where: str) -> None:
    extra = sorted(set(table) - set(known))
    if extra:
        raise _error(source, f"{where}{extra[0]}", f"unknown key; expected one of {sorted(known)}")


def _task(value: Any, source: str, key: str) -> Pairs:
    _expect(value, dict, source, key, "a table")
    _unknown({k: v for k, v in value.items() if k != "label"}, TASK_KEYS, source, f"{key}.")
    task = []
    for name, item in value.items():
        if name == "label":
            task.append((name, _expect(item, str, source, f"{key}.label", "a string")))
            continue
        kind = TASK_KEYS[name]
        item = _expect(item, kind, source, f"{key}.{name}", kind.__name__)
        if kind is list:
            item = tuple(tuple(row) if isinstance(row, list) else row for row in item)
        task.append((name, item))
    return tuple(task)


def _sphere_fit(collision: Mapping[str, Any], source: str) -> str:
    """``[collision] sphere_fit``, checked; a file without it reads ``"cover"``."""
    fit = collision.get("sphere_fit", "cover")
    if fit not in SPHERE_FITS:
        raise _error(source, "collision.sphere_fit", f"expected one of {', '.join(map(repr, SPHERE_FITS))}, got {fit!r}")
    return fit


def _posture(value: Any, actuated: tuple[str, ...], source: str) -> Pairs:
    """The ``[posture]`` table: its target in ``actuated`` order, then its numbers."""
    _expect(value, dict, source, "posture", "a table")
    _unknown(value, set(POSTURE_KEYS), source, "posture.")
    if not value:
        return ()
    if "target" not in value:
        raise _error(source, "posture.target", "missing (required in a [posture] table)")
    target = dict(_table(value["target"], float, source, "posture.target", "angles"))
    if set(target) != set(actuated):
        raise _error(source, "posture.target", f"expected an angle for each of {list(actuated)}, got {sorted(target)}")
    numbers = _table({k: v for k, v in value.items() if k != "target"}, float, source, "posture", "numbers")
    for key, number in numbers:
        if number < 0:
            raise _error(source, f"posture.{key}", f"expected a number >= 0, got {number}")
    return (("target", tuple(target[joint] for joint in actuated)), *numbers)


def resolve_urdf(urdf: str, package: str | None, folder: Path, source: str) -> Path:
    """The URDF's path: inside the installed ``package``, or absolute, or relative to ``folder``."""
    if package is not None:
        found = importlib.util.find_spec(package) if package.replace(".", "").isidentifier() else None
        if found is None or not found.submodule_search_locations:
            hint = " (pip install 'sb3_rmp2[panda]')" if package == "pybullet_data" else ""
            raise _error(source, "package", f"the Python package {package!r} is not installed; it holds {urdf!r}{hint}")
        path = Path(next(iter(found.submodule_search_locations))) / urdf
    else:
        path = Path(urdf) if Path(urdf).is_absolute() else folder / urdf
    if not path.is_file():
        raise _error(source, "urdf", f"no file at {str(path)!r}")
    return path.resolve()


def robot_description(
    content: Mapping[str, Any], source: str = "<robot file>", folder: Path | None = None, check_urdf: bool = True
) -> RobotDescription:
    """A :class:`RobotDescription` from a parsed robot file's tables (``folder``: where relative
    paths start; ``check_urdf``: refuse a URDF that is not there now, rather than when it is read).

    :raises RobotFileError: naming the key: one missing, unknown, of the wrong type or out of range.
    """
    _unknown(content, _TOP_KEYS, source, "")
    for key in ("name", "urdf", "actuated_joints", "end_effector"):
        if key not in content:
            raise _error(source, key, "missing (required)")
    name = _expect(content["name"], str, source, "name", "a string")
    if not name or "/" in name or not name.replace("_", "").replace("-", "").isalnum():
        raise _error(source, "name", f"expected letters, digits, '_' or '-', got {name!r}")
    urdf = _expect(content["urdf"], str, source, "urdf", "a path")
    package = content.get("package")
    if package is not None:
        _expect(package, str, source, "package", "a package name")
    folder = Path(source).parent if folder is None else folder
    collision = content.get("collision", {})
    _expect(collision, dict, source, "collision", "a table")
    _unknown(collision, _COLLISION_KEYS, source, "collision.")
    spheres = _table(collision.get("spheres", {}), int, source, "collision.spheres", "sphere counts")
    for link, count in spheres:
        if count < 1:
            raise _error(source, f"collision.spheres.{link}", f"expected a count >= 1, got {count}")
    pairs = collision.get("self_collision_pairs", [])
    _expect(pairs, list, source, "collision.self_collision_pairs", "a list of [link, link] pairs")
    for pair in pairs:
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(link, str) for link in pair)):
            raise _error(source, "collision.self_collision_pairs", f"expected [link, link] pairs, got {pair!r}")
    prior = content.get("prior", {})
    _expect(prior, dict, source, "prior", "a table")
    _unknown(prior, set(PRIOR_KEYS), source, "prior.")
    envs = content.get("envs", {"Reach-v0": {"label": "train"}})
    _expect(envs, dict, source, "envs", "a table of env tables")
    action_scale = _expect(content.get("action_scale", 10.0), float, source, "action_scale", "a number")
    max_speed = content.get("max_joint_speed")
    max_speed = None if max_speed is None else _expect(max_speed, float, source, "max_joint_speed", "a number")
    soft_speed = _expect(content.get("soft_joint_speed", 1.5), float, source, "soft_joint_speed", "a number")
    margin = _expect(collision.get("sphere_margin", 0.005), float, source, "collision.sphere_margin", "a number")
    for key, value in (("action_scale", action_scale), ("max_joint_speed", max_speed), ("soft_joint_speed", soft_speed)):
        if value is not None and value <= 0:
            raise _error(source, key, f"expected a positive number, got {value}")
    if max_speed is not None and not soft_speed < max_speed:
        raise _error(source, "soft_joint_speed", f"expected below max_joint_speed ({max_speed}), got {soft_speed}")
    if margin < 0:
        raise _error(source, "collision.sphere_margin", f"expected a number >= 0, got {margin}")
    actuated = _names(content["actuated_joints"], source, "actuated_joints")
    if not actuated:
        raise _error(source, "actuated_joints", "expected at least one joint")
    if check_urdf:
        resolve_urdf(urdf, package, folder, source)  # refused now, not when an env or graph is made
    return RobotDescription(
        name=name,
        urdf=urdf,
        package=package,
        folder=str(folder),
        actuated_joints=actuated,
        end_effector=_expect(content["end_effector"], str, source, "end_effector", "a link name"),
        held_joints=_table(content.get("held_joints", {}), float, source, "held_joints", "joint positions"),
        action_scale=action_scale,
        max_joint_speed=max_speed,
        soft_joint_speed=soft_speed,
        spheres=spheres,
        sphere_margin=margin,
        sphere_fit=_sphere_fit(collision, source),
        floor_free_links=_names(collision.get("floor_free_links", []), source, "collision.floor_free_links"),
        self_collision_pairs=tuple(tuple(pair) for pair in pairs),
        joint_lower_limits=_table(
            collision.get("joint_lower_limits", {}), float, source, "collision.joint_lower_limits", "angles"
        ),
        joint_upper_limits=_table(
            collision.get("joint_upper_limits", {}), float, source, "collision.joint_upper_limits", "angles"
        ),
        prior=_table(prior, float, source, "prior", "numbers"),
        posture=_posture(content.get("posture", {}), actuated, source),
        task=_task(content.get("task", {}), source, "task"),
        envs=tuple((env, _task(arguments, source, f"envs.{env}")) for env, arguments in envs.items()),
        source=source,
    )


def read_robot_file(path: str | Path, check_urdf: bool = True) -> RobotDescription:
    """Read and check the robot file at ``path`` (TOML); see :func:`robot_description`.

    :raises FileNotFoundError: no file at ``path``.
    :raises RobotFileError: not TOML, or a key missing, unknown, of the wrong type or out of range.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"robot file {str(path)!r} not found")
    try:
        content = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise RobotFileError(f"{path}: not a TOML file: {error}") from error
    return robot_description(content, str(path.resolve()), path.resolve().parent, check_urdf)


def shipped_robot_file(name: str) -> Path:
    """The robot file this package ships for ``name`` (``"panda"``, ``"iiwa"``)."""
    path = SHIPPED_ROBOTS / f"{name}.toml"
    if not path.is_file():
        shipped = sorted(file.stem for file in SHIPPED_ROBOTS.glob("*.toml"))
        raise ValueError(f"no shipped robot file {name!r}; shipped: {shipped}")
    return path
