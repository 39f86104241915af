"""One interface for every reaching robot's batched task, and the Gymnasium env built on it.

A robot's task (:class:`ReachingTask`) holds its config and says how N robots' tasks are drawn,
stepped, observed and drawn on screen, all on one batch of arrays with a leading dimension N
(a ``TaskRows`` dataclass). :class:`ReachingEnv` runs a task with N = 1 as a Gymnasium env;
``sb3_rmp2.vec_env.ReachingVecEnv`` runs the same task with N robots as an SB3 ``VecEnv``, with
one random generator per robot drawn in the same order, so the two agree step by step.
A new robot implements a ``ReachingTask`` and subclasses ``ReachingEnv``; the bookkeeping
(seeding, options, trails, rendering, episode ends) is shared.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from .observation_box import ReachingObservationBox
from .spec import ReachingSpec
from .task_batch import TaskRows, Transition, check_actions, refuse_horizon

__all__ = ["ReachingEnv", "ReachingTask"]


class ReachingTask(abc.ABC):
    """A robot's reaching task on a batch of N robots. Subclasses set :attr:`config_class` and
    implement the abstract methods; ``config`` is a frozen dataclass with at least ``horizon``
    and ``task_spec`` (a :class:`ReachingSpec`)."""

    config_class: ClassVar[type]

    def __init__(self, config) -> None:
        if not isinstance(config, self.config_class):
            raise TypeError(f"config must be a {self.config_class.__name__}, got {type(config).__name__}")
        self.config = config

    @classmethod
    def from_arguments(cls, **arguments: Any) -> ReachingTask:
        """The task of an env's keyword arguments (fields of the config), unknown names refused."""
        unknown = set(arguments) - set(cls.config_class.__dataclass_fields__)
        if unknown:
            raise TypeError(
                f"unknown env arguments {sorted(unknown)}; the arguments are the fields of {cls.config_class.__name__}"
            )
        return cls(cls.config_class(**arguments))

    @property
    def task_spec(self) -> ReachingSpec:
        return self.config.task_spec

    @property
    def horizon(self) -> int:
        """Steps per episode, registered as ``max_episode_steps``."""
        return self.config.horizon

    @property
    @abc.abstractmethod
    def view(self) -> float:
        """Half-width of the square, in metres, that renders and trajectory plots show."""

    @abc.abstractmethod
    def observation_space(self) -> ReachingObservationBox:
        """The observation box, carrying :attr:`task_spec`."""

    def action_space(self) -> gym.spaces.Box:
        """Normalised: the acceleration is ``task_spec.action_scale * action``."""
        return gym.spaces.Box(-1.0, 1.0, shape=(self.task_spec.configuration_dim,), dtype=np.float32)

    @abc.abstractmethod
    def empty(self, n: int) -> TaskRows:
        """A batch of ``n`` placeholder tasks."""

    @abc.abstractmethod
    def sample(self, rng: np.random.Generator, options: dict[str, Any] | None) -> TaskRows:
        """One robot's task (a batch of one), all randomness from ``rng``; ``options`` from ``reset``."""

    @abc.abstractmethod
    def step(self, tasks: TaskRows, actions: np.ndarray, generators: Sequence[np.random.Generator]) -> Transition:
        """Step every robot in place with checked actions ``(N, d)``; ``generators``: one per robot."""

    @abc.abstractmethod
    def observe(self, tasks: TaskRows) -> np.ndarray:
        """Flat float32 observations ``(N, task_spec.size)``."""

    @abc.abstractmethod
    def robot_positions(self, observations: np.ndarray) -> np.ndarray:
        """Where each robot is in the workspace, ``(N, size) -> (N, w)``: a point, an end effector."""

    @abc.abstractmethod
    def render(self, tasks: TaskRows, index: int, trail: list[np.ndarray]) -> np.ndarray:
        """Robot ``index``'s scene as an ``(H, W, 3)`` uint8 image; ``trail``: its past positions."""


class ReachingEnv(gym.Env):
    """A :class:`ReachingTask` with one robot as a Gymnasium env. Subclasses set ``task_class``
    and may override :meth:`make_task` (e.g. for named variants).

    ``reset(options=...)`` passes its options to the task; ``info`` holds ``collision``,
    ``distance_to_goal`` and ``is_success``; episodes end at ``gym.make``'s ``max_episode_steps``
    (or on the task's termination).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}
    task_class: ClassVar[type[ReachingTask]]

    def __init__(self, render_mode: str | None = None, **arguments: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        refuse_horizon(arguments)  # a vec env truncates itself at the config's horizon; a Gymnasium env does not
        self.task = self.make_task(**arguments)
        self.config = self.task.config
        self.task_spec = self.task.task_spec
        self.observation_space = self.task.observation_space()
        self.action_space = self.task.action_space()
        self.render_mode = render_mode
        self.tasks = self.task.empty(1)
        self.trail: list[np.ndarray] = []
        self._figure = None

    @classmethod
    def make_task(cls, **arguments: Any) -> ReachingTask:
        return cls.task_class.from_arguments(**arguments)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.tasks = self.task.sample(self.np_random, options)
        observation = self.task.observe(self.tasks)
        self.trail = [self.task.robot_positions(observation)[0]] if self.render_mode is not None else []
        return observation[0], {}

    def step(self, action):
        actions = check_actions(action, None, self.action_space.shape[0])
        transition = self.task.step(self.tasks, actions, [self.np_random])
        observation = self.task.observe(self.tasks)
        if self.render_mode is not None:  # the trail is drawn only
            self.trail.append(self.task.robot_positions(observation)[0])
        if self.render_mode == "human":
            self.render()
        return observation[0], float(transition.reward[0]), bool(transition.terminated[0]), False, transition.info(0)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        image = self.task.render(self.tasks, 0, self.trail)
        if self.render_mode == "rgb_array":
            return image
        return self._show(image)

    def _show(self, image: np.ndarray) -> None:
        import matplotlib.pyplot as plt  # only "human" rendering needs a window

        if self._figure is None:
            self._figure, axis = plt.subplots()
            axis.set_axis_off()
            self._artist = axis.imshow(image)
        else:
            self._artist.set_data(image)
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
