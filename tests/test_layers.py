"""The layering rules of docs/architecture.md, checked in fresh interpreters (``sys.modules``)."""

from __future__ import annotations

import configparser
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def run_python(code: str, cwd: Path = ROOT) -> str:
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, capture_output=True, text=True, timeout=300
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
        assert "gymnasium" not in sys.modules
        """
    )


@pytest.mark.parametrize(
    "first_import",
    ["from sb3_rmp2.envs import EPISODE_EVALUATION_TASKS", "import sb3_rmp2.envs.robot_registration", "import sb3_rmp2.envs.urdf_reach"],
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


def test_the_wheel_installs_envs_under_the_package_only():
    """setup.cfg's package list (what the wheel holds): sb3_rmp2.envs, through the sb3_rmp2/envs
    link to the top-level envs/ folder, and no top-level envs."""
    setuptools = pytest.importorskip("setuptools")
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")
    include = config["options.packages.find"]["include"].split()
    packages = setuptools.find_packages(where=ROOT, include=include)
    assert "sb3_rmp2.envs" in packages and "sb3_rmp2.rmp" in packages and "sb3_rmp2.npg" in packages
    assert not [package for package in packages if package == "envs" or package.startswith("envs.")]
    assert (ROOT / "sb3_rmp2" / "envs").resolve() == (ROOT / "envs").resolve()
