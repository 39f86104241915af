# RL Zoo hyperparameters of sb3_rmp2 for TRPO: the settings `python train.py --algorithm trpo` uses
# (its default run: 30 iterations of 32 robots x 100 steps, RMP2Policy with the residual graph).
# `python -m sb3_rmp2.zoo train --algo trpo --env <id>` reads this file unless -conf names another.
default: &default
  policy: RMP2Policy
  policy_kwargs: "dict(log_std_init=0.0, graph='residual')"
  n_envs: 32
  n_steps: 100
  n_timesteps: 96000
  gamma: 0.99
  gae_lambda: 0.98
  stats_window_size: 32
  batch_size: 256
  target_kl: 0.01
sb3_rmp2/PointReach-v0:
  <<: *default
  env_kwargs: {collision_check: sampled}  # the paper's training-time check, as train.py
sb3_rmp2/PointReachOOD-v0:
  <<: *default
  env_kwargs: {collision_check: sampled}  # the paper's training-time check, as train.py
sb3_rmp2/PlanarArmReach-v0:
  <<: *default
sb3_rmp2/PandaReach-v0:
  <<: *default
sb3_rmp2/PandaReachOOD-v0:
  <<: *default
sb3_rmp2/IiwaReach-v0:
  <<: *default
sb3_rmp2/IiwaReachOOD-v0:
  <<: *default
