"""Save models with sb3_rmp2 0.2.0 (commit c1cfecb) for tests/test_saved_settings.py (tests/data/README.md)."""

import sys

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

import sb3_rmp2

assert sb3_rmp2.__version__ == "0.2.0", sb3_rmp2.__file__
out = sys.argv[1]
for name, env_id in (("point_reach", "sb3_rmp2/PointReach-v0"), ("panda", "sb3_rmp2/PandaReach-v0")):
    torch.manual_seed(0)
    model = PPO("RMP2Policy", env_id, n_steps=8, batch_size=8, seed=0)
    env = gym.make(env_id)
    observations = np.stack([env.reset(seed=k)[0] for k in range(4)])
    actions, _ = model.predict(observations, deterministic=True)
    model.save(f"{out}/{name}_0.2.0.zip")
    np.savez(f"{out}/{name}_0.2.0_actions.npz", observations=observations, actions=actions)
    print(name, sb3_rmp2.__version__, actions[0])
