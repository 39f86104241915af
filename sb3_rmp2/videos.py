"""Evaluation episodes a person can watch: ``train.py evaluate MODEL --video N`` writes N episodes
of each task distribution as an animated GIF beside the model.

The envs render themselves (``render_mode="rgb_array"``: the point robot and the arm with the
package's numpy rasteriser, the Panda with PyBullet's TinyRenderer, no display needed), so
Gymnasium's ``RecordVideo`` and RL Zoo's ``record_video`` work on them too; GIFs need only
Pillow, which matplotlib already brings, where an MP4 would need ffmpeg.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["record_episodes", "write_evaluation_videos", "write_gif"]


def record_episodes(
    model: Any, env_id: str, env_kwargs: dict[str, Any], episodes: int, seed: int
) -> tuple[list[np.ndarray], float]:
    """The frames ``(H, W, 3)`` uint8 of ``episodes`` deterministic episodes on ``env_id``, the
    tasks of seeds ``seed, seed + 1, ...`` (the first frame of each episode, then one per step),
    and the env's frame rate."""
    import gymnasium as gym

    env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
    fps = float(env.metadata.get("render_fps", 10))
    frames = []
    try:
        for episode in range(episodes):
            observation, _ = env.reset(seed=seed + episode)
            frames.append(env.render())
            done = False
            while not done:
                action, _ = model.predict(observation, deterministic=True)
                observation, _, terminated, truncated, _ = env.step(action)
                frames.append(env.render())
                done = terminated or truncated
    finally:
        env.close()
    return frames, fps


def write_gif(frames: list[np.ndarray], path: Path, fps: float) -> Path:
    """An animated GIF of ``frames`` at ``fps`` frames a second, looping."""
    from PIL import Image

    if not frames:
        raise ValueError("write_gif needs at least one frame")
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return Path(path)


def write_evaluation_videos(
    model: Any, env_id: str, env_kwargs: dict[str, Any], directory: Path, episodes: int, seed: int
) -> list[Path]:
    """``video_<label>.gif`` in ``directory`` for each evaluation distribution of ``env_id``."""
    from sb3_rmp2.training import evaluation_tasks

    if episodes < 1:
        raise ValueError(f"--video must be >= 1 episodes, got {episodes}")
    written = []
    for label, (eval_id, arguments) in evaluation_tasks(env_id).items():
        frames, fps = record_episodes(model, eval_id, {**env_kwargs, **arguments}, episodes, seed)
        written.append(write_gif(frames, Path(directory) / f"video_{label}.gif", fps))
    return written
