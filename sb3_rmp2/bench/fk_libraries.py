"""Forward kinematics from a library beside ours: pytorch_kinematics against ``KinematicTree``.

``python -m sb3_rmp2.bench.fk_libraries [--robot panda] [--repeats 200]`` (needs the ``[panda]``
extra and ``pip install pytorch_kinematics``; ``--libraries ours`` without it) prints, for a shipped robot file's arm:

- each library's largest error against PyBullet's link frames (``worldLinkFramePosition`` and
  orientation) over 20 random configurations, float64;
- the time of one forward-kinematics call of every link frame at batch sizes 1, 16 and 256, and
  of the call plus a backward pass (what the reverse backend does), eager, one torch thread,
  both measured in one loop, alternating;
- whether forward-mode AD (``torch.func.jvp``), second derivatives (a double backward) and
  ``torch.compile`` (``fullgraph=True``) go through.

This is the measurement behind issue 31's choice to keep the hand-written ``KinematicTree``.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Callable

import numpy as np
import torch


def pybullet_frames(robot, q: np.ndarray, held: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """PyBullet's link frames of every link at the actuated joints' positions ``q (n,)``."""
    import pybullet

    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(robot.urdf_path()), useFixedBase=True, physicsClientId=client)
        joints = range(pybullet.getNumJoints(body, physicsClientId=client))
        for index in joints:
            name = pybullet.getJointInfo(body, index, physicsClientId=client)[1].decode()
            value = q[robot.actuated_joints.index(name)] if name in robot.actuated_joints else held.get(name, 0.0)
            pybullet.resetJointState(body, index, value, physicsClientId=client)
        frames = {}
        for index in joints:
            link = pybullet.getJointInfo(body, index, physicsClientId=client)[12].decode()
            state = pybullet.getLinkState(body, index, computeForwardKinematics=True, physicsClientId=client)
            frames[link] = (np.array(state[4]), np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3))
        return frames
    finally:
        pybullet.disconnect(client)


def ours(robot) -> tuple[Callable[[torch.Tensor], torch.Tensor], list[str]]:
    """``q (B, n) -> (B, L, 3, 4)`` link frames by :class:`KinematicTree`, and the link names."""
    from sb3_rmp2.robots.kinematic_tree import KinematicTree
    from sb3_rmp2.robots.urdf_arm import robot_urdf

    kinematics = KinematicTree(robot_urdf(robot), robot.actuated_joints, held=dict(robot.held_joints))

    def frames(q: torch.Tensor) -> torch.Tensor:
        positions, rotations = kinematics(q)
        return torch.cat((rotations, positions.unsqueeze(-1)), dim=-1)

    return frames, list(kinematics.links)


def theirs(robot) -> tuple[Callable[[torch.Tensor], torch.Tensor], list[str]]:
    """The same by pytorch_kinematics' chain (held joints filled in as constants)."""
    import pytorch_kinematics

    chain = pytorch_kinematics.build_chain_from_urdf(robot.urdf_path().read_bytes()).to(dtype=torch.float64)
    names = chain.get_joint_parameter_names()
    held = dict(robot.held_joints)
    columns = [robot.actuated_joints.index(name) if name in robot.actuated_joints else -1 for name in names]
    constants = torch.tensor([held.get(name, 0.0) for name in names], dtype=torch.float64)
    links = chain.get_link_names()
    rows = torch.tensor([chain.frame_to_idx[link] for link in links])

    def frames(q: torch.Tensor) -> torch.Tensor:
        full = torch.stack([q[:, c] if c >= 0 else constants[k].to(q).expand(q.shape[0]) for k, c in enumerate(columns)], 1)
        # The tensor entry point (no Transform3d per frame), with autograd's backward: its default
        # analytical backward has no second derivatives, which RMP²'s curvature terms need.
        transforms = chain.forward_kinematics_tensor(full, analytical_grad=False)  # (frames, B, 4, 4)
        return transforms[rows, :, :3].transpose(0, 1)

    return frames, links


LIBRARIES = {"ours": ("KinematicTree (ours)", ours), "pytorch_kinematics": ("pytorch_kinematics", theirs)}


def largest_error(frames: Callable, links: list[str], robot, q: np.ndarray) -> float:
    """Largest |position| or |rotation entry| difference to PyBullet over the configurations ``q (C, n)``."""
    computed = frames(torch.as_tensor(q)).detach().numpy()
    worst = 0.0
    for row, configuration in enumerate(q):
        for link, (position, rotation) in pybullet_frames(robot, configuration, dict(robot.held_joints)).items():
            if link in links:
                frame = computed[row, links.index(link)]
                worst = max(worst, np.abs(frame[:, 3] - position).max(), np.abs(frame[:, :3] - rotation).max())
    return float(worst)


def seconds_per_call(call: Callable[[], object], repeats: int) -> float:
    call()
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats


def second_derivative(frames: Callable, q: torch.Tensor) -> torch.Tensor:
    """d/dq of (d/dq sum of the frames) . 1: the double backward of the reverse backend's curvature."""
    leaf = q.clone().requires_grad_()
    (first,) = torch.autograd.grad(frames(leaf).sum(), leaf, create_graph=True)
    (second,) = torch.autograd.grad(first.sum(), leaf)
    return second


def goes_through(test: Callable[[], object]) -> str:
    try:
        test()
        return "yes"
    except Exception as error:  # a report, not a check: say what broke
        return f"no ({type(error).__name__}: {str(error).splitlines()[0][:80]})"


def main(argv: list[str] | None = None) -> dict[str, float]:
    from sb3_rmp2.envs.robot_file import read_robot_file, shipped_robot_file

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="panda", help="a shipped robot file: panda or iiwa")
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--libraries", nargs="+", choices=sorted(LIBRARIES), default=sorted(LIBRARIES))
    args = parser.parse_args(argv)
    if "pytorch_kinematics" in args.libraries and importlib.util.find_spec("pytorch_kinematics") is None:
        parser.error("--libraries pytorch_kinematics needs `pip install pytorch_kinematics` (or leave it out)")
    torch.set_num_threads(1)
    robot = read_robot_file(shipped_robot_file(args.robot))
    libraries = {LIBRARIES[name][0]: LIBRARIES[name][1](robot) for name in args.libraries}
    n = len(robot.actuated_joints)
    q = np.random.default_rng(0).uniform(-1.5, 1.5, size=(20, n))
    print(f"{robot.name}: {n} actuated joints\n")
    print("| library | largest error vs PyBullet | B | FK (µs) | FK + backward (µs) |")
    print("|---|---|---|---|---|")
    errors = {name: largest_error(frames, links, robot, q) for name, (frames, links) in libraries.items()}
    for batch in (1, 16, 256):
        q_batch = torch.as_tensor(np.random.default_rng(batch).uniform(-1.5, 1.5, size=(batch, n)))
        times = {name: [0.0, 0.0] for name in libraries}
        for _ in range(3):  # alternate the libraries: the machine's noise falls on both
            for name, (frames, _) in libraries.items():
                times[name][0] += seconds_per_call(lambda f=frames, q=q_batch: f(q), args.repeats) / 3
                leaf = q_batch.clone().requires_grad_()
                times[name][1] += seconds_per_call(lambda f=frames, q=leaf: f(q).sum().backward(), args.repeats) / 3
        for name in libraries:
            fk, backward = times[name]
            print(f"| {name} | {errors[name]:.1e} | {batch} | {1e6 * fk:.0f} | {1e6 * backward:.0f} |")
    print()
    q_one = torch.as_tensor(q[:4])
    for name, (frames, _) in libraries.items():
        jvp = goes_through(lambda f=frames: torch.func.jvp(f, (q_one,), (torch.ones_like(q_one),)))
        second = goes_through(lambda f=frames: second_derivative(f, q_one))
        compiled = goes_through(lambda f=frames: torch.compile(f, fullgraph=True)(q_one))
        print(
            f"{name}: forward-mode AD (torch.func.jvp): {jvp}; second derivatives: {second};"
            f" torch.compile(fullgraph=True): {compiled}"
        )
    return errors


if __name__ == "__main__":
    main()
