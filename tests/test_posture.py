"""The posture RMP (``sb3_rmp2/rmp/posture.py``) and a robot file's ``[posture]``: read, checked,
built into the URDF arm's graph, switched off, and absent from a description saved before it
(which also keeps its axis-fitted spheres)."""

from __future__ import annotations

import dataclasses
import pickle

import pytest
import torch

pytest.importorskip("pybullet_data")  # the Panda's URDF

from sb3_rmp2.envs.robot_file import RobotFileError, read_robot_file
from sb3_rmp2.envs.spec import URDFReachSpec
from sb3_rmp2.rmp.posture import PostureRMP
from sb3_rmp2.robots.urdf_arm import URDFArmGraph

PANDA_SPEC = URDFReachSpec.shipped("panda")
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)

ARM = """\
name = "arm"
urdf = "arm.urdf"
actuated_joints = ["j1", "j2"]
end_effector = "tip"

[posture]
target = { j2 = 0.5, j1 = -0.25 }
weight = 2.0
"""


def test_the_posture_pulls_each_joint_towards_its_target_with_a_constant_metric():
    posture = PostureRMP([0.0, 1.0], weight=2.0, gain=3.0, alpha=1.0, eta=0.0)
    q = torch.tensor([[0.0, 0.0], [0.0, 1.0]], dtype=torch.float64)
    metric, force = posture.bind_batch(q)(q, torch.zeros_like(q))
    assert torch.equal(metric, 2.0 * torch.eye(2, dtype=torch.float64).expand(2, 2, 2))
    assert force[0, 1] > 0 and force[0, 0] == 0  # towards q2 = 1
    assert torch.allclose(force[1], torch.zeros(2, dtype=torch.float64))  # at the target: no pull
    for dtype in (torch.float32, torch.float64):  # on the target exactly: finite in both
        at_target = torch.tensor([[0.0, 1.0]], dtype=dtype)
        assert all(torch.isfinite(t).all() for t in posture.bind_batch(at_target)(at_target, torch.zeros_like(at_target)))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (dict(target=[]), "target must be a non-empty"),
        (dict(target=[float("nan")]), "target must be a non-empty"),
        (dict(target=[0.0], weight=0.0), "weight must be a finite number > 0"),
        (dict(target=[0.0], gain=-1.0), "gain must be a finite number >= 0"),
    ],
)
def test_bad_posture_arguments_are_refused_by_name(arguments, message):
    with pytest.raises(ValueError, match=message):
        PostureRMP(**arguments)
    with pytest.raises(ValueError, match=r"q must have shape \(B, 2\)"):
        PostureRMP([0.0, 0.0]).bind_batch(torch.zeros(1, 3))


def test_a_robot_files_posture_is_read_in_joint_order(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(ARM)
    assert read_robot_file(path, check_urdf=False).posture == (("target", (-0.25, 0.5)), ("weight", 2.0))
    for text, key, expected in [
        (ARM.replace("j2 = 0.5, ", ""), "posture.target", "an angle for each of ['j1', 'j2']"),
        (ARM.replace("weight = 2.0", "weight = -2.0"), "posture.weight", ">= 0"),
        (ARM.replace("weight = 2.0", "colour = 2.0"), "posture.colour", "unknown key"),
        (ARM.replace("target = { j2 = 0.5, j1 = -0.25 }\n", ""), "posture.target", "missing"),
    ]:
        path.write_text(text)
        with pytest.raises(RobotFileError) as error:
            read_robot_file(path, check_urdf=False)
        assert key in str(error.value) and expected in str(error.value), str(error.value)


def panda_observation(dtype: torch.dtype) -> torch.Tensor:
    graph = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="attractor")
    observation = torch.zeros(2, PANDA_SPEC.size, dtype=dtype)
    observation[:, :7] = ((graph.lower + graph.upper) / 2).to(dtype)
    observation[1, :7] = torch.tensor(READY, dtype=dtype)  # at the posture's target
    observation[:, 14:17] = torch.tensor([0.4, 0.0, 0.5], dtype=dtype)
    observation[:, 20::4] = -1.0  # empty obstacle slots
    return observation


def test_the_panda_graph_has_the_files_posture_and_it_changes_the_motion():
    assert dict(PANDA_SPEC.robot.posture)["target"] == READY
    with_posture = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="attractor")
    without = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="attractor", posture_kwargs={"weight": 0})
    assert with_posture.posture is not None and without.posture is None
    stiffer = URDFArmGraph(spec=PANDA_SPEC, goal_rmp="attractor", posture_kwargs={"gain": 30.0})
    assert stiffer.posture.target == READY and stiffer.posture.attractor.gain == 30.0
    for dtype in (torch.float32, torch.float64):
        observation = panda_observation(dtype)
        with torch.no_grad():
            actions = [graph(observation) for graph in (with_posture, without)]
        assert all(torch.isfinite(action).all() for action in actions)
        assert not torch.allclose(actions[0][0], actions[1][0])  # away from the posture it pulls


def test_a_description_saved_before_posture_and_sphere_fit_builds_its_old_graph():
    state = dict(vars(PANDA_SPEC.robot))
    del state["posture"], state["sphere_fit"]
    old = object.__new__(type(PANDA_SPEC.robot))
    object.__setattr__(old, "__dict__", state)  # what unpickling a description of an older version gives
    old = pickle.loads(pickle.dumps(old))
    assert old.posture == () and old.sphere_fit == "axis" and PANDA_SPEC.robot.sphere_fit == "cover"
    specs = [dataclasses.replace(PANDA_SPEC, robot=robot) for robot in (old, PANDA_SPEC.robot)]
    graphs = [URDFArmGraph(spec=spec, goal_rmp="attractor") for spec in specs]
    assert graphs[0].posture is None
    assert not torch.allclose(graphs[0].sphere_radii, graphs[1].sphere_radii)  # the spheres it was trained with


def test_bad_posture_kwargs_name_the_joint_or_the_key():
    with pytest.raises(ValueError, match=r"the target of panda_joint6 \(0.0\) lies outside its joint limits \[0.75"):
        URDFArmGraph(spec=PANDA_SPEC, posture_kwargs={"target": [0.0] * 7})
    with pytest.raises(ValueError, match="target must have 7 joint positions"):
        URDFArmGraph(spec=PANDA_SPEC, posture_kwargs={"target": [0.0] * 3})
    with pytest.raises(ValueError, match="unknown key 'stiffness'"):
        URDFArmGraph(spec=PANDA_SPEC, posture_kwargs={"stiffness": 1.0})
    no_posture = dataclasses.replace(PANDA_SPEC, robot=dataclasses.replace(PANDA_SPEC.robot, posture=()))
    assert URDFArmGraph(spec=no_posture).posture is None
    with pytest.raises(ValueError, match="posture_kwargs needs a target"):
        URDFArmGraph(spec=no_posture, posture_kwargs={"weight": 1.0})
