"""The layering rules of docs/architecture.md, checked in fresh interpreters (``sys.modules``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def run_python(code: str, cwd: Path = ROOT, pythonpath: Path | None = None) -> str:
    environment = None if pythonpath is None else {**os.environ, "PYTHONPATH": str(pythonpath)}
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, capture_output=True, text=True, timeout=300, env=environment
    )
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_the_math_core_loads_neither_sb3_nor_gymnasium_nor_the_envs():
    run_python(
        """
        import pkgutil, sys
        from sb3_rmp2 import rmp2, RMPGraph, LearnedGoalRMP
        import sb3_rmp2.rmp
        for module in pkgutil.walk_packages(sb3_rmp2.rmp.__path__, "sb3_rmp2.rmp."):
            __import__(module.name)
        forbidden = ("stable_baselines3", "gymnasium", "sb3_rmp2.envs", "sb3_rmp2.robots")
        loaded = [name for name in forbidden if name in sys.modules]
        assert not loaded, loaded
        """
    )


def test_the_envs_load_neither_torch_nor_sb3():
    run_python(
        """
        import sys
        import gymnasium as gym
        import sb3_rmp2.envs
        gym.make("sb3_rmp2/PointReach-v0").reset(seed=0)
        gym.make("sb3_rmp2/PlanarArmReach-v0").reset(seed=0)
        loaded = [name for name in ("torch", "stable_baselines3") if name in sys.modules]
        assert not loaded, loaded
        """
    )


def test_the_specs_import_the_standard_library_only_and_the_robots_no_gymnasium():
    run_python(
        """
        import sys
        import sb3_rmp2.envs.spec, sb3_rmp2.envs.robot_file
        loaded = [name for name in ("numpy", "gymnasium", "torch") if name in sys.modules]
        assert not loaded, loaded
        from sb3_rmp2.envs.spec import DEFAULT_SPEC, URDFReachSpec
        from sb3_rmp2.robots import robot_for_spec
        for spec in (DEFAULT_SPEC, URDFReachSpec.shipped("iiwa")):
            robot_for_spec(spec).make_graph(spec)
        # A graph that plans steps the env's numpy core, and still loads no Gymnasium.
        import torch
        from sb3_rmp2.envs.spec import PlanarArmSpec
        from sb3_rmp2.robots.planar_arm import PlanarArmGraph
        graph = PlanarArmGraph(PlanarArmSpec(), goal_rmp="attractor", rollout_candidates=[{}], rollout_config={"horizon": 2})
        observation = torch.zeros(1, PlanarArmSpec().size)
        observation[0, PlanarArmSpec().obstacles] = torch.tensor([0.0, 0.0, -1.0] * 3)  # empty slots
        graph(observation)
        assert "sb3_rmp2.envs.planar_arm_core" in sys.modules and "gymnasium" not in sys.modules
        """
    )


@pytest.mark.parametrize(
    "first_import",
    [
        "from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS",
        "import sb3_rmp2.envs.robot_registration",
        "import sb3_rmp2.envs.urdf_reach",
    ],
)
def test_any_envs_module_can_be_the_first_import_and_the_ids_are_registered(first_import):
    """The registration runs inside Gymnasium's first import; a module that it reads must not be
    half-built then (a circular import)."""
    run_python(
        first_import
        + """
import gymnasium as gym
from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS, EVALUATION_TASKS
assert "sb3_rmp2/IiwaReach-v0" in EPISODE_EVALUATION_TASKS and "sb3_rmp2/PointReach-v0" in EVALUATION_TASKS
gym.make("sb3_rmp2/PointReach-v0").reset(seed=0)
"""
    )


def test_import_envs_from_the_repository_root_is_refused():
    """A second copy of every env class (``envs.spec.PointReachSpec`` beside ``sb3_rmp2.envs.spec``'s)."""
    result = subprocess.run([sys.executable, "-c", "import envs"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode != 0 and "import sb3_rmp2.envs, not 'envs'" in result.stderr


@pytest.mark.parametrize("order", ["sb3_rmp2 first", "libraries first"])
def test_import_sb3_rmp2_registers_envs_and_the_policy_alias_in_any_order(order):
    libraries = "import gymnasium as gym\nfrom stable_baselines3 import PPO\n"
    ours = "import sb3_rmp2\n"
    code = (ours + libraries if order == "sb3_rmp2 first" else libraries + ours) + textwrap.dedent(
        """
        assert "RMP2Policy" in PPO.policy_aliases
        env = gym.make("sb3_rmp2/PlanarArmReach-v0")
        print(type(PPO("RMP2Policy", env, n_steps=8, batch_size=8).policy.graph).__name__)
        """
    )
    assert run_python(code).strip() == "PlanarArmGraph"


def test_the_policy_module_can_be_the_first_import():
    """It crashed (a circular import: its SB3 import ran the alias hook on the half-built module)."""
    run_python(
        """
        from sb3_rmp2.policies import RMP2Policy
        from stable_baselines3 import PPO
        assert PPO.policy_aliases["RMP2Policy"] is RMP2Policy
        """
    )


def test_a_users_own_envs_package_does_not_shadow_ours(tmp_path):
    (tmp_path / "envs").mkdir()
    (tmp_path / "envs" / "__init__.py").write_text("USERS = True\n")
    run_python(
        """
        import gymnasium as gym
        import sb3_rmp2
        import envs
        assert envs.USERS
        gym.make("sb3_rmp2/PointReach-v0").reset(seed=0)
        """,
        cwd=tmp_path,
    )


def copy_of_the_sources(destination: Path) -> Path:
    """What a build reads (the package, the envs, the metadata), the sb3_rmp2/envs link kept a link."""
    for name in ("sb3_rmp2", "envs"):
        shutil.copytree(ROOT / name, destination / name, symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("setup.cfg", "pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, destination / name)
    return destination


USE_THE_INSTALLED_COPY = """
    import pathlib, sys
    import gymnasium as gym
    import sb3_rmp2, sb3_rmp2.envs
    from sb3_rmp2.envs.spec import URDFReachSpec
    where = pathlib.Path("{where}").resolve()
    assert pathlib.Path(sb3_rmp2.envs.__file__).resolve().is_relative_to(where), sb3_rmp2.envs.__file__
    assert URDFReachSpec.shipped("iiwa").robot.name == "iiwa"
    assert "sb3_rmp2/IiwaReach-v0" in sb3_rmp2.envs.EPISODE_EVALUATION_TASKS
    gym.make("sb3_rmp2/PointReach-v0").reset(seed=0)
    """


def test_the_wheel_holds_the_envs_and_the_robot_files_under_the_package_only(tmp_path):
    """Built and installed (into a folder on PYTHONPATH, the venv's dependencies beside it), the
    wheel has sb3_rmp2/envs with its robot files, no top-level envs, and runs from elsewhere."""
    sources = copy_of_the_sources(tmp_path / "sources")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    build = [*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", tmp_path / "wheel", sources]
    subprocess.run(build, check=True, timeout=300)
    (wheel,) = (tmp_path / "wheel").glob("sb3_rmp2-*.whl")
    site = tmp_path / "site"
    subprocess.run([*pip, "install", "--no-deps", "--target", site, wheel], check=True, timeout=300)
    assert (site / "sb3_rmp2" / "envs" / "robots" / "iiwa.toml").is_file() and not (site / "envs").exists()
    assert (site / "sb3_rmp2" / "zoo" / "hyperparams" / "npg.py").is_file()
    run_python(USE_THE_INSTALLED_COPY.format(where=site), cwd=tmp_path, pythonpath=site)


def test_a_checkout_without_the_link_finds_the_envs_folder(tmp_path):
    """Git without symlinks (Windows' default) writes the link as a small text file."""
    checkout = copy_of_the_sources(tmp_path / "checkout")
    (checkout / "sb3_rmp2" / "envs").unlink()
    (checkout / "sb3_rmp2" / "envs").write_text("../envs")
    run_python(USE_THE_INSTALLED_COPY.format(where=checkout / "envs"), cwd=tmp_path, pythonpath=checkout)
