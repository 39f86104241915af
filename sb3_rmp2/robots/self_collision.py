"""Which link pairs of a robot file's arm need a self-collision barrier: found by sampling, not by hand.

``python -m sb3_rmp2.robots.self_collision ROBOT_FILE [--samples 2000] [--seed 0] [--write]``

As MoveIt's setup assistant does: sample configurations uniformly within the joint limits (the file's
``joint_lower_limits`` / ``joint_upper_limits`` applied), ask
PyBullet which pairs of links that no joint connects touch, and classify every pair:

- **never** in contact: no barrier needed;
- **always** in contact (links that overlap by design): no barrier can help, left out;
- **sometimes**: a barrier on the pair's fitted spheres, *if* the spheres can tell contact from
  clearance: in the sampled configurations where PyBullet finds the pair apart, the spheres must
  overlap in at most ``--max-false-overlap`` of them (otherwise the barrier would hold the arm in
  free configurations; such a pair needs a joint-space clearance, the file's ``joint_lower_limits``,
  as the Panda's wrist has).

It prints the table and the ``self_collision_pairs`` line; ``--write`` puts that line into the file's
``[collision]`` table (replacing the old one).
"""

from __future__ import annotations

import argparse
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from sb3_rmp2.envs.robot_file import RobotDescription, read_robot_file
from sb3_rmp2.robots.collision_spheres import link_spheres
from sb3_rmp2.robots.kinematic_tree import AttachedPoints, KinematicTree
from sb3_rmp2.robots.urdf_arm import lowered_limits, raised_limits, robot_urdf

__all__ = ["PairReport", "find_self_collision_pairs", "main", "write_pairs"]


@dataclass(frozen=True)
class PairReport:
    """One pair of links no joint connects: how often PyBullet found it in contact, and how often its
    spheres overlapped where PyBullet found it apart (None: a link without spheres)."""

    links: tuple[str, str]
    contact_fraction: float
    false_overlap_fraction: float | None

    def verdict(self, max_false_overlap: float) -> str:
        if self.contact_fraction == 0:
            return "never"
        if self.contact_fraction == 1:
            return "always"
        if self.false_overlap_fraction is None:
            return "no spheres"
        return "barrier" if self.false_overlap_fraction <= max_false_overlap else "clearance"


def _sample_configurations(lower: np.ndarray, upper: np.ndarray, samples: int, seed: int) -> np.ndarray:
    bounded = np.isfinite(lower) & np.isfinite(upper)
    lower, upper = np.where(bounded, lower, -np.pi), np.where(bounded, upper, np.pi)
    return np.random.default_rng(seed).uniform(lower, upper, size=(samples, len(lower)))


def find_self_collision_pairs(robot: RobotDescription, samples: int = 2000, seed: int = 0) -> list[PairReport]:
    """Sample ``samples`` configurations within the joint limits and report every unjoined link pair."""
    from sb3_rmp2.envs.urdf_reach import URDFReachEnv

    env = URDFReachEnv(robot, obstacles=(0, 0))
    try:
        p, body, client = env._p, env.robot, env.client
        names = {-1: p.getBodyInfo(body, physicsClientId=client)[0].decode()}
        for index in range(p.getNumJoints(body, physicsClientId=client)):
            names[index] = p.getJointInfo(body, index, physicsClientId=client)[12].decode()
        pairs = sorted(env.self_collision_pairs)
        tree = robot_urdf(robot)
        kinematics = KinematicTree(tree, robot.actuated_joints, held=dict(robot.held_joints))
        # Within the limits the graph keeps (the file's raised / lowered ones): a pair that touches
        # only beyond them is kept apart by the joint-limit barrier already.
        lower = raised_limits(kinematics, dict(robot.joint_lower_limits)).numpy()
        upper = lowered_limits(kinematics, dict(robot.joint_upper_limits)).numpy()
        q = _sample_configurations(lower, upper, samples, seed)
        contacts = np.zeros((samples, len(pairs)), dtype=bool)
        column = {pair: k for k, pair in enumerate(pairs)}
        for sample, configuration in enumerate(q):
            env._set_configuration(configuration)
            for point in p.getClosestPoints(body, body, 0.0, physicsClientId=client):
                pair = (min(point[3], point[4]), max(point[3], point[4]))
                if pair in column:
                    contacts[sample, column[pair]] = True
    finally:
        env.close()
    spheres = link_spheres(tree, dict(robot.spheres), margin=robot.sphere_margin, fit=robot.sphere_fit)
    links = [link for link, (centers, _) in spheres.items() for _ in centers]
    centers = torch.cat([torch.as_tensor(c) for c, _ in spheres.values()]).reshape(-1, 3)
    radii = np.concatenate([r for _, r in spheres.values()])
    with torch.no_grad():
        placed = AttachedPoints(kinematics, links, centers)(kinematics.anchor_frames(torch.as_tensor(q))).numpy()  # (N, S, 3)
    reports = []
    for k, (a, b) in enumerate(pairs):
        link_a, link_b = names[a], names[b]
        first = [i for i, link in enumerate(links) if link == link_a]
        second = [i for i, link in enumerate(links) if link == link_b]
        contact_fraction = float(contacts[:, k].mean())
        false_overlap = None
        apart = ~contacts[:, k]
        if first and second and apart.any():
            gaps = np.linalg.norm(placed[:, first, None] - placed[:, None, second], axis=-1)
            gaps = gaps - radii[first][:, None] - radii[second][None, :]  # (N, |a|, |b|)
            false_overlap = float((gaps[apart].reshape(int(apart.sum()), -1).min(axis=1) < 0).mean())
        reports.append(PairReport((link_a, link_b), contact_fraction, false_overlap))
    return reports


def pairs_line(pairs: list[tuple[str, str]]) -> str:
    """The robot file's ``self_collision_pairs`` line (TOML)."""
    return "self_collision_pairs = [" + ", ".join(f'["{a}", "{b}"]' for a, b in pairs) + "]"


def write_pairs(path: Path, pairs: list[tuple[str, str]]) -> None:
    """Put ``self_collision_pairs`` into the ``[collision]`` table of the robot file at ``path``
    (replacing the old value, however many lines it spans), atomically."""
    text = path.read_text()
    line = pairs_line(pairs)
    match = re.search(r"^self_collision_pairs\s*=\s*\[", text, flags=re.MULTILINE)
    if match:
        depth, end = 0, match.end() - 1
        for end in range(match.end() - 1, len(text)):
            depth += {"[": 1, "]": -1}.get(text[end], 0)
            if depth == 0:
                break
        text = text[: match.start()] + line + text[end + 1 :]
    elif re.search(r"^\[collision\]\s*$", text, flags=re.MULTILINE):
        text = re.sub(r"^\[collision\]\s*$", "[collision]\n" + line, text, count=1, flags=re.MULTILINE)
    else:
        text = text.rstrip("\n") + "\n\n[collision]\n" + line + "\n"
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    try:
        read_robot_file(temporary, check_urdf=False)  # still a valid robot file, or the old one stays
    except BaseException:
        temporary.unlink()
        raise
    os.replace(temporary, path)


def main(argv: list[str] | None = None) -> list[tuple[str, str]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot_file", type=Path)
    parser.add_argument("--samples", type=int, default=2000, help="configurations sampled within the joint limits")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-false-overlap", type=float, default=0.2, help="see the module docstring")
    parser.add_argument("--write", action="store_true", help="write the pairs into the robot file")
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error(f"--samples must be >= 1, got {args.samples}")
    robot = read_robot_file(args.robot_file)
    reports = find_self_collision_pairs(robot, args.samples, args.seed)
    print(f"{len(reports)} link pairs no joint connects, {args.samples} configurations (seed {args.seed}):\n")
    print("| links | in contact | spheres overlap while apart | verdict |\n|---|---|---|---|")
    for report in reports:
        if report.contact_fraction > 0:
            overlap = "-" if report.false_overlap_fraction is None else f"{100 * report.false_overlap_fraction:.1f} %"
            verdict = report.verdict(args.max_false_overlap)
            print(f"| {report.links[0]} - {report.links[1]} | {100 * report.contact_fraction:.1f} % | {overlap} | {verdict} |")
    never = sum(report.verdict(args.max_false_overlap) == "never" for report in reports)
    print(f"\n{never} pairs never in contact (not listed).")
    pairs = [report.links for report in reports if report.verdict(args.max_false_overlap) == "barrier"]
    clearance = [report.links for report in reports if report.verdict(args.max_false_overlap) == "clearance"]
    if clearance:
        print(f"Pairs the spheres cannot separate (give them a joint-space clearance, joint_lower_limits): {clearance}")
    print("\n" + pairs_line(pairs))
    if args.write:
        write_pairs(args.robot_file, pairs)
        print(f"written to {args.robot_file}")
    return pairs


if __name__ == "__main__":
    main()
