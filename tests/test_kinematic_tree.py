"""URDF forward kinematics: the Franka Panda from pybullet_data's description against PyBullet's
own link frames, and the parser's refusals."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from sb3_rmp2.envs.spec import URDFReachSpec
from sb3_rmp2.robots.kinematic_tree import KinematicTree, rotation_about_axis, rpy_matrix
from sb3_rmp2.robots.urdf import read_urdf

PANDA_SPEC = URDFReachSpec.shipped("panda")
PANDA_ARM_JOINTS = PANDA_SPEC.robot.actuated_joints
PANDA_FINGERS = dict(PANDA_SPEC.robot.held_joints)


@pytest.fixture(scope="module")
def panda():
    pybullet = pytest.importorskip("pybullet")
    import pybullet_data

    path = os.path.join(pybullet_data.getDataPath(), "franka_panda", "panda.urdf")
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(path, useFixedBase=True, physicsClientId=client)
    yield pybullet, client, body, read_urdf(path)
    pybullet.disconnect(client)


def pybullet_link_frames(pybullet, client, body, q: np.ndarray, fingers: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """PyBullet's URDF link frames (``worldLinkFramePosition/Orientation``) at joint positions ``q``."""
    frames = {}
    for index in range(pybullet.getNumJoints(body, physicsClientId=client)):
        info = pybullet.getJointInfo(body, index, physicsClientId=client)
        name = info[1].decode()
        value = q[PANDA_ARM_JOINTS.index(name)] if name in PANDA_ARM_JOINTS else (fingers if "finger" in name else 0.0)
        pybullet.resetJointState(body, index, value, physicsClientId=client)
    for index in range(pybullet.getNumJoints(body, physicsClientId=client)):
        link = pybullet.getJointInfo(body, index, physicsClientId=client)[12].decode()
        state = pybullet.getLinkState(body, index, computeForwardKinematics=True, physicsClientId=client)
        rotation = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        frames[link] = (np.array(state[4]), rotation)
    return frames


def test_panda_forward_kinematics_equal_pybullets_link_frames(panda):
    pybullet, client, body, tree = panda
    kinematics = KinematicTree(tree, PANDA_ARM_JOINTS, held={"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03})
    generator = np.random.default_rng(0)
    lower, upper = kinematics.lower.numpy(), kinematics.upper.numpy()
    q = generator.uniform(lower, upper, size=(20, 7))
    positions, rotations = kinematics(torch.as_tensor(q))
    assert positions.shape == (20, len(kinematics.links), 3) and rotations.shape == (20, len(kinematics.links), 3, 3)
    checked = 0
    for row in range(len(q)):
        for link, (position, rotation) in pybullet_link_frames(pybullet, client, body, q[row], 0.03).items():
            index = kinematics.link_index(link)
            np.testing.assert_allclose(positions[row, index].numpy(), position, atol=1e-6, err_msg=link)
            np.testing.assert_allclose(rotations[row, index].numpy(), rotation, atol=1e-6, err_msg=link)
            checked += 1
    assert checked == 20 * 12  # every joint's child link, arm, hand, fingers and grasp target


def test_panda_tree_and_limits_come_from_the_description(panda):
    _, _, _, tree = panda
    assert tree.root == "panda_link0" and len(tree.joints) == 12
    kinematics = KinematicTree(tree, PANDA_ARM_JOINTS)
    np.testing.assert_allclose(kinematics.lower[3], -3.0718, atol=0.1)  # joint 4 bends one way only
    assert float(kinematics.upper[3]) == 0.0 and float(kinematics.max_velocity[0]) == pytest.approx(2.175)


def test_kinematics_are_differentiable_in_q(panda):
    _, _, _, tree = panda
    kinematics = KinematicTree(tree, PANDA_ARM_JOINTS)
    q = torch.zeros(3, 7, dtype=torch.float64, requires_grad=True)
    positions, _ = kinematics(q)
    (gradient,) = torch.autograd.grad(positions[:, kinematics.link_index("panda_grasptarget")].sum(), q)
    assert torch.isfinite(gradient).all() and gradient.abs().sum() > 0


def test_rotation_helpers_are_rotations():
    rotation = rpy_matrix(0.3, -1.1, 2.0)
    torch.testing.assert_close(rotation @ rotation.T, torch.eye(3, dtype=torch.float64))
    x, y, z = torch.eye(3, dtype=torch.float64)
    quarter = rotation_about_axis(z, torch.tensor([torch.pi / 2], dtype=torch.float64))[0]
    torch.testing.assert_close(quarter @ x, y)


def two_link_urdf(folder, name: str, joint: str) -> str:
    """A URDF of links a and b joined by ``joint`` (XML), written to ``folder / name``."""
    path = folder / name
    path.write_text(f'<robot name="r"><link name="a"/><link name="b"/>{joint}</robot>')
    return path


def test_bad_trees_and_joint_names_are_refused(tmp_path):
    with pytest.raises(ValueError, match="exactly one root link"):
        read_urdf(two_link_urdf(tmp_path, "two_roots.urdf", ""))
    floating = '<joint name="j" type="floating"><parent link="a"/><child link="b"/></joint>'
    with pytest.raises(ValueError, match="type 'floating'"):
        read_urdf(two_link_urdf(tmp_path, "floating.urdf", floating))
    revolute = (
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 1"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2"/></joint>'
    )
    arm = two_link_urdf(tmp_path, "arm.urdf", revolute)
    tree = read_urdf(arm)
    with pytest.raises(ValueError, match="'k' is not a movable joint"):
        KinematicTree(tree, ["k"])
    with pytest.raises(ValueError, match=r"q must have shape \(B, 1\)"):
        KinematicTree(tree, ["j"])(torch.zeros(2, 3))


PANDA_SPHERES = {f"panda_link{i}": 3 for i in range(8)} | {"panda_hand": 3, "panda_leftfinger": 1, "panda_rightfinger": 1}


@pytest.mark.parametrize("fit", ["cover", "axis"])
def test_fitted_spheres_cover_every_collision_mesh_face(panda, fit):
    """Every point of a finer barycentric grid (16 steps per edge) on each link's collision mesh than
    the fit used (4) lies inside one of the link's spheres."""
    from sb3_rmp2.robots.collision_spheres import link_spheres, mesh_surface_points

    _, _, _, tree = panda
    spheres = link_spheres(tree, PANDA_SPHERES, fit=fit)
    for link, (centers, radii) in spheres.items():
        for mesh in tree.collisions[link]:
            points = mesh_surface_points(mesh, 16)
            clearance = (np.linalg.norm(points[:, None] - centers[None], axis=2) - radii).min(axis=1)
            assert clearance.max() <= 0, f"{link}: a mesh point {clearance.max():.4f} m outside every sphere"
        assert (radii > 0).all() and (radii < 0.2).all(), link


def test_the_cover_fit_is_tighter_than_the_axis_fit_on_the_bulky_links(panda):
    """k-means centres inside the volume give the Panda's links 0-6 (not long along one axis)
    spheres of at most 75 % of the axis fit's volume with as many spheres (measured: 30-71 %)."""
    from sb3_rmp2.robots.collision_spheres import link_spheres

    _, _, _, tree = panda
    cover, axis = (link_spheres(tree, PANDA_SPHERES, fit=fit) for fit in ("cover", "axis"))
    for link in [f"panda_link{i}" for i in range(7)]:
        assert len(cover[link][1]) == len(axis[link][1]) == 3
        assert (cover[link][1] ** 3).sum() <= 0.75 * (axis[link][1] ** 3).sum(), link
    again = link_spheres(tree, PANDA_SPHERES, fit="cover")  # no random start: a reloaded model gets the same spheres
    for link in cover:
        assert np.array_equal(again[link][0], cover[link][0]) and np.array_equal(again[link][1], cover[link][1])
    with pytest.raises(ValueError, match="fit must be one of"):
        link_spheres(tree, PANDA_SPHERES, fit="tight")


def panda_observations(count: int, seed: int = 0) -> torch.Tensor:
    """Random Panda observations: joints inside their limits, obstacles 0.3–0.9 m from the base."""
    from sb3_rmp2.robots.urdf_arm import robot_urdf

    tree = robot_urdf(PANDA_SPEC.robot)
    lower = np.array([tree.joint(name).lower for name in PANDA_ARM_JOINTS])
    upper = np.array([tree.joint(name).upper for name in PANDA_ARM_JOINTS])
    rng = np.random.default_rng(seed)
    q = rng.uniform(lower + 0.1, upper - 0.1, size=(count, 7))
    qd = rng.normal(0, 0.5, size=(count, 7))
    goal = rng.uniform([0.3, -0.5, 0.1], [0.7, 0.5, 0.8], size=(count, 3))
    direction = rng.normal(size=(count, 3, 3))
    centers = direction / np.linalg.norm(direction, axis=2, keepdims=True) * rng.uniform(0.3, 0.9, (count, 3, 1))
    centers[..., 2] = np.abs(centers[..., 2]) + 0.2
    radii = rng.uniform(0.03, 0.1, size=(count, 3))
    radii[0, 2] = -1.0  # an empty slot
    obstacles = np.concatenate([centers, radii[..., None]], axis=2).reshape(count, -1)
    return torch.as_tensor(np.concatenate([q, qd, goal, obstacles], axis=1))


# Direct on the one-pair graph takes ~55 s whatever the batch (its cost is the leaf coordinates'
# backward passes): slow, out of CI; test_robot_conformance checks Direct on the smaller robots.
@pytest.mark.parametrize("self_collision_pairs", [pytest.param("one pair", marks=pytest.mark.slow), "default"])
def test_every_backend_equals_direct_on_the_panda_graph(panda, self_collision_pairs):
    """Direct (one backward pass per leaf coordinate) against the fast backends; on the default
    graph (126 self-collision distances, ~2 min for Direct here) reverse against forward."""
    from sb3_rmp2.robots.urdf_arm import URDFArmGraph

    pairs = dict(self_collision_pairs=[("panda_link0", "panda_hand")]) if self_collision_pairs == "one pair" else {}
    reference = "direct" if pairs else "reverse"
    torch.manual_seed(0)
    graphs = {
        backend: URDFArmGraph(spec=PANDA_SPEC, backend=backend, max_action=None, **pairs)
        for backend in (reference, "reverse", "forward")
    }
    for graph in graphs.values():
        graph.load_state_dict(graphs[reference].state_dict())
    observation = panda_observations(6)
    with torch.no_grad():
        actions = {backend: graph(observation) for backend, graph in graphs.items()}
    assert torch.isfinite(actions[reference]).all() and actions[reference].shape == (6, 7)
    for backend in ("reverse", "forward"):
        torch.testing.assert_close(actions[backend], actions[reference], rtol=1e-9, atol=1e-9)


def test_rmp2_policy_finds_the_panda_graph_from_its_spec(panda):
    from gymnasium import spaces

    from sb3_rmp2.envs.observation_box import ReachingObservationBox
    from sb3_rmp2.policies import RMP2Policy
    from sb3_rmp2.robots.urdf_arm import URDFArmGraph

    spec = PANDA_SPEC
    observation_space = ReachingObservationBox(np.full(spec.size, -10.0), np.full(spec.size, 10.0), spec)
    policy = RMP2Policy(observation_space, spaces.Box(-1.0, 1.0, (7,)), lambda _: 1e-3)
    assert isinstance(policy.graph, URDFArmGraph)
    actions, _, _ = policy(panda_observations(4).float())
    assert actions.shape == (4, 7) and torch.isfinite(actions).all()


@pytest.mark.parametrize("fit", ["cover", "axis"])
def test_no_pybullet_contact_where_every_collision_sphere_is_clear(panda, fit):
    """Probe spheres at random places around random configurations: wherever the collision spheres
    (placed by our FK) are all clear of a probe, PyBullet finds no contact between the probe and the
    arm's collision meshes."""
    from sb3_rmp2.robots.collision_spheres import link_spheres

    pybullet, client, body, tree = panda
    kinematics = KinematicTree(tree, PANDA_ARM_JOINTS, held=PANDA_FINGERS)
    spheres = link_spheres(tree, PANDA_SPHERES, fit=fit)
    links = [kinematics.link_index(link) for link, (centers, _) in spheres.items() for _ in centers]
    local = np.concatenate([centers for centers, _ in spheres.values()])
    radii = np.concatenate([r for _, r in spheres.values()])
    rng = np.random.default_rng(1)
    lower, upper = kinematics.lower.numpy(), kinematics.upper.numpy()
    probe_radius = 0.03
    shape = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=probe_radius, physicsClientId=client)
    probe = pybullet.createMultiBody(0, shape, basePosition=[2, 2, 2], physicsClientId=client)
    clear_probes = touching = 0
    for _ in range(10):
        q = rng.uniform(lower, upper)
        pybullet_link_frames(pybullet, client, body, q, 0.04)  # sets the joints
        positions, rotations = kinematics(torch.as_tensor(q[None]))
        world = (positions[0, links] + (rotations[0, links] @ torch.as_tensor(local).unsqueeze(-1)).squeeze(-1)).numpy()
        for point in rng.uniform([-0.9, -0.9, 0.0], [0.9, 0.9, 1.2], size=(200, 3)):
            if (np.linalg.norm(world - point, axis=1) - radii - probe_radius).min() <= 0:
                continue
            clear_probes += 1
            pybullet.resetBasePositionAndOrientation(probe, point.tolist(), [0, 0, 0, 1], physicsClientId=client)
            touching += bool(pybullet.getClosestPoints(body, probe, 0.0, physicsClientId=client))
    pybullet.removeBody(probe, physicsClientId=client)
    assert clear_probes > 1000 and touching == 0


def test_attached_points_are_placed_by_their_links_frames(panda):
    """Points fixed on links (the Panda graph's end effector and sphere centres) through the
    anchor frames equal the link frames of ``forward`` applied to the points' offsets."""
    from sb3_rmp2.robots.kinematic_tree import AttachedPoints

    _, _, _, tree = panda
    kinematics = KinematicTree(tree, PANDA_ARM_JOINTS, held={"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03})
    links = ["panda_link0", "panda_link3", "panda_hand", "panda_leftfinger", "panda_grasptarget"]
    offsets = torch.tensor([[0.1, 0.0, 0.0], [0.0, -0.05, 0.02], [0.01, 0.02, 0.03], [0.0, 0.0, 0.04], [0.0, 0.0, 0.0]])
    points = AttachedPoints(kinematics, links, offsets)
    q = torch.as_tensor(np.random.default_rng(1).uniform(kinematics.lower, kinematics.upper, size=(5, 7)))
    positions, rotations = kinematics(q)
    indices = [kinematics.link_index(link) for link in links]
    expected = positions[:, indices] + (rotations[:, indices] @ offsets.double().unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(points(kinematics.anchor_frames(q)), expected, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match=r"offsets must have shape \(5, 3\)"):
        AttachedPoints(kinematics, links, offsets[:4])


@pytest.mark.slow  # two compiles of the Panda solve (no grad, then with grad): ~4 min on 2 cores
def test_the_panda_graph_compiles_and_equals_the_eager_reverse_solve(panda):
    """The Panda graph fell back to eager on every compile (a boolean-mask index, then a crash in
    Inductor's code for constants of the forward-mode kinematics); compiled it equals the eager
    reverse solve to round-off in actions and in gradients to every parameter (float64)."""
    import warnings

    from sb3_rmp2.robots.urdf_arm import URDFArmGraph

    torch.manual_seed(0)
    compiled = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="residual", compile_solve=True, max_action=None).double()
    reverse = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="residual", backend="reverse", max_action=None).double()
    reverse.load_state_dict(compiled.state_dict())
    observation = panda_observations(5)
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*torch.compile failed")
        with torch.no_grad():
            torch.testing.assert_close(compiled(observation), reverse(observation), rtol=1e-9, atol=1e-9)
        compiled(observation).square().sum().backward()
    reverse(observation).square().sum().backward()
    for (name, mine), theirs in zip(compiled.named_parameters(), reverse.parameters(), strict=True):
        assert theirs.grad.abs().max() > 0, name
        torch.testing.assert_close(mine.grad, theirs.grad, rtol=1e-9, atol=1e-9, msg=name)
    assert compiled.compile_solve is True  # nothing failed and fell back


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_the_panda_graph_runs_on_cuda_as_on_the_cpu(panda):
    from sb3_rmp2.robots.urdf_arm import URDFArmGraph

    torch.manual_seed(0)
    graph = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="residual", compile_solve=False)
    observation = panda_observations(8).float()
    with torch.no_grad():
        on_cpu = graph(observation)
        on_cuda = graph.to("cuda")(observation.to("cuda"))
    assert on_cuda.device.type == "cuda"
    torch.testing.assert_close(on_cuda.cpu(), on_cpu, rtol=1e-6, atol=1e-6)


def test_prismatic_revolute_and_held_joints_by_hand(tmp_path):
    """a -(revolute z, at x = 1)-> b -(prismatic x)-> c -(held revolute z, at x = 0.5)-> d."""
    joints = (
        '<joint name="turn" type="revolute"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1"/></joint>'
        '<joint name="slide" type="prismatic"><parent link="b"/><child link="c"/>'
        '<axis xyz="1 0 0"/><limit lower="0" upper="1" velocity="1"/></joint>'
        '<joint name="wrist" type="continuous"><parent link="c"/><child link="d"/><origin xyz="0.5 0 0"/>'
        '<axis xyz="0 0 1"/></joint>'
    )
    path = tmp_path / "slider.urdf"
    path.write_text(f'<robot name="r"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>{joints}</robot>')
    kinematics = KinematicTree(read_urdf(path), ["slide", "turn"], held={"wrist": torch.pi / 2})  # q's order differs
    q = torch.tensor([[0.3, torch.pi / 2]], dtype=torch.float64)  # slide 0.3, turn 90 degrees
    positions, rotations = kinematics(q)
    # b at (1, 0, 0) turned to face +y; c 0.3 along b's x (= +y); d 0.5 further, turned another 90 degrees.
    expected = {"b": (1.0, 0.0, 0.0), "c": (1.0, 0.3, 0.0), "d": (1.0, 0.8, 0.0)}
    for link, position in expected.items():
        torch.testing.assert_close(positions[0, kinematics.link_index(link)], torch.tensor(position, dtype=torch.float64))
    x_of_d = rotations[0, kinematics.link_index("d")] @ torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    torch.testing.assert_close(x_of_d, torch.tensor([-1.0, 0.0, 0.0], dtype=torch.float64), atol=1e-12, rtol=0)
