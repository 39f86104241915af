"""Robot files (``envs/robot_file.py``): what a file that cannot be read is told, and the
self-collision tool's write into one (whole or not at all)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sb3_rmp2.envs.robot_file import RobotFileError, read_robot_file, shipped_robot_file

VALID = """\
name = "arm"
urdf = "arm.urdf"
actuated_joints = ["j1", "j2"]
end_effector = "tip"
action_scale = 10.0

[collision]
spheres = { base = 2, tip = 1 }
self_collision_pairs = [
    ["base", "tip"],
]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        (VALID.replace('name = "arm"\n', ""), "name", "missing"),
        (VALID.replace('name = "arm"', 'name = "my arm"'), "name", "letters, digits"),
        (VALID + "colour = 3\n", "colour", "unknown key"),
        (VALID.replace("action_scale = 10.0", 'action_scale = "fast"'), "action_scale", "expected"),
        (VALID.replace("action_scale = 10.0", "action_scale = -1.0"), "action_scale", "positive"),
        (VALID.replace('["j1", "j2"]', '["j1", "j1"]'), "actuated_joints", "distinct"),
        (VALID.replace("tip = 1", "tip = 0"), "collision.spheres.tip", ">= 1"),
        (VALID.replace('["base", "tip"]', '["base"]'), "collision.self_collision_pairs", "pairs"),
        (VALID.replace("[collision]", '[collision]\nsphere_fit = "tight"'), "collision.sphere_fit", "'cover', 'axis'"),
    ],
)
def test_a_bad_key_is_refused_with_the_file_and_the_key_named(tmp_path, text, key, expected):
    path = write(tmp_path, text)
    with pytest.raises(RobotFileError) as error:
        read_robot_file(path, check_urdf=False)
    message = str(error.value)
    assert str(path) in message and key in message and expected in message, message


def test_a_missing_urdf_names_the_key_and_a_missing_file_is_not_found(tmp_path):
    path = write(tmp_path, VALID)
    assert read_robot_file(path, check_urdf=False).actuated_joints == ("j1", "j2")
    assert read_robot_file(path, check_urdf=False).sphere_fit == "cover"  # a file's default
    with pytest.raises(RobotFileError, match="urdf"):
        read_robot_file(path)  # arm.urdf is not beside it
    with pytest.raises(FileNotFoundError, match=r"nothing\.toml"):
        read_robot_file(tmp_path / "nothing.toml")
    with pytest.raises(RobotFileError, match="not a TOML file"):
        read_robot_file(write(tmp_path, "name = \n"), check_urdf=False)


def test_the_tool_replaces_the_pairs_whole_and_leaves_a_file_it_cannot_read_as_it_was(tmp_path):
    from sb3_rmp2.robots.self_collision import write_pairs

    path = write(tmp_path, VALID)
    write_pairs(path, [("base", "tip"), ("j1link", "tip")])
    written = path.read_text()
    assert written.count("self_collision_pairs") == 1 and "[\n" not in written.split("self_collision_pairs")[1][:5]
    assert read_robot_file(path, check_urdf=False).self_collision_pairs == (("base", "tip"), ("j1link", "tip"))
    broken = VALID + "colour = 3\n"
    path.write_text(broken)
    with pytest.raises(RobotFileError, match="colour"):
        write_pairs(path, [("base", "tip")])
    assert path.read_text() == broken and not list(tmp_path.glob("*.tmp"))


def test_the_shipped_files_read():
    for name in ("panda", "iiwa"):
        assert read_robot_file(shipped_robot_file(name), check_urdf=False).name == name
    with pytest.raises(ValueError, match="shipped: \\['iiwa', 'panda'\\]"):
        shipped_robot_file("ur5")
